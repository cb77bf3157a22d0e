"""Issue 21, items 6-9 of "Found": names are bounded and escaped, the
``--scheduler`` forms and unsupported Mitsuba variants are one-line errors,
and messages say what is wrong (a FIFO, a directory, a device; a string
where a number belongs; a mesh outside the scene's folder; an OBJ line that
does not parse, without its contents)."""

import copy
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cli.main import main
from conftest import REPO, one_error_line
from methods.scene import SceneError
from methods.scene_file import MAX_NAME_LENGTH, load_scene, outside_meshes, scene_from_dict
from test_cli_errors import SCENE, matrix_file, replaced, scene_file

EXE = REPO / ".venv" / "bin" / "penumbra"
CMD = [str(EXE)] if EXE.exists() else [sys.executable, "-m", "cli.main"]
TRI = "v 0 0 1\nv 1 0 1\nv 0 1 1\nf 1 2 3\n"


def one_line_error(capsys, code, argv, *words):
    """``main(argv)`` exits ``code`` with one line ``penumbra: error: ...`` holding every word."""
    assert main(argv) == code
    return one_error_line(capsys, *words)


def mesh_scene(tmp, mesh_path, name="s.toml"):
    return scene_file(tmp, SCENE + f'[[objects]]\ntype = "mesh"\npath = "{mesh_path}"\nmaterial = "floor"\n', name)


# --- item 6: names -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("where", ["scene", "object", "material"])
@pytest.mark.parametrize("bad, words", [
    ("x" * (MAX_NAME_LENGTH + 1), [f"too long: {MAX_NAME_LENGTH + 1} characters (at most {MAX_NAME_LENGTH})"]),
    ("red\x1b[31mname", ["control character U+001B at position 3"]),
    ("two\nlines", ["control character U+000A at position 3"]),
    ("abc\u202eevil", ["control character U+202E at position 3"]),  # a bidirectional override (Cf)
])
def test_names_are_bounded_and_printable(base_scene_dict, where, bad, words):
    d = copy.deepcopy(base_scene_dict)
    if where == "scene":
        d["name"], field = bad, "s.toml: name: "
    elif where == "object":
        d["objects"][0]["name"], field = bad, "s.toml: objects[0].name: "
    else:
        d["materials"][bad] = d["materials"].pop("floor")
        for o in d["objects"]:
            o["material"] = bad
        field = "s.toml: materials: material 1 (in file order): its name "
    with pytest.raises(SceneError) as err:
        scene_from_dict(d, source="s.toml")
    message = str(err.value)
    assert message.startswith(field), message
    assert all(w in message for w in words), message
    assert bad not in message  # the name itself is not echoed (no escape sequence reaches the terminal)


def test_a_name_of_the_longest_length_is_accepted(base_scene_dict):
    d = copy.deepcopy(base_scene_dict)
    d["name"] = "ü" * MAX_NAME_LENGTH  # characters, not bytes
    assert scene_from_dict(d).name == d["name"]


def test_the_stem_that_stands_in_for_a_missing_name_is_bounded_too(tmp_path):
    path = tmp_path / ("s" * 200 + ".toml")
    path.write_text(SCENE.replace('name = "tiny"\n', ""))
    with pytest.raises(SceneError, match=r": name: too long: 200 characters .*file name's stem stands in"):
        load_scene(path)


def test_matrix_and_group_names_are_bounded(tmp_path, capsys):
    long = "m" * (MAX_NAME_LENGTH + 1)
    path = matrix_file(tmp_path)
    Path(path).write_text(Path(path).read_text().replace('name = "m"', f'name = "{long}"'))
    one_line_error(capsys, 2, ["run", path, "--out", str(tmp_path / "o")], "m.toml: name: too long")
    path = matrix_file(tmp_path, group_extra='name = "g\\u0007"')
    one_line_error(capsys, 2, ["run", path, "--out", str(tmp_path / "o")], "m.toml: group[0].name",
                   "control character U+0007")
    assert not (tmp_path / "o").exists()


