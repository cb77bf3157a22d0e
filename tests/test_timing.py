"""bench.timing: calibration, samples, interleaving and the bootstrap
intervals, on synthetic runs whose stage records carry made-up seconds
(nothing here is timed)."""

from dataclasses import dataclass, field

import numpy as np
import pytest

from bench import timing as T
from methods.limits import LimitError


@pytest.fixture(autouse=True)
def default_sample_length(monkeypatch):
    """These tests calibrate against the default 0.2 s (conftest shortens it for the rest of the suite)."""
    monkeypatch.delenv(T.MIN_SAMPLE_ENV, raising=False)


def test_the_sample_length_comes_from_the_environment(monkeypatch):
    assert T.min_sample_seconds() == T.MIN_SAMPLE_SECONDS == 0.2
    monkeypatch.setenv(T.MIN_SAMPLE_ENV, "0.05")
    run, _ = fake_run(0.01)
    assert T.sampled(run, 3).iterations == [5, 5, 5]  # 5 x 10 ms = 0.05 s
    assert T.record_fields([], [])["timing"]["min_sample_seconds"] == 0.05
    for bad in ("0", "-1", "nan", "fast", "61"):
        monkeypatch.setenv(T.MIN_SAMPLE_ENV, bad)
        with pytest.raises(LimitError, match=T.MIN_SAMPLE_ENV):
            T.min_sample_seconds()


@dataclass
class Work:
    def as_dict(self):
        return {"rays": 1}


@dataclass
class Rec:
    name: str
    seconds: float
    bytes: int = 8
    detail: dict = field(default_factory=dict)
    work: Work = field(default_factory=Work)


def fake_run(seconds, log=None, name="a"):
    """A run of two stages taking seconds[i] each call (a list is consumed in turn, then its last value)."""
    times = list(seconds) if isinstance(seconds, (list, tuple)) else [seconds]
    calls = [0]

    def run():
        t = times[min(calls[0], len(times) - 1)]
        calls[0] += 1
        if log is not None:
            log.append(name)
        return calls[0], [Rec("s0", t / 4), Rec("s1", 3 * t / 4)]

    return run, calls


def test_iterations_make_a_sample_at_least_the_minimum():
    assert T.iterations_for(0.01) == 20
    assert T.iterations_for(0.3) == 1
    assert T.iterations_for(0.2) == 1
    assert T.iterations_for(0.0) == T.MAX_ITERATIONS
    assert T.iterations_for(0.07, 0.2) * 0.07 >= 0.2


def test_sampled_calibrates_on_the_warm_up_and_keeps_every_sample():
    run, calls = fake_run([1.0, 0.05])  # cold 1 s (JIT), then 50 ms per run
    s = T.sampled(run, 10)
    assert s.cold[0].seconds == 0.25 and s.iterations == [4] * 10  # 4 x 50 ms = 0.2 s
    assert calls[0] == 1 + 1 + 40 and s.value == calls[0]
    assert np.allclose(s.samples, [[0.0125, 0.0375]] * 10)
    summary = T.stage_summaries(s)
    assert [x["name"] for x in summary] == ["s0", "s1"]
    assert summary[1]["warm_median"] == pytest.approx(0.0375) and summary[1]["warm_ci"] == pytest.approx([0.0375] * 2)
    assert len(summary[0]["samples"]) == 10 and summary[0]["cold"] == 0.25
    assert T.total_samples(summary) == pytest.approx([0.05] * 10)


def test_a_slow_warm_up_is_recalibrated_after_a_short_sample():
    run, _ = fake_run([1.0, 0.2, 0.01])  # the warm-up (0.2 s) says 1 iteration; the runs take 10 ms
    s = T.sampled(run, 4)
    assert s.iterations == [1, 20, 20, 20]


def test_a_given_cold_run_is_not_repeated():
    run, calls = fake_run(0.3)
    s = T.sampled(run, 3, cold=("built", [Rec("s0", 9.0), Rec("s1", 9.0)]))
    assert calls[0] == 1 + 3 and s.cold[0].seconds == 9.0


@dataclass
class JitRec(Rec):
    jit: dict = field(default_factory=dict)


