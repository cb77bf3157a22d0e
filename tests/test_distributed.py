"""The matrix on Dask distributed: the same cells and bit-identical errors
in-process, on a local cluster and on an external scheduler with workers
started here on 127.0.0.1; a worker killed mid-run loses nothing; a
cluster without the timing resource is refused."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bench import runner
from bench.metrics import registry
from bench.executors import DaskExecutor, ExecutorError
from bench.matrix import load_matrix
from bench.store import read_store

DASK = Path(sys.executable).with_name("dask")


def _scores(out):
    view = read_store(out)
    assert view.complete and not view.skipped
    columns = registry()  # every metric the registry has, FLIP included
    return {r["identity"]: {k: v for k, v in r.items() if k in columns} for r in view.records}


def _run(out, cache, monkeypatch, executor=None):
    monkeypatch.setenv("PENUMBRA_CACHE", str(cache))  # a cache of its own: the truth is rendered where the run is
    try:
        return runner.run_matrix(load_matrix("smoke"), out, executor=executor)
    finally:
        if executor is not None:
            executor.close()


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    out = tmp_path_factory.mktemp("inproc")
    mp = pytest.MonkeyPatch()
    try:
        _run(out / "store", out / "cache", mp)
    finally:
        mp.undo()
    return _scores(out / "store")


def test_local_cluster_gives_the_same_cells_and_identical_errors(in_process, tmp_path, monkeypatch, capsys):
    summary = _run(tmp_path / "store", tmp_path / "cache", monkeypatch, DaskExecutor(workers=2))
    assert summary["executor"].startswith("dask")
    assert _scores(tmp_path / "store") == in_process
    assert any("flip_radiance_truth" in v for v in in_process.values())
    # progress counts the cells as the workers' results arrive, with elapsed time and ETA
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("run smoke")]
    n = summary["cells"]
    assert lines[-2].startswith(f"run smoke {n}/{n} cells, ") and "ETA 0s" in lines[-2]
    assert lines[-1].startswith(f"run smoke: finished {n}/{n} cells in ")
    workers = {r["ran_on"]["worker"] for r in read_store(tmp_path / "store").records}
    assert None not in workers and len(workers) >= 1
    assert (tmp_path / "cache" / "manifest.json").is_file()  # the client stored the worker's truth


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_and_workers_give_identical_errors(in_process, tmp_path, monkeypatch):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ)
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--resources",
                                           "timing=1", "--no-dashboard", "--host", "127.0.0.1"], env=env,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        deadline = time.time() + 60
        while True:
            try:
                with Client(address, timeout=5) as c:
                    c.wait_for_workers(2, timeout=60)
                break
            except OSError:
                if time.time() > deadline:
                    raise
                time.sleep(0.5)
        _run(tmp_path / "store", tmp_path / "cache", monkeypatch, DaskExecutor(scheduler=address))
        assert _scores(tmp_path / "store") == in_process
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


def test_a_worker_killed_mid_run_loses_nothing(in_process, tmp_path, monkeypatch):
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
    assert _scores(out) == in_process  # complete, one record per cell, identical errors
    assert len(list((out / "records").glob("*.json"))) == len(in_process)
    assert not list(out.rglob("*.tmp"))


def test_a_cluster_without_the_timing_resource_is_refused():
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        with pytest.raises(ExecutorError, match="timing"):
            DaskExecutor(scheduler=cluster.scheduler_address)


def test_check_warns_when_times_come_from_another_host(tmp_path, monkeypatch):
    import json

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
    from bench.cli import main

    assert main(["run", "smoke", "--workers", "0"]) == 2
    assert "--workers 0" in capsys.readouterr().err
    assert main(["run", "smoke", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "not allowed with" in capsys.readouterr().err
    with pytest.raises(ExecutorError, match="cannot reach the Dask scheduler"):
        DaskExecutor(scheduler=f"tcp://127.0.0.1:{_free_port()}", timeout_s=1.0)
