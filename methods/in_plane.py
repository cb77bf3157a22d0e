"""Whether the light's line lies in a triangle's plane, as far as float64
can tell: such a triangle hides nothing (``methods.clipping``'s docstring),
and float32 renderers are unreliable there (their shadow rays end on the
surface). Its own module so that the truth, which only warns with it, does
not depend on the clipping code."""

from __future__ import annotations

import numpy as np

from .scene import Light

# A light end is in a triangle's plane when its distance to the plane is
# below IN_PLANE_EPS (M + R |e1| |e2| / |n|): M, the largest coordinate, for
# the rounding of the inputs themselves (a point put on an edge or into a
# plane by arithmetic, or rotated there, is off it by ~1e-16 M); the second
# term for the rounding of the distance (R: the end's distance to the
# vertex, |e1| |e2| / |n| the triangle's aspect). 64 * 2^-53 = 7.1e-15 keeps
# such rounding 30x inside and resolves offsets of 1e-12 of the scene's
# size (tests/test_clipping_in_plane.py).
IN_PLANE_EPS = 64 * 2.0 ** -53


def light_line_in_plane(light: Light, tris: np.ndarray) -> np.ndarray:
    """Per triangle ``tris [K, 3, 3]``: True where both light ends lie in the
    triangle's plane as far as float64 can tell (module docstring), so the
    triangle contains the light's line and hides nothing. A degenerate
    triangle (no plane) is True as well: it hides nothing either."""
    v0 = tris[:, 0]
    e1, e2 = tris[:, 1] - v0, tris[:, 2] - v0
    normal = np.cross(e1, e2)  # |normal| = 2 area; distances are n . (p - v0) / |n|
    n_len = np.linalg.norm(normal, axis=1)
    edges = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    in_plane = np.ones(len(tris), dtype=bool)
    for end in (light.end0, light.end1):
        rel = end - v0
        magnitude = np.maximum(np.abs(tris).max(axis=(1, 2)), np.abs(end).max())
        reach = np.linalg.norm(rel, axis=1)
        # distance <= IN_PLANE_EPS (magnitude + reach |e1| |e2| / |n|), multiplied through by |n|
        in_plane &= np.abs(np.einsum("ki,ki->k", rel, normal)) <= IN_PLANE_EPS * (magnitude * n_len + reach * edges)
    return in_plane


def light_in_plane_warning(scene) -> str | None:
    """A caveat for renderers that cast float32 rays (the Mitsuba truth,
    ``path_traced``) when the light lies in the plane of some triangles:
    there a shadow ray ends on a surface, and whether float32 counts that
    as a hit is rounding. Names the objects; None for an ordinary scene."""
    in_plane = light_line_in_plane(scene.light, scene.triangles)
    if not in_plane.any():
        return None
    names = [o.name for o in scene.objects
             if in_plane[o.first_triangle:o.first_triangle + o.triangle_count].any()]
    return (f"the light lies in the plane of {int(in_plane.sum())} triangle(s) (objects: {', '.join(names)}): "
            "exact clipping lets them hide nothing, but Mitsuba's float32 shadow rays end on those surfaces "
            "and may count the light as hidden there; compare against exact clipping")
