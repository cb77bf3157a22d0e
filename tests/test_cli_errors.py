"""Every bad input to the command line is a clean error: exit code 2, one
line on stderr naming the file and the field (or the option), no traceback,
and nothing computed or written before the error."""

import os
import shutil
import subprocess
import sys

from pathlib import Path

import pytest

from cli.main import main
from conftest import REPO, one_error_line

SCENE = """name = "tiny"
[camera]
eye = [0.0, -4.0, 3.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
fov = 40.0
resolution = [16, 16]
[light]
end0 = [-1.0, 0.0, 2.0]
end1 = [1.0, 0.0, 2.0]
intensity = [1.0, 1.0, 1.0]
[materials.floor]
kd = [0.6, 0.6, 0.6]
[[objects]]
type = "quad"
points = [[-3.0, -3.0, 0.0], [3.0, -3.0, 0.0], [3.0, 3.0, 0.0], [-3.0, 3.0, 0.0]]
material = "floor"
[[objects]]
type = "triangle"
points = [[-0.6, -0.5, 1.0], [0.6, -0.4, 1.0], [0.1, 0.6, 1.0]]
material = "floor"
"""

PLY = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n")


def scene_file(tmp, text=SCENE, name="s.toml"):
    path = tmp / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(path)


def with_mesh(tmp, mesh_name, content):
    (tmp / mesh_name).write_bytes(content if isinstance(content, bytes) else content.encode())
    return scene_file(tmp, SCENE + f'[[objects]]\ntype = "mesh"\npath = "{mesh_name}"\nmaterial = "floor"\n')


def replaced(old, new):
    assert old in SCENE
    return SCENE.replace(old, new)


def matrix_file(tmp, extra_truth="", group_extra=""):
    scene = scene_file(tmp)
    path = tmp / "m.toml"
    path.write_text(f'name = "m"\n[truth]\nspp = 0\n{extra_truth}\n[[group]]\nscenes = ["{scene}"]\n{group_extra}\n'
                    "[group.methods.exact]\n")
    return str(path)


def edited_matrix(tmp, old: bytes, new: bytes):
    path = matrix_file(tmp)
    data = Path(path).read_bytes()
    assert old in data
    Path(path).write_bytes(data.replace(old, new))
    return path


def a_file(tmp, name="taken"):
    path = tmp / name
    path.write_text("not a folder")
    return str(path)


def render(tmp, scene=None, out=None, *extra):
    return ["render", scene or scene_file(tmp), "--method", "exact", "--out", out or str(tmp / "out"), *extra]


def results(tmp):
    (tmp / "res").mkdir()
    return str(tmp / "res")


def read_only(tmp, monkeypatch):
    """Root ignores mode bits, so 'read-only' is simulated where the CLI
    probes it: creating a file in the folder fails with EROFS."""
    import cli.common

    folder = tmp / "ro"
    folder.mkdir()
    real_open = os.open

    def refusing(path, flags, *a, **kw):
        if str(path).startswith(str(folder)) and flags & os.O_CREAT:
            raise OSError(30, "Read-only file system", str(path))
        return real_open(path, flags, *a, **kw)

    monkeypatch.setattr(cli.common.os, "open", refusing)
    return str(folder)


