"""Writing a store: files replaced atomically with the umask's mode, byte-
stable arrays, one writer at a time (a lock), a killed writer's temp files
removed, one cell's arrays held at a time, non-finite output failing its
cell, work counts stored as computed."""

import json
import multiprocessing

import numpy as np
import pytest

from bench import runner
from cli.main import main
from bench.regression import make_baseline
from results.store import StoreError, read_store
from conftest import REPO
from infra.atomic import LockedError, file_lock, npz_bytes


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


def test_stale_temp_files_of_a_killed_writer_are_removed(small, small_store, tmp_path):
    out = small_store
    left = out / "records" / ".abc.json.x1y2.tmp"
    left.write_bytes(b"half a record")
    runner.run_matrix(small, out)
    assert not left.exists()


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


@pytest.mark.usefixtures("figures_not_drawn")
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


@pytest.mark.usefixtures("figures_not_drawn")
def test_work_counts_round_trip_through_the_store(small, small_store, tmp_path):
    import pandas as pd

    from methods.run import prepare, run_method
    from methods.scene_file import load_scene

    out = small_store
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
