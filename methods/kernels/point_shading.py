"""Kernel: the shared shading over point samples (``methods.shading.
shade_point_samples``): point lights at light parameters ``t`` with weights
``w`` standing for the light's length, each seen or not per point.

Per lane (point p, light sample k), in float64 (``d`` from the point to the
light point, ``dist = |d|``):

    cos_n = n.d / dist,  sin_phi = sqrt(max(0, 1 - (u.d / dist)^2))
    seen  = lit[p, k] and cos_n > 0
    g     = seen ? sin_phi cos_n / dist^2 * length * w[k] : 0      (irradiance / I_lin)
    lobe  = cos_a > 0 ? exp(n_exp log cos_a) : 0,  cos_a = r.d / dist (r the mirror direction)

summed over k per point: ``sum g``, ``sum seen w`` (visibility) and the
count of seen lanes, and ``sum g lobe`` for the points with ks > 0 only. One
lane a point: a symbolic Dr.Jit loop runs over the light samples and keeps
the sums in registers, so a block of points is one kernel, evaluated once;
blocks of ``LANES`` points bound the memory. The lobe is a second kernel
whose lanes are the shiny points alone (a lane cannot skip the float64 exp
and log where its neighbours need them). The layout of the shadow rays,
lanes = points x samples with Dr.Jit's block reduction of the per-lane
terms, was measured 2-2.6x slower (it writes and reads back every lane's
terms): README "Kernels". The power ``cos^n`` is ``exp(n log cos)`` in
float64, as NUMERICS.md asks for large n."""

from __future__ import annotations

import numpy as np

from . import LANES, backend, download, opaque, opaque3, upload
from .shadow_rays import LitMask, check_lanes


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
    dr.eval(x, nrm, lit_dr, t_dr, w_dr)
    n_samples = opaque(samples, "u32")

    def terms(k, p, row, xp, np_):
        """Per lane: ``d``, ``dist`` and ``g`` (zero where unseen), and ``seen``, ``w``."""
        t_k = dr.gather(mi.Float64, t_dr, k if t.ndim == 1 else row + k)
        d = e0 + t_k * span - xp
        dist2 = _dot(d, d)
        dist = dr.sqrt(dist2)
        cos_n = _dot(d, np_) / dist
        cos_axis = _dot(d, axis) / dist
        sin_phi = dr.sqrt(dr.maximum(0.0, 1.0 - cos_axis * cos_axis))
        seen = dr.gather(mi.Bool, lit_dr, row + k) & (cos_n > 0.0)
        w = dr.gather(mi.Float64, w_dr, k)
        return d, dist, dr.select(seen, sin_phi * cos_n / dist2, 0.0) * (length_dr * w), seen, w

    # diffuse terms and visibility: every point, one lane a point
    irr_geo, visibility = np.zeros(points), np.zeros(points)
    seen_total = 0
    for p0 in range(0, points, LANES):
        lanes = min(LANES, points - p0)
        p = dr.arange(mi.UInt32, lanes) + opaque(p0, "u32")
        row, xp, np_ = p * n_samples, dr.gather(mi.Vector3d, x, p), dr.gather(mi.Vector3d, nrm, p)

        def diffuse(k, irr, vis, seen_count):
            _, _, g, seen, w = terms(k, p, row, xp, np_)
            return (k + 1, irr + g, vis + dr.select(seen, w, 0.0),
                    seen_count + dr.select(seen, mi.UInt32(1), mi.UInt32(0)))

        state = (mi.UInt32(0), dr.zeros(mi.Float64, lanes), dr.zeros(mi.Float64, lanes), dr.zeros(mi.UInt32, lanes))
        _, irr, vis, seen_count = dr.while_loop(state, lambda k, *_: k < n_samples, diffuse)
        dr.eval(irr, vis, seen_count)
        irr_geo[p0:p0 + lanes], visibility[p0:p0 + lanes] = download(irr), download(vis)
        seen_total += int(download(seen_count).sum(dtype=np.int64))

    # the Phong lobe: only the points with ks > 0 (their own lanes, so that the
    # float64 exp and log run for them alone)
    spec_geo = np.zeros(points)
    shiny = np.nonzero(ks.max(axis=1) > 0.0)[0]
    if shiny.size:
        shiny_dr, n_dr = upload(shiny, "u32"), upload(n_exp)
        r = 2.0 * _dot(nrm, v) * nrm - v
        dr.eval(shiny_dr, n_dr, r)
        for s0 in range(0, shiny.size, LANES):
            lanes = min(LANES, shiny.size - s0)
            p = dr.gather(mi.UInt32, shiny_dr, dr.arange(mi.UInt32, lanes) + opaque(s0, "u32"))
            row, xp, np_ = p * n_samples, dr.gather(mi.Vector3d, x, p), dr.gather(mi.Vector3d, nrm, p)
            rp, n_p = dr.gather(mi.Vector3d, r, p), dr.gather(mi.Float64, n_dr, p)

            def specular(k, spec):
                d, dist, g, _, _ = terms(k, p, row, xp, np_)
                cos_a = _dot(d, rp) / dist
                up = cos_a > 0.0
                lobe = dr.select(up, dr.exp(n_p * dr.log(dr.select(up, cos_a, 1.0))), 0.0)
                return k + 1, spec + g * lobe

            _, spec = dr.while_loop((mi.UInt32(0), dr.zeros(mi.Float64, lanes)), lambda k, _: k < n_samples, specular)
            dr.eval(spec)
            spec_geo[shiny[s0:s0 + lanes]] = download(spec)
    # the outputs' assembly, O(P): the per-point sums times the materials and the light's RGB
    irradiance = irr_geo[:, None] * intensity[None, :]
    radiance = kd / np.pi * irradiance + ks * ((n_exp + 2.0) / (2.0 * np.pi))[:, None] * spec_geo[:, None] * intensity[None, :]
    return irradiance, radiance, visibility, seen_total
