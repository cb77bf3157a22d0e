"""Runs cut short: SIGKILL loses nothing finished, SIGINT in a sweep keeps
every finished setting (in-process and on Dask), a resumed run does only
the rest, and the interrupt message says only what is true."""

import json
import subprocess
import sys

import pytest

from bench import runner
from cli.main import main
from bench.matrix import load_matrix
from results.store import read_store
from conftest import REPO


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
