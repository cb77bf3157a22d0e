"""Kernel: a polygon light as N point lights (``methods.algorithms.
polygon_sampling``), one lane a point, float64.

The light points ``q_k`` (``[N, 3]``, each standing for the area a_k of its
stratum, about A/N) act as Lambertian point lights of intensity L a_k
cos(theta_k) toward x, with
cos(theta_k) = |N.(x - q_k)| / |x - q_k| (N the polygon's normal); per lane
(point x, normal n, mirror direction r, exponent e), with d = q_k - x and
w = d / |d|:

    D ~ sum_k a_k max(0, n.w) cos(theta_k) / |d|^2
    S ~ sum_k a_k max(0, n.w) max(0, r.w)^e cos(theta_k) / |d|^2
    visibility ~ sum_k a_k [n.w > 0] / A

(the full integrands: both clips of the shared model are in the max(0, .)),
on the emitting side only (``polygon_lambert.side_of``), else 0. A symbolic
Dr.Jit loop runs over the light points and keeps the three sums in
registers; the light points and their count enter as device arrays and an
opaque count, so one compiled kernel serves every N, every polygon and
every image size. The power is ``exp(e log cos)`` in float64."""

from __future__ import annotations

import numpy as np

from . import LANES, backend, download, opaque, upload
from .polygon_lambert import dot, polygon_constants, side_of


def sample_lanes(const, x, n, v, e, q, area, count):
    """``(D, S, visibility)`` for the lanes' points (Dr.Jit values) from the light points ``q``
    (a Vector3d array of ``count`` entries, opaque UInt32) and the areas they stand for (``area``)."""
    mi, dr = backend()
    lit, _ = side_of(const, [p - x for p in const["vertices"]])
    N = const["normal"]
    r = 2.0 * dot(n, v) * n - v

    def body(k, d_sum, s_sum, seen):
        d = dr.gather(mi.Vector3d, q, k) - x
        a_k = dr.gather(mi.Float64, area, k)
        dist2 = dot(d, d)
        inv = 1.0 / dr.sqrt(dist2)
        cos_n = dot(n, d) * inv
        up = cos_n > 0.0
        g = dr.select(up, cos_n * dr.abs(dot(N, d)) * inv / dist2, 0.0)
        cos_a = dot(r, d) * inv
        front = cos_a > 0.0
        lobe = dr.select(front, dr.exp(e * dr.log(dr.select(front, cos_a, 1.0))), 0.0)
        return k + 1, d_sum + a_k * g, s_sum + a_k * g * lobe, seen + dr.select(up, a_k, 0.0)

    state = (mi.UInt32(0), mi.Float64(0.0), mi.Float64(0.0), mi.Float64(0.0))
    _, d_sum, s_sum, seen = dr.while_loop(state, lambda k, *_: k < count, body)
    return dr.select(lit, d_sum, 0.0), dr.select(lit, s_sum, 0.0), dr.select(lit, seen / const["area"], 0.0)


def shade(light, samples: np.ndarray, weights: np.ndarray, position: np.ndarray, normal: np.ndarray, view: np.ndarray,
          n_exp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(D [P], S [P], visibility [P])`` of the polygon light ``light`` from its light points
    ``samples [N, 3]`` standing for the areas ``weights [N]``, at points ``position [P, 3]`` with unit ``normal``
    (facing the camera), unit ``view`` (toward the eye) and Phong exponents ``n_exp [P]``."""
    mi, dr = backend()
    points = len(position)
    out = [np.zeros(points) for _ in range(3)]
    if points == 0:
        return tuple(out)
    const = polygon_constants(light)
    q, area = upload(samples, "v3"), upload(np.asarray(weights, np.float64))
    x_all, n_all, v_all = upload(position, "v3"), upload(normal, "v3"), upload(view, "v3")
    e_all = upload(np.asarray(n_exp, np.float64))
    dr.eval(q, area, x_all, n_all, v_all, e_all)
    count = opaque(len(samples), "u32")
    for p0 in range(0, points, LANES):
        lanes = min(LANES, points - p0)
        p = dr.arange(mi.UInt32, lanes) + opaque(p0, "u32")
        res = sample_lanes(const, dr.gather(mi.Vector3d, x_all, p), dr.gather(mi.Vector3d, n_all, p),
                           dr.gather(mi.Vector3d, v_all, p), dr.gather(mi.Float64, e_all, p), q, area, count)
        dr.eval(*res)
        for o, r in zip(out, res):
            o[p0:p0 + lanes] = download(r)
    return tuple(out)
