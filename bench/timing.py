"""Timing as a benchmark harness times (criterion, pyperf): calibrated
samples, stored, with bootstrap confidence intervals.

A *run* is one call of a function that returns ``(value, stage_records)``
(``methods.run.build_method`` / ``render_method``: every stage record has
``.seconds``). ``sampled(run, samples)``:

1. one **cold** run (drjit's JIT compilation and caches: reported apart);
2. one **warm-up** run (skipped where the cold run compiled and loaded no
   kernel, ``made_no_kernels``: that run was warm, and calibrates; the
   stages then say ``calibrated_on: "cold"``), whose time calibrates the *iterations*: the number
   of runs a sample loops so that one sample is at least ``min_seconds``
   (default ``min_sample_seconds()``: 0.2 s, or ``PENUMBRA_MIN_SAMPLE_SECONDS``;
   the test suite sets 0.001, since it checks what is stored, not how fast) of
   work (timer resolution and
   scheduler jitter then weigh little); a sample that still came out shorter
   (its stages' seconds summed) recalibrates the next ones;
3. ``samples`` samples; a sample's time of each stage is its mean over the
   sample's iterations (seconds per run).

``interleaved({"a": run_a, "b": run_b}, samples)`` takes the samples of
several runs in turn, A B A B ..., each with its own calibration: two
methods compared by a ratio see the same machine load, and the per-pair
ratios cancel a drift that would bias two separate blocks of samples.

Intervals (``median_ci``, ``ratio_ci``, ``slope_ci``) are percentile
bootstraps (``BOOTSTRAP`` resamples, level ``LEVEL`` = 95%) drawn from a
fixed seed, so the same samples always give the same interval. With fewer
than ``MIN_SAMPLES_FOR_CI`` samples an interval is ``None``: *unknown*,
which a verdict must treat as inconclusive (a store written before samples
were kept has none).

Nothing here imports a method: the runs are handed in."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from methods.work import COUNTS

MIN_SAMPLE_SECONDS = 0.2
MIN_SAMPLE_ENV = "PENUMBRA_MIN_SAMPLE_SECONDS"
MAX_ITERATIONS = 10_000
LEVEL = 0.95
BOOTSTRAP = 2000
SEED = 0
MIN_SAMPLES_FOR_CI = 3


def min_sample_seconds(matrix_value: float | None = None) -> float:
    """The shortest sample: the environment's ``PENUMBRA_MIN_SAMPLE_SECONDS``
    where set (a number in (0, 60]), else the matrix's ``[timing]
    min_sample_seconds`` (``matrix_value``), else ``MIN_SAMPLE_SECONDS``;
    stored with every record's timing, so a store says how it was timed."""
    text = os.environ.get(MIN_SAMPLE_ENV, "").strip()
    if not text:
        return MIN_SAMPLE_SECONDS if matrix_value is None else float(matrix_value)
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 < value <= 60.0:
        from methods.limits import LimitError

        raise LimitError(f"{MIN_SAMPLE_ENV}={text!r}: expected seconds in (0, 60]")
    return value


@dataclass
class Sampled:
    """What ``sampled`` measured: the cold run's records, per sample the
    seconds per run of each stage (in the cold run's stage order), the
    iterations of each sample, the last run's value and records (the
    result a cell keeps), and what calibrated the iterations: the
    ``"warm-up"`` run, or the ``"cold"`` run where it made no kernel."""

    cold: list
    samples: list[list[float]] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    value: object = None
    last: list = field(default_factory=list)
    calibration: str = "warm-up"


def made_no_kernels(records) -> bool:
    """Whether a run measured under ``methods.jit.tracking`` (every stage
    record's ``jit`` filled) compiled no kernel and loaded none from the
    cache on disk: its time is a warm run's, so it can calibrate the
    samples in place of a warm-up. A record without that measure is unknown
    (False)."""
    jits = [getattr(r, "jit", None) or {} for r in records]
    return bool(jits) and all("kernels_compiled" in j and not j["kernels_compiled"] and not j.get("kernels_loaded")
                              for j in jits)


def jit_tracking():
    """``methods.jit.tracking()``, imported when a run is timed (the report
    reads this module's intervals and loads no method code)."""
    from methods.jit import tracking

    return tracking()


def iterations_for(seconds_per_run: float, min_seconds: float = MIN_SAMPLE_SECONDS) -> int:
    """Runs per sample so that a sample lasts ≥ ``min_seconds``."""
    if not math.isfinite(seconds_per_run) or seconds_per_run <= 0:
        return MAX_ITERATIONS
    return int(max(1, min(MAX_ITERATIONS, math.ceil(min_seconds / seconds_per_run))))


