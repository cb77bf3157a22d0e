"""Trust in stored numbers: keys that cover the code, one generation per
cell, corruption detected and recomputed, non-finite output refused,
locks against concurrent writers."""

import json
import multiprocessing
import shutil
import subprocess
import sys

import numpy as np
import pytest

from bench import runner
from cli.main import main
from bench.matrix import load_matrix
from bench.regression import check, make_baseline
from results.store import RECORD_FORMAT, StoreError, read_store, record_path
from conftest import REPO
from infra.atomic import LockedError, file_lock, npz_bytes
from infra.code_hash import code_hash, module_closure

SMALL = """
name = "small"
[truth]
spp = 0
[timing]
repeats = 1
[[group]]
scenes = ["fig15"]
image_sizes = [16]
[group.methods.exact]
[group.methods.point_sampling]
points = [2, 4]
"""


@pytest.fixture
def small(tmp_path, monkeypatch):
    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return load_matrix(path)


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


def test_new_code_replaces_the_old_generation(small, tmp_path, monkeypatch):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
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


def _corrupt(path, how):
    data = path.read_bytes()
    if how == "non-utf8":
        path.write_bytes(data[:40] + b"\xff\xfe" + data[40:])
    elif how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "digit":
        record = json.loads(data)
        record["rmse_visibility_exact"] = record["rmse_visibility_exact"] * 0.5 + 1e-3
        path.write_text(json.dumps(record, indent=2, sort_keys=True))
    elif how == "not-an-object":
        path.write_text("[1, 2, 3]")


@pytest.mark.parametrize("target, how", [("record", "non-utf8"), ("record", "truncated"), ("record", "digit"),
                                         ("record", "not-an-object"), ("arrays", "truncated"),
                                         ("reference", "truncated")])
def test_corruption_is_named_skipped_and_recomputed(small, tmp_path, capsys, target, how):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    victim = next(r for r in read_store(out).records if r["method"] == "point_sampling")
    path = {"record": record_path(out, victim["identity"]), "arrays": out / victim["arrays"]["file"],
            "reference": out / victim["reference_arrays"]["file"]}[target]
    _corrupt(path, how)
    capsys.readouterr()
    if target == "reference":
        # the numbers stand; the report leaves the image grid out and says why, run rewrites the file
        assert not read_store(out).skipped
        assert main(["report", str(out)]) == 0
        assert "image grid left out" in capsys.readouterr().err
        assert runner.run_matrix(small, out)["skipped"] == len(small.cells)
        assert "rewriting it" in capsys.readouterr().err
        assert all(store_file_ok(out, r) for r in read_store(out).records)
        return
    view = read_store(out)
    assert view.skipped and any(str(record_path(out, victim["identity"])) == f for f, _ in view.skipped)
    assert not view.complete
    # the report names what it skipped and says the store is incomplete; no traceback
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    err = capsys.readouterr().err
    assert victim["identity"] in err and "of 3 cells recorded" in err
    index = (out / "report" / "index.md").read_text()
    assert "This store is incomplete" in index and "skipped" in index
    # run recomputes exactly what is not valid, and says which file it replaces
    summary = runner.run_matrix(small, out)
    err = capsys.readouterr().err
    assert "recomputing" in err and victim["identity"] in err
    assert summary["skipped"] == len(small.cells) - 1
    view = read_store(out)
    assert view.complete and not view.skipped and len(view.records) == len(small.cells)


def store_file_ok(out, record):
    from results.store import file_problem

    return file_problem(out, record["reference_arrays"]) is None


def test_check_fails_on_an_invalid_record(small, tmp_path):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    base = tmp_path / "base.json"
    make_baseline(out, base)
    assert check(out, base)[0] == []
    victim = read_store(out).records[0]
    _corrupt(record_path(out, victim["identity"]), "digit")
    failures, _ = check(out, base)
    assert any("not a valid record" in f for f in failures) and any("missing from the run" in f for f in failures)
    with pytest.raises(StoreError, match="not valid"):
        make_baseline(out, tmp_path / "base2.json")


