"""Bounds up front (README, "Limits"): each a clean exit 2 before any work,
one line naming the file and field (or option) and the limit; a
``MemoryError`` named by command or cell; readers that survive hostile
JSON and TOML (deep nesting), naming the file, and ``run`` recomputing
such a record."""

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from bench import runner
from cli.main import main
from bench.matrix import load_matrix
from results.store import read_store, record_path
from conftest import REPO, one_error_line
from methods import limits
from methods.interface import MAX_CHUNK_PAIRS
from methods.registry import available, get_method
from methods.scene_file import load_scene, scene_from_dict
from test_cli_errors import SCENE, replaced, scene_file, with_mesh

DEEP_JSON = "[" * 100_000 + "]" * 100_000
DEEP_TOML = {  # 5000 deep, each way TOML nests
    "inline arrays": "x = " + "[" * 5000 + "]" * 5000 + "\n",
    "inline tables": "x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n",
    "dotted keys": "a" + ".a" * 5000 + " = 1\n",
    "table headers": "[a" + ".a" * 5000 + "]\nb = 1\n",
}




def refused(tmp_path, capsys, argv, *words):
    """``argv`` exits 2 with one line holding ``words``, and writes nothing."""
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    assert main(argv) == 2
    line = one_error_line(capsys, *words)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    return line


def matrix(tmp_path, methods: str, sizes: str = "[16]", scene: str | None = None) -> str:
    scene = scene or scene_file(tmp_path)
    path = tmp_path / "m.toml"
    path.write_text(f'name = "m"\n[truth]\nspp = 0\n[timing]\nrepeats = 1\n[[group]]\nname = "g"\n'
                    f'scenes = ["{scene}"]\nimage_sizes = {sizes}\n{methods}\n')
    return str(path)




@pytest.fixture
def store(small_store):
    """A copy of the small matrix's finished store of three cells (conftest), its matrix beside it."""
    return small_store


# --- image pixels -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("resolution", ["[8192, 8192]", "[4097, 4096]", "[16384, 1025]"])
def test_an_image_beyond_the_pixel_limit_is_refused(tmp_path, capsys, resolution):
    scene = scene_file(tmp_path, replaced("resolution = [16, 16]", f"resolution = {resolution}"))
    refused(tmp_path, capsys, ["render", scene, "--method", "exact", "--out", str(tmp_path / "out")],
            scene, "camera.resolution", str(limits.MAX_PIXELS))


def test_the_pixel_limit_itself_is_accepted():
    assert limits.MAX_PIXELS == 4096 * 4096
    for width, height in ((4096, 4096), (16384, 1024)):
        scene_text = replaced("resolution = [16, 16]", f"resolution = [{width}, {height}]")
        scene = scene_from_dict(tomllib.loads(scene_text))
        assert (scene.camera.width, scene.camera.height) == (width, height)


def test_a_matrix_size_beyond_the_pixel_limit_is_refused(tmp_path, capsys):
    path = matrix(tmp_path, "[group.methods.exact]", sizes="[4097]")
    refused(tmp_path, capsys, ["run", path, "--out", str(tmp_path / "out")], path, "image_sizes", "4096")
    assert load_matrix(matrix(tmp_path, "[group.methods.exact]", sizes="[4096]")).cells[0].image_size == 4096


# (the studies' size options: tests/test_studies.py)


# --- memory of maps and pixels against the free memory ----------------------------------------------------

def test_point_shadow_maps_of_the_issue_are_refused_by_memory(tmp_path, capsys):
    # 1024 maps of 8192^2 cells keep 275 GB (4 B a cell), twice that while stacked: more than any test machine
    scene = scene_file(tmp_path)
    line = refused(tmp_path, capsys, ["render", scene, "--method", "point_shadow_maps", "--set", "points=1024",
                                      "--set", "resolution=8192", "--out", str(tmp_path / "out")],
                   scene, "point_shadow_maps", "points=1024", "resolution=8192", "free")
    assert "517.0 GiB" in line