class _Timed:
    """One run function's state during sampling."""

    def __init__(self, run: Callable, min_seconds: float, cold: tuple | None = None):
        self.run, self.min_seconds = run, min_seconds
        if cold is None:
            with jit_tracking():  # the cold run's compilation, measured per stage (methods.jit)
                cold = run()
        value, records = cold
        self.out = Sampled(cold=list(records), value=value, last=list(records))
        if made_no_kernels(records):
            self.out.calibration = "cold"  # the cold run compiled and loaded nothing: it ran warm, and calibrates
        else:
            value, records = run()  # warm-up: calibrates
            self.out.value, self.out.last = value, list(records)
        self.n = iterations_for(sum(r.seconds for r in records), min_seconds)

    def sample(self) -> None:
        sums = np.zeros(len(self.out.cold))
        for _ in range(self.n):
            value, records = self.run()
            if len(records) != len(sums):
                raise RuntimeError(f"a run recorded {len(records)} stage(s), the cold run {len(sums)}")
            sums += [r.seconds for r in records]
        self.out.value, self.out.last = value, list(records)
        self.out.samples.append([float(s / self.n) for s in sums])
        self.out.iterations.append(self.n)
        work = float(sums.sum())  # the stages' seconds: the timed work of the sample
        if work < self.min_seconds:  # the warm-up was slower than the runs: more iterations from now on
            self.n = iterations_for(work / self.n, self.min_seconds)


def sampled(run: Callable, samples: int, min_seconds: float | None = None, cold: tuple | None = None) -> Sampled:
    """Cold run (or the given ``(value, records)`` of one), warm-up,
    calibration, then ``samples`` samples of ≥ ``min_seconds`` each
    (default ``min_sample_seconds()``)."""
    timed = _Timed(run, min_sample_seconds() if min_seconds is None else min_seconds, cold)
    for _ in range(samples):
        timed.sample()
    return timed.out


def interleaved(runs: dict[str, Callable], samples: int, min_seconds: float | None = None) -> dict[str, Sampled]:
    """``sampled`` for each run, the samples taken in turn (A B A B ...)."""
    min_seconds = min_sample_seconds() if min_seconds is None else min_seconds
    timed = {name: _Timed(run, min_seconds) for name, run in runs.items()}
    for _ in range(samples):
        for t in timed.values():
            t.sample()
    return {name: t.out for name, t in timed.items()}


# --- records ------------------------------------------------------------------------------------------------------


def stage_summaries(s: Sampled) -> list[dict]:
    """Per stage: ``cold``, ``warm_median``/``warm_min``/``warm_max`` over the
    samples, ``warm_ci`` (bootstrap 95% interval of the median, or None),
    the ``samples`` themselves and their ``iterations``; ``bytes``, ``detail``
    and ``work`` of the last run; ``rates`` (``stage_rates``) and
    ``cold_jit``, the cold run's compilation (``methods.jit``)."""
    out = []
    per_stage = np.asarray(s.samples, float).reshape(len(s.samples), len(s.cold)).T if s.samples else None
    for i, st in enumerate(s.cold):
        w = per_stage[i] if per_stage is not None else np.array([st.seconds])
        last = s.last[i] if s.last else st
        ci = median_ci(w)
        median = float(np.median(w))
        work = last.work.as_dict()
        out.append({"name": st.name, "cold": st.seconds, "warm_median": median,
                    "cold_jit": dict(getattr(st, "jit", None) or {}),
                    "rates": stage_rates(work, median, None if ci is None else (ci[1], ci[2])),
                    "warm_min": float(w.min()), "warm_max": float(w.max()),
                    "warm_ci": None if ci is None else [ci[1], ci[2]],
                    "samples": [float(x) for x in w] if per_stage is not None else [],
                    "iterations": list(s.iterations), "calibrated_on": s.calibration,
                    "bytes": int(last.bytes), "detail": last.detail, "work": work})
    return out


def stage_rates(work: dict, seconds: float, seconds_ci: tuple[float, float] | None) -> dict:
    """Per work count done in a stage (``methods.work.COUNTS``, > 0): units
    per second of its warm median, ``{"per_s", "ci"}`` (the interval from
    the median's: a count is deterministic, so the rate's interval is the
    time's, inverted)."""
    out = {}
    if not seconds > 0:
        return out
    for name in COUNTS:
        n = work.get(name)
        if isinstance(n, int) and n > 0:
            ci = None if seconds_ci is None or not min(seconds_ci) > 0 else [n / seconds_ci[1], n / seconds_ci[0]]
            out[name] = {"per_s": n / seconds, "ci": ci}
    return out