def test_a_record_of_other_code_than_its_key_is_stale(small, tmp_path, capsys):
    """What a worker on other code would have stored (its own hash as
    ``ran_code``, the client's in the key): ``check`` flags it, ``run``
    recomputes it."""
    from results.store import write_record

    out = tmp_path / "res"
    runner.run_matrix(small, out)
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


def test_old_format_records_are_refused_then_replaced(small, tmp_path, capsys):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    old = out / "records" / "0123abcd.json"  # a format-1 record: no format field, keyed by its key
    old.write_text(json.dumps({"key": "0123abcd", "scene": "fig15", "method": "exact"}))
    view = read_store(out)
    assert any("record format 1" in why for _, why in view.skipped)
    runner.run_matrix(small, out)
    assert "older format" in capsys.readouterr().err and not old.exists()
    assert all(r["format"] == RECORD_FORMAT for r in read_store(out).records)


def test_nonfinite_output_fails_the_cell_and_the_baseline_refuses_it(small, tmp_path, monkeypatch, capsys):
    from methods.algorithms import point_sampling

    real = point_sampling.PointSampling.render

    def nan_render(self, ctx, **kw):
        shading = real(self, ctx, **kw)
        if kw["points"] == 4:
            shading.radiance[:3] = np.nan
        return shading

    monkeypatch.setattr(point_sampling.PointSampling, "render", nan_render)
    out = tmp_path / "res"
    summary = runner.run_matrix(small, out)
    assert summary["failed"] == 1
    failed = [r for r in read_store(out).records if r.get("failure")]
    assert len(failed) == 1 and "radiance in 3 pixel(s)" in failed[0]["failure"]
    assert "rmse_visibility_exact" not in failed[0] and "arrays" not in failed[0]
    with pytest.raises(StoreError, match="failed"):
        make_baseline(out, tmp_path / "base.json")
    assert main(["baseline", str(out), "--out", str(tmp_path / "base.json")]) == 2
    assert not (tmp_path / "base.json").exists()
    # the report lists the failed cell apart and scores the rest
    assert main(["report", str(out)]) == 0
    index = (out / "report" / "index.md").read_text()
    assert "Failed cells" in index and "radiance in 3 pixel(s)" in index
    # `run` exits 1 when a cell failed
    capsys.readouterr()
    assert main(["run", str(tmp_path / "small.toml"), "--out", str(out), "--force"]) == 1
    assert "FAILED" in capsys.readouterr().out


def test_check_fails_on_nan_on_either_side(small, tmp_path):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    base = tmp_path / "base.json"
    make_baseline(out, base)
    data = json.loads(base.read_text())
    cid = next(iter(data["cells"]))
    data["cells"][cid]["errors"]["rmse_visibility_exact"] = float("nan")
    base.write_text(json.dumps(data))  # json writes NaN
    failures, _ = check(out, base)
    assert any(cid in f and "not a finite number" in f for f in failures)


def _hold_lock(path, ready, release):
    with file_lock(path, wait=False, what="test store"):
        ready.set()
        release.wait(30)


