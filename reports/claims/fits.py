"""Fits and intervals the claims read: log-log slopes, rank correlation,
ratios, and the bootstrap intervals of time ratios (``bench.timing``'s
percentile bootstrap, its level, resample count and seed)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .records import samples_of, visibility_samples

TIME_UNKNOWN = "unknown: the records hold no timed samples (a store written before bench.timing)"


def loglog_slope(x, y) -> float:
    """Slope of the least-squares line through (log x, log y); NaN without
    two distinct positive x or with a non-positive y."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or not (np.all(x > 0) and np.all(y > 0)) or np.ptp(np.log(x)) == 0:
        return np.nan
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def rank_correlation(x, y) -> float:
    """Spearman's rank correlation (NaN where either side is constant)."""
    rx, ry = pd.Series(x).rank().to_numpy(float), pd.Series(y).rank().to_numpy(float)
    if len(rx) < 2 or np.ptp(rx) == 0 or np.ptp(ry) == 0:
        return np.nan
    return round(float(np.corrcoef(rx, ry)[0, 1]), 12)  # 0.8 from ranks is 0.8, not 0.7999999999999999


def safe_ratio(a, b) -> float:
    """a / b, with 0 / 0 as 1 (equal) and a / 0 as inf; NaN if either is."""
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return np.nan
    if b > 0:
        return a / b
    return 1.0 if a == 0 else np.inf


def ratio_of(a_cells: pd.DataFrame, b_cells: pd.DataFrame, pair: dict | None, column: str = "render_samples") -> dict:
    """The ratio median(a) / median(b) with its 95% interval: from the
    interleaved samples of ``pair`` where there is one (per-pair ratios),
    else from the two cells' own samples (resampled apart), else the
    medians' ratio with an unknown interval."""
    from bench.timing import ratio_ci

    if pair is not None:
        key = column if column in ("render_samples", "visibility_samples") else "render_samples"
        ci = ratio_ci(pair["a"].get(key), pair["b"].get(key), paired=True)
        if ci is not None:
            return {"ratio": ci[0], "ci": [ci[1], ci[2]], "timing": "interleaved (A B A B) in one process"}
    if column == "visibility_samples":
        a = [x for st in a_cells["stages"] for x in visibility_samples(st)]
        b = [x for st in b_cells["stages"] for x in visibility_samples(st)]
        point = safe_ratio(a_cells["visibility_s"].median(), b_cells["visibility_s"].median())
    else:
        a, b = samples_of(a_cells, column), samples_of(b_cells, column)
        point = safe_ratio(a_cells["render_seconds"].median(), b_cells["render_seconds"].median())
    ci = ratio_ci(a, b)
    if ci is not None:
        return {"ratio": ci[0], "ci": [ci[1], ci[2]], "timing": "the two cells' samples, resampled apart"}
    return {"ratio": point, "ci": None, "timing": TIME_UNKNOWN}


def _finite(values) -> np.ndarray | None:
    """The finite values, or None with fewer than ``bench.timing.MIN_SAMPLES_FOR_CI``."""
    from bench.timing import MIN_SAMPLES_FOR_CI

    a = np.asarray([v for v in (values or []) if isinstance(v, (int, float))], float)
    a = a[np.isfinite(a)]
    return a if a.size >= MIN_SAMPLES_FOR_CI else None


def pooled_ratio_ci(strata: list[dict]):
    """``(ratio, lo, hi)``: one ratio over several strata (image sizes), the
    geometric mean of each stratum's ratio, with a stratified percentile
    bootstrap (``bench.timing``'s level, resample count and seed) that
    resamples within each stratum only. A stratum is ``{"pairs": ratios}``
    (per-pair ratios of samples taken interleaved: their median, pairs
    resampled together) or ``{"a": samples, "b": samples}`` (median(a) /
    median(b), the two resampled apart). None where a stratum has too few
    samples or a non-positive one, or there is no stratum."""
    from bench.timing import BOOTSTRAP, LEVEL, SEED

    if not strata:
        return None
    rng = np.random.default_rng(SEED)
    points, boots = [], []
    for st in strata:
        sides = [_finite(st.get("pairs"))] if "pairs" in st else [_finite(st.get("a")), _finite(st.get("b"))]
        if any(x is None or np.any(x <= 0) for x in sides):
            return None
        medians = [np.median(x[rng.integers(0, x.size, (BOOTSTRAP, x.size))], axis=1) for x in sides]
        if len(sides) == 1:
            points.append(np.log(np.median(sides[0])))
            boots.append(np.log(medians[0]))
        else:
            points.append(np.log(np.median(sides[0])) - np.log(np.median(sides[1])))
            boots.append(np.log(medians[0]) - np.log(medians[1]))
    stats = np.exp(np.mean(boots, axis=0))
    tail = (1 - LEVEL) / 2 * 100
    lo, hi = np.percentile(stats, [tail, 100 - tail])
    return float(np.exp(np.mean(points))), float(lo), float(hi)


def geometric_mean(values) -> float:
    """exp(mean(log v)); NaN where any value is missing or not positive."""
    v = np.asarray([np.nan if x is None else x for x in values], float)
    if not v.size or not np.all(np.isfinite(v)) or np.any(v <= 0):
        return np.nan
    return float(np.exp(np.mean(np.log(v))))


def ratio_stratum(a_cells: pd.DataFrame, b_cells: pd.DataFrame, pair: dict | None,
                  column: str = "render_samples") -> dict:
    """The samples ``ratio_of`` reads for the same arguments, as a stratum of
    ``pooled_ratio_ci``: the pair's per-pair ratios where ``ratio_of`` takes
    the interleaved samples, else the two cells' own samples."""
    from bench.timing import ratio_ci

    if pair is not None:
        key = column if column in ("render_samples", "visibility_samples") else "render_samples"
        a, b = pair["a"].get(key), pair["b"].get(key)
        if ratio_ci(a, b, paired=True) is not None:
            m = min(len(a), len(b))
            return {"pairs": [x / y for x, y in zip(a[:m], b[:m])]}
    if column == "visibility_samples":
        return {"a": [x for st in a_cells["stages"] for x in visibility_samples(st)],
                "b": [x for st in b_cells["stages"] for x in visibility_samples(st)]}
    return {"a": samples_of(a_cells, column), "b": samples_of(b_cells, column)}
