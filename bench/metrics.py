"""Error metrics, as a registry: name, description, and which direction is
worse. The regression check (``bench.regression.check``) reads ``worse`` to
know which way a change is a regression; ``metrics.json`` in every store
holds the registry for readers of the records.

Each base metric is taken on ``radiance`` (per channel, then averaged) and
on ``visibility``, against the Mitsuba truth and against exact clipping, on
all valid pixels and on penumbra pixels only (0 < exact visibility < 1).

relMSE uses ``mean((t - r)^2 / (r^2 + eps))`` with radiance first divided
by the reference's mean over the mask, and ``eps = RELMSE_EPS = 1e-2``
(so dark pixels count as if their reference were 0.1 of the mean)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

RELMSE_EPS = 1e-2


@dataclass(frozen=True)
class Metric:
    name: str
    description: str
    worse: str  # "higher" | "lower"
    fn: Callable[[np.ndarray, np.ndarray], float]


def _rmse(t, r):
    return float(np.sqrt(np.mean((t - r) ** 2)))


def _mse(t, r):
    return float(np.mean((t - r) ** 2))


def _relmse(t, r):
    scale = float(np.mean(np.abs(r))) or 1.0
    tt, rr = t / scale, r / scale
    return float(np.mean((tt - rr) ** 2 / (rr ** 2 + RELMSE_EPS)))


def _mae(t, r):
    return float(np.mean(np.abs(t - r)))


def _max(t, r):
    return float(np.max(np.abs(t - r)))


def _p99(t, r):
    return float(np.percentile(np.abs(t - r), 99))


BASE_METRICS = {
    m.name: m for m in [
        Metric("rmse", "root-mean-square error", "higher", _rmse),
        Metric("mse", "mean squared error", "higher", _mse),
        Metric("relmse", f"relative MSE, eps = {RELMSE_EPS} on mean-normalized values", "higher", _relmse),
        Metric("mae", "mean absolute error", "higher", _mae),
        Metric("max", "largest absolute error", "higher", _max),
        Metric("p99", "99th percentile of the absolute error", "higher", _p99),
    ]
}
QUANTITIES = ("radiance", "visibility")
MASKS = ("all", "penumbra")
REFERENCES = ("truth", "exact")


def metric_name(base: str, quantity: str, reference: str, mask: str) -> str:
    return f"{base}_{quantity}_{reference}" + ("_penumbra" if mask == "penumbra" else "")


def registry() -> dict[str, dict]:
    """Every column the runner writes: name -> {description, worse}."""
    out = {}
    for b, m in BASE_METRICS.items():
        for q in QUANTITIES:
            for ref in REFERENCES:
                for mask in MASKS:
                    out[metric_name(b, q, ref, mask)] = {
                        "description": f"{m.description} of {q} against {ref}" + (" on penumbra pixels" if mask ==
                                                                                   "penumbra" else ""),
                        "worse": m.worse}
    for q in QUANTITIES:
        for mask in MASKS:
            suffix = "_penumbra" if mask == "penumbra" else ""
            out[f"truth_noise_mse_{q}{suffix}"] = {
                "description": f"mean variance of the truth's pixel means ({q}): the MSE floor", "worse": "higher"}
            out[f"bias_corrected_mse_{q}_truth{suffix}"] = {
                "description": f"MSE of {q} against truth minus the truth's mean variance", "worse": "higher"}
    return out


def compute(test: dict, exact: dict, truth: dict | None) -> dict[str, float]:
    """All metrics of one result. ``test``/``exact`` hold images
    (radiance [H,W,3], visibility [H,W], valid); ``truth`` holds mean/var/valid."""
    valid = test["valid"] & exact["valid"]
    if truth is not None:
        valid = valid & truth["valid"]
    penumbra = valid & (exact["visibility"] > 0) & (exact["visibility"] < 1)
    out: dict[str, float] = {"pixels": int(valid.sum()), "penumbra_pixels": int(penumbra.sum())}
    refs = {"exact": {q: exact[q] for q in QUANTITIES}}
    if truth is not None:
        refs["truth"] = {q: truth["mean"][q] for q in QUANTITIES}
    for ref_name, ref in refs.items():
        for mask_name, mask in (("all", valid), ("penumbra", penumbra)):
            if not mask.any():
                continue
            for q in QUANTITIES:
                t = np.asarray(test[q], dtype=np.float64)[mask]
                r = np.asarray(ref[q], dtype=np.float64)[mask]
                for b, m in BASE_METRICS.items():
                    out[metric_name(b, q, ref_name, mask_name)] = m.fn(t, r)
    if truth is not None:
        for mask_name, mask in (("all", valid), ("penumbra", penumbra)):
            if not mask.any():
                continue
            suffix = "_penumbra" if mask_name == "penumbra" else ""
            for q in QUANTITIES:
                noise = float(np.mean(np.asarray(truth["var"][q], dtype=np.float64)[mask]))
                out[f"truth_noise_mse_{q}{suffix}"] = noise
                out[f"bias_corrected_mse_{q}_truth{suffix}"] = out[metric_name("mse", q, "truth", mask_name)] - noise
    return out
