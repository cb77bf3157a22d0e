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

Where it runs
-------------
The cull, the pair test and the union are Dr.Jit kernels
(``methods.kernels.clipping``), float64 throughout: the methods call
``clip_visible_segments`` (one lane a point, a loop over its candidates:
every triangle, or the light buffer's sector list), which fuses the cull
and the pair test; ``candidate_pairs``, ``occluded_intervals`` (one lane a
pair) and ``visible_segments_from_pairs`` run the same kernel code apart.
The in-plane mask is computed once per triangle. numpy here is O(P + T):
the bounding spheres, the mask, the blocks' concatenation.
"""

from __future__ import annotations

import numpy as np

from .in_plane import light_line_in_plane
from .kernels import LANES, upload
from .kernels import clipping as kernel
from .scene import Light
from .segments import Segments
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


def _light_frame(light: Light):
    return kernel.LightFrame(light, H_EPS, BETA_MIN)


def _own(own_triangle: np.ndarray) -> np.ndarray:
    """Own-triangle ids as the kernels' UInt32 (-1, none, as 0xFFFFFFFF: no triangle has that id)."""
    return np.where(own_triangle >= 0, own_triangle, 0xFFFFFFFF).astype(np.uint32)


def occluded_intervals(light: Light, x: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Occluded light-parameter interval ``[lo, hi]`` of each (point, triangle)
    pair: ``x [K, 3]``, ``tris [K, 3, 3]``. No occlusion gives ``lo >= hi``.
    Each pair is one ``pair_tests`` work count (``methods.work``), whoever
    clips: exact clipping, the light buffer, a fallback. A triangle whose
    plane contains the light's line hides nothing (module docstring). The
    pair test is the kernel's (``methods.kernels.clipping``), one lane a
    pair; the clipping methods run it inside the kernel's point loop
    instead (``clip_visible_segments``)."""
    count(pair_tests=len(x))
    return kernel.pair_intervals(_light_frame(light), x, tris, ~light_line_in_plane(light, tris))


def visible_segments_from_pairs(light: Light, x: np.ndarray, triangles: np.ndarray,
                                pair_point: np.ndarray, pair_tri: np.ndarray,
                                chunk_pairs: int = 1 << 20) -> tuple[Segments, int]:
    """Visible segments of the points ``x``, clipping each point only by its
    candidate triangles (the (point, triangle) pairs given). Returns the
    segments and the number of occluding pairs found."""
    if len(pair_point) == 0:
        return Segments.full(len(x)), 0
    los, his, pts = [], [], []
    for start in range(0, len(pair_point), chunk_pairs):
        pp = pair_point[start:start + chunk_pairs]
        pt = pair_tri[start:start + chunk_pairs]
        lo, hi = occluded_intervals(light, x[pp], triangles[pt])
        hit = (hi > lo) & (hi > 0.0) & (lo < 1.0)
        los.append(lo[hit])
        his.append(hi[hit])
        pts.append(pp[hit])
    point = np.concatenate(pts) if pts else np.zeros(0, np.int64)
    lo = np.concatenate(los) if los else np.zeros(0)
    hi = np.concatenate(his) if his else np.zeros(0)
    hits = kernel.Hits(upload(point, "u32"), None, upload(lo), upload(hi), len(point),
                       upload(np.bincount(point, minlength=len(x)), "u32"), len(x))
    seg_point, t0, t1 = kernel.union_complement(hits)
    return Segments(seg_point, t0, t1, len(x)), len(point)


def bounding_spheres(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and radius (to the farthest vertex) of each triangle."""
    centre = triangles.mean(axis=1)
    radius = np.linalg.norm(triangles - centre[:, None, :], axis=2).max(axis=1)
    return centre, radius * (1.0 + 1e-9) + 1e-300


def candidate_pairs(light: Light, x: np.ndarray, centre: np.ndarray, radius: np.ndarray,
                    own_triangle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point, triangle) pairs that may occlude: the triangle's bounding
    sphere meets the plane through the point and the light's line, inside
    the strip between the point and the line (points near the line keep
    every triangle whose sphere meets the line: its radius padded by 2 h).
    A conservative cull; ``occluded_intervals`` decides exactly. The
    point's own triangle is left out: its surface cannot shade itself.
    The kernel's cull (``methods.kernels.clipping``) alone, sorted by
    (point, triangle); the clipping methods run it fused with the pair
    test (``clip_visible_segments``)."""
    if len(centre) == 0 or len(x) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    tris = kernel.Triangles(None, centre, radius, None)
    lf, x_dr, own_dr = _light_frame(light), upload(x, "v3"), upload(_own(own_triangle), "u32")
    points, triangles = [], []
    for p0 in range(0, len(x), LANES):
        hits, _ = kernel.clip_block(lf, tris, x_dr, own_dr, p0, min(LANES, len(x) - p0), test_pairs=False)
        points.append(kernel.download(hits.point)[:hits.found].astype(np.int64) + p0)
        triangles.append(kernel.download(hits.tri)[:hits.found].astype(np.int64))
    pts = np.concatenate(points) if points else np.zeros(0, np.int64)
    tri = np.concatenate(triangles) if triangles else np.zeros(0, np.int64)
    order = np.lexsort((tri, pts))
    return pts[order], tri[order]


def concatenate(parts: list[tuple[int, Segments]], count: int) -> Segments:
    """Join the segments of consecutive point blocks ``(first_point, segments)``."""
    if not parts:  # no points at all
        return Segments.full(count)
    return Segments(np.concatenate([seg.point + first for first, seg in parts]),
                    np.concatenate([seg.t0 for _, seg in parts]),
                    np.concatenate([seg.t1 for _, seg in parts]), count)


def clip_visible_segments(light: Light, x: np.ndarray, triangles: np.ndarray, own_triangle: np.ndarray,
                          lists: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                          sphere_cull: bool = True, chunk_pairs: int = 1 << 20,
                          spheres: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[Segments, dict]:
    """Exact clipping of the points ``x``: each point by every triangle
    (``lists`` None) or by its own candidate list: ``lists = (start [P],
    count [P], ids)``, the triangles ``ids[start[p] : start[p] + count[p]]``,
    or a ``methods.kernels.clipping.SectorLists`` (the light buffer's sector
    lists, each point's sector found in the kernel); bounding-sphere cull
    (``sphere_cull``) then the pair test of each survivor, then the union of
    the occluding intervals: the kernels of ``methods.kernels.clipping``,
    one lane a point, in blocks of at most ``chunk_pairs`` point x candidate
    pairs (at least one point, at most ``LANES``). Each survivor of the cull
    is one ``pair_tests`` count. Returns the visible segments and the counts:
    ``candidate_pairs`` (the survivors, tested), ``occluding_pairs`` and
    ``visited`` (the candidates the loop visited, culled ones included)."""
    points = len(x)
    by_sector = isinstance(lists, kernel.SectorLists)
    listed = 0 if lists is None else lists.longest if by_sector else len(lists[2])
    if len(triangles) == 0 or (lists is not None and listed == 0):  # nothing can occlude
        return Segments.full(points), {"candidate_pairs": 0, "occluding_pairs": 0, "visited": 0}
    if spheres is None:
        spheres = bounding_spheres(triangles)
    # the in-plane mask once per triangle (methods.in_plane), read by the pair test
    tris = kernel.Triangles(triangles, spheres[0], spheres[1], ~light_line_in_plane(light, triangles))
    lf, x_dr, own_dr = _light_frame(light), upload(x, "v3"), upload(_own(own_triangle), "u32")
    longest = len(triangles)
    lists_dr = lists
    if by_sector:
        longest = lists.longest
    elif lists is not None:
        longest = int(lists[1].max()) if points else 0
        lists_dr = (upload(lists[0], "u32"), upload(lists[1], "u32"), upload(lists[2], "u32"))
    block = min(LANES, max(1, chunk_pairs // max(1, longest)))
    parts, occluding, tested, visited = [], 0, 0, 0
    for p0 in range(0, points, block):
        lanes = min(block, points - p0)
        hits, pairs = kernel.clip_block(lf, tris, x_dr, own_dr, p0, lanes, lists_dr, sphere_cull,
                                          longest=longest)
        seg_point, t0, t1 = kernel.union_complement(hits)
        parts.append((p0, Segments(seg_point, t0, t1, lanes)))
        occluding += hits.found
        tested += pairs
        visited += hits.visited
    count(pair_tests=tested)
    return concatenate(parts, points), {"candidate_pairs": tested, "occluding_pairs": occluding, "visited": visited}


def exact_visible_segments(light: Light, x: np.ndarray, triangles: np.ndarray, own_triangle: np.ndarray,
                           chunk_pairs: int = 1 << 20) -> tuple[Segments, dict]:
    """Exact clipping of the points ``x`` by every triangle
    (``clip_visible_segments``), in blocks of about ``chunk_pairs`` point x
    triangle pairs. Returns the visible segments and pair counts."""
    return clip_visible_segments(light, x, triangles, own_triangle, chunk_pairs=chunk_pairs)