def test_long_folder_names_are_shortened_with_a_hash():
    from infra.paths import MAX_NAME_PART, safe_name

    a, b = "a" * 120 + "1", "a" * 120 + "2"
    assert len(safe_name(a)) == MAX_NAME_PART and safe_name(a) != safe_name(b)
    assert re.fullmatch(r"a{67}-[0-9a-f]{12}", safe_name(a))
    assert safe_name("x" * MAX_NAME_PART) == "x" * MAX_NAME_PART  # up to the limit: unchanged
    assert safe_name("../../escaped", "f") == "_.._escaped"


def test_render_scenes_refuses_a_bad_name_before_rendering_anything(tmp_path, capsys):
    good = scene_file(tmp_path, name="a.toml")
    bad = scene_file(tmp_path, replaced('name = "tiny"', f'name = "{"n" * 300}"'), name="b.toml")
    one_line_error(capsys, 2, ["render-scenes", good, bad, "--out", str(tmp_path / "o")],
                   "b.toml: name: too long: 300 characters")
    assert not (tmp_path / "o").exists()


def test_render_scenes_writes_a_long_name_into_a_short_folder(tmp_path, capsys):
    name = "<b>|" + "z" * (MAX_NAME_LENGTH - 4)
    scene = scene_file(tmp_path, replaced('name = "tiny"', f'name = "{name}"'))
    assert main(["render-scenes", scene, "--out", str(tmp_path / "o")]) == 0
    [folder] = (tmp_path / "o").iterdir()
    assert len(folder.name) == 80 and folder.name.startswith("_b__zzz") and (folder / "result.json").is_file()


HOSTILE = '<script>alert(1)</script> | <img src=x onerror=alert(2)> & ' + "y" * 60


def test_report_escapes_names_in_index_md_and_keeps_file_names_short(tmp_path, capsys):
    """A store whose scene, matrix and group names are HTML and table syntax:
    ``index.md`` copies them escaped, every file of the report has a short
    name, and ``report`` prints the page's path, index.html."""
    text = (REPO / "scenes" / "fig15.toml").read_text().replace("[256, 256]", "[16, 16]")
    text = re.sub(r'^name = .*$', lambda m: f'name = "{HOSTILE}"', text, count=1, flags=re.M)
    (tmp_path / "s.toml").write_text(text)
    (tmp_path / "m.toml").write_text(
        f'name = "m | <b>bold</b>"\n[truth]\nspp = 0\n[timing]\nrepeats = 1\n[[group]]\nname = "<i>g</i>"\n'
        f'scenes = ["{tmp_path / "s.toml"}"]\n[group.methods.exact]\n[group.methods.point_sampling]\n'
        "points = [2, 4]\n")
    store = tmp_path / "store"
    assert main(["run", str(tmp_path / "m.toml"), "--out", str(store)]) == 0
    capsys.readouterr()
    assert main(["report", str(store)]) == 0
    out = capsys.readouterr().out
    assert f"report: {store / 'report' / 'index.html'} " in out, out
    index = (store / "report" / "index.md").read_text()
    for raw in ("<script", "<img", "<b>", "<i>", "& y"):
        assert raw not in index, raw
    assert "&lt;script&gt;alert(1)&lt;/script&gt; \\| &lt;img src=x onerror=alert(2)&gt; &amp; yyy" in index
    assert "# penumbra report: m \\| &lt;b&gt;bold&lt;/b&gt;" in index
    # every table row has as many unescaped cell separators as its header
    for table in re.findall(r"(?m)((?:^\|.*\|\n)+)", index):
        rows = table.splitlines()
        widths = {len(re.findall(r"(?<!\\)\|", r)) for r in rows}
        assert len(widths) == 1, rows
    names = [p.name for p in (store / "report").rglob("*")]
    assert (store / "report" / "index.html").is_file()
    assert max(len(n.encode()) for n in names) < 160, max(names, key=len)
    assert any(n.startswith("images__script_alert_1_") and re.search(r"-[0-9a-f]{12}_16x16\.png$", n) for n in names)


def test_md_escape():
    from reports.table import Table, md_escape

    assert md_escape("a|b<c>&d\ne") == "a\\|b&lt;c&gt;&amp;d e"
    assert md_escape("x\\|y") == "x\\\\\\|y"  # a backslash cannot cancel the pipe's escape
    assert Table(["<h>"], [["<td>|"]]).markdown() == "| &lt;h&gt; |\n|---|\n| &lt;td&gt;\\| |\n"


