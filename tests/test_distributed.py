"""The matrix on Dask distributed: the same cells and bit-identical errors
in-process, on a local cluster and on an external scheduler with workers
started here on 127.0.0.1; a worker killed mid-run loses nothing; a
cluster without the timing resource is refused; a worker on other code
(another checkout, or files edited after it started) is refused."""

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bench import runner
from results.metrics import registry
from bench.executors import DaskExecutor, ExecutorError
from bench.matrix import load_matrix
from results.store import read_store
from conftest import SMALL

DASK = Path(sys.executable).with_name("dask")


def _scores(out):
    view = read_store(out)
    assert view.complete and not view.skipped
    columns = registry()  # every metric the registry has, FLIP included
    return {r["identity"]: {k: v for k, v in r.items() if k in columns} for r in view.records}


def _run(out, cache, monkeypatch, executor=None, matrix="smoke"):
    monkeypatch.setenv("PENUMBRA_CACHE", str(cache))  # a cache of its own: the truth is rendered where the run is
    try:
        return runner.run_matrix(load_matrix(matrix), out, executor=executor)
    finally:
        if executor is not None:
            executor.close()


@pytest.fixture(scope="module")
def in_process(smoke_store):
    """The scores of the smoke matrix run in-process (conftest's session store)."""
    return _scores(smoke_store)


def test_local_cluster_gives_the_same_cells_and_identical_errors_with_a_worker_killed(in_process, tmp_path,
                                                                                   monkeypatch, capsys):
    """One smoke run on a local cluster of two workers, one of them killed
    (SIGKILL) once the first record is written: the run still ends with
    every cell, the errors bit-identical to the in-process run, nothing
    lost, no temp file left. (Two tests before, each running the smoke
    matrix on a local cluster: the kill is one more thing the same run
    survives, so one run checks both.)"""
    executor = DaskExecutor(workers=2)
    out = tmp_path / "store"
    pids = executor.client.run(os.getpid)  # worker address -> pid (nannies restart killed workers)
    result = {}

    def go():
        try:
            result["summary"] = _run(out, tmp_path / "cache", monkeypatch, executor)
        except BaseException as exc:  # reported below
            result["error"] = exc

    thread = threading.Thread(target=go)
    thread.start()
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "records").glob("*.json")) and thread.is_alive():
        time.sleep(0.05)
    alive_at_kill = thread.is_alive()
    victim = sorted(pids.values())[0]
    os.kill(victim, signal.SIGKILL)
    thread.join(300)
    assert not thread.is_alive() and "error" not in result, result
    assert alive_at_kill, "the run ended before the kill (the matrix is too small to test this)"
    summary = result["summary"]
    assert summary["executor"].startswith("dask")
    assert _scores(out) == in_process  # complete, one record per cell, identical errors
    assert any("flip_radiance_truth" in v for v in in_process.values())
    assert len(list((out / "records").glob("*.json"))) == len(in_process)
    assert not list(out.rglob("*.tmp"))
    # progress counts the cells as the workers' results arrive, with elapsed time and ETA
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("run smoke")]
    n = summary["cells"]
    assert lines[-2].startswith(f"run smoke {n}/{n} cells, ") and "ETA 0s" in lines[-2]
    assert lines[-1].startswith(f"run smoke: finished {n}/{n} cells in ")
    records = read_store(out).records
    workers = {r["ran_on"]["worker"] for r in records}
    assert None not in workers and len(workers) >= 1
    # one cell a task, and at most one build per build group (a scene's cells of one method and build) per
    # worker process (by process, not by worker name: the nanny restarts the killed worker under its name,
    # and the new process builds again)
    groups = {}
    for r in records:
        groups.setdefault((r["scene"], r["method"], json.dumps(r["build_params"], sort_keys=True)), []).append(r)
    process = lambda r: (r["ran_on"]["worker"], r["ran_on"]["pid"])  # noqa: E731
    for cells in groups.values():
        built = [process(r) for r in cells if not r["build_reused"]]
        # every group has a recorded build, and no process built a group twice. A process can hold a group's
        # build with no record saying it built it: Dask recomputes the finished cells whose results were on
        # the killed worker (a later cell of the chain depends on them), the recomputed cell builds on another
        # process, and its result is not recorded again (the first was)
        assert built and len(built) == len(set(built)), cells
    assert (tmp_path / "cache" / "manifest.json").is_file()  # the client stored the worker's truth


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_worker(address, env=None, cwd=None):
    return subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--resources", "timing=1",
                             "--no-dashboard", "--host", "127.0.0.1"], env=env or dict(os.environ), cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wait_for_workers(address, n):
    from distributed import Client

    deadline = time.time() + 60
    while True:
        try:
            with Client(address, timeout=5) as c:
                c.wait_for_workers(n, timeout=60)
            return
        except OSError:
            if time.time() > deadline:
                raise
            time.sleep(0.5)


