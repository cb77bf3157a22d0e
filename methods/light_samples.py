"""Placing N point lights on the segment, for the sampling methods."""

from __future__ import annotations

import numpy as np

PLACEMENTS = ("uniform", "stratified", "jittered")


def light_samples(points: int, placement: str, seed: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Light parameters ``t`` and weights (sum 1) of N point lights.

    - ``uniform``: the centres ``(k + 1/2)/N``, the same for every point
      (N = 1 is a hard shadow from the light's centre);
    - ``stratified``: one random position per stratum, the same pattern for
      every point (banding traded for a per-frame offset);
    - ``jittered``: independent stratified positions per point (noise
      instead of banding).

    Returns ``t`` of shape ``[N]`` (uniform, stratified) or ``[count, N]``
    (jittered); weights ``[N]`` all ``1/N``.
    """
    k = np.arange(points)
    weight = np.full(points, 1.0 / points)
    rng = np.random.default_rng(seed)
    if placement == "uniform":
        return (k + 0.5) / points, weight
    if placement == "stratified":
        return (k + rng.random(points)) / points, weight
    if placement == "jittered":
        return (k[None, :] + rng.random((count, points))) / points, weight
    raise ValueError(f"unknown placement {placement!r} (known: {', '.join(PLACEMENTS)})")
