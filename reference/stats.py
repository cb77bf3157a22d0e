"""Statistics for comparing Monte Carlo truth with analytic results:
per-pixel t-tests with a Sidak-corrected significance (Mitsuba's render-test
rule: accept when >= 99.75% of pixels pass at alpha = 0.01), and Welch's test
for two noisy renders."""

from __future__ import annotations

import numpy as np


def _betacf(a: float, b: float, x: np.ndarray, iterations: int = 300) -> np.ndarray:
    """Continued fraction of the regularized incomplete beta (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = np.ones_like(x)
    d = 1.0 - qab * x / qap
    d = np.where(np.abs(d) < tiny, tiny, d)
    d = 1.0 / d
    h = d.copy()
    for m in range(1, iterations + 1):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = np.where(np.abs(d) < tiny, tiny, d)
        c = 1.0 + aa / c
        c = np.where(np.abs(c) < tiny, tiny, c)
        d = 1.0 / d
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = np.where(np.abs(d) < tiny, tiny, d)
        c = 1.0 + aa / c
        c = np.where(np.abs(c) < tiny, tiny, c)
        d = 1.0 / d
        delta = d * c
        h *= delta
        if np.all(np.abs(delta - 1.0) < 1e-15):
            break
    return h


def betainc(a: float, b: float, x: np.ndarray) -> np.ndarray:
    from math import lgamma

    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    with np.errstate(divide="ignore"):
        front = np.exp(lgamma(a + b) - lgamma(a) - lgamma(b) + a * np.log(x) + b * np.log1p(-x))
    swap = x > (a + 1.0) / (a + b + 2.0)
    out = np.empty_like(x)
    xs = np.where(swap, 1.0 - x, x)
    direct = front * _betacf(a, b, np.where(swap, 0.5, xs)) / a
    mirrored = 1.0 - front * _betacf(b, a, np.where(swap, xs, 0.5)) / b
    out = np.where(swap, mirrored, direct)
    out = np.where(x == 0.0, 0.0, np.where(x == 1.0, 1.0, out))
    return out


def t_two_sided_p(t: np.ndarray, dof: float) -> np.ndarray:
    """Two-sided p-value of Student's t: ``I_{dof/(dof+t^2)}(dof/2, 1/2)``."""
    t = np.asarray(t, dtype=np.float64)
    return betainc(dof / 2.0, 0.5, dof / (dof + t * t))


def sidak_alpha(alpha: float, tests: int) -> float:
    return 1.0 - (1.0 - alpha) ** (1.0 / max(tests, 1))


def pixel_test(mean: np.ndarray, var: np.ndarray, ref: np.ndarray, mask: np.ndarray, dof: float, spp: int,
               alpha: float = 0.01, resolution: np.ndarray | None = None) -> dict:
    """Per-pixel t-test of ``mean`` (variance of the mean ``var``) against
    ``ref`` on ``mask``. Replicates that all agreed (zero spread) do not
    prove the mean exact, so the standard error has a floor: the truth's
    per-pixel ``resolution`` when given (``reference.truth``), else
    ``max|ref| / spp`` (with all N samples equal, the part they missed has
    measure about 1/N). Returns the fraction passing at the Sidak-corrected
    level and details (``beyond_4``: the share of pixels with |t| > 4)."""
    m = np.asarray(mean, dtype=np.float64)[mask]
    v = np.asarray(var, dtype=np.float64)[mask]
    r = np.asarray(ref, dtype=np.float64)[mask]
    if resolution is not None:
        floor = np.asarray(resolution, dtype=np.float64)[mask]
    else:
        floor = np.full(m.shape, (np.abs(r).max() if r.size else 0.0) / spp)
    if m.ndim > 1:  # channels are tested as separate pixels
        m, v, r, floor = m.reshape(-1), v.reshape(-1), r.reshape(-1), floor.reshape(-1)
    se = np.sqrt(v + floor * floor)
    # a zero standard error claims the value exact: anything beyond rounding then fails
    rounding = 1e-6 * max(float(np.abs(r).max()) if r.size else 0.0, 1e-300)
    t = np.where(se > 0, np.abs(m - r) / np.where(se > 0, se, 1.0), np.where(np.abs(m - r) > rounding, np.inf, 0.0))
    p = np.where(np.isinf(t), 0.0, t_two_sided_p(np.where(np.isinf(t), 0.0, t), dof))
    a = sidak_alpha(alpha, m.size)
    passed = p > a
    return {"pass_fraction": float(passed.mean()) if m.size else 1.0, "alpha_sidak": a, "tests": int(m.size),
            "worst_p": float(p.min()) if m.size else 1.0, "mean_t": float(t.mean()) if m.size else 0.0,
            "beyond_4": float((t > 4).mean()) if m.size else 0.0}


def welch_test(mean_a, var_a, mean_b, var_b, mask, dof: float, alpha: float = 0.01) -> dict:
    """Two noisy renders, per pixel: Welch's ``t = (a - b) / sqrt(va + vb)``.
    The Welch-Satterthwaite degrees of freedom are at least ``dof`` (each
    render's), so p-values at ``dof`` are conservative. Pixels where both
    variances are zero pass only if the means are equal."""
    a = np.asarray(mean_a, dtype=np.float64)[mask].reshape(-1)
    b = np.asarray(mean_b, dtype=np.float64)[mask].reshape(-1)
    s = (np.asarray(var_a, dtype=np.float64)[mask] + np.asarray(var_b, dtype=np.float64)[mask]).reshape(-1)
    noisy = s > 0
    p = t_two_sided_p(np.abs(a - b)[noisy] / np.sqrt(s[noisy]), dof)
    al = sidak_alpha(alpha, a.size)
    passed = np.concatenate([p > al, (a == b)[~noisy]])
    return {"pass_fraction": float(passed.mean()) if passed.size else 1.0, "alpha_sidak": al,
            "tests": int(a.size)}