def test_a_second_run_on_a_locked_store_is_refused(small, tmp_path, capsys):
    out = tmp_path / "res"
    out.mkdir()
    ctx = multiprocessing.get_context("fork")
    ready, release = ctx.Event(), ctx.Event()
    holder = ctx.Process(target=_hold_lock, args=(out / ".lock", ready, release))
    holder.start()
    try:
        assert ready.wait(30)
        with pytest.raises(LockedError, match="in use by another process"):
            runner.run_matrix(small, out)
        capsys.readouterr()
        assert main(["run", str(tmp_path / "small.toml"), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "in use by another process" in err and f"pid {holder.pid}" in err and "Traceback" not in err
        assert not (out / "records").exists()  # nothing was done twice
    finally:
        release.set()
        holder.join(30)
    runner.run_matrix(small, out)  # released when its holder ends
    assert len(read_store(out).records) == len(small.cells)


def test_stale_temp_files_of_a_killed_writer_are_removed(small, tmp_path):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    left = out / "records" / ".abc.json.x1y2.tmp"
    left.write_bytes(b"half a record")
    runner.run_matrix(small, out)
    assert not left.exists()


def test_files_get_the_umask_mode(tmp_path):
    import os

    from infra.atomic import write_json

    old = os.umask(0o022)
    try:
        write_json(tmp_path / "a.json", {"a": 1})
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644


def test_npz_bytes_depend_only_on_content():
    a = {"x": np.arange(5.0), "m": np.eye(2, dtype=bool)}
    assert npz_bytes(a) == npz_bytes({k: v.copy() for k, v in a.items()})
    assert npz_bytes(a) != npz_bytes({"x": np.arange(5.0) + 1e-12, "m": a["m"]})


# --- the truth cache -------------------------------------------------------------------------

def _truth_worker(args):
    cache, scene_file, seed = args
    import os

    os.environ["PENUMBRA_CACHE"] = cache
    from methods.scene_file import load_scene
    from reference.cache import get_truth

    scene = load_scene(scene_file).with_resolution(8, 8)
    return get_truth(scene, 32, seed=seed)[1]


def test_parallel_truth_renders_keep_every_manifest_entry(tmp_path):
    cache = tmp_path / "cache"
    jobs = [(str(cache), str(REPO / "scenes" / "fig15.toml"), seed) for seed in range(6)] * 2
    with multiprocessing.get_context("spawn").Pool(4) as pool:
        keys = pool.map(_truth_worker, jobs)
    manifest = json.loads((cache / "manifest.json").read_text())
    assert set(manifest) == set(keys) and len(manifest) == 6
    assert len(list(cache.glob("*.npz"))) == 6


def test_truth_cache_entry_that_is_not_an_object_is_rerendered(tmp_path, monkeypatch, capsys):
    from methods.scene_file import load_scene
    from reference.cache import get_truth

    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    scene = load_scene(REPO / "scenes" / "fig15.toml").with_resolution(8, 8)
    truth, key, path, cached = get_truth(scene, 32)
    path.with_suffix(".json").write_text('"a string"')
    _, _, _, cached = get_truth(scene, 32)
    assert not cached and "not an object" in capsys.readouterr().err
    assert get_truth(scene, 32)[3]  # and stored again


def test_unwritable_truth_cache_keeps_the_truth_in_memory(tmp_path, monkeypatch, capsys):
    from methods.scene_file import load_scene
    from reference.cache import get_truth

    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("PENUMBRA_CACHE", str(blocker / "cache"))  # a folder under a file cannot be made
    scene = load_scene(REPO / "scenes" / "fig15.toml").with_resolution(8, 8)
    truth, _, _, cached = get_truth(scene, 32)
    assert not cached and truth.valid.any()
    assert "kept in memory only" in capsys.readouterr().err
    assert main(["reference", str(REPO / "scenes" / "fig15.toml"), "--spp", "32"]) == 0


def test_a_camera_that_sees_nothing_is_refused_before_the_truth(tmp_path, monkeypatch, capsys):
    text = (REPO / "scenes" / "fig15.toml").read_text()
    assert "target = [0.0, 0.0, 0.0]" in text
    scene = tmp_path / "away.toml"
    scene.write_text(text.replace("target = [0.0, 0.0, 0.0]", "target = [0.0, -8.0, 6.0]"))  # looks away
    cache = tmp_path / "cache"
    monkeypatch.setenv("PENUMBRA_CACHE", str(cache))
    assert main(["reference", str(scene), "--spp", "32"]) == 2
    err = capsys.readouterr().err
    assert "camera" in err and "sees no surface" in err and str(scene) in err
    assert not list(cache.glob("*.npz")) and not list(cache.glob("*.json"))  # no orphan entry


def test_report_of_a_partial_store_says_so(small, tmp_path, capsys):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    gone = read_store(out).records[0]
    record_path(out, gone["identity"]).unlink()
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    assert "2 of 3 cells recorded" in capsys.readouterr().err
    assert "2 of 3 cells recorded" in (out / "report" / "index.md").read_text()


def test_report_cli_never_shows_a_traceback(tmp_path):
    out = tmp_path / "res"
    (out / "records").mkdir(parents=True)
    (out / "records" / "x.json").write_bytes(b"\xff\xfe garbage")
    res = subprocess.run([sys.executable, "-m", "cli.main", "report", str(out)], capture_output=True, text=True,
                         cwd=REPO)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "x.json" in res.stderr and "not valid UTF-8" in res.stderr


def test_a_run_killed_mid_way_loses_nothing_finished(small, tmp_path):
    """SIGKILL (no cleanup handlers run) during a run: the finished records
    stay valid, the lock dies with the process, the next run removes the
    killed writer's temp files and does only what is missing."""
    import os
    import signal
    import time

    out = tmp_path / "res"
    env = dict(os.environ, PENUMBRA_CACHE=str(tmp_path / "cache"))
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", "run", str(tmp_path / "small.toml"), "--out", str(out)],
                            cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "records").glob("*.json")) and proc.poll() is None:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(30)
    finished = {p.name: p.stat().st_mtime_ns for p in (out / "records").glob("*.json")}
    assert finished, "the run was killed before its first record (make the matrix slower)"
    (out / "arrays" / ".x.npz.abc.tmp").write_bytes(b"a write the kill cut short")
    summary = runner.run_matrix(small, out)
    assert summary["skipped"] >= len(finished)
    assert not list(out.rglob("*.tmp"))
    view = read_store(out)
    assert view.complete and not view.skipped
    for name, mtime in finished.items():
        assert (out / "records" / name).stat().st_mtime_ns == mtime


