"""Kernel: the shared shading over point samples (``methods.shading.
shade_point_samples``): point lights at light parameters ``t`` with weights
``w`` standing for the light's length, each seen or not per point.

Per lane (point p, light sample k), in float64 (``d`` from the point to the
light point, ``dist = |d|``):

    cos_n = n.d / dist,  sin_phi = sqrt(max(0, 1 - (u.d / dist)^2))
    seen  = lit[p, k] and cos_n > 0
    g     = seen ? sin_phi cos_n / dist^2 * length * w[k] : 0      (irradiance / I_lin)
    lobe  = cos_a > 0 ? exp(n_exp log cos_a) : 0,  cos_a = r.d / dist (r the mirror direction)

summed over k per point: ``sum g``, ``sum g lobe`` (points with ks > 0 only),
``sum seen w`` (visibility) and the count of seen lanes. Lanes are points x
light samples in blocks sized to ``LANES`` (``lane = p * block + j``); a
block is one traced kernel, its per-point sums Dr.Jit's block reduction
(deterministic, unlike atomic scatter-adds), all evaluated at once. The
power ``cos^n`` is ``exp(n log cos)`` in float64, as NUMERICS.md asks for
large n."""

from __future__ import annotations

import numpy as np

from . import LANES, backend, block_samples, download, opaque, opaque3, upload
from .shadow_rays import LitMask, check_lanes, lane_indices, sample_parameter


def _dot(a, b):
    return a.x * b.x + a.y * b.y + a.z * b.z


def shade_point_samples(position: np.ndarray, normal: np.ndarray, view: np.ndarray, kd: np.ndarray,
                        ks: np.ndarray, n_exp: np.ndarray, end0: np.ndarray, end1: np.ndarray,
                        intensity: np.ndarray, t: np.ndarray, weight: np.ndarray,
                        lit: np.ndarray | LitMask):
    """``(irradiance [P, 3], radiance [P, 3], visibility [P], seen)``, with
    ``seen`` the number of (point, sample) pairs lit and above the horizon.
    ``kd``, ``ks`` are ``[P, 3]``, ``n_exp`` ``[P]``; ``lit`` is ``[P, N]``
    numpy or a ``LitMask`` from the shadow-ray kernel (left on the device)."""
    mi, dr = backend()
    points, samples = len(position), t.shape[-1]
    check_lanes(points, samples)
    if points == 0:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), 0
    end0 = np.asarray(end0, np.float64)
    span_np = np.asarray(end1, np.float64) - end0
    length = float(np.linalg.norm(span_np))
    e0, span, axis = opaque3(end0), opaque3(span_np), opaque3(span_np / length)
    x, nrm, v = upload(position, "v3"), upload(normal, "v3"), upload(view, "v3")
    lit_dr = lit.mask if isinstance(lit, LitMask) else upload(lit, "bool")
    t_dr, w_dr, length_dr = upload(t), upload(weight), opaque(length)
    shiny = ks.max(axis=1) > 0.0
    specular = bool(shiny.any())
    if specular:
        r = 2.0 * _dot(nrm, v) * nrm - v
        shiny_dr, n_dr = upload(shiny, "bool"), upload(n_exp)
        dr.eval(r, shiny_dr, n_dr)
    dr.eval(x, nrm, lit_dr, t_dr, w_dr)
    irr = dr.zeros(mi.Float64, points)
    spec = dr.zeros(mi.Float64, points)
    vis = dr.zeros(mi.Float64, points)
    count = dr.zeros(mi.UInt32, points)
    n_samples = opaque(samples, "u32")
    block = block_samples(points, samples, LANES)
    for k0 in range(0, samples, block):
        b = min(block, samples - k0)
        p, k = lane_indices(points, b, k0)
        d = e0 + sample_parameter(t, t_dr, p, k, samples) * span - dr.gather(mi.Vector3d, x, p)
        dist2 = _dot(d, d)
        dist = dr.sqrt(dist2)
        cos_n = _dot(d, dr.gather(mi.Vector3d, nrm, p)) / dist
        cos_axis = _dot(d, axis) / dist
        sin_phi = dr.sqrt(dr.maximum(0.0, 1.0 - cos_axis * cos_axis))
        seen = dr.gather(mi.Bool, lit_dr, p * n_samples + k) & (cos_n > 0.0)
        w = dr.gather(mi.Float64, w_dr, k)
        g = dr.select(seen, sin_phi * cos_n / dist2, 0.0) * (length_dr * w)
        sums = [g, dr.select(seen, w, 0.0), dr.select(seen, mi.UInt32(1), mi.UInt32(0))]
        if specular:
            cos_a = _dot(d, dr.gather(mi.Vector3d, r, p)) / dist
            up = cos_a > 0.0
            lobe = dr.select(up, dr.exp(dr.gather(mi.Float64, n_dr, p) * dr.log(dr.select(up, cos_a, 1.0))), 0.0)
            sums.append(dr.select(dr.gather(mi.Bool, shiny_dr, p), g * lobe, 0.0))
        dr.eval(sums)  # one kernel for every per-lane term, then the reductions read them
        reduced = dr.block_sum(sums, b)
        irr, vis, count = irr + reduced[0], vis + reduced[1], count + reduced[2]
        if specular:
            spec = spec + reduced[3]
        dr.eval(irr, vis, count, spec)
    irr_geo, spec_geo = download(irr), download(spec)
    # the outputs' assembly, O(P): the per-point sums times the materials and the light's RGB
    irradiance = irr_geo[:, None] * intensity[None, :]
    radiance = kd / np.pi * irradiance + ks * ((n_exp + 2.0) / (2.0 * np.pi))[:, None] * spec_geo[:, None] * intensity[None, :]
    return irradiance, radiance, download(vis), int(download(count).sum())