# id, build(tmp, monkeypatch) -> (argv, words the message must contain)
CASES = [
    # mesh files
    ("ply-vertex-count-not-a-number",
     lambda t, m: (render(t, with_mesh(t, "m.ply", "ply\nformat ascii 1.0\nelement vertex abc\nend_header\n")),
                   ["s.toml", "objects[2].path", "m.ply", "line 3: element vertex count 'abc'"])),
    ("ply-bare-format",
     lambda t, m: (render(t, with_mesh(t, "m.ply", "ply\nformat\nelement vertex 3\nend_header\n")),
                   ["s.toml", "objects[2].path", "m.ply", "'format' without a value"])),
    ("ply-vertex-with-2-numbers",
     lambda t, m: (render(t, with_mesh(t, "m.ply", PLY + "0 0\n1 0 0\n0 1 0\n3 0 1 2\n")),
                   ["s.toml", "objects[2].path", "m.ply", "line 10: a vertex needs 3 coordinates"])),
    ("ply-non-utf8",
     lambda t, m: (render(t, with_mesh(t, "m.ply", PLY.encode() + b"0 0 0\n1 0 0\xb5\n0 1 0\n3 0 1 2\n")),
                   ["s.toml", "objects[2].path", "m.ply", "not valid UTF-8 (byte 0xb5"])),
    ("ply-binary",
     lambda t, m: (render(t, with_mesh(t, "m.ply", b"ply\nformat binary_little_endian 1.0\nend_header\n\xff\x00")),
                   ["s.toml", "objects[2].path", "m.ply", "not supported (ASCII only)"])),
    ("obj-vertex-with-2-coordinates",
     lambda t, m: (render(t, with_mesh(t, "m.obj", "v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n")),
                   ["s.toml", "objects[2].path", "m.obj", "line 1: a vertex needs 3 coordinates, got 2"])),
    ("obj-non-utf8",
     lambda t, m: (render(t, with_mesh(t, "m.obj", b"v 0 0 1\nv 1 0 1\xff\nv 0 1 1\nf 1 2 3\n")),
                   ["s.toml", "objects[2].path", "m.obj", "not valid UTF-8 (byte 0xff at offset 15)"])),
    # scene files
    ("scene-non-utf8",
     lambda t, m: (render(t, scene_file(t, SCENE.encode().replace(b'"tiny"', b'"t\xe9"'))),
                   ["s.toml", ": file: not valid UTF-8 (byte 0xe9 at offset 9)"])),
    ("eye-beyond-coordinate-bound",
     lambda t, m: (render(t, scene_file(t, replaced("eye = [0.0, -4.0", "eye = [0.0, -4e7"))),
                   ["s.toml", "camera.eye[1]", "float32 ray casting"])),
    ("light-ends-1e308",
     lambda t, m: (render(t, scene_file(t, replaced("end0 = [-1.0", "end0 = [-1e308").replace("end1 = [1.0",
                                                                                               "end1 = [1e308"))),
                   ["s.toml", "light.end0[0]", "float32 ray casting"])),
    ("intensity-1e300",
     lambda t, m: (render(t, scene_file(t, replaced("intensity = [1.0", "intensity = [1e300"))),
                   ["s.toml", "light.intensity[0]", "float32 radiance would overflow"])),
    ("light-too-short",
     lambda t, m: (render(t, scene_file(t, replaced("end1 = [1.0, 0.0, 2.0]", "end1 = [-0.9999999, 0.0, 2.0]"))),
                   ["s.toml", "light.end1", "light too short to resolve in float32 ray casting"])),
    ("quad-1e308",
     lambda t, m: (render(t, scene_file(t, replaced("[[-3.0, -3.0, 0.0], [3.0", "[[-1e308, -3.0, 0.0], [1e308"))),
                   ["s.toml", "objects[0].points[0][0]", "float32 ray casting"])),
    # output folders and files, refused before any work
    ("render-out-is-a-file", lambda t, m: (render(t, out=a_file(t)), ["--out", "taken", "is a file"])),
    ("render-out-under-a-file", lambda t, m: (render(t, out=a_file(t) + "/sub/dir"),
                                              ["--out", "taken/sub/dir", "cannot be created", "is a file"])),
    ("render-out-read-only", lambda t, m: (render(t, out=read_only(t, m) + "/new"),
                                           ["--out", "ro/new", "not writable (Read-only file system in"])),
    ("render-scenes-out-is-a-file",
     lambda t, m: (["render-scenes", scene_file(t), "--out", a_file(t)], ["--out", "taken", "is a file"])),
    ("render-scenes-out-read-only",
     lambda t, m: (["render-scenes", scene_file(t), "--out", read_only(t, m)], ["--out", "ro", "not writable"])),
    ("run-out-is-a-file", lambda t, m: (["run", matrix_file(t), "--out", a_file(t)], ["--out", "taken", "is a file"])),
    ("report-out-is-a-file",
     lambda t, m: (["report", results(t), "--out", a_file(t)], ["--out", "taken", "is a file"])),
    ("report-results-is-a-file", lambda t, m: (["report", a_file(t)], ["taken", "not a result folder"])),
    ("reference-out-is-a-file",
     lambda t, m: (["reference", scene_file(t), "--spp", "32", "--out", a_file(t)], ["--out", "taken", "is a file"])),
    ("stability-out-is-a-file",
     lambda t, m: (["stability", "--methods", "exact", "--out", a_file(t)], ["--out", "taken", "is a file"])),
    ("baseline-out-is-a-folder",
     lambda t, m: (["baseline", results(t), "--out", str(t)], ["--out", str(t), "is a folder, not a file"])),
    ("baseline-out-under-a-file",
     lambda t, m: (["baseline", results(t), "--out", a_file(t) + "/b.json"], ["--out", "taken/b.json", "is a file"])),
    # a folder where the baseline JSON should be
    ("check-baseline-is-a-folder",
     lambda t, m: (["check", results(t), "--baseline", str(t)], [f"penumbra: error: {t}: cannot read the baseline (Is a directory)"])),
    # scene names that would collide as output folders
    ("render-scenes-same-folder",
     lambda t, m: (["render-scenes", scene_file(t, name="a.toml"),
                    scene_file(t, replaced('name = "tiny"', 'name = ".tiny"'), name="b.toml"), "--out", str(t / "o")],
                   ["a.toml", "b.toml", "would both write", "tiny"])),
    # options
    ("reference-negative-seed",
     lambda t, m: (["reference", scene_file(t), "--spp", "32", "--seed", "-1"], ["--seed -1", "must be in [0,"])),
    ("reference-seed-beyond-32-bit",
     lambda t, m: (["reference", scene_file(t), "--spp", "32", "--seed", str(2 ** 32)], ["--seed", "32-bit"])),
    ("reference-spp-zero", lambda t, m: (["reference", scene_file(t), "--spp", "0"], ["--spp 0", "multiple of 16"])),
    ("reference-spp-33", lambda t, m: (["reference", scene_file(t), "--spp", "33"], ["--spp 33", "multiple of 16"])),
    ("render-exposure-nan", lambda t, m: (render(t, None, None, "--exposure", "nan"), ["--exposure nan"])),
    ("baseline-rel-tol-negative",
     lambda t, m: (["baseline", results(t), "--out", str(t / "b.json"), "--rel-tol", "-1"], ["--rel-tol -1"])),
    ("pcf-samples-without-jitter",
     lambda t, m: (["render", scene_file(t), "--method", "pcf", "--set", "kernel=cells", "--set", "samples=16",
                    "--out", str(t / "o")],
                   ["'pcf'", "'samples'", "needs jitter=true"])),
    ("pcf-cell-filter-with-light-kernel",
     lambda t, m: (["render", scene_file(t), "--method", "pcf", "--set", "filter=9", "--out", str(t / "o")],
                   ["'pcf'", "'filter'", "not read with kernel='light'"])),
    # matrix files
    ("matrix-seed-true", lambda t, m: (["run", matrix_file(t, "seed = true"), "--out", str(t / "o")],
                                       ["m.toml", "truth.seed", "got True"])),
    ("matrix-seed-beyond-32-bit", lambda t, m: (["run", matrix_file(t, "seed = 4294967296"), "--out", str(t / "o")],
                                                ["m.toml", "truth.seed", "2^32 - 1"])),
    ("matrix-spp-true", lambda t, m: (["run", edited_matrix(t, b"spp = 0", b"spp = true"), "--out", str(t / "o")],
                                      ["m.toml", "truth.spp", "got True"])),
    ("matrix-group-truth-spp-true",
     lambda t, m: (["run", matrix_file(t, group_extra="truth_spp = true"), "--out", str(t / "o")],
                   ["m.toml", "group[0].truth_spp", "got True"])),
    ("matrix-image-size-true",
     lambda t, m: (["run", matrix_file(t, group_extra="image_sizes = [true]"), "--out", str(t / "o")],
                   ["m.toml", "group[0].image_sizes", "True"])),
    ("matrix-non-utf8",
     lambda t, m: (["run", edited_matrix(t, b'name = "m"', b'name = "m\xe9"'), "--out", str(t / "o")],
                   ["m.toml", ": file: not valid UTF-8 (byte 0xe9 at offset 9)"])),
]