SWEEP = 30  # render settings of one build group: long enough to interrupt after a few, short enough to finish


def _sweep(tmp_path):
    sizes = ", ".join(f"{0.05 * (i + 1):.2f}" for i in range(SWEEP))
    path = tmp_path / "sweep.toml"
    path.write_text('name = "sweep"\n[truth]\nspp = 0\n[timing]\nrepeats = 1\n[[group]]\nscenes = ["fig15"]\n'
                    f'image_sizes = [16]\n[group.methods.pcf]\nresolution = [32]\n'
                    f'filter_size = [{sizes}]\n')
    return path


def _build_stages(record):
    return [s for s in record["stages"] if s["kind"] == "build"]


# loaded by every Python process of the interrupted run (the CLI, and Dask's workers): each render a method
# finishes is logged, so the test knows which settings had finished rendering when the interrupt came. Each
# pcf render also sleeps 0.1 s: a cell then lasts longer than the client's recording of one whatever the
# method's speed (the Dr.Jit filter renders a 16x16 cell in a millisecond: the whole sweep could end before
# the interrupt, or on Dask several finished results be on their way at it)
_RENDER_LOG = """
import json, os, time
import methods.run as _run
_render = _run.render_method
def render_method(method, prepared, params, *args, **kwargs):
    out = _render(method, prepared, params, *args, **kwargs)
    if "filter_size" in params:  # pcf's, not exact's
        time.sleep(0.1)
        with open(os.environ["PENUMBRA_TEST_RENDER_LOG"], "a") as f:
            f.write(json.dumps(params["filter_size"]) + "\\n")
    return out
_run.render_method = render_method
"""


