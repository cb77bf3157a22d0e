"""Exact clipping of the light segment by triangles (the report's "perfect
solution", §3.2).

For a point x, the plane through x and the light's line cuts a triangle in
a segment (or nothing). In that plane take 2-D coordinates ``alpha`` along
the light's axis u and ``beta`` toward the line (v): x is the origin and
the light lies on ``beta = h``. A blocker point ``(alpha, beta)`` with
``0 < beta < h`` hides the light point ``s = alpha h / beta``; central
projection is monotone along a segment, so the segment clipped to the
strip ``beta_min <= beta < h`` hides exactly the interval between its two
ends' projections. What lies behind x (``beta <= 0``) or beyond the light
cannot occlude.
"""

from __future__ import annotations

import numpy as np

from .scene import Light
from .segments import Segments, complement_of_union

# Blockers closer to x than BETA_MIN * h (toward the light's line) are
# ignored: that strip is where the rounding of x onto its own surface and
# onto coplanar neighbours would otherwise project into spurious occlusion.
# Its effect on true contact shadows is below 1e-7 of the light's distance,
# far under Mitsuba's own ray offset (~1e-4).
BETA_MIN = 1e-7

_EDGES = ((0, 1), (1, 2), (2, 0))
_EDGE_PAIRS = ((0, 1), (1, 2), (2, 0))


def _perpendicular(u: np.ndarray) -> np.ndarray:
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    p = np.cross(u, a)
    return p / np.linalg.norm(p)