def jit_run(cold_jit: dict, seconds=(0.02, 0.05)):
    """A run whose first call's stage records carry ``cold_jit`` as their compilation measure (the cold run,
    under methods.jit.tracking), later calls none; 20 ms the first call, 50 ms each later one."""
    calls = [0]

    def run():
        t = seconds[min(calls[0], 1)]
        jit = dict(cold_jit) if calls[0] == 0 else {}
        calls[0] += 1
        return calls[0], [JitRec("s0", t / 2, jit=jit), JitRec("s1", t / 2, jit=jit)]

    return run, calls


def test_a_cold_run_that_made_no_kernel_calibrates_in_place_of_a_warm_up():
    run, calls = jit_run({"jit_seconds": 1e-4, "kernels_compiled": 0, "kernels_loaded": 0})
    s = T.sampled(run, 3)
    # no warm-up: the cold run's 20 ms calibrates 10 iterations (0.2 s); the samples then run 50 ms each
    assert calls[0] == 1 + 3 * 10 and s.iterations == [10, 10, 10] and s.calibration == "cold"
    assert all(x["calibrated_on"] == "cold" for x in T.stage_summaries(s))
    assert s.value == calls[0]  # the value kept is the last sample's


@pytest.mark.parametrize("cold_jit", [{"jit_seconds": 0.3, "kernels_compiled": 2, "kernels_loaded": 0},
                                      {"jit_seconds": 0.1, "kernels_compiled": 0, "kernels_loaded": 1},
                                      {}])  # compiled, loaded from disk, or not measured: a warm-up
def test_a_cold_run_that_made_kernels_or_is_unmeasured_gets_a_warm_up(cold_jit):
    run, calls = jit_run(cold_jit)
    s = T.sampled(run, 3)
    # the warm-up's 50 ms calibrates 4 iterations
    assert calls[0] == 1 + 1 + 3 * 4 and s.iterations == [4, 4, 4] and s.calibration == "warm-up"
    assert T.made_no_kernels([JitRec("s0", 0.1, jit=cold_jit)]) is False
    assert T.made_no_kernels([]) is False


def test_interleaved_takes_the_samples_in_turn():
    log = []
    a, _ = fake_run(0.1, log, "a")
    b, _ = fake_run(0.2, log, "b")
    out = T.interleaved({"a": a, "b": b}, 3)
    # cold + warm-up of each, then per round a's sample (2 runs of 0.1 s) and b's (1 run of 0.2 s)
    assert log == ["a", "a", "b", "b"] + ["a", "a", "b"] * 3
    assert out["a"].iterations == [2, 2, 2] and out["b"].iterations == [1, 1, 1]


def test_record_fields_sum_the_stages_per_sample():
    stages = [{"samples": [1.0, 2.0, 3.0]}, {"samples": [1.0, 1.0, 1.0]}]
    f = T.record_fields([], stages)
    assert f["render_samples"] == [2.0, 3.0, 4.0] and f["build_samples"] == []
    assert f["build_ci"] is None and f["render_ci"][0] <= 3.0 <= f["render_ci"][1]
    assert f["timing"]["min_sample_seconds"] == T.min_sample_seconds()
    assert T.total_samples([{"samples": [1.0]}, {"samples": [1.0, 2.0]}]) == []
    assert T.total_samples([{"warm_median": 1.0}]) == []  # an old record: no samples


def test_median_interval_closed_forms():
    assert T.median_ci([2.0] * 10) == (2.0, 2.0, 2.0)
    assert T.median_ci([1.0, 2.0]) is None  # too few: unknown
    assert T.median_ci(None) is None
    m, lo, hi = T.median_ci(np.arange(1.0, 12.0))
    assert m == 6.0 and 1.0 <= lo < 6.0 < hi <= 11.0
    assert T.median_ci(np.arange(1.0, 12.0)) == (m, lo, hi)  # a fixed seed: the same interval every time


def test_the_interval_of_the_median_covers_it_about_95_percent():
    rng = np.random.default_rng(1)
    covered = sum(lo <= 0.0 <= hi for lo, hi in (T.median_ci(rng.normal(size=15), n=400)[1:] for _ in range(200)))
    assert 0.88 * 200 <= covered <= 200


def test_ratio_intervals():
    a, b = [1.0, 2.0, 3.0, 4.0], [2.0, 4.0, 6.0, 8.0]
    assert T.ratio_ci(a, b, paired=True) == (0.5, 0.5, 0.5)  # per-pair ratios are all 0.5: a drift cancels
    r, lo, hi = T.ratio_ci(a, b)  # resampled apart: the drift widens it
    assert r == pytest.approx(0.5) and lo < 0.5 < hi
    assert T.ratio_ci([1.0, 1.0], b) is None
    assert T.ratio_ci(a, [0.0] * 4, paired=True) is None