@pytest.mark.parametrize("workers", [None, 1], ids=["in-process", "dask"])
def test_an_interrupted_sweep_keeps_every_finished_setting(tmp_path, monkeypatch, workers):
    """SIGINT in the middle of one build group's render settings (pcf's
    filter_size, one shadow map): every setting that had finished rendering
    is recorded but the one in progress (on Dask, also one whose result was
    on its way), the records are the group's first k cells (no gap),
    results.csv lists them, the run says so and exits 130; a resumed run
    computes only the others. One build serves the group in each run: the
    first cell builds, the others reuse it and carry its timings."""
    import os
    import signal
    import time

    import pandas as pd

    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    path = _sweep(tmp_path)
    matrix = load_matrix(path)
    order = [runner.cell_identity(c, matrix) for c in matrix.cells]
    out = tmp_path / "res"
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_RENDER_LOG)
    log = tmp_path / "renders.log"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(hook), *filter(None, [os.environ.get("PYTHONPATH")])]),
               PENUMBRA_TEST_RENDER_LOG=str(log))
    cmd = [sys.executable, "-m", "cli.main", "run", str(path), "--out", str(out)]
    # SIGINT at its default in the child: a test run started in the background by a non-interactive shell
    # (`cmd &`) has it ignored, and a child inherits that (Python then installs no KeyboardInterrupt handler)
    proc = subprocess.Popen(cmd + (["--workers", str(workers)] if workers else []), cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "records").glob("*.json"))) < 3 and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "penumbra: interrupted (finished results are kept)"
    view = read_store(out)
    kept = {r["identity"]: r for r in view.records}
    assert not view.skipped and 3 <= len(kept) < SWEEP, f"{len(kept)} of {SWEEP} recorded (make the sweep longer)"
    assert set(kept) == set(order[: len(kept)])
    # a setting is rendered once cold and once warm (repeats = 1): those logged twice had finished rendering
    renders = [json.loads(line) for line in log.read_text().splitlines()]
    rendered = [v for i, v in enumerate(renders) if renders[: i + 1].count(v) == 2]
    recorded = {r["render_params"]["filter_size"] for r in kept.values()}
    lost = [v for v in rendered if v not in recorded]
    assert recorded <= set(rendered) and lost == rendered[len(rendered) - len(lost):]
    assert len(lost) <= (1 if workers is None else 2), (lost, sorted(recorded))
    assert sorted(pd.read_csv(out / "results.csv")["identity"]) == sorted(kept)
    first = kept[order[0]]
    assert _build_stages(first) and not first["build_reused"]
    assert all(kept[i]["build_reused"] and _build_stages(kept[i]) == _build_stages(first) for i in order[1:len(kept)])
    before = {p.name: p.stat().st_mtime_ns for p in (out / "records").glob("*.json")}

    summary = runner.run_matrix(matrix, out)
    assert summary["skipped"] == len(kept)
    view = read_store(out)
    assert view.complete and not view.skipped and len(view.records) == SWEEP
    for name, mtime in before.items():
        assert (out / "records" / name).stat().st_mtime_ns == mtime
    new = [r for r in view.records if r["identity"] not in kept]
    assert sorted(r["build_reused"] for r in new) == [False] + [True] * (len(new) - 1)


def test_the_interrupt_message_says_what_is_kept(monkeypatch, capsys, tmp_path):
    """"finished results are kept" is said only where it is true: not by
    ``stability``, which stores its tables at the end."""
    from bench import stability

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(stability, "run_stability", interrupted)
    assert main(["stability", "--out", str(tmp_path / "st")]) == 130
    assert capsys.readouterr().err.strip() == ("penumbra: interrupted (nothing written: stability stores its tables "
                                               "once every case has run)")


def test_the_runner_holds_one_cells_arrays_at_a_time(small, tmp_path):
    """Each cell's result is released once written, before the next one is
    taken: never two cells' arrays at once, none at the end."""
    from bench.executors import InProcess

    class Counting(InProcess):
        def __init__(self):
            self.held, self.most, self.cells = set(), 0, []

        def submit(self, fn, *args, **kw):
            future = super().submit(fn, *args, **kw)
            if fn.__name__ == "cell":
                self.cells.append(future)
            return future

        def as_completed(self, futures, started=None):
            for f in super().as_completed(futures, started):
                self.held.add(id(f))
                self.most = max(self.most, len(self.held))
                yield f

        def release(self, future):
            self.held.discard(id(future))
            super().release(future)

    executor = Counting()
    runner.run_matrix(small, tmp_path / "res", executor=executor)
    assert len(executor.cells) == len(small.cells) and executor.most == 1 and not executor.held
    assert all(f._done and f._value is None for f in executor.cells)


