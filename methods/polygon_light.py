"""A planar polygonal light (§2.2 of the seed): a Lambertian emitter of
uniform radiance, convex or simple non-convex (Fig. 4's star).

Its geometry in one place: the unit normal and area by Newell's formula
(exact for any simple planar polygon, whatever its convexity), a plane
frame, the checks a scene file's polygon must pass (planar within
``PLANARITY_TOLERANCE``, simple, of non-zero area), and an ear-clipping
triangulation for the Mitsuba truth (``reference``), which renders the
light as a triangle mesh with an ``area`` emitter.

The emitting side follows the vertex order: ``front`` emits along the
right-hand normal of ``vertices`` (counter-clockwise seen from the lit
side), ``back`` along its opposite, ``both`` to either side.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

SIDES = ("front", "back", "both")
# A vertex farther than this times the polygon's diameter from its best-fit plane makes it non-planar.
# The truth renders the polygon in float32 (2^-24 = 6e-8 relative), so a tolerance a few float32 steps
# wide (1e-6) accepts coordinates typed or computed to float precision and refuses a visibly warped one.
PLANARITY_TOLERANCE = 1e-6
# Area below this times the squared diameter is a zero-area (collinear) polygon.
MIN_AREA_RATIO = 1e-10


@dataclass(frozen=True)
class PolygonLight:
    """Vertices ``[K, 3]`` (float64, in order, K >= 3), RGB ``radiance``
    (W m^-2 sr^-1) and the emitting ``sides``."""

    vertices: np.ndarray
    radiance: np.ndarray
    sides: str = "front"
    kind: ClassVar[str] = "polygon"

    @property
    def points(self) -> np.ndarray:
        """The points that bound the light (for scene extents)."""
        return self.vertices

    @property
    def vector_area(self) -> np.ndarray:
        """Newell's vector: area times the right-hand unit normal."""
        return vector_area(self.vertices)

    @property
    def area(self) -> float:
        return float(np.linalg.norm(self.vector_area))

    @property
    def normal(self) -> np.ndarray:
        """The right-hand unit normal of the vertex order (the ``front`` side)."""
        v = self.vector_area
        return v / np.linalg.norm(v)

    @property
    def centroid(self) -> np.ndarray:
        """The area centroid (of the triangulation), not the vertex mean."""
        tris = self.triangles()
        areas = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
        return (tris.mean(axis=1) * areas[:, None]).sum(axis=0) / areas.sum()

    def emits(self, direction_from_light: np.ndarray) -> np.ndarray:
        """Whether light leaves toward ``direction_from_light`` [..., 3] (from the light's plane outward)."""
        side = np.asarray(direction_from_light) @ self.normal
        if self.sides == "front":
            return side > 0
        if self.sides == "back":
            return side < 0
        return side != 0

    def triangles(self) -> np.ndarray:
        """An ear-clipping triangulation ``[K - 2, 3, 3]``, each triangle in the polygon's own orientation."""
        return self.vertices[ear_clip(self.vertices)]

    def meta(self) -> dict:
        """What changes an image, for the scene's content hash."""
        return {"kind": "polygon", "vertices": self.vertices.tolist(), "radiance": self.radiance.tolist(),
                "sides": self.sides}

    def mapped(self, f) -> "PolygonLight":
        """The light under a point map ``f`` (a similarity that keeps orientation)."""
        return PolygonLight(f(self.vertices), self.radiance.copy(), self.sides)


def vector_area(vertices: np.ndarray) -> np.ndarray:
    v = np.asarray(vertices, dtype=np.float64)
    return 0.5 * np.cross(v, np.roll(v, -1, axis=0)).sum(axis=0)