def total_samples(stages: Sequence[dict]) -> list[float]:
    """Per sample the sum of the stages' times (the stages of one sample ran
    in the same runs); [] where the stages hold no samples or differ in
    number."""
    lists = [s.get("samples") or [] for s in stages]
    if not lists or not all(lists) or len({len(x) for x in lists}) != 1:
        return []
    return [float(x) for x in np.sum(np.asarray(lists, float), axis=0)]


def record_fields(build: Sequence[dict], render: Sequence[dict], min_seconds: float | None = None) -> dict:
    """A cell record's timing fields: ``build_samples`` and
    ``render_samples`` (seconds per run of each sample, the stages summed),
    their medians' intervals and how they were taken."""
    min_seconds = min_sample_seconds() if min_seconds is None else min_seconds
    b, r = total_samples(build), total_samples(render)
    out = {"build_samples": b, "render_samples": r,
           "timing": {"harness": "bench.timing", "min_sample_seconds": min_seconds,
                      "samples": len(r), "level": LEVEL, "bootstrap": BOOTSTRAP}}
    for name, values in (("build", b), ("render", r)):
        ci = median_ci(values)
        out[f"{name}_ci"] = None if ci is None else [ci[1], ci[2]]
    return out


# --- intervals ----------------------------------------------------------------------------------------------------


def _clean(values) -> np.ndarray | None:
    if values is None:
        return None
    a = np.asarray([v for v in values if v is not None], float)
    a = a[np.isfinite(a)]
    return a if a.size >= MIN_SAMPLES_FOR_CI else None


def _percentiles(stats: np.ndarray, level: float) -> tuple[float, float]:
    tail = (1 - level) / 2 * 100
    lo, hi = np.percentile(stats, [tail, 100 - tail])
    return float(lo), float(hi)


def median_ci(samples, level: float = LEVEL, n: int = BOOTSTRAP, seed: int = SEED):
    """``(median, lo, hi)``: the bootstrap interval of the median; None with
    fewer than ``MIN_SAMPLES_FOR_CI`` finite samples."""
    a = _clean(samples)
    if a is None:
        return None
    rng = np.random.default_rng(seed)
    stats = np.median(a[rng.integers(0, a.size, (n, a.size))], axis=1)
    return (float(np.median(a)), *_percentiles(stats, level))


def ratio_ci(a, b, paired: bool = False, level: float = LEVEL, n: int = BOOTSTRAP, seed: int = SEED):
    """``(ratio, lo, hi)`` of median(a) / median(b). ``paired`` (samples
    taken interleaved, ``a[i]`` beside ``b[i]``): the median of the per-pair
    ratios, pairs resampled together; else the two resampled apart. None
    where either side has too few samples or a non-positive median."""
    a, b = _clean(a), _clean(b)
    if a is None or b is None:
        return None
    rng = np.random.default_rng(seed)
    if paired:
        m = min(a.size, b.size)
        if m < MIN_SAMPLES_FOR_CI or np.any(b[:m] <= 0):
            return None
        r = a[:m] / b[:m]
        stats = np.median(r[rng.integers(0, m, (n, m))], axis=1)
        return (float(np.median(r)), *_percentiles(stats, level))
    if np.median(b) <= 0:
        return None
    ma = np.median(a[rng.integers(0, a.size, (n, a.size))], axis=1)
    mb = np.median(b[rng.integers(0, b.size, (n, b.size))], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        stats = ma / mb
    return (float(np.median(a) / np.median(b)), *_percentiles(stats[np.isfinite(stats)], level))


def loglog_slope(x, y) -> float:
    """Least-squares slope of log y against log x; NaN without two distinct
    positive x or with a non-positive y."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or not (np.all(x > 0) and np.all(y > 0)) or np.ptp(np.log(x)) == 0:
        return float("nan")
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def slope_ci(x, samples_per_x, level: float = LEVEL, n: int = BOOTSTRAP, seed: int = SEED):
    """``(slope, lo, hi)``: the log-log slope of the medians against ``x``,
    with each ``x``'s samples resampled apart. None where any ``x`` has too
    few samples, fewer than two distinct positive ``x``, or a non-positive
    sample."""
    x = np.asarray(x, float)
    cleaned = [_clean(s) for s in samples_per_x]
    if len(x) < 2 or any(c is None for c in cleaned) or not np.all(x > 0) or np.ptp(np.log(x)) == 0:
        return None
    if any(np.any(c <= 0) for c in cleaned):
        return None
    rng = np.random.default_rng(seed)
    boots = np.stack([np.median(c[rng.integers(0, c.size, (n, c.size))], axis=1) for c in cleaned], axis=1)
    lx = np.log(x) - np.log(x).mean()
    ly = np.log(boots)
    slopes = (ly - ly.mean(axis=1, keepdims=True)) @ lx / float(lx @ lx)
    point = loglog_slope(x, [np.median(c) for c in cleaned])
    return (point, *_percentiles(slopes, level))