# --- found by an adversarial pass -------------------------------------------------------------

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


@pytest.mark.parametrize("edit, field", [
    (lambda b: b.update(rel_tol=float("nan")), "rel_tol"),
    (lambda b: b.update(noise_sigmas=float("inf")), "noise_sigmas"),
    (lambda b: b.update(rel_tol="abc"), "rel_tol"),
    (lambda b: b["cells"].update({next(iter(b["cells"])): 5}), "expected an object"),
    (lambda b: next(iter(b["cells"].values())).update(errors=[1, 2]), "errors: expected an object"),
    (lambda b: next(iter(b["cells"].values())).update(truth_noise_rmse_radiance=float("nan")),
     "truth_noise_rmse_radiance"),
])
def test_a_malformed_baseline_is_a_clean_error(small, tmp_path, capsys, edit, field):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    base = tmp_path / "base.json"
    make_baseline(out, base)
    data = json.loads(base.read_text())
    edit(data)
    base.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["check", str(out), "--baseline", str(base)]) == 2
    err = capsys.readouterr().err
    assert str(base) in err and field in err and "Traceback" not in err


@pytest.mark.parametrize("meta", ['{"matrices": {"m": {"cells": 5}}}', '{"matrices": {"m": "x"}}',
                                  '{"format": 9, "matrices": {}}'])
def test_a_malformed_store_description_is_a_clean_error(small, tmp_path, capsys, meta):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    (out / "store.json").write_text(meta)
    for command in (["report", str(out)], ["run", str(tmp_path / "small.toml"), "--out", str(out)]):
        capsys.readouterr()
        assert main(command) == 2, command
        err = capsys.readouterr().err
        assert "store.json" in err and "Traceback" not in err


def test_a_resealed_record_missing_a_field_is_not_valid(small, tmp_path):
    from results.store import write_record

    out = tmp_path / "res"
    runner.run_matrix(small, out)
    record = read_store(out).records[0]
    del record["stages"]
    write_record(out, record)  # a valid checksum over a record that lacks what readers need
    view = read_store(out)
    assert any("'stages' missing" in why for _, why in view.skipped)
    assert main(["report", str(out)]) == 0


def test_a_record_that_is_not_a_regular_file_is_skipped(small, tmp_path):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    victim = record_path(out, read_store(out).records[0]["identity"])
    victim.unlink()
    victim.symlink_to("/dev/zero")
    view = read_store(out)
    assert any("not a regular file" in why for _, why in view.skipped)


def test_a_newer_store_format_is_refused_not_deleted(small, tmp_path):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    newer = out / "records" / "future.json"
    newer.write_text(json.dumps({"format": RECORD_FORMAT + 1}))
    with pytest.raises(StoreError, match="newer penumbra"):
        runner.run_matrix(small, out)
    assert newer.exists()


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


def test_timing_repeats_are_bounded(tmp_path):
    from bench.matrix import MatrixError

    path = tmp_path / "m.toml"
    path.write_text(SMALL.replace("repeats = 1", "repeats = 99999999999999999"))
    with pytest.raises(MatrixError, match="timing.repeats"):
        load_matrix(path)