@pytest.mark.parametrize("build", [c[1] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_a_clean_error(tmp_path, monkeypatch, capsys, build):
    argv, words = build(tmp_path, monkeypatch)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(argv) == 2
    one_error_line(capsys, *words)
    # refused before any work: nothing new beside the inputs (no output folder, no probe file)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    for p in tmp_path.rglob(".penumbra-probe-*"):
        pytest.fail(f"probe left behind: {p}")


def test_scene_name_cannot_leave_the_out_folder(tmp_path, capsys):
    scene = scene_file(tmp_path, replaced('name = "tiny"', 'name = "../../escaped"'))
    out = tmp_path / "a" / "b" / "out"
    assert main(["render-scenes", scene, "--out", str(out)]) == 0
    assert (out / "_.._escaped" / "result.json").is_file()
    assert not (tmp_path / "escaped").exists() and not (tmp_path / "a" / "escaped").exists()
    assert str(out / "_.._escaped") in capsys.readouterr().out


def test_immutable_folder_is_not_writable_even_for_root(tmp_path, capsys):
    folder = tmp_path / "frozen"
    folder.mkdir()
    chattr = shutil.which("chattr")
    if chattr is None or subprocess.run([chattr, "+i", str(folder)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not available here (tool missing or file system without the attribute)")
    try:
        assert main(render(tmp_path, out=str(folder))) == 2
        err = capsys.readouterr().err
        assert f"--out {folder}: not writable (Operation not permitted)" in err, err
    finally:
        subprocess.run([chattr, "-i", str(folder)], check=True)


def test_no_traceback_reaches_the_terminal(tmp_path):
    exe = REPO / ".venv" / "bin" / "penumbra"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cli.main"]
    bad = with_mesh(tmp_path, "m.ply", "ply\nformat ascii 1.0\nelement vertex abc\nend_header\n")
    res = subprocess.run(cmd + ["check-scene", bad], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 2
    assert "Traceback" not in res.stdout + res.stderr
    assert res.stderr.strip() == (f"penumbra: error: {bad}: objects[2].path: {tmp_path / 'm.ply'}: line 3: element "
                                  "vertex count 'abc' is not an integer")


def test_pcf_samples_apply_only_with_jitter():
    from methods.interface import ParameterError
    from methods.registry import get_method

    pcf = get_method("pcf")
    cells = {"kernel": "cells"}
    assert pcf.resolve_params({**cells, "samples": 16, "jitter": True})[1]["samples"] == 16
    assert pcf.resolve_params({**cells, "samples": 0})[1]["samples"] == 0
    with pytest.raises(ParameterError, match="samples=16 needs jitter=true"):
        pcf.resolve_params({**cells, "samples": "16"})  # as --set gives it
    # the light kernel's taps are regular stratum centres without jitter: samples counts them
    assert pcf.resolve_params({"samples": 16})[1]["samples"] == 16
    with pytest.raises(ParameterError, match="'filter_size': not read with kernel='cells'"):
        pcf.resolve_params({**cells, "filter_size": 0.5})


@pytest.mark.parametrize("args, words", [
    (["--estimator", "stratified", "--sampler", "stratified"], ["--sampler applies to --estimator independent"]),
    (["--estimator", "independent", "--no-lobe-sampling"], ["--no-lobe-sampling applies"]),
    (["--estimator", "independent", "--sampler", "stratified", "--spp", "96"], ["square power of two"]),
    (["--estimator", "independent", "--spp", "48"], ["--spp 48", "multiple of 32"]),
])
def test_reference_options_that_do_not_apply_are_refused(tmp_path, capsys, args, words):
    assert main(["reference", scene_file(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words) and "Traceback" not in err, err
