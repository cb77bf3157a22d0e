"""The metric registry drives its consumers (the runner's scores, the
Pareto front, ``baseline``/``check``), and ``penumbra metrics DIR``
recomputes every record's metrics from the stored arrays."""

import json

import numpy as np
import pytest

from results import metrics
from bench import runner
from cli.main import main
from bench.regression import check, make_baseline
from results.rescore import rescore_store
from results.store import read_store, record_path, seal

def _closeness(t, r):
    """A score where higher is better: 1 - mean |t - r|."""
    return float(1.0 - np.mean(np.abs(t - r)))


@pytest.fixture
def higher_is_better(monkeypatch):
    """A metric registered for one test, whose better direction is up, gated on visibility against exact."""
    monkeypatch.setattr(metrics, "BASE_METRICS", dict(metrics.BASE_METRICS))
    return metrics.register(metrics.Metric("closeness", "1 - mean absolute error", "lower", _closeness,
                                           gated=(("visibility", "exact"),)))


def _records(out):
    return {r["identity"]: r for r in read_store(out).records}


def _metric_fields(record):
    return {k: record[k] for k in record["metric_fields"]}


# --- the registry's declarations ---------------------------------------------------------------------------


def test_every_column_declares_direction_quantity_gate_and_whole_image():
    reg = metrics.registry()
    for name, info in reg.items():
        assert info["worse"] in ("higher", "lower") and info["description"], name
        assert info["quantity"] in metrics.QUANTITIES and info["reference"] in metrics.REFERENCES, name
        assert info["mask"] in metrics.MASKS and isinstance(info["gated"], bool), name
        assert isinstance(info["whole_image"], bool), name
    assert metrics.gated_metrics() == [n for n, i in reg.items() if i["gated"]]
    assert {"rmse_radiance_truth", "rmse_radiance_exact", "rmse_visibility_exact", "mae_visibility_exact",
            "flip_radiance_exact"} == set(metrics.gated_metrics())
    with pytest.raises(ValueError, match="not a metric"):
        metrics.direction("rmse_nothing")


@pytest.mark.parametrize("bad, field", [
    (dict(worse="up"), "worse"), (dict(quantities=("irradiance",)), "quantities"),
    (dict(gated=(("radiance", "exact"),), quantities=("visibility",)), "gated"), (dict(name="rmse"), "already"),
])
def test_a_malformed_metric_is_refused_by_name(monkeypatch, bad, field):
    monkeypatch.setattr(metrics, "BASE_METRICS", dict(metrics.BASE_METRICS))
    spec = dict(name="new_one", description="d", worse="higher", fn=_closeness, **{})
    spec.update(bad)
    with pytest.raises(ValueError, match=field):
        metrics.register(metrics.Metric(**spec))


# --- Pareto front ----------------------------------------------------------------------------------------


def test_the_pareto_front_follows_the_metrics_direction(higher_is_better):
    times = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    score = np.array([0.50, 0.40, 0.90, 0.95, 0.93])
    # higher is better: each point on the front is slower and better than the last
    assert metrics.pareto_front(times, score, "closeness_visibility_exact").tolist() == [0, 2, 3]
    # the same numbers as an error (lower is better): a consumer that ignored the direction would give this
    assert metrics.pareto_front(times, score, "rmse_visibility_exact").tolist() == [0, 1]
    with pytest.raises(ValueError, match="not a metric"):
        metrics.pareto_front(times, score, "speed")


def test_the_reports_front_uses_the_registry():
    import reports.plots as plots

    assert not hasattr(plots, "pareto")  # one implementation: results.metrics.pareto_front
    assert plots.pareto_front is metrics.pareto_front


# --- baseline and check ----------------------------------------------------------------------------------


