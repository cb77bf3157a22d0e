"""Keys that cover the code: a cell's key hashes every file its method,
the harness and the truth import, so new code (or a new truth) makes a new
generation of the cell and the old one is replaced, and a record of other
code than its key is stale."""

import json
import shutil

import pytest

from bench import runner
from cli.main import main
from bench.matrix import load_matrix
from bench.regression import check, make_baseline
from results.store import read_store
from conftest import REPO, SMALL
from infra.code_hash import code_hash, module_closure


def _files(entry):
    return {p.relative_to(REPO).as_posix() for p in module_closure(entry)}


def test_method_code_covers_sibling_modules_it_imports():
    # pcf, point shadow maps and view interpolation share the visibility helpers of methods/visibility.py
    # (in algorithms/point_sampling.py before 7a25ab4)
    for name in ("pcf", "point_shadow_maps", "view_interpolation"):
        files = set(runner.cell_code(name)[1])
        assert "methods/visibility.py" in files, name
        assert {"methods/run.py", "methods/gbuffer.py", "methods/shading.py", "methods/algorithms/exact.py",
                "methods/clipping.py", "methods/__init__.py"} <= files, name
        # the metrics are hashed apart: a record with current images is re-scored, not re-run
        assert "results/metrics.py" not in files, name
    # a method's key does not depend on methods it does not import
    assert "methods/algorithms/pcf.py" not in runner.cell_code("light_buffer")[1]
    # the metric code: the registry, FLIP's module and the tone map it scores through
    from results.metrics import metrics_code

    assert {"results/metrics.py", "results/image_metrics.py", "results/tonemap.py"} <= set(metrics_code()[1])


def test_truth_code_covers_the_methods_modules_it_runs():
    from reference.cache import source_hash

    files = set(source_hash()[1])
    assert {"reference/truth.py", "reference/convert.py", "reference/plugins.py", "reference/cache.py",
            "methods/scene.py", "methods/mitsuba_backend.py"} <= files
    assert not any(f.startswith("bench/") for f in files)


