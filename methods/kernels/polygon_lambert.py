"""Kernel: the diffuse term of a polygon light (§2.2; Lambert 1760,
Nishita & Nakamae 1985), one lane a point, float64.

For a point x with unit normal n and the polygon P (vertices p_i, taken
relative to x), the irradiance factor

    D = \\int_{P+} max(0, n.w) dw = 1/2 sum_edges Theta_e (n . unit(a_e x b_e))

over the edges (a_e -> b_e) of P clipped to x's horizon n.(p - x) >= 0,
Theta_e = atan2(|a x b|, a.b) the angle an edge subtends (Lambert's contour
formula: Stokes' theorem on the sphere, ``methods.algorithms.polygon_exact``
derives it with the higher moments). It is written for the vertex order seen
counter-clockwise from outside the sphere around x, i.e. for x behind the
polygon's right-hand normal N; ``sign(N.(p_0 - x))`` makes it positive on
either side.

No variable-length clipping per lane: the clipped region's boundary is the
parts of the edges above the horizon plus chords along the line L where the
polygon's plane meets the horizon plane. Each chord runs from an edge that
leaves the half-space (an exit) to one that enters it (an entry), and a
chord's term is the signed angle it subtends about n, phi(end) - phi(start),
with phi(c) = atan2(n.(c_ref x c), c_ref.c) measured from any fixed point
c_ref of L (the directions toward L's points span less than a half circle,
so phi never wraps). So the chords together give
sum_entries phi - sum_exits phi, whatever the pairing of exits with entries
(a non-convex polygon can cross L several times). c_ref is the lane's first
crossing point. The edge loop is unrolled in Python over the K vertices (K is
a scene constant; vertices, normal and sides enter as opaque values, so one
compiled kernel serves every polygon with K vertices).

``visibility``: the area of P above the horizon, over P's area, by the
shoelace sum (1/2) N.((a - o) x (b - o)) over the same clipped edges with the
origin o on L (c_ref), where the chords add nothing.

The emitting side: x sees the polygon only from the side it emits to
(``front``: N.(x - p) > 0, ``back``: < 0, ``both``: either); elsewhere D and
visibility are 0, and so is a point in the polygon's plane.
"""

from __future__ import annotations

import numpy as np

from . import LANES, backend, download, opaque, opaque3, upload


def dot(a, b):
    return a.x * b.x + a.y * b.y + a.z * b.z


def cross(a, b):
    mi, _ = backend()
    return mi.Vector3d(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x)


def polygon_constants(light) -> dict:
    """The light as opaque kernel parameters: ``vertices`` (a list of K ``Vector3d``), ``normal``,
    ``area``, ``front``/``back`` (1.0 where that side emits, else 0.0)."""
    v = np.asarray(light.vertices, np.float64)
    return {"vertices": [opaque3(p) for p in v], "normal": opaque3(light.normal), "area": opaque(light.area),
            "front": opaque(1.0 if light.sides in ("front", "both") else 0.0),
            "back": opaque(1.0 if light.sides in ("back", "both") else 0.0)}


def side_of(const, rel):
    """``(lit, s)`` per lane: whether x sees the emitting side, and the orientation sign
    ``s = sign(N.(p_0 - x))`` (+1 when the vertex order runs counter-clockwise seen from x)."""
    mi, dr = backend()
    d = dot(const["normal"], rel[0])
    lit = ((d < 0.0) & (const["front"] > 0.0)) | ((d > 0.0) & (const["back"] > 0.0))
    return lit, dr.select(d > 0.0, mi.Float64(1.0), mi.Float64(-1.0))


def clipped_edges(rel, height):
    """The K edges clipped to ``height >= 0``: per edge ``(a', b', inside_a, inside_b, t, crossing)``
    with ``crossing`` the point where the edge crosses the plane (meaningful where
    ``inside_a != inside_b``) and ``t`` its parameter along the edge. An edge wholly outside gets
    ``a' = b' = a`` (it subtends nothing)."""
    _, dr = backend()
    k = len(rel)
    out = []
    for i in range(k):
        a, b, ha, hb = rel[i], rel[(i + 1) % k], height[i], height[(i + 1) % k]
        ina, inb = ha >= 0.0, hb >= 0.0
        crosses = ina != inb
        t = dr.select(crosses, ha / dr.select(crosses, ha - hb, 1.0), 0.0)
        c = a + t * (b - a)
        a2 = dr.select(ina, a, dr.select(inb, c, a))
        b2 = dr.select(inb, b, dr.select(ina, c, a))
        out.append((a2, b2, ina, inb, t, c))
    return out


def subtended(a, b, axis):
    """``Theta (axis . unit(a x b))`` for the arc a -> b (a, b of any length; 0 for a degenerate arc)."""
    _, dr = backend()
    w = cross(a, b)
    length = dr.sqrt(dot(w, w))
    theta = dr.atan2(length, dot(a, b))
    return dr.select(length > 0.0, theta * dot(axis, w) / dr.select(length > 0.0, length, 1.0), 0.0)


def lambert_lanes(const, x, n):
    """``(D, visibility)`` for the lanes' points ``x`` and unit normals ``n`` (Dr.Jit values)."""
    mi, dr = backend()
    rel = [p - x for p in const["vertices"]]
    lit, s = side_of(const, rel)
    edges = clipped_edges(rel, [dot(n, p) for p in rel])
    # c_ref: the lane's first horizon crossing (any point of L would do)
    ref, found = rel[0], mi.Bool(False)
    for _, _, ina, inb, _, c in edges:
        crosses = ina != inb
        ref = dr.select(crosses & ~found, c, ref)
        found = found | crosses
    total = mi.Float64(0.0)
    area = mi.Float64(0.0)
    N = const["normal"]
    for a2, b2, ina, inb, _, c in edges:
        total += subtended(a2, b2, n)
        area += dot(N, cross(a2 - ref, b2 - ref))
        sigma = dr.select(~ina & inb, 1.0, dr.select(ina & ~inb, -1.0, 0.0))
        total += sigma * dr.atan2(dot(n, cross(ref, c)), dot(ref, c))
    d = dr.select(lit, 0.5 * s * total, 0.0)
    vis = dr.select(lit, dr.clip(0.5 * area / const["area"], 0.0, 1.0), 0.0)
    return d, vis


def lambert(light, position: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(D [P], visibility [P])`` of the polygon light ``light`` (``methods.polygon_light.PolygonLight``)
    at points ``position [P, 3]`` with unit normals ``normal [P, 3]``: the irradiance factor
    \\int_{P+} max(0, n.w) dw (irradiance = radiance x D) and the fraction of the light's area above
    the point's horizon on its emitting side."""
    mi, dr = backend()
    points = len(position)
    D, vis = np.zeros(points), np.zeros(points)
    if points == 0:
        return D, vis
    const = polygon_constants(light)
    x_all, n_all = upload(position, "v3"), upload(normal, "v3")
    dr.eval(x_all, n_all)
    for p0 in range(0, points, LANES):
        lanes = min(LANES, points - p0)
        p = dr.arange(mi.UInt32, lanes) + opaque(p0, "u32")
        d, v = lambert_lanes(const, dr.gather(mi.Vector3d, x_all, p), dr.gather(mi.Vector3d, n_all, p))
        dr.eval(d, v)
        D[p0:p0 + lanes], vis[p0:p0 + lanes] = download(d), download(v)
    return D, vis