def test_check_gates_what_the_registry_says_in_its_direction(small_with_truth, tmp_path, higher_is_better):
    out = tmp_path / "res"
    runner.run_matrix(small_with_truth, out)
    rec = next(r for r in read_store(out).records if r["method"] == "point_sampling")
    assert 0 < rec["closeness_visibility_exact"] <= 1  # the runner computed the registered metric
    base = tmp_path / "base.json"
    data = make_baseline(out, base)
    assert set(data["checked"]) == set(metrics.gated_metrics()) and "closeness_visibility_exact" in data["checked"]
    for cell in data["cells"].values():
        assert set(cell["errors"]) <= set(metrics.gated_metrics())
        assert "mse_radiance_exact" not in cell["errors"]  # not gated: not in the baseline
    assert check(out, base)[0] == []
    cid = next(k for k in data["cells"] if "point_sampling" in k and '"points": 2' in k)
    edited = json.loads(base.read_text())
    old = edited["cells"][cid]["errors"]["closeness_visibility_exact"]
    # the baseline was *better* (higher): the run's value is a regression of a higher-is-better metric
    edited["cells"][cid]["errors"]["closeness_visibility_exact"] = old * 1.2
    base.write_text(json.dumps(edited))
    failures, _ = check(out, base)
    assert len(failures) == 1 and cid in failures[0] and "closeness_visibility_exact fell" in failures[0]
    # the baseline was worse (lower): the run improved, nothing fails
    edited["cells"][cid]["errors"]["closeness_visibility_exact"] = old * 0.5
    base.write_text(json.dumps(edited))
    assert check(out, base)[0] == []


def test_a_baseline_metric_the_registry_lost_fails_clearly(small_with_truth_store, tmp_path):
    out = small_with_truth_store
    base = tmp_path / "base.json"
    data = make_baseline(out, base)
    cid = next(iter(data["cells"]))
    data["cells"][cid]["errors"]["gone_metric_radiance_exact"] = 0.1
    base.write_text(json.dumps(data))
    failures, _ = check(out, base)
    assert any("gone_metric_radiance_exact is not a metric" in f for f in failures)


def test_check_reads_the_registrys_gating_not_only_the_baseline(small_with_truth_store, tmp_path, monkeypatch):
    import bench.regression as regression

    out = small_with_truth_store
    base = tmp_path / "base.json"
    data = make_baseline(out, base)
    cid = next(k for k in data["cells"] if "point_sampling" in k)  # exact's errors are 0 or within truth noise
    # an error (higher is worse) whose baseline value is made 0: the run's value is a regression
    name = next(m for m in sorted(data["cells"][cid]["errors"]) if metrics.direction(m) == "higher"
                and data["cells"][cid]["errors"][m] > 0)
    data["cells"][cid]["errors"][name] = 0.0
    base.write_text(json.dumps(data))
    assert any(name in f and "rose" in f for f in check(out, base)[0])
    # the registry stops gating it: check no longer fails on it, and says so
    monkeypatch.setattr(regression, "gated_metrics", lambda: [m for m in metrics.gated_metrics() if m != name])
    failures, warnings = check(out, base)
    assert not any(name in f for f in failures)
    assert any(name in w and "no longer gates" in w for w in warnings)
    # the registry gates a metric the baseline lacks: check warns that it cannot check it
    monkeypatch.setattr(regression, "gated_metrics", lambda: [*metrics.gated_metrics(), "mse_radiance_exact"])
    failures, warnings = check(out, base)
    assert any("mse_radiance_exact" in w and "baseline has no value" in w for w in warnings)


# --- penumbra metrics DIR --------------------------------------------------------------------------------


def test_rescoring_with_the_same_code_changes_no_byte(small_with_truth_store, tmp_path, capsys):
    out = small_with_truth_store
    before = {p.name: p.read_bytes() for p in (out / "records").glob("*.json")}
    assert main(["metrics", str(out)]) == 0
    assert "3 record(s) re-scored" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in (out / "records").glob("*.json")} == before
    assert (out / "results.csv").is_file()