def test_render_scenes_redoes_a_result_made_with_other_parameters(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text((REPO / "scenes" / "fig15.toml").read_text().replace("[256, 256]", "[16, 16]"))
    out = tmp_path / "o"
    assert main(["render-scenes", str(scene), "--method", "point_sampling", "--set", "points=2", "--out",
                 str(out)]) == 0
    assert main(["render-scenes", str(scene), "--method", "point_sampling", "--out", str(out)]) == 0
    stored = json.loads((out / "fig15" / "result.json").read_text())
    assert stored["params"]["points"] == 16  # the default, not the earlier run's 2


def test_a_face_index_beyond_int64_is_a_clean_error(tmp_path, capsys):
    mesh = tmp_path / "big.obj"
    mesh.write_text("v 0 0 1\nv 1 0 1\nv 0 1 1\nf 1 2 99999999999999999999\n")
    scene = tmp_path / "s.toml"
    scene.write_text((REPO / "scenes" / "fig15.toml").read_text()
                     + '\n[[objects]]\ntype = "mesh"\npath = "big.obj"\nmaterial = "floor"\n')
    assert main(["check-scene", str(scene)]) == 2
    err = capsys.readouterr().err
    assert "big.obj" in err and "out of range" in err and "Traceback" not in err


def test_cells_a_matrix_no_longer_has_are_removed(small, tmp_path, capsys):
    out = tmp_path / "res"
    runner.run_matrix(small, out)
    path = tmp_path / "small.toml"
    path.write_text(SMALL.replace("points = [2, 4]", "points = [2]"))
    runner.run_matrix(load_matrix(path), out)
    assert "removed 1 record(s)" in capsys.readouterr().err
    view = read_store(out)
    assert view.complete and len(view.records) == 2 and len(list((out / "arrays").glob("*.npz"))) == 3


def test_work_counts_round_trip_through_the_store(small, tmp_path):
    import pandas as pd

    from methods.run import prepare, run_method
    from methods.scene_file import load_scene

    out = tmp_path / "res"
    runner.run_matrix(small, out)
    records = read_store(out).records
    assert len(records) == len(small.cells)
    prepared = prepare(load_scene(REPO / "scenes" / "fig15.toml").with_resolution(16, 16))
    for r in records:
        # the stored counts are the counts of the same cell computed here, and its stages' sum
        assert r["work"] == run_method(r["method"], prepared, r["params"]).work.as_dict()
        for name, value in r["work"].items():
            assert sum(s["work"][name] for s in r["stages"]) == value
        if r["method"] == "point_sampling":
            with np.load(out / r["arrays"]["file"]) as z:
                assert r["work"]["rays"] == int(z["valid"].sum()) * r["params"]["points"]
    table = pd.read_csv(out / "results.csv")
    assert sorted(json.loads(w)["rays"] for w in table["work"]) == sorted(r["work"]["rays"] for r in records)
    assert main(["report", str(out)]) == 0
    stages = pd.read_csv(out / "report" / "table1_stages.csv")
    assert sorted(stages["pair_tests"]) == sorted(r["work"]["pair_tests"] for r in records)
    index = (out / "report" / "index.md").read_text()
    assert "| pair tests | shading evaluations |" in index  # exact: no rays, no texels, no crossings
    assert "| rays | shading evaluations |" in index  # point sampling


def test_format_2_records_without_work_are_refused_then_recomputed(small, tmp_path, capsys):
    from results.store import _body_checksum

    out = tmp_path / "res"
    runner.run_matrix(small, out)
    path = sorted((out / "records").glob("*.json"))[0]
    record = json.loads(path.read_text())
    del record["work"]  # what the previous penumbra wrote: no work counts, format 2, a sound checksum
    for st in record["stages"]:
        del st["work"]
    record["format"] = 2
    record["checksum"] = _body_checksum(record)
    path.write_text(json.dumps(record))
    view = read_store(out)
    assert any(f"record format 2 (this penumbra reads {RECORD_FORMAT})" in why for _, why in view.skipped)
    runner.run_matrix(small, out)
    assert "removed 1 record(s) of an older format" in capsys.readouterr().err
    records = read_store(out).records
    assert len(records) == len(small.cells) and all(isinstance(r["work"], dict) for r in records)


def test_a_record_with_malformed_work_counts_is_not_valid(small, tmp_path):
    from results.store import write_record

    out = tmp_path / "res"
    runner.run_matrix(small, out)
    record = read_store(out).records[0]
    record["work"]["rays"] = -3
    write_record(out, record)  # a valid checksum over counts no run can produce
    view = read_store(out)
    assert any("field 'work'" in why and "'rays' must be an integer >= 0" in why for _, why in view.skipped)