@pytest.mark.parametrize("method, params", [("pcf", {"resolution": 4096}), ("pcss", {"resolution": 4096}),
                                            ("view_interpolation", {"resolution": 2048, "views": 8}),
                                            ("polygonal_shadow_map", {"resolution": 4096}),
                                            ("point_shadow_maps", {"resolution": 2048, "points": 64})])
def test_a_map_beyond_the_free_memory_is_refused_before_any_work(tmp_path, capsys, monkeypatch, method, params):
    scene = load_scene(scene_file(tmp_path))
    need = sum(limits.render_bytes(scene, method, params))
    assert need > 1 << 30
    sets = [a for k, v in params.items() for a in ("--set", f"{k}={v}")]
    argv = ["render", str(scene.source), "--method", method, *sets, "--out", str(tmp_path / "out")]
    monkeypatch.setenv(limits.MEMORY_ENV, str(need - 1))
    refused(tmp_path, capsys, argv, scene.source, method, limits.MEMORY_ENV, limits.gib(need))
    monkeypatch.setenv(limits.MEMORY_ENV, str(need))  # exactly enough: accepted
    assert limits.check_render_memory(scene, method, params, "x") == need


def test_every_map_method_estimates_its_maps():
    scene = load_scene(REPO / "scenes" / "fig15.toml")
    estimated = set()
    for name, cls in available().items():
        if "resolution" not in cls.param_map():
            continue
        b, r = cls.resolve_params({"resolution": 512})
        small = cls.estimated_bytes(scene, {**b, **r})
        b, r = cls.resolve_params({"resolution": 1024})
        large = cls.estimated_bytes(scene, {**b, **r})
        assert large == 4 * small > 512 ** 2 * 4, name  # at least a float32 map, growing with its cells
        estimated.add(name)
    assert estimated == {"pcf", "pcss", "point_shadow_maps", "view_interpolation", "multilayer_view_interpolation",
                         "polygonal_shadow_map"}
    # the maps the issue counts: 1024 x 8192^2 x 4 B kept (275 GB), twice while they are stacked
    psm = get_method("point_shadow_maps")
    b, r = psm.resolve_params({"points": 1024, "resolution": 8192})
    assert psm.estimated_bytes(scene, {**b, **r}) >= 2 * 1024 * 8192 ** 2 * 4
    b, r = psm.resolve_params({"points": 1024, "resolution": 8192, "self_test": "id"})
    assert psm.estimated_bytes(scene, {**b, **r}) >= 2 * 1024 * 8192 ** 2 * 8
    assert get_method("exact").estimated_bytes(scene, {}) == 0  # the default: pixels only


def test_pixels_count_in_the_estimate(tmp_path):
    scene = load_scene(scene_file(tmp_path)).with_resolution(1000, 2000)
    assert limits.render_bytes(scene, "exact", {}) == (1000 * 2000 * limits.BYTES_PER_PIXEL, 0)


def test_render_scenes_checks_every_scene_before_the_first(tmp_path, capsys, monkeypatch):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    scene_file(scenes, name="a.toml")
    scene_file(scenes, replaced("resolution = [16, 16]", "resolution = [4000, 4000]"), name="b.toml")
    monkeypatch.setenv(limits.MEMORY_ENV, str(1 << 30))  # 16 Mpx x 400 B = 6 GB: b does not fit
    refused(tmp_path, capsys, ["render-scenes", str(scenes), "--out", str(tmp_path / "out")],
            str(scenes / "b.toml"), "4000x4000")