def test_slope_intervals():
    x = [100, 200, 400]
    exact = [[(v / 100) ** 2 * f for f in (0.9, 1.0, 1.1)] for v in x]  # the same spread at each x
    slope, lo, hi = T.slope_ci(x, exact)
    assert slope == pytest.approx(2.0) and lo < 2.0 < hi
    flat = [[1.0] * 5 for _ in x]
    assert T.slope_ci(x, flat) == (pytest.approx(0.0), pytest.approx(0.0), pytest.approx(0.0))
    assert T.slope_ci(x, [[1.0] * 5, [1.0], [1.0] * 5]) is None
    assert T.slope_ci([100, 100], [[1.0] * 5] * 2) is None


# --- rates and the cold run's compilation ------------------------------------------------------------------------


def test_stage_rates_are_the_counts_over_the_median_with_the_times_interval_inverted():
    rates = T.stage_rates({"rays": 100, "pair_tests": 0, "texels": None, "texel_reads": 30}, 2.0, (1.0, 4.0))
    assert rates == {"rays": {"per_s": 50.0, "ci": [25.0, 100.0]}, "texel_reads": {"per_s": 15.0, "ci": [7.5, 30.0]}}
    assert T.stage_rates({"rays": 100}, 0.0, None) == {}  # no time, no rate
    assert T.stage_rates({"rays": 100}, 2.0, None) == {"rays": {"per_s": 50.0, "ci": None}}


def test_summaries_carry_rates_and_the_cold_runs_compilation():
    run, _ = fake_run(0.01)
    summary = T.stage_summaries(T.sampled(run, 3, min_seconds=0.001))
    assert [s["rates"]["rays"]["per_s"] for s in summary] == [1 / s["warm_median"] for s in summary]
    assert all(s["cold_jit"] == {} for s in summary)  # these fake stages launch no kernel


def test_a_stage_reports_the_kernels_it_compiled_in_the_cold_run_only():
    """A kernel no other test launches (its literal is baked in): the first
    launch in this process compiles it or loads it from the disk cache; a
    second launch is a cache hit (code generation only); outside
    ``tracking`` nothing is measured."""
    import drjit as dr

    from methods import jit
    from methods.interface import StageRecorder
    from methods.mitsuba_backend import mitsuba

    mi = mitsuba()
    recorder = StageRecorder()

    def launch():
        dr.eval(dr.arange(mi.Float64, 17) * 0.318309886183790671 + 2.718281828459045)

    with jit.tracking():
        with recorder.stage("first"):
            launch()
        with recorder.stage("again"):
            launch()
    with recorder.stage("untracked"):
        launch()
    first, again, untracked = recorder.records
    assert first.jit["kernels_compiled"] + first.jit["kernels_loaded"] == 1 and first.jit["jit_seconds"] > 0
    assert again.jit["kernels_compiled"] + again.jit["kernels_loaded"] == 0
    assert untracked.jit == {} and not jit.active()
    assert not dr.flag(dr.JitFlag.KernelHistory)  # left as it was


def test_the_matrix_sets_the_sample_length_and_the_environment_overrides_it(monkeypatch, tmp_path):
    from bench.matrix import MatrixError, load_matrix

    assert T.min_sample_seconds(0.05) == 0.05 and T.min_sample_seconds(None) == T.MIN_SAMPLE_SECONDS
    monkeypatch.setenv(T.MIN_SAMPLE_ENV, "0.01")
    assert T.min_sample_seconds(0.05) == 0.01
    body = '[timing]\nmin_sample_seconds = {}\n[[group]]\nscenes = ["fig15"]\n[group.methods.exact]\n'
    ok = tmp_path / "ok.toml"
    ok.write_text(body.format("0.05"))
    assert load_matrix(ok).min_sample_seconds == 0.05
    for bad in ("0", "-1", "61", "true", '"fast"'):
        path = tmp_path / "bad.toml"
        path.write_text(body.format(bad))
        with pytest.raises(MatrixError, match="timing.min_sample_seconds"):
            load_matrix(path)