def test_a_new_metric_is_added_without_rerunning_any_method(small_with_truth, small_with_truth_store, tmp_path,
                                                            monkeypatch, capsys):
    out = small_with_truth_store
    before = _records(out)
    monkeypatch.setattr(metrics, "BASE_METRICS", dict(metrics.BASE_METRICS))
    metrics.register(metrics.Metric("closeness", "1 - mean absolute error", "lower", _closeness))
    monkeypatch.setattr(metrics, "metrics_code", lambda: ("changed-metrics", []))  # as if results/metrics.py changed

    def no_method(*a, **k):
        raise AssertionError("a method ran")

    monkeypatch.setattr("methods.run.build_method", no_method)
    monkeypatch.setattr("methods.run.render_method", no_method)
    assert main(["metrics", str(out)]) == 0
    after = _records(out)
    new_columns = {f"closeness_{q}_{ref}{m}" for q in ("radiance", "visibility") for ref in ("truth", "exact")
                   for m in ("", "_penumbra")}
    for ident, old in before.items():
        new = after[ident]
        assert new_columns <= set(new) and new_columns <= set(new["metric_fields"])
        assert new["metrics_code"] == "changed-metrics"
        changed = {k for k in set(old) | set(new) if old.get(k) != new.get(k)}
        assert changed == new_columns | {"metric_fields", "metrics_code", "checksum"}, ident  # nothing else
    assert "closeness_radiance_truth" in (out / "results.csv").read_text().splitlines()[0]
    assert "closeness_radiance_truth" in json.loads((out / "metrics.json").read_text())
    # the values are what a fresh run computes
    monkeypatch.undo()
    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(metrics, "BASE_METRICS", dict(metrics.BASE_METRICS))
    metrics.register(metrics.Metric("closeness", "1 - mean absolute error", "lower", _closeness))
    fresh = tmp_path / "fresh"
    runner.run_matrix(small_with_truth, fresh)
    for ident, r in _records(fresh).items():
        assert _metric_fields(r) == _metric_fields(after[ident]), ident


def test_run_rescores_records_whose_metric_code_changed_instead_of_rerunning(small_with_truth, small_with_truth_store,
                                                                             tmp_path, capsys):
    out = small_with_truth_store
    before = _records(out)
    for ident, r in before.items():  # records as an older metric code left them: no FLIP, another metrics_code
        old = {k: v for k, v in r.items() if not k.startswith("flip_")}
        old.update(metrics_code="older", metric_fields=[k for k in r["metric_fields"] if not k.startswith("flip_")])
        record_path(out, ident).write_text(json.dumps(seal(old)))
    capsys.readouterr()
    summary = runner.run_matrix(small_with_truth, out)
    assert summary["skipped"] == 3 and summary["failed"] == 0
    assert "re-scoring 3 record(s)" in capsys.readouterr().err
    for ident, r in _records(out).items():
        assert r == before[ident]  # same run_id and timings (not re-run), FLIP back, bit for bit


def test_records_that_cannot_be_rescored_are_named_and_the_rest_are_done(small_with_truth_store, tmp_path, capsys):
    out = small_with_truth_store
    records = sorted((out / "records").glob("*.json"))
    records[0].write_text(records[0].read_text()[:100])  # an interrupted write
    partial = _records(out)
    victim = next(iter(partial.values()))
    arrays = out / victim["arrays"]["file"]
    arrays.write_bytes(arrays.read_bytes()[:50])  # a damaged array file
    capsys.readouterr()
    assert main(["metrics", str(out)]) == 1
    captured = capsys.readouterr()
    assert f"{records[0]}: not valid JSON" in captured.err
    assert f"{victim['arrays']['file']} fails its checksum" in captured.err
    assert "1 record(s) re-scored" in captured.out and "2 not valid or not re-scored" in captured.out


def test_a_reference_file_without_the_truths_arrays_is_a_clear_problem(small_with_truth_store, tmp_path):
    out = small_with_truth_store
    rec = next(iter(_records(out).values()))
    ref_file = out / rec["reference_arrays"]["file"]
    with np.load(ref_file) as data:
        older = {k: data[k] for k in data.files if k not in ("truth_visibility_var", "truth_valid")}
    from infra.atomic import npz_bytes, sha256

    blob = npz_bytes(older)
    ref_file.write_bytes(blob)
    for r in _records(out).values():  # checksums kept consistent: only the content is older
        record_path(out, r["identity"]).write_text(json.dumps(seal(dict(
            r, reference_arrays={"file": r["reference_arrays"]["file"], "sha256": sha256(blob)}))))
    summary = rescore_store(out)
    assert summary.rescored == 0 and len(summary.problems) == 3
    assert all("lack" in p and "truth_visibility_var, truth_valid" in p and "older penumbra" in p
               for p in summary.problems)