def test_a_matrix_beyond_the_free_memory_is_refused_naming_the_group(tmp_path, capsys, monkeypatch):
    path = matrix(tmp_path, "[group.methods.pcf]\nresolution = [256, 2048]")
    scene = load_scene(scene_file(tmp_path)).with_resolution(16, 16)
    need = sum(limits.render_bytes(scene, "pcf", {"resolution": 2048}))
    monkeypatch.setenv(limits.MEMORY_ENV, str(need - 1))
    refused(tmp_path, capsys, ["run", path, "--out", str(tmp_path / "out")], path, "group 'g'",
            "resolution=2048", limits.gib(need))
    # two workers hold the two largest cells at once
    small = sum(limits.render_bytes(scene, "pcf", {"resolution": 256}))
    monkeypatch.setenv(limits.MEMORY_ENV, str(need + small - 1))
    refused(tmp_path, capsys, ["run", path, "--out", str(tmp_path / "out"), "--workers", "2"], path,
            "2 workers at once", limits.gib(need + small))
    # with --scheduler the memory is the workers': not checked here (the cluster is refused later instead)
    from bench.limits import check_run

    check_run(load_matrix(path), None, "tcp://127.0.0.1:1")
    monkeypatch.setenv(limits.MEMORY_ENV, str(need + small))
    check_run(load_matrix(path), 2, None)


# --- chunk_pairs ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["exact", "light_buffer", "polygonal_shadow_map"])
def test_chunk_pairs_has_a_maximum(tmp_path, capsys, method):
    scene = scene_file(tmp_path)
    refused(tmp_path, capsys, ["render", scene, "--method", method, "--set", "chunk_pairs=1000000000000",
                               "--out", str(tmp_path / "out")], method, "chunk_pairs", str(MAX_CHUNK_PAIRS))
    cls = get_method(method)
    assert cls.resolve_params({"chunk_pairs": MAX_CHUNK_PAIRS})[1]["chunk_pairs"] == MAX_CHUNK_PAIRS


# --- file sizes -----------------------------------------------------------------------------------------------

def sparse(path: Path, size: int) -> str:
    with open(path, "wb") as f:
        f.truncate(size)
    return str(path)


def test_a_huge_mesh_is_refused_by_its_size_unread(tmp_path, capsys):
    scene = with_mesh(tmp_path, "m.obj", "")
    sparse(tmp_path / "m.obj", 2 << 30)  # the issue's 2 GB sparse .obj: refused by stat, never read
    refused(tmp_path, capsys, ["check-scene", scene], scene, "objects[2].path", "larger than the limit",
            limits.gib(limits.MAX_MESH_BYTES))


def test_a_mesh_at_the_limit_is_read(tmp_path, capsys):
    scene = with_mesh(tmp_path, "m.obj", "")
    text = "v 0 0 1\nv 1 0 1\nv 0 1 1\nf 1 2 3\n"
    (tmp_path / "m.obj").write_text(text + "#" * (limits.MAX_MESH_BYTES - len(text) - 1) + "\n")
    assert (tmp_path / "m.obj").stat().st_size == limits.MAX_MESH_BYTES
    assert main(["check-scene", scene]) == 0


def test_a_huge_scene_or_matrix_file_is_refused_by_its_size(tmp_path, capsys):
    scene = sparse(tmp_path / "s.toml", limits.MAX_SCENE_BYTES + 1)
    refused(tmp_path, capsys, ["check-scene", scene], scene, "file", "larger than the limit",
            limits.gib(limits.MAX_SCENE_BYTES))
    path = sparse(tmp_path / "m.toml", limits.MAX_MATRIX_BYTES + 1)
    refused(tmp_path, capsys, ["run", path, "--out", str(tmp_path / "out")], path, "file", "larger than the limit")


def test_a_huge_baseline_is_refused_by_its_size(store, tmp_path, capsys):
    base = sparse(tmp_path / "base.json", limits.MAX_JSON_BYTES + 1)
    assert main(["check", str(store), "--baseline", base]) == 2
    one_error_line(capsys, base, "larger than the limit")


# --- nesting -------------------------------------------------------------------------------------------------

def test_nesting_depth_is_counted_without_recursion():
    assert limits.depth(1) == 0 and limits.depth([]) == 1 and limits.depth({"a": [1, {"b": []}]}) == 4
    ok = "[" * limits.MAX_NESTING + "]" * limits.MAX_NESTING
    assert limits.depth(limits.loads_json(ok, "x")) == limits.MAX_NESTING
    deeper = "[" + ok + "]"  # parsed fine by json, refused by the bound
    with pytest.raises(limits.NestingError, match=f"x: nested deeper than {limits.MAX_NESTING}"):
        limits.loads_json(deeper, "x")
    with pytest.raises(limits.NestingError):
        limits.loads_json(DEEP_JSON, "x")
    for text in DEEP_TOML.values():
        with pytest.raises(limits.NestingError):
            limits.loads_toml(text, "x")