def occluded_intervals(light: Light, x: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Occluded light-parameter interval ``[lo, hi]`` of each (point, triangle)
    pair: ``x [K, 3]``, ``tris [K, 3, 3]``. No occlusion gives ``lo >= hi``."""
    u, length = light.axis, light.length
    rel = x - light.end0
    along = rel @ u
    w = along[:, None] * u[None, :] - rel  # x -> foot on the line
    h = np.linalg.norm(w, axis=1)
    on_line = h <= 1e-300
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(on_line[:, None], _perpendicular(u)[None, :], w / h[:, None])
    m = np.cross(u[None, :], v)  # normal of the plane through x and the line
    d = tris - x[:, None, :]
    delta = np.einsum("kij,kj->ki", d, m)
    alpha = d @ u
    beta = np.einsum("kij,kj->ki", d, v)

    qa, qb, ok = [], [], []
    for i, j in _EDGES:
        di, dj = delta[:, i], delta[:, j]
        valid = (((di <= 0) & (dj >= 0)) | ((di >= 0) & (dj <= 0))) & (di != dj)
        with np.errstate(invalid="ignore", divide="ignore"):
            lam = np.where(valid, di / (di - dj), 0.0)
        qa.append(alpha[:, i] + lam * (alpha[:, j] - alpha[:, i]))
        qb.append(beta[:, i] + lam * (beta[:, j] - beta[:, i]))
        ok.append(valid)

    beta_min = BETA_MIN * h
    lo = np.full(len(x), np.inf)
    hi = np.full(len(x), -np.inf)
    for e1, e2 in _EDGE_PAIRS:
        valid = ok[e1] & ok[e2]
        a1, b1, a2, b2 = qa[e1], qb[e1], qa[e2], qb[e2]
        db = b2 - b1
        # Liang-Barsky on beta in [beta_min, h]
        with np.errstate(invalid="ignore", divide="ignore"):
            l_min = (beta_min - b1) / db
            l_max = (h - b1) / db
        flat = db == 0.0
        l_enter = np.where(flat, np.where((b1 >= beta_min) & (b1 < h), 0.0, np.inf),
                           np.maximum(0.0, np.minimum(l_min, l_max)))
        l_leave = np.where(flat, np.where((b1 >= beta_min) & (b1 < h), 1.0, -np.inf),
                           np.minimum(1.0, np.maximum(l_min, l_max)))
        valid &= l_leave > l_enter
        valid &= ~on_line
        with np.errstate(invalid="ignore", divide="ignore"):  # masked lanes may hold inf * 0
            pa_a = a1 + l_enter * (a2 - a1)
            pa_b = b1 + l_enter * (b2 - b1)
            pb_a = a1 + l_leave * (a2 - a1)
            pb_b = b1 + l_leave * (b2 - b1)
            s1 = pa_a * h / pa_b
            s2 = pb_a * h / pb_b
        lo = np.where(valid, np.minimum(lo, np.minimum(s1, s2)), lo)
        hi = np.where(valid, np.maximum(hi, np.maximum(s1, s2)), hi)
    t_foot = along / length
    return t_foot + lo / length, t_foot + hi / length


def visible_segments_from_pairs(light: Light, x: np.ndarray, triangles: np.ndarray,
                                pair_point: np.ndarray, pair_tri: np.ndarray,
                                chunk_pairs: int = 1 << 20) -> tuple[Segments, int]:
    """Visible segments of the points ``x``, clipping each point only by its
    candidate triangles (the (point, triangle) pairs given). Returns the
    segments and the number of occluding pairs found."""
    count = len(x)
    los, his, pts = [], [], []
    for start in range(0, len(pair_point), chunk_pairs):
        pp = pair_point[start:start + chunk_pairs]
        pt = pair_tri[start:start + chunk_pairs]
        lo, hi = occluded_intervals(light, x[pp], triangles[pt])
        hit = (hi > lo) & (hi > 0.0) & (lo < 1.0)
        los.append(lo[hit])
        his.append(hi[hit])
        pts.append(pp[hit])
    if los:
        point, lo, hi = np.concatenate(pts), np.concatenate(los), np.concatenate(his)
    else:
        point = np.zeros(0, dtype=np.int64)
        lo = hi = np.zeros(0)
    return complement_of_union(count, point, lo, hi), len(point)


def bounding_spheres(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and radius (to the farthest vertex) of each triangle."""
    centre = triangles.mean(axis=1)
    radius = np.linalg.norm(triangles - centre[:, None, :], axis=2).max(axis=1)
    return centre, radius * (1.0 + 1e-9) + 1e-300


def _line_plane_frame(light: Light, x: np.ndarray):
    """For each point: distance h to the light's line, unit v toward it, and
    m, the normal of the plane through the point and the line."""
    u = light.axis
    rel = x - light.end0
    w = (rel @ u)[:, None] * u[None, :] - rel
    h = np.linalg.norm(w, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(h[:, None] > 1e-300, w / h[:, None], _perpendicular(u)[None, :])
    return h, v, np.cross(u[None, :], v)


def candidate_pairs(light: Light, x: np.ndarray, centre: np.ndarray, radius: np.ndarray,
                    own_triangle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point, triangle) pairs that may occlude: the triangle's bounding
    sphere meets the plane through the point and the light's line, inside
    the strip between the point and the line. A conservative cull (two
    matrix products per block); ``occluded_intervals`` decides exactly.
    The point's own triangle is left out: its surface cannot shade itself."""
    h, v, m = _line_plane_frame(light, x)
    off_plane = np.abs(m @ centre.T - np.einsum("ij,ij->i", m, x)[:, None])
    beta = v @ centre.T - np.einsum("ij,ij->i", v, x)[:, None]
    near = (off_plane <= radius[None, :]) & (beta + radius[None, :] > 0.0) & (beta - radius[None, :] < h[:, None])
    has_own = own_triangle >= 0
    near[np.nonzero(has_own)[0], own_triangle[has_own]] = False
    pts, tri = np.nonzero(near)
    return pts.astype(np.int64), tri.astype(np.int64)


def concatenate(parts: list[tuple[int, Segments]], count: int) -> Segments:
    """Join the segments of consecutive point blocks ``(first_point, segments)``."""
    if not parts:  # no points at all
        return Segments.full(count)
    return Segments(np.concatenate([seg.point + first for first, seg in parts]),
                    np.concatenate([seg.t0 for _, seg in parts]),
                    np.concatenate([seg.t1 for _, seg in parts]), count)


def exact_visible_segments(light: Light, x: np.ndarray, triangles: np.ndarray, own_triangle: np.ndarray,
                           chunk_pairs: int = 1 << 20) -> tuple[Segments, dict]:
    """Exact clipping of the points ``x`` by every triangle (bounding-sphere
    cull, then ``occluded_intervals``), in blocks of about ``chunk_pairs``
    point x triangle pairs. Returns the visible segments and pair counts."""
    block = max(1, chunk_pairs // max(1, len(triangles)))
    centre, radius = bounding_spheres(triangles)
    parts, occluding, candidates = [], 0, 0
    for start in range(0, len(x), block):  # blocks of points, each vectorized
        stop = min(len(x), start + block)
        pp, pt = candidate_pairs(light, x[start:stop], centre, radius, own_triangle[start:stop])
        candidates += len(pp)
        seg, found = visible_segments_from_pairs(light, x[start:stop], triangles, pp, pt, chunk_pairs)
        parts.append((start, seg))
        occluding += found
    return concatenate(parts, len(x)), {"candidate_pairs": candidates, "occluding_pairs": occluding}