# --- item 7: --scheduler and variants ------------------------------------------------------------------------------


@pytest.mark.parametrize("address, words", [
    ("nonsense", ["--scheduler 'nonsense': no port"]),
    ("tcp://h:abc", ["port 'abc' is not a number in 1..65535"]),
    ("tcp://h:0", ["port '0' is not a number in 1..65535"]),
    ("inproc://x", ["protocol 'inproc://' is not supported"]),
    ("ucx://h:1234", ["protocol 'ucx://' is not supported"]),
    ("", ["--scheduler '': empty"]),
    ("  ", ["empty"]),
    ("tcp://:8786", ["no host"]),
    ("tcp://h:1:2", ["host 'h:1' is not a host name or address"]),
])
def test_bad_scheduler_addresses_are_one_line_errors(tmp_path, capsys, address, words):
    one_line_error(capsys, 2, ["run", matrix_file(tmp_path), "--out", str(tmp_path / "o"), "--scheduler", address],
                   *words)
    assert not (tmp_path / "o").exists()


def test_good_scheduler_addresses_pass_the_check():
    from bench.executors import check_scheduler_address

    for address in ("tcp://127.0.0.1:8786", "localhost:8786", "tcp://[::1]:8786", "tcp://node-7.cluster:1"):
        assert check_scheduler_address(address) == address


def _penumbra(args, variant, cwd):
    env = dict(os.environ, PENUMBRA_MI_VARIANT=variant)
    return subprocess.run(CMD + args, capture_output=True, text=True, cwd=cwd, env=env, timeout=300)


@pytest.mark.parametrize("variant, command", [
    ("scalar_rgb", "render"), ("scalar_rgb", "run"), ("llvm_ad_mono", "reference"), ("llvm_ad_mono", "run"),
    ("llvm_ad_spectral", "reference"), ("llvm_ad_spectral", "run"), ("no_such_variant", "render-scenes"),
])
def test_unsupported_variants_are_refused_up_front(tmp_path, variant, command):
    scene = scene_file(tmp_path)
    out = str(tmp_path / "o")
    args = {"render": ["render", scene, "--method", "exact", "--out", out],
            "render-scenes": ["render-scenes", scene, "--out", out],
            "reference": ["reference", scene, "--spp", "32", "--force", "--out", out],
            "run": ["run", matrix_file(tmp_path), "--out", out]}[command]
    res = _penumbra(args, variant, tmp_path)
    assert res.returncode == 3, res.stderr
    assert "Traceback" not in res.stdout + res.stderr and "bad_cast" not in res.stderr
    assert res.stderr.strip() == (f"penumbra: error: PENUMBRA_MI_VARIANT={variant!r}: variant not supported "
                                  "(supported: llvm_ad_rgb, cuda_ad_rgb; the suite's kernels need a vectorized "
                                  "RGB variant)")
    assert not (tmp_path / "o").exists()


def test_an_empty_variant_is_the_default(monkeypatch):
    from methods import mitsuba_backend as mb

    monkeypatch.setenv("PENUMBRA_MI_VARIANT", "")
    assert mb.check_variant() == mb.DEFAULT_VARIANT == "llvm_ad_rgb"


# --- item 8: messages that say what is wrong -----------------------------------------------------------------------


@pytest.mark.parametrize("make, words", [
    (lambda p: os.mkfifo(p), "is a FIFO (named pipe), not a regular file"),
    (lambda p: p.mkdir(), "is a directory, not a regular file"),
])
def test_a_mesh_that_is_not_a_regular_file_says_what_it_is(tmp_path, capsys, make, words):
    make(tmp_path / "m.obj")
    one_line_error(capsys, 2, ["check-scene", mesh_scene(tmp_path, "m.obj")],
                   "s.toml: objects[2].path: mesh file", "m.obj", words)