@pytest.mark.parametrize("form", list(DEEP_TOML))
def test_a_deep_scene_file_is_one_line(tmp_path, capsys, form):
    scene = scene_file(tmp_path, DEEP_TOML[form])
    refused(tmp_path, capsys, ["check-scene", scene], scene, "file", f"nested deeper than {limits.MAX_NESTING}")


@pytest.mark.parametrize("form", list(DEEP_TOML))
def test_a_deep_matrix_file_is_one_line(tmp_path, capsys, form):
    path = tmp_path / "m.toml"
    path.write_text(DEEP_TOML[form])
    refused(tmp_path, capsys, ["run", str(path), "--out", str(tmp_path / "out")], str(path), "file",
            f"nested deeper than {limits.MAX_NESTING}")


def test_a_deep_scene_file_is_one_line_at_the_terminal(tmp_path):
    exe = REPO / ".venv" / "bin" / "penumbra"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cli.main"]
    scene = scene_file(tmp_path, DEEP_TOML["inline arrays"])
    res = subprocess.run(cmd + ["check-scene", scene], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr == f"penumbra: error: {scene}: file: nested deeper than {limits.MAX_NESTING} levels (the " \
                         "limit on nesting)\n"


# --- --workers ------------------------------------------------------------------------------------------------

def test_workers_are_bounded_by_the_cores(tmp_path, capsys):
    cores = len(os.sched_getaffinity(0))
    most = limits.MAX_WORKERS_PER_CORE * cores
    path = matrix(tmp_path, "[group.methods.exact]")
    refused(tmp_path, capsys, ["run", path, "--out", str(tmp_path / "out"), "--workers", str(most + 1)],
            f"--workers {most + 1}", f"more than {most}", "--scheduler")
    limits.check_workers(most)  # the bound itself is allowed


# --- matrix cells ---------------------------------------------------------------------------------------------

def test_matrix_cells_are_bounded_before_expansion(tmp_path, capsys):
    # 10^6 combinations: counted, never expanded (expanding them would take minutes)
    path = matrix(tmp_path, "[group.methods.point_sampling]\npoints = " + str(list(range(1, 1001)))
                  + "\nseed = " + str(list(range(1000))))
    refused(tmp_path, capsys, ["run", path, "--out", str(tmp_path / "out")], path,
            "group[0].methods.point_sampling", "1000000 cells", str(limits.MAX_MATRIX_CELLS))


def test_the_cell_limit_counts_every_group_and_size(tmp_path):
    at_limit = matrix(tmp_path, "[group.methods.point_sampling]\nseed = " + str(list(range(2500))), sizes="[8, 16]")
    at_limit = Path(at_limit).read_text()
    Path(tmp_path / "m.toml").write_text(at_limit + at_limit[at_limit.index("[[group]]"):])
    assert len(load_matrix(tmp_path / "m.toml").cells) == 5000  # the second group repeats the first's cells
    Path(tmp_path / "m.toml").write_text(at_limit.replace("[8, 16]", "[8, 16, 32]")
                                         + at_limit[at_limit.index("[[group]]"):])
    with pytest.raises(Exception, match="group\\[1\\].methods.point_sampling: the matrix reaches 12500 cells"):
        load_matrix(tmp_path / "m.toml")


# --- MemoryError ------------------------------------------------------------------------------------------------

def test_memory_error_in_a_command_names_it(tmp_path, capsys, monkeypatch):
    import methods.run

    def exhausted(scene):
        raise MemoryError

    monkeypatch.setattr(methods.run, "prepare", exhausted)
    scene = scene_file(tmp_path)
    assert main(["render", scene, "--method", "pcf", "--set", "resolution=64", "--out", str(tmp_path / "o")]) == 1
    one_error_line(capsys, f"penumbra render {scene} --method pcf --set resolution=64", "out of memory", "free now")
    monkeypatch.setenv(limits.MEMORY_ENV, "lots")  # refused as an input, but never in the way of this line
    assert limits.out_of_memory("x") == "x: out of memory (MemoryError)"
    with pytest.raises(limits.LimitError, match=f"{limits.MEMORY_ENV}='lots': expected a number of bytes"):
        limits.free_memory()


def test_memory_error_in_a_cell_fails_that_cell_only(store, capsys, monkeypatch):
    from methods.algorithms import point_sampling

    def exhausted(self, ctx, **params):
        raise MemoryError

    monkeypatch.setattr(point_sampling.PointSampling, "render", exhausted)
    matrix_file = str(store.parent / "small.toml")
    capsys.readouterr()
    assert main(["run", matrix_file, "--out", str(store), "--force"]) == 1
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    # each cell is its own task; the second setting shares the failed build's chain and fails with it, named
    assert "fig15@16 point_sampling(points=2): out of memory" in err
    assert "fig15@16 point_sampling(points=4): out of memory" in err
    assert "1 FAILED" not in out and "2 FAILED" in out  # both settings of the failed build, and only those
    monkeypatch.undo()
    summary = runner.run_matrix(load_matrix(matrix_file), store)  # not recorded: the next run tries again
    assert summary["failed"] == 0 and read_store(store).complete


# --- hostile JSON in a store ------------------------------------------------------------------------------------

@pytest.mark.usefixtures("figures_not_drawn")
def test_a_deep_record_is_named_by_every_reader_and_recomputed(store, tmp_path, capsys):
    victim = next(r for r in read_store(store).records if r["method"] == "point_sampling")
    path = record_path(store, victim["identity"])
    base = tmp_path / "base.json"
    assert main(["baseline", str(store), "--out", str(base)]) == 0
    path.write_text(DEEP_JSON)
    why = f"nested deeper than {limits.MAX_NESTING} levels"
    capsys.readouterr()
    assert main(["report", str(store)]) == 0
    out, err = capsys.readouterr()
    assert str(path) in err and why in err and "Traceback" not in out + err
    assert main(["metrics", str(store)]) == 1
    out, err = capsys.readouterr()
    assert str(path) in err and why in err and "Traceback" not in out + err
    assert main(["check", str(store), "--baseline", str(base)]) == 1
    out, err = capsys.readouterr()
    assert victim["identity"] in out and "Traceback" not in out + err
    assert main(["run", str(store.parent / "small.toml"), "--out", str(store)]) == 0
    out, err = capsys.readouterr()
    assert f"{path}: {why}: not a record; recomputing" in err and "Traceback" not in out + err
    assert "(2 already done)" in out
    view = read_store(store)
    assert view.complete and not view.skipped


def test_a_record_deeper_than_the_bound_but_parsable_is_not_valid(store, capsys):
    victim = read_store(store).records[0]
    path = record_path(store, victim["identity"])
    record = json.loads(path.read_text())
    nested = 1
    for _ in range(limits.MAX_NESTING):
        nested = [nested]
    record["info"] = {"x": nested}
    path.write_text(json.dumps(record))
    assert any(f == str(path) and "nested deeper" in why for f, why in read_store(store).skipped)


def test_a_deep_record_at_the_terminal(store):
    victim = read_store(store).records[0]
    record_path(store, victim["identity"]).write_text(DEEP_JSON)
    exe = REPO / ".venv" / "bin" / "penumbra"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "cli.main"]
    res = subprocess.run(cmd + ["report", str(store)], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0 and "Traceback" not in res.stdout + res.stderr
    assert f"{record_path(store, victim['identity'])}: nested deeper than" in res.stderr


@pytest.mark.usefixtures("figures_not_drawn")
@pytest.mark.parametrize("name", ["metrics.json", "methods.json"])
def test_a_deep_store_file_the_report_can_do_without_is_named(store, capsys, name):
    (store / name).write_text(DEEP_JSON)
    capsys.readouterr()
    assert main(["report", str(store)]) == 0
    out, err = capsys.readouterr()
    assert f"{store / name}: missing or unreadable" in err and "Traceback" not in out + err


def test_a_deep_store_description_is_one_line(store, capsys):
    (store / "store.json").write_text(DEEP_JSON)
    for command in (["report", str(store)], ["run", str(store.parent / "small.toml"), "--out", str(store)]):
        capsys.readouterr()
        assert main(command) == 2, command
        one_error_line(capsys, str(store / "store.json"), "nested deeper than")


def test_a_deep_baseline_is_one_line(store, tmp_path, capsys):
    base = tmp_path / "base.json"
    base.write_text(DEEP_JSON)
    capsys.readouterr()
    assert main(["check", str(store), "--baseline", str(base)]) == 2
    one_error_line(capsys, str(base), "nested deeper than", "not a baseline file")


def test_a_deep_previous_result_is_rendered_again(tmp_path, capsys):
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    scene_file(scenes, name="a.toml")
    out = tmp_path / "out"
    assert main(["render-scenes", str(scenes), "--out", str(out)]) == 0
    result = out / "tiny" / "result.json"
    result.write_text(DEEP_JSON)
    assert main(["render-scenes", str(scenes), "--out", str(out)]) == 0
    assert json.loads(result.read_text())["method"] == "exact"


# --- the truth cache -------------------------------------------------------------------------------------------

def test_a_deep_truth_cache_entry_is_rendered_again(tmp_path, monkeypatch, capsys):
    from reference.cache import get_truth

    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    scene = load_scene(scene_file(tmp_path)).with_resolution(4, 4)
    get_truth(scene, 32, 0)
    meta = next(p for p in (tmp_path / "cache").rglob("*.json") if p.name != "manifest.json")
    meta.write_text(DEEP_JSON)
    capsys.readouterr()
    _, _, _, cached = get_truth(scene, 32, 0)
    assert not cached and "re-rendering" in capsys.readouterr().err


# --- the README states each limit as the code has it --------------------------------------------------------

def test_the_readme_states_each_limit():
    from methods.algorithms.polygonal_shadow_map import PSM_BYTES_PER_CELL
    from methods.algorithms.view_interpolation import WARP_BYTES_PER_CELL
    from methods.shadow_maps import CAST_BYTES_PER_CELL

    readme = (REPO / "README.md").read_text()
    section = readme[readme.index("## Limits"):readme.index("## Known limits")]

    def spaced(n: int) -> str:
        return f"{n:,}".replace(",", " ")

    def mib(n: int) -> str:
        return f"{n >> 20} MiB"

    side = int(limits.MAX_PIXELS ** 0.5)
    for text in (f"{side} × {side} = {spaced(limits.MAX_PIXELS)}", f"at most {side})",
                 f"{limits.BYTES_PER_PIXEL} B per pixel", limits.MEMORY_ENV,
                 f"2^24 = {spaced(MAX_CHUNK_PAIRS)} pairs", f"scene file, matrix file | {mib(limits.MAX_SCENE_BYTES)}",
                 f"mesh file (OBJ, PLY) | {mib(limits.MAX_MESH_BYTES)}", f"| {mib(limits.MAX_JSON_BYTES)}; a store's",
                 f"{limits.MAX_NESTING} levels", f"{limits.MAX_WORKERS_PER_CORE} per core",
                 f"{spaced(limits.MAX_MATRIX_CELLS)} (the paper matrix", f"R² × ({CAST_BYTES_PER_CELL} + 4) B",
                 f"R² × ({CAST_BYTES_PER_CELL} + 2N × 4) B", f"R² × ({WARP_BYTES_PER_CELL} + (K + 2) × 4) B",
                 f"2 × R² × {PSM_BYTES_PER_CELL} B"):
        assert text in section, text
    assert limits.MAX_SCENE_BYTES == limits.MAX_MATRIX_BYTES and MAX_CHUNK_PAIRS == 1 << 24
    assert len(load_matrix("paper").cells) == 628
    from results.store import MAX_RECORD_BYTES

    assert f"a store's record {mib(MAX_RECORD_BYTES)}" in section
