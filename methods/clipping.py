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

Points on, or near, the light's line
------------------------------------
The plane above is undefined on the line (h = 0) and ill-conditioned near
it: the rounding of the inputs (``~1e-16 * S`` with S the point's distance
to the farther end of the light) moves the plane's line relative to the
triangles, which changes the projections by a relative ``~1e-16 * S / h``.
So a point with ``h < H_EPS * S`` (``H_EPS = 1e-8``, about the square
root of the float64 epsilon: there the rounding error just above the
switch, ~1e-8, and the largest change of the true answer between
``h = H_EPS * S`` and the line, ~1e-8 from a triangle edge that close to
the line, balance) is NOT clipped in its own plane; it gets the LIMIT of
the off-line answer as the point approaches the line, computed directly:

- every light point lies on the line through x along u (within h of the
  light's line), so only triangles that this line crosses can hide
  anything. A triangle crossed at signed
  distance ``a`` from x (``x + a u``) hides the light points beyond the
  crossing, seen from x: ``a <= s <= a / BETA_MIN`` for ``a > 0`` and
  ``a / BETA_MIN <= s <= a`` for ``a < 0`` (the off-line rule's own bound
  ``beta >= BETA_MIN h`` in the limit); a crossing at ``a = 0`` (a surface
  through x) hides nothing, as a plane through x does off the line;
- for x on the line's extension beyond an end, all of the light is on one
  side: the part beyond the nearest crossing between x and the far end is
  hidden (all of it when the crossing is before the near end);
- for x on the light segment itself the irradiance is infinite and the
  light has no single direction from x; the visibility returned is still
  the limit: the part of the light between the nearest crossing on either
  side of x;
- a triangle containing the line (all of its vertices coplanar with the
  line) hides nothing (seen edge-on); a line through a triangle's edge or
  vertex counts as crossing it (closed triangles).

This is the limit for every direction of approach, at the light's ends
too (the light points within ~h of an end are a vanishing fraction),
unless a triangle's boundary meets the line or a triangle crosses it at x
itself. Off the line, a triangle crossed by the light's line hides exactly
``[a, ~a / BETA_MIN]`` at every h (its cut meets the line at the same point
in every plane through the line), so the answer is locally constant in h
once h is below the distance from the line to every triangle edge; below
the switch, taking the crossings of the line through x (rather than of the
light's line) moves them by ``h cot(angle)``, at most ~1e-8 of S: that is
what keeps a surface through x from hiding anything, as it does off the
line. ``tests/test_clipping.py`` sweeps h from 1e-3 to 0. The rule is
covariant under rotation, uniform scale and translation, because S is.

Triangles whose plane contains the light's line
-----------------------------------------------
A tube flush in a ceiling, a light along a triangle's edge or inside a
triangle: every ray from a point off that plane to a light point meets the
plane only at the light point itself, which is not between the two, so the
triangle hides nothing, from every point (a point in the plane has the
light on its horizon, where the horizon hides it). The strip test cannot
see this: the triangle's cut lies on the light's line, ``beta = h`` up to
rounding, and the rounding puts some cuts just inside the strip, where
they project onto the whole light (a speckle of false shadow). So such
triangles are decided before the strip test (and in the on-line limit),
by both light ends' distances to the triangle's plane
(``methods.in_plane.light_line_in_plane``): "in the plane" when they are
below the rounding of the inputs and of the distance itself, i.e. when
float64 cannot tell the ends from the plane. A light 1e-12 (relative) off the plane is resolved
and clipped as usual: behind the plane it is hidden, in front it is not.
"""

from __future__ import annotations

import numpy as np

from .in_plane import light_line_in_plane
from .scene import Light
from .segments import Segments, complement_of_union
from .work import count

# Blockers closer to x than BETA_MIN * h (toward the light's line) are
# ignored: that strip is where the rounding of x onto its own surface and
# onto coplanar neighbours would otherwise project into spurious occlusion.
# Its effect on true contact shadows is below 1e-7 of the light's distance,
# far under Mitsuba's own ray offset (~1e-4).
BETA_MIN = 1e-7

# Points closer to the light's line than H_EPS * S (S: distance to the
# farther end) get the on-line limit (module docstring).
H_EPS = 1e-8


_EDGES = ((0, 1), (1, 2), (2, 0))
_EDGE_PAIRS = ((0, 1), (1, 2), (2, 0))


def _perpendicular(u: np.ndarray) -> np.ndarray:
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    p = np.cross(u, a)
    return p / np.linalg.norm(p)


def occluded_intervals(light: Light, x: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Occluded light-parameter interval ``[lo, hi]`` of each (point, triangle)
    pair: ``x [K, 3]``, ``tris [K, 3, 3]``. No occlusion gives ``lo >= hi``.
    Each pair is one ``pair_tests`` work count (``methods.work``), whoever
    clips: exact clipping, the light buffer, a fallback. A triangle whose
    plane contains the light's line hides nothing (module docstring)."""
    count(pair_tests=len(x))
    u, length = light.axis, light.length
    can_hide = ~light_line_in_plane(light, tris)
    along, h, v, m, near = _line_plane_frame(light, x)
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
        valid &= ~near & can_hide
        with np.errstate(invalid="ignore", divide="ignore"):  # masked lanes may hold inf * 0
            pa_a = a1 + l_enter * (a2 - a1)
            pa_b = b1 + l_enter * (b2 - b1)
            pb_a = a1 + l_leave * (a2 - a1)
            pb_b = b1 + l_leave * (b2 - b1)
            s1 = pa_a * h / pa_b
            s2 = pb_a * h / pb_b
        lo = np.where(valid, np.minimum(lo, np.minimum(s1, s2)), lo)
        hi = np.where(valid, np.maximum(hi, np.maximum(s1, s2)), hi)
    if near.any():
        k = np.nonzero(near)[0]
        lo[k], hi[k] = _on_line_intervals(u, d[k])
        lo[k] = np.where(can_hide[k], lo[k], np.inf)
        hi[k] = np.where(can_hide[k], hi[k], -np.inf)
    t_foot = along / length
    return t_foot + lo / length, t_foot + hi / length


def _on_line_intervals(u: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The on-line limit (module docstring): the occluded interval, in signed
    distance along u from x, of each triangle ``d [K, 3, 3]`` (vertices
    relative to x) for the line through x along u; ``lo >= hi`` for none."""
    # the line crosses the closed triangle iff the three triple products
    # u . (d_i x d_j) over its edges share a sign (all zero: the line lies
    # in the triangle's plane, edge-on)
    vol = np.stack([np.cross(d[:, i], d[:, j]) @ u for i, j in _EDGES], axis=1)
    crosses = ((vol >= 0).all(axis=1) | (vol <= 0).all(axis=1)) & (vol != 0).any(axis=1)
    n_u = vol.sum(axis=1)  # = u . ((d1 - d0) x (d2 - d0)), nonzero where the line crosses
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.einsum("ki,ki->k", np.cross(d[:, 1] - d[:, 0], d[:, 2] - d[:, 0]), d[:, 0]) / n_u
    crosses &= a != 0.0
    far = a / BETA_MIN
    lo = np.where(crosses, np.minimum(a, far), np.inf)
    hi = np.where(crosses, np.maximum(a, far), -np.inf)
    return lo, hi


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
    """For each point: its coordinate ``along`` the light's axis (from end0),
    distance h to the light's line, unit v toward it, m, the normal of the
    plane through the point and the line, and ``near``: h below
    ``H_EPS * S`` (module docstring), where v is a fixed perpendicular of
    the axis instead, so that the frame stays orthonormal."""
    u = light.axis
    rel = x - light.end0
    along = rel @ u
    w = along[:, None] * u[None, :] - rel
    h = np.linalg.norm(w, axis=1)
    reach = np.maximum(np.linalg.norm(rel, axis=1), np.linalg.norm(x - light.end1, axis=1))
    near = h < H_EPS * reach
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(near[:, None], _perpendicular(u)[None, :], w / h[:, None])
    return along, h, v, np.cross(u[None, :], v), near


def candidate_pairs(light: Light, x: np.ndarray, centre: np.ndarray, radius: np.ndarray,
                    own_triangle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point, triangle) pairs that may occlude: the triangle's bounding
    sphere meets the plane through the point and the light's line, inside
    the strip between the point and the line. A conservative cull (two
    matrix products per block); ``occluded_intervals`` decides exactly.
    The point's own triangle is left out: its surface cannot shade itself."""
    _, h, v, m, on_line = _line_plane_frame(light, x)
    # points near the line keep every triangle whose sphere meets the line
    # (it lies within h < H_EPS * S of x in the fixed frame): padded by 2 h
    pad = np.where(on_line, 2.0 * h, 0.0)[:, None]
    r = radius[None, :] + pad
    off_plane = np.abs(m @ centre.T - np.einsum("ij,ij->i", m, x)[:, None])
    beta = v @ centre.T - np.einsum("ij,ij->i", v, x)[:, None]
    near = (off_plane <= r) & (beta + r > 0.0) & (beta - r < h[:, None])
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