def test_a_mesh_symlink_to_a_device(tmp_path, capsys):
    (tmp_path / "m.obj").symlink_to("/dev/null")
    scene = mesh_scene(tmp_path, "m.obj")
    one_line_error(capsys, 2, ["check-scene", scene], "objects[2].path: 'm.obj' leads outside the scene's folder "
                                                      "through a symbolic link", "--allow-outside-meshes")
    one_line_error(capsys, 2, ["check-scene", scene, "--allow-outside-meshes"],
                   "objects[2].path: mesh file", "is a character device, not a regular file")


def test_a_mesh_link_loop_a_dangling_link_and_a_nul(tmp_path, capsys):
    (tmp_path / "loop.obj").symlink_to("loop.obj")
    (tmp_path / "dangling.obj").symlink_to("nothing.obj")
    for mesh, words in (("loop.obj", "loop.obj' is a loop of symbolic links"),
                        ("dangling.obj", "dangling.obj' is a dangling symbolic link"),
                        ("a\\u0000b.obj", "holds a NUL character")):
        for extra in ([], ["--allow-outside-meshes"]):
            one_line_error(capsys, 2, ["check-scene", mesh_scene(tmp_path, mesh), *extra], "objects[2].path: ", words)


@pytest.mark.parametrize("command", ["check-scene", "render", "reference"])
def test_a_scene_path_that_is_a_fifo_or_a_device_is_named_as_such(tmp_path, command):
    os.mkfifo(tmp_path / "f.toml")
    (tmp_path / "d.toml").symlink_to("/dev/zero")
    for name, words in (("f.toml", "is a FIFO (named pipe), not a regular file"),
                        ("d.toml", "is a character device, not a regular file")):
        args = {"check-scene": [command, name], "render": [command, name, "--method", "exact", "--out", "o"],
                "reference": [command, name, "--spp", "32"]}[command]
        res = subprocess.run(CMD + args, capture_output=True, text=True, cwd=tmp_path, timeout=120)  # never blocks
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        assert res.stderr.startswith(f"penumbra: error: {name}: ") and words in res.stderr, res.stderr
        assert "not found" not in res.stderr and not (tmp_path / "o").exists()


def test_a_matrix_whose_file_or_scene_is_a_fifo(tmp_path, capsys):
    os.mkfifo(tmp_path / "pipe.toml")
    one_line_error(capsys, 2, ["run", str(tmp_path / "pipe.toml"), "--out", str(tmp_path / "o")],
                   "pipe.toml: file: is a FIFO")
    path = matrix_file(tmp_path)
    Path(path).write_text(re.sub(r'scenes = \[".*"\]', f'scenes = ["{tmp_path / "pipe.toml"}"]',
                                 Path(path).read_text()))
    one_line_error(capsys, 2, ["run", path, "--out", str(tmp_path / "o")], "m.toml: group[0].scenes",
                   "is a FIFO (named pipe), not a regular file")


@pytest.mark.parametrize("value, words", [
    ('["1_6"]', "expected int, got the string '1_6' (write it without quotes)"),
    ('"16"', "expected int, got the string '16'"),
    ("[4, \"8\"]", "got the string '8'"),
])
def test_matrix_values_must_have_their_type(tmp_path, capsys, value, words):
    path = matrix_file(tmp_path)
    Path(path).write_text(Path(path).read_text().replace("[group.methods.exact]\n",
                                                         f"[group.methods.point_sampling]\npoints = {value}\n"))
    one_line_error(capsys, 2, ["run", path, "--out", str(tmp_path / "o")],
                   "m.toml: group[0].methods.point_sampling.points", words)


def test_matrix_string_parameters_stay_strings(tmp_path):
    from bench.matrix import load_matrix

    path = matrix_file(tmp_path)
    Path(path).write_text(Path(path).read_text().replace(
        "[group.methods.exact]\n", '[group.methods.point_sampling]\npoints = [4]\nplacement = ["uniform"]\n'))
    [cell] = load_matrix(path).cells
    assert cell.params["points"] == 4 and cell.params["placement"] == "uniform"


@pytest.mark.parametrize("text", ["1_6", " 16", "16 ", "\u0661\u0666", "16.0", "0x10", ""])
def test_set_refuses_numbers_python_would_stretch_to_read(tmp_path, capsys, text):
    one_line_error(capsys, 2, ["render", scene_file(tmp_path), "--method", "point_sampling", "--set",
                               f"points={text}", "--out", str(tmp_path / "o")],
                   f"'points': cannot read {text!r} as int (an optional sign and digits only")
    assert not (tmp_path / "o").exists()