def test_run_and_metrics_name_a_record_that_cannot_be_rescored_alike(small_with_truth, small_with_truth_store,
                                                                     capsys):
    """One re-score loop (``results.rescore.rescore``) serves ``run`` and
    ``metrics``: a record whose reference file lacks the truth's arrays is
    named by both, with its record file, and keeps its old metrics."""
    out = small_with_truth_store
    rec = next(iter(_records(out).values()))
    ref_file = out / rec["reference_arrays"]["file"]
    with np.load(ref_file) as data:
        older = {k: data[k] for k in data.files if k != "truth_valid"}
    from infra.atomic import npz_bytes, sha256

    blob = npz_bytes(older)
    ref_file.write_bytes(blob)
    for r in _records(out).values():  # checksums consistent, and an older metric code: run re-scores them
        record_path(out, r["identity"]).write_text(json.dumps(seal(dict(
            r, metrics_code="older", reference_arrays={"file": r["reference_arrays"]["file"], "sha256": sha256(blob)}))))
    kept = _records(out)
    capsys.readouterr()
    summary = runner.run_matrix(small_with_truth, out)
    err = capsys.readouterr().err
    assert summary["skipped"] == 3 and summary["failed"] == 3
    for ident in kept:
        assert f"{record_path(out, ident)}: record {ident}: the stored arrays lack" in err
    assert err.count("it keeps its old metrics") == 3
    assert _records(out) == kept  # not rewritten
    from_metrics = rescore_store(out)
    assert from_metrics.rescored == 0 and sorted(from_metrics.problems) == sorted(
        line.removeprefix("penumbra: ").removesuffix("; it keeps its old metrics (rerun with --force to recompute it)")
        for line in err.splitlines() if "keeps its old metrics" in line)


def _hold_lock(path, ready, release):
    from infra.atomic import file_lock

    with file_lock(path, wait=False, what="test store"):
        ready.set()
        release.wait(30)


def test_metrics_on_a_store_being_written_is_refused(small_with_truth_store, tmp_path, capsys):
    import multiprocessing

    out = small_with_truth_store
    before = {p.name: p.read_bytes() for p in (out / "records").glob("*.json")}
    ctx = multiprocessing.get_context("fork")
    ready, release = ctx.Event(), ctx.Event()
    holder = ctx.Process(target=_hold_lock, args=(out / ".lock", ready, release))
    holder.start()
    try:
        assert ready.wait(30)
        capsys.readouterr()
        assert main(["metrics", str(out)]) == 2
        err = capsys.readouterr().err
        assert "in use by another process" in err and "Traceback" not in err
    finally:
        release.set()
        holder.join(30)
    assert {p.name: p.read_bytes() for p in (out / "records").glob("*.json")} == before


def test_a_run_says_where_its_time_went(small_with_truth, tmp_path):
    """The run's phases are parts of its wall time (in-process they are disjoint intervals of it): one truth
    rendered, then none from the cache; every cell record carries its own build, render and scoring seconds."""
    from cli.commands.run import time_went

    first = runner.run_matrix(small_with_truth, tmp_path / "a")
    phases = first["phases"]
    assert phases["truths"] == 1 and phases["truth"] > 0
    records = read_store(tmp_path / "a").records
    cells = [r["phase_seconds"] for r in records if not r.get("reason")]
    assert len(cells) == len(small_with_truth.cells)
    assert all(set(c) == {"build", "render", "score"} and min(c.values()) >= 0 for c in cells)
    for phase in ("build", "render", "score"):
        assert phases[phase] == pytest.approx(sum(c[phase] for c in cells))
    assert phases["truth"] + phases["build"] + phases["render"] + phases["score"] <= first["wall_seconds"]
    assert "1 truth(s) rendered in" in time_went(first)
    again = runner.run_matrix(small_with_truth, tmp_path / "b")  # the truth comes from the cache now
    assert again["phases"]["truths"] == 0 and again["phases"]["truth"] == 0.0