def plane_frame(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(origin, u, w)``: the vertex mean and two unit axes spanning the polygon's plane, with
    ``u x w`` the right-hand normal (so 2-D coordinates keep the vertex order's orientation)."""
    v = np.asarray(vertices, dtype=np.float64)
    origin = v.mean(axis=0)
    n = vector_area(v)
    n = n / np.linalg.norm(n)
    edge = v[np.argmax(np.linalg.norm(v - origin, axis=1))] - origin
    u = edge - (edge @ n) * n
    u /= np.linalg.norm(u)
    return origin, u, np.cross(n, u)


def planar_coordinates(vertices: np.ndarray) -> np.ndarray:
    origin, u, w = plane_frame(vertices)
    d = np.asarray(vertices, dtype=np.float64) - origin
    return np.stack([d @ u, d @ w], axis=1)


def _segments_meet(a, b, c, d) -> bool:
    """Whether closed 2-D segments ab and cd share a point."""
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    def on(p, q, r):  # r on segment pq, given collinear
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])

    o1, o2, o3, o4 = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
    if ((o1 > 0) != (o2 > 0)) and ((o3 > 0) != (o4 > 0)) and 0 not in (o1, o2, o3, o4):
        return True
    return ((o1 == 0 and on(a, b, c)) or (o2 == 0 and on(a, b, d)) or (o3 == 0 and on(c, d, a))
            or (o4 == 0 and on(c, d, b)))


def polygon_problem(vertices: np.ndarray) -> tuple[str, str] | None:
    """``(field, message)`` for the first thing that makes ``vertices`` no valid light polygon, or None.
    ``field`` is ``'vertices'`` or ``'vertices[i]'``."""
    v = np.asarray(vertices, dtype=np.float64)
    k = len(v)
    if k < 3:
        return "vertices", f"a polygon needs at least 3 vertices, got {k}"
    for i in range(k):
        if np.array_equal(v[i], v[(i + 1) % k]):
            return f"vertices[{(i + 1) % k}]", f"repeats vertex {i} (a zero-length edge)"
    diameter = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    area = float(np.linalg.norm(vector_area(v)))
    if not area > MIN_AREA_RATIO * diameter ** 2:
        return "vertices", (f"zero area ({area:.3g} for a diameter of {diameter:.3g}): the vertices are "
                            "collinear, or the polygon's loops cancel")
    origin, u, w = plane_frame(v)
    n = np.cross(u, w)
    off = np.abs((v - origin) @ n)
    worst = int(np.argmax(off))
    if off[worst] > PLANARITY_TOLERANCE * diameter:
        return f"vertices[{worst}]", (f"not planar: {off[worst]:.3g} off the polygon's plane, more than "
                                      f"{PLANARITY_TOLERANCE:g} x its diameter ({diameter:.3g})")
    p = planar_coordinates(v)
    for i in range(k):
        for j in range(i + 1, k):
            if j == i + 1 or (i == 0 and j == k - 1):
                continue  # adjacent edges share a vertex by construction
            if _segments_meet(p[i], p[(i + 1) % k], p[j], p[(j + 1) % k]):
                return "vertices", (f"self-intersecting: edge {i}-{(i + 1) % k} meets edge {j}-{(j + 1) % k} "
                                    "(a light polygon must be simple)")
    return None


def ear_clip(vertices: np.ndarray) -> np.ndarray:
    """Vertex indices ``[K - 2, 3]`` of a triangulation of a simple polygon (O(K^2) ear clipping)."""
    p = planar_coordinates(vertices)
    ccw = 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]) > 0
    order = list(range(len(p))) if ccw else list(range(len(p)))[::-1]

    def cross(a, b, c):
        return (p[b, 0] - p[a, 0]) * (p[c, 1] - p[a, 1]) - (p[b, 1] - p[a, 1]) * (p[c, 0] - p[a, 0])

    def inside(q, a, b, c):
        return cross(a, b, q) >= 0 and cross(b, c, q) >= 0 and cross(c, a, q) >= 0

    out = []
    while len(order) > 3:
        m = len(order)
        for i in range(m):
            a, b, c = order[i - 1], order[i], order[(i + 1) % m]
            if cross(a, b, c) <= 0:
                continue  # reflex (or flat) corner: no ear
            if any(inside(q, a, b, c) for q in order if q not in (a, b, c)):
                continue
            out.append((a, b, c))
            del order[i]
            break
        else:  # only flat corners left (collinear vertices): fan the rest
            out.extend((order[0], order[i], order[i + 1]) for i in range(1, len(order) - 1))
            order = []
            break
    if order:
        out.append(tuple(order))
    tris = np.array(out, dtype=np.int64)
    return tris if ccw else tris[:, ::-1]