def test_set_reads_the_documented_forms():
    from methods.registry import get_method

    ps, pcf = get_method("point_sampling"), get_method("pcf")
    assert ps.resolve_params({"points": "16"})[1]["points"] == 16
    assert ps.resolve_params({"points": "+8"})[1]["points"] == 8
    for text, value in (("0.5", 0.5), ("2", 2.0), ("1e-1", 0.1), (".25", 0.25), ("3.", 3.0)):
        assert pcf.resolve_params({"filter_size": text})[1]["filter_size"] == value
    from methods.interface import ParameterError

    for text in ("1_0.5", "0.5 ", "nan"):
        with pytest.raises(ParameterError, match="filter_size"):
            pcf.resolve_params({"filter_size": text})


def test_mesh_paths_stay_in_the_scene_folder_unless_allowed(tmp_path, capsys):
    outside = tmp_path / "outside.obj"
    outside.write_text(TRI)
    folder = tmp_path / "scene"
    (folder / "meshes").mkdir(parents=True)
    (folder / "meshes" / "in.obj").write_text(TRI)
    (folder / "link.obj").symlink_to(outside)
    assert main(["check-scene", mesh_scene(folder, "meshes/in.obj")]) == 0
    capsys.readouterr()
    for rel, words in ((str(outside), f"'{outside}' is an absolute path"),
                       ("../outside.obj", "'../outside.obj' leads outside the scene's folder:"),
                       ("meshes/../../outside.obj", "leads outside the scene's folder:"),
                       ("link.obj", "leads outside the scene's folder through a symbolic link")):
        scene = mesh_scene(folder, rel)
        line = one_line_error(capsys, 2, ["check-scene", scene], "s.toml: objects[2].path: ", words,
                              f"relative to the scene's folder ({folder.resolve()})", "--allow-outside-meshes")
        assert "not found" not in line
        assert main(["check-scene", scene, "--allow-outside-meshes"]) == 0
        capsys.readouterr()
    # refused before the file is looked at: a missing file outside is not reported as missing
    line = one_line_error(capsys, 2, ["check-scene", mesh_scene(folder, "../nothing.obj")], "leads outside")
    assert "not found" not in line
    # the library default is the same; the context manager is what --allow-outside-meshes sets
    with pytest.raises(SceneError, match="leads outside"):
        load_scene(mesh_scene(folder, "../outside.obj"))
    with outside_meshes():
        assert load_scene(mesh_scene(folder, "../outside.obj")).triangle_count == 4


@pytest.mark.parametrize("command", ["render", "reference", "run", "render-scenes"])
def test_every_command_that_reads_scenes_takes_the_flag(command):
    from cli.main import build_parser

    args = {"render": ["render", "s.toml", "--method", "exact", "--out", "o"], "reference": ["reference", "s.toml"],
            "run": ["run", "smoke"], "render-scenes": ["render-scenes"]}[command]
    assert build_parser().parse_args(args + ["--allow-outside-meshes"]).allow_outside_meshes is True
    assert build_parser().parse_args(args).allow_outside_meshes is False


@pytest.mark.parametrize("content, words", [
    ("v 0 0 1\nv 1 SECRET 1\nv 0 1 1\nf 1 2 3\n", "line 2: vertex coordinate 2 is not a number"),
    ("v 0 0 1\nv 1 0 1\nv 0 1 1\nf 1 2 SECRET\n", "line 4: face vertex 3 is not an integer index"),
    ("v 0 0 1\nv 1 0 1\nv 0 1 1\nf 1 SECRET/2 3\n", "line 4: face vertex 2 is not an integer index"),
])
def test_obj_parse_errors_name_the_line_not_its_contents(tmp_path, capsys, content, words):
    (tmp_path / "m.obj").write_text(content)
    line = one_line_error(capsys, 2, ["check-scene", mesh_scene(tmp_path, "m.obj")],
                          f"objects[2].path: {tmp_path / 'm.obj'}: {words}")
    assert "SECRET" not in line