def _stop(procs):
    for p in procs[::-1]:
        p.terminate()
    for p in procs:
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            p.kill()


@contextlib.contextmanager
def _scheduler():
    """A scheduler on 127.0.0.1 (its address), stopped on exit."""
    port = _free_port()
    proc = subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        yield f"tcp://127.0.0.1:{port}"
    finally:
        _stop([proc])


def test_external_scheduler_and_workers_give_identical_errors(small_with_truth_store, tmp_path, monkeypatch):
    """The small matrix with its truth (conftest) on a scheduler and two
    workers started here: the errors of the in-process run, bit for bit,
    the truth rendered on a worker. (Every method on Dask: the local
    cluster's smoke run above; this one checks the external path.)"""
    with _scheduler() as address:
        workers = [_start_worker(address) for _ in range(2)]
        try:
            _wait_for_workers(address, 2)
            _run(tmp_path / "dask", tmp_path / "dask-cache", monkeypatch, DaskExecutor(scheduler=address),
                 tmp_path / "small.toml")
            assert _scores(tmp_path / "dask") == _scores(small_with_truth_store)
            assert (tmp_path / "dask-cache" / "manifest.json").is_file()
        finally:
            _stop(workers)


def test_a_worker_on_other_code_is_refused(tmp_path, monkeypatch, capsys):
    """The issue's case: a worker whose point_sampling.py is edited after it
    started, then a worker started on that edited checkout: each is refused
    with the worker, its code hash and the client's, one line, exit 2, and
    nothing of the refused cells is recorded."""
    from cli.main import main
    from infra.code_hash import PACKAGES
    from infra.paths import REPO_ROOT

    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    checkout = tmp_path / "checkout"  # another checkout of the same code, the workers' own
    for package in PACKAGES:
        shutil.copytree(REPO_ROOT / package, checkout / package, ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, PYTHONPATH=str(checkout))
    matrix = tmp_path / "tiny.toml"
    matrix.write_text(SMALL)
    ours = runner.cell_code("point_sampling")[0]

    def point_sampling_records(out):
        return [r for r in read_store(out).records if r["method"] == "point_sampling"] if (out / "records").is_dir() \
            else []

    def refused(out):
        capsys.readouterr()
        assert main(["run", str(matrix), "--scheduler", address, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "Traceback" not in err and err.count("penumbra: error:") == 1, err
        assert point_sampling_records(out) == []
        return err.strip().splitlines()[-1]

    with _scheduler() as address:
        worker = _start_worker(address, env, cwd=checkout)
        try:
            _wait_for_workers(address, 1)
            # the same code in another folder: it runs, and each record holds the worker's hash of it
            assert main(["run", str(matrix), "--scheduler", address, "--out", str(tmp_path / "a")]) == 0
            records = read_store(tmp_path / "a").records
            assert len(records) == 3 and all(r["ran_code"] == r["method_source"] for r in records)
            assert all(r["ran_on"]["worker"].startswith("tcp://127.0.0.1:") for r in records)
            # a one-line change on the worker's disk after it loaded its code
            source = checkout / "methods" / "algorithms" / "point_sampling.py"
            source.write_text(source.read_text() + "# a one-line change\n")
            theirs = subprocess.run([sys.executable, "-c", "from bench.runner import cell_code; "
                                     "print(cell_code('point_sampling')[0])"], cwd=checkout, env=env, check=True,
                                    capture_output=True, text=True).stdout.strip()
            assert theirs and theirs != ours
            line = refused(tmp_path / "b")
            assert line.startswith("penumbra: error: worker tcp://127.0.0.1:") and str(checkout) in line
            assert "point_sampling.py changed on disk after it loaded them" in line
            assert f"it would run code {ours}, not its files' {theirs}" in line and f"client's code is {ours}" in line
        finally:
            _stop([worker])
        # a worker started on the edited checkout
        worker = _start_worker(address, env, cwd=checkout)
        try:
            _wait_for_workers(address, 1)
            line = refused(tmp_path / "c")
            assert line.startswith("penumbra: error: worker tcp://127.0.0.1:")
            assert f"runs code {theirs} for method point_sampling" in line and f"client's code is {ours}" in line
        finally:
            _stop([worker])


def test_own_code_is_cached_and_notices_edits(monkeypatch):
    """The worker side in this process: the hash is computed once per spec,
    then a stat per call tells an edit since the process loaded its code."""
    from bench import tasks
    from bench.executors import CodeMismatch

    monkeypatch.setattr(tasks, "_OWN", {})
    spec = ("cell", "point_sampling")
    ours = runner.cell_code("point_sampling")[0]
    assert tasks.own_code(spec) == ours and spec in tasks._OWN
    monkeypatch.setattr(tasks, "_code_of", lambda spec: pytest.fail("the hash was computed again"))
    assert tasks.own_code(spec) == ours
    source = next(f for f in tasks._OWN[spec][1] if f.endswith("point_sampling.py"))
    tasks._OWN[spec][1][source] = (0, 0, 0)  # as if the file had changed since it was hashed
    monkeypatch.setattr(tasks, "_code_of", lambda spec: ("f" * 16, []))
    with pytest.raises(CodeMismatch, match=f"point_sampling.py changed on disk after it loaded them: it would run "
                                           f"code {ours}, not its files' {'f' * 16} \\(the client's code is x\\)"):
        tasks.own_code(spec, "x")
    # a spec first hashed after one of its files changed since the process started: refused as well
    monkeypatch.setattr(tasks, "_OWN", {})
    monkeypatch.setitem(tasks._LOADED, source, (0, 0, 0))
    monkeypatch.setattr(tasks, "_code_of", lambda spec: runner.cell_code(spec[1]))
    with pytest.raises(CodeMismatch, match="it would run its older code"):
        tasks.own_code(spec)
    # in-process there is nothing to compare: the client's hash is this process's
    assert tasks.require_code(spec, "anything") == "anything"


def test_a_cluster_without_the_timing_resource_is_refused():
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        with pytest.raises(ExecutorError, match="timing"):
            DaskExecutor(scheduler=cluster.scheduler_address)


def test_check_warns_when_times_come_from_another_host(tmp_path, monkeypatch):
    from bench.regression import check, make_baseline

    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "m.toml"
    path.write_text('[truth]\nspp = 0\n[timing]\nrepeats = 1\n[[group]]\nscenes = ["fig15"]\nimage_sizes = [16]\n'
                    '[group.methods.exact]\n')
    out = tmp_path / "res"
    runner.run_matrix(load_matrix(path), out)
    base = tmp_path / "base.json"
    make_baseline(out, base)
    assert check(out, base) == ([], [])
    data = json.loads(base.read_text())
    for cell in data["cells"].values():
        cell["host"] = "some-other-node"
    base.write_text(json.dumps(data))
    failures, warnings = check(out, base)
    assert failures == [] and any("across hosts" in w and "some-other-node" in w for w in warnings)


def test_bad_cluster_options_are_clean_errors(capsys):
    from cli.main import main

    assert main(["run", "smoke", "--workers", "0"]) == 2
    assert "--workers 0" in capsys.readouterr().err
    assert main(["run", "smoke", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "not allowed with" in capsys.readouterr().err
    with pytest.raises(ExecutorError, match="cannot reach the Dask scheduler"):
        DaskExecutor(scheduler=f"tcp://127.0.0.1:{_free_port()}", timeout_s=1.0)
