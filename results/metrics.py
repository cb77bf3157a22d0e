"""Error metrics, as a registry that its consumers read: each metric
declares which way is worse, which quantities it applies to, whether
``penumbra check`` gates it, and whether it needs whole images.

- ``bench.regression`` (``baseline``/``check``) stores and gates exactly the
  columns whose metric says ``gated`` (``gated_metrics()``), and a change is
  a regression in the metric's ``worse`` direction;
- the Pareto front of an error-against-time plot (``pareto_front``) keeps
  the points no other point beats in time and in the metric's direction;
- ``metrics.json`` in every store holds ``registry()`` for readers of the
  records (the report's descriptions).

Each base metric is taken on the quantities it declares (``radiance``, per
channel then averaged, and ``visibility``), against the Mitsuba truth and
against exact clipping, on all valid pixels and on penumbra pixels only
(0 < exact visibility < 1). A pixel metric is a function of the masked
values ``(t, r)``; a whole-image metric (FLIP, ``results.image_metrics``)
returns a per-pixel map from the full images and the valid mask, and its
value on a mask is the map's mean there.

relMSE uses ``mean((t - r)^2 / (r^2 + eps))`` with radiance first divided
by the reference's mean over the mask, and ``eps = RELMSE_EPS = 1e-2``
(so dark pixels count as if their reference were 0.1 of the mean)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .image_metrics import FLIP_PPD, flip_error_map

RELMSE_EPS = 1e-2
# A pixel is in the penumbra where exact clipping sees between PENUMBRA_EPS and 1 - PENUMBRA_EPS of the
# light: the mask must not depend on rounding. Exact visibility is stored in float32 (an ulp below 1 is
# 6e-8) and its union of intervals leaves slivers of ~1e-16 between the cuts of triangles that share an
# edge; with 0 < v < 1 those slivers and ulps moved 50 of fig18b's 28,307 penumbra pixels in or out of
# the mask when the clipping's arithmetic changed (issue 22), and the relative-error metrics with them.
# 1e-6 of the light is 16 float32 ulps from either end and far below any visible penumbra.
PENUMBRA_EPS = 1e-6


def penumbra_mask(exact_visibility, valid):
    """Valid pixels whose exact visibility lies in (PENUMBRA_EPS, 1 - PENUMBRA_EPS)."""
    v = np.asarray(exact_visibility)
    return np.asarray(valid) & (v > PENUMBRA_EPS) & (v < 1.0 - PENUMBRA_EPS)
QUANTITIES = ("radiance", "visibility")
MASKS = ("all", "penumbra")
REFERENCES = ("truth", "exact")
DIRECTIONS = ("higher", "lower")


@dataclass(frozen=True)
class Metric:
    name: str
    description: str
    worse: str  # "higher" | "lower": the direction of a regression, and of a worse point on a Pareto front
    fn: Callable  # pixel metric: fn(t, r) -> float on the mask's values; whole-image: fn(test, ref, valid) -> [H, W]
    quantities: tuple[str, ...] = QUANTITIES  # the outputs it is taken on
    whole_image: bool = False  # needs the images (a spatial filter), not a list of pixel values
    gated: tuple[tuple[str, str], ...] = ()  # (quantity, reference) pairs, on all pixels, that `check` gates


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


BASE_METRICS: dict[str, Metric] = {}


def register(metric: Metric) -> Metric:
    """Add ``metric`` to the registry (every consumer then takes it: the
    runner computes it, ``check`` gates it if it says so, the Pareto front
    reads its direction). Raises ``ValueError`` for a malformed one."""
    where = f"metric {metric.name!r}"
    if not metric.name or not metric.name.isidentifier():
        raise ValueError(f"{where}: name must be a non-empty identifier")
    if metric.name in BASE_METRICS:
        raise ValueError(f"{where}: already registered")
    if metric.worse not in DIRECTIONS:
        raise ValueError(f"{where}: worse: {metric.worse!r} is not one of {DIRECTIONS}")
    if not metric.quantities or not set(metric.quantities) <= set(QUANTITIES):
        raise ValueError(f"{where}: quantities: {metric.quantities!r} must be a non-empty subset of {QUANTITIES}")
    for pair in metric.gated:
        if len(pair) != 2 or pair[0] not in metric.quantities or pair[1] not in REFERENCES:
            raise ValueError(f"{where}: gated: {pair!r} is not a (quantity of the metric, reference) pair")
    BASE_METRICS[metric.name] = metric
    return metric


for _m in [
    Metric("rmse", "root-mean-square error", "higher", _rmse,
           gated=(("radiance", "truth"), ("radiance", "exact"), ("visibility", "exact"))),
    Metric("mse", "mean squared error", "higher", _mse),
    Metric("relmse", f"relative MSE, eps = {RELMSE_EPS} on mean-normalized values", "higher", _relmse),
    Metric("mae", "mean absolute error", "higher", _mae, gated=(("visibility", "exact"),)),
    Metric("max", "largest absolute error", "higher", _max),
    Metric("p99", "99th percentile of the absolute error", "higher", _p99),
    # radiance only: FLIP scores colour images as a viewer sees them; visibility is no image anyone looks at.
    # Gated against exact clipping only: against the truth it carries the truth's noise, which the check's
    # noise allowance (an RMSE) does not describe.
    Metric("flip", f"mean LDR-FLIP (tone-mapped with the reference's exposure, {FLIP_PPD:.2f} pixels per degree)",
           "higher", flip_error_map, quantities=("radiance",), whole_image=True, gated=(("radiance", "exact"),)),
]:
    register(_m)


def metric_name(base: str, quantity: str, reference: str, mask: str) -> str:
    return f"{base}_{quantity}_{reference}" + ("_penumbra" if mask == "penumbra" else "")


def registry() -> dict[str, dict]:
    """Every column the runner writes: name -> {description, worse, base,
    quantity, reference, mask, gated, whole_image}. The report and other
    readers take directions and descriptions from here (or from the
    store's ``metrics.json``, a copy of it)."""
    out = {}
    for b, m in BASE_METRICS.items():
        for q in m.quantities:
            for ref in REFERENCES:
                for mask in MASKS:
                    out[metric_name(b, q, ref, mask)] = {
                        "description": f"{m.description} of {q} against {ref}" + (" on penumbra pixels" if mask ==
                                                                                   "penumbra" else ""),
                        "worse": m.worse, "base": b, "quantity": q, "reference": ref, "mask": mask,
                        "gated": mask == "all" and (q, ref) in m.gated, "whole_image": m.whole_image}
    for q in QUANTITIES:
        for mask in MASKS:
            suffix = "_penumbra" if mask == "penumbra" else ""
            common = {"worse": "higher", "quantity": q, "reference": "truth", "mask": mask, "gated": False,
                      "whole_image": False}
            out[f"truth_noise_mse_{q}{suffix}"] = {
                "description": f"mean variance of the truth's pixel means ({q}): the MSE floor",
                "base": "truth_noise_mse", **common}
            out[f"bias_corrected_mse_{q}_truth{suffix}"] = {
                "description": f"MSE of {q} against truth minus the truth's mean variance",
                "base": "bias_corrected_mse", **common}
    return out


def direction(name: str) -> str:
    """Which way metric column ``name`` is worse: "higher" or "lower"."""
    info = registry().get(name)
    if info is None:
        raise ValueError(f"{name}: not a metric of the registry (results/metrics.py)")
    return info["worse"]


def gated_metrics() -> list[str]:
    """The metric columns ``penumbra baseline`` stores and ``check`` gates."""
    return [name for name, info in registry().items() if info["gated"]]


def pareto_front(times, values, metric: str) -> np.ndarray:
    """Indices of the points that no other point beats both in time (lower
    is better) and in ``metric`` (its registry direction), by time."""
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if times.shape != values.shape or times.ndim != 1:
        raise ValueError(f"pareto_front: times {times.shape} and values {values.shape} must be 1-D of one length")
    badness = values if direction(metric) == "higher" else -values  # lower badness is better
    order = np.lexsort((badness, times))
    front, best = [], np.inf
    for i in order:  # a loop over a plot's points (tens), not pixels
        if badness[i] < best:
            front.append(i)
            best = badness[i]
    return np.array(front, dtype=int)


def compute(test: dict, exact: dict, truth: dict | None) -> dict[str, float]:
    """All metrics of one result (``{column: value}``, plus the pixel
    counts). ``test``/``exact`` hold images (radiance [H,W,3], visibility
    [H,W], valid); ``truth`` holds mean/var/valid. ``results.rescore`` calls
    it on the stored arrays, so it must need nothing else."""
    valid = test["valid"] & exact["valid"]
    if truth is not None:
        valid = valid & truth["valid"]
    penumbra = penumbra_mask(exact["visibility"], valid)
    out: dict[str, float] = {"pixels": int(valid.sum()), "penumbra_pixels": int(penumbra.sum())}
    refs = {"exact": {q: exact[q] for q in QUANTITIES}}
    if truth is not None:
        refs["truth"] = {q: truth["mean"][q] for q in QUANTITIES}
    masks = [(name, mask) for name, mask in (("all", valid), ("penumbra", penumbra)) if mask.any()]
    for ref_name, ref in refs.items():
        maps = {}  # whole-image metrics: one map per (reference, quantity), averaged over each mask
        for mask_name, mask in masks:
            for q in QUANTITIES:
                t = np.asarray(test[q], dtype=np.float64)[mask]
                r = np.asarray(ref[q], dtype=np.float64)[mask]
                for b, m in BASE_METRICS.items():
                    if q not in m.quantities:
                        continue
                    if m.whole_image:
                        if (b, q) not in maps:
                            maps[b, q] = m.fn(test[q], ref[q], valid)
                        value = float(np.mean(maps[b, q][mask], dtype=np.float64))
                    else:
                        value = m.fn(t, r)
                    out[metric_name(b, q, ref_name, mask_name)] = value
    if truth is not None:
        for mask_name, mask in masks:
            suffix = "_penumbra" if mask_name == "penumbra" else ""
            for q in QUANTITIES:
                noise = float(np.mean(np.asarray(truth["var"][q], dtype=np.float64)[mask]))
                out[f"truth_noise_mse_{q}{suffix}"] = noise
                out[f"bias_corrected_mse_{q}_truth{suffix}"] = out[metric_name("mse", q, "truth", mask_name)] - noise
    return out


# The metric code is hashed apart from a cell's (``bench.runner.cell_code``): a record whose images are
# current but whose metric code changed is re-scored from its stored arrays (``results.rescore``), not re-run.
METRICS_CODE = ("results.metrics",)


def metrics_code() -> tuple[str, list[str]]:
    """Hash and files of the metric code (``results.metrics`` and all it
    imports, FLIP's module included): a record holds it as ``metrics_code``."""
    from infra.code_hash import code_hash

    return code_hash(list(METRICS_CODE))