def test_code_hash_changes_with_any_file_in_the_closure(tmp_path, monkeypatch):
    import infra.code_hash as ch

    for pkg in ("methods", "reference", "bench", "reports"):
        shutil.copytree(REPO / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(ch, "REPO_ROOT", tmp_path)
    entry = ["methods.algorithms.pcf"]
    before = code_hash(entry)[0]
    sibling = tmp_path / "methods" / "visibility.py"  # a module pcf imports
    sibling.write_text(sibling.read_text() + "\n# a change\n")
    assert code_hash(entry)[0] != before
    unrelated = tmp_path / "methods" / "algorithms" / "light_buffer.py"
    after = code_hash(entry)[0]
    unrelated.write_text(unrelated.read_text() + "\n# a change elsewhere\n")
    assert code_hash(entry)[0] == after
    truth_before = code_hash(["reference.cache"])[0]
    scene = tmp_path / "methods" / "scene.py"
    scene.write_text(scene.read_text() + "\n# the camera's rays changed\n")
    assert code_hash(["reference.cache"])[0] != truth_before


def test_the_harness_is_in_every_cell_key():
    files = set(runner.cell_code("exact")[1])
    assert {"bench/runner.py", "results/store.py", "bench/tasks.py", "bench/timing.py"} <= files
    assert "infra/progress.py" not in files  # the harness's own files, not all it imports


def test_a_change_to_the_timing_harness_changes_every_cell_key(tmp_path, monkeypatch):
    """A record stores bench.timing's calibration, samples and intervals: a change there (the bootstrap,
    the calibration) must recompute the records, as a change to the method's code does."""
    import infra.code_hash as ch

    for pkg in ("methods", "reference", "bench", "reports"):
        shutil.copytree(REPO / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(ch, "REPO_ROOT", tmp_path)
    before = {name: runner.cell_code(name)[0] for name in ("exact", "polygonal_shadow_map")}
    timing = tmp_path / "bench" / "timing.py"
    text = timing.read_text()
    assert "\nBOOTSTRAP = 2000\n" in text
    timing.write_text(text.replace("\nBOOTSTRAP = 2000\n", "\nBOOTSTRAP = 4000\n"))
    after = {name: runner.cell_code(name)[0] for name in before}
    assert all(after[name] != before[name] for name in before)


def test_new_code_replaces_the_old_generation(small, small_store, tmp_path, monkeypatch):
    out = small_store
    first = {r["identity"]: r for r in read_store(out).records}
    assert len(first) == len(small.cells)
    real = runner.cell_code
    monkeypatch.setattr(runner, "cell_code", lambda name: (("changed" + real(name)[0])[:16], real(name)[1])
                        if name == "point_sampling" else real(name))
    summary = runner.run_matrix(small, out)
    assert summary["skipped"] == 1  # exact only: its code did not change
    second = {r["identity"]: r for r in read_store(out).records}
    assert len(second) == len(small.cells) == len(list((out / "records").glob("*.json")))
    changed = [i for i in second if second[i]["key"] != first[i]["key"]]
    assert sorted(second[i]["method"] for i in changed) == ["point_sampling", "point_sampling"]
    assert len(list((out / "arrays").glob("*.npz"))) == len(small.cells) + 1  # + one reference file


def test_a_record_of_other_code_than_its_key_is_stale(small, small_store, tmp_path, capsys):
    """What a worker on other code would have stored (its own hash as
    ``ran_code``, the client's in the key): ``check`` flags it, ``run``
    recomputes it."""
    from results.store import write_record

    out = small_store
    assert all(r["ran_code"] == r["method_source"] for r in read_store(out).records)
    base = tmp_path / "base.json"
    make_baseline(out, base)
    victim = next(r for r in read_store(out).records if r["method"] == "point_sampling")
    write_record(out, {**victim, "ran_code": "0" * 16})  # sealed: a sound checksum
    why = f"ran code {'0' * 16}, not its key's code {victim['method_source']} (a worker on other code): stale"
    assert any(why in w for _, w in read_store(out).skipped)
    failures, _ = check(out, base)
    assert any("not a valid record" in f and why in f for f in failures)
    capsys.readouterr()
    summary = runner.run_matrix(small, out)
    assert f"{victim['identity']}.json: {why}; recomputing" in capsys.readouterr().err
    assert summary["skipped"] == len(small.cells) - 1
    view = read_store(out)
    assert view.complete and not view.skipped and all(r["ran_code"] == r["method_source"] for r in view.records)


def test_a_process_whose_files_changed_after_it_loaded_them_refuses_to_run(small, tmp_path, monkeypatch):
    """In-process, the code that runs is what this process loaded: a key
    hashed from files edited since (a long Python session) would name other
    code, so the run stops before any task."""
    from bench import tasks
    from bench.executors import CodeMismatch

    source = REPO / "methods" / "algorithms" / "point_sampling.py"
    monkeypatch.setitem(tasks._LOADED, str(source), (0, 0, 0))  # as if edited after this process loaded it
    with pytest.raises(CodeMismatch, match=r"loaded methods/algorithms/point_sampling\.py before it changed on disk"
                                           r".*start a new process"):
        runner.run_matrix(small, tmp_path / "res")
    assert not list((tmp_path / "res" / "records").glob("*.json"))


def test_matrices_that_differ_in_their_truth_keep_both_generations(tmp_path, monkeypatch):
    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "res"
    for spp in (32, 64):
        path = tmp_path / f"m{spp}.toml"
        path.write_text(SMALL.replace('name = "small"', f'name = "m{spp}"').replace("spp = 0", f"spp = {spp}"))
        runner.run_matrix(load_matrix(path), out)
    view = read_store(out)
    assert view.complete and len(view.records) == 6
    assert sorted({r["truth_spp"] for r in view.records}) == [32, 64]
    assert runner.run_matrix(load_matrix(tmp_path / "m32.toml"), out)["skipped"] == 3


def test_cells_a_matrix_no_longer_has_are_removed(small, small_store, tmp_path, capsys):
    out = small_store
    path = tmp_path / "small.toml"
    path.write_text(SMALL.replace("points = [2, 4]", "points = [2]"))
    runner.run_matrix(load_matrix(path), out)
    assert "removed 1 record(s)" in capsys.readouterr().err
    view = read_store(out)
    assert view.complete and len(view.records) == 2 and len(list((out / "arrays").glob("*.npz"))) == 3


def test_render_scenes_redoes_a_result_made_with_other_parameters(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text((REPO / "scenes" / "fig15.toml").read_text().replace("[256, 256]", "[16, 16]"))
    out = tmp_path / "o"
    assert main(["render-scenes", str(scene), "--method", "point_sampling", "--set", "points=2", "--out",
                 str(out)]) == 0
    assert main(["render-scenes", str(scene), "--method", "point_sampling", "--out", str(out)]) == 0
    stored = json.loads((out / "fig15" / "result.json").read_text())
    assert stored["params"]["points"] == 16  # the default, not the earlier run's 2
