"""Property-based tests (Hypothesis) of the shading integrals and clipping."""

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st

from methods.clipping import H_EPS, visible_segments_from_pairs
from methods.scene import Light, Material
from methods.segments import Segments
from methods.shading import shade_segments
from conftest import point_scene, points_gbuffer

coord = st.floats(-3, 3, allow_nan=False)
vec3 = st.tuples(coord, coord, coord).map(np.array)
unit_interval = st.floats(0.0, 1.0)
EPS = np.finfo(float).eps


def _light(a, b):
    b = b + np.array([0.0, 0.0, 3.5])
    return Light(a, b, np.ones(3)) if np.linalg.norm(b - a) > 1e-3 else None


def _line_distance(light, x):
    """Distance h from x to the light's line, and S, to the farther end."""
    rel = x - light.end0
    h = np.linalg.norm(rel - (rel @ light.axis) * light.axis)
    return h, max(np.linalg.norm(rel), np.linalg.norm(x - light.end1))


def _far_from(light, x, tol=1e-3):
    """A shading point on the light itself has infinite irradiance: excluded."""
    t = np.clip((x - light.end0) @ light.axis / light.length, 0, 1)
    return np.linalg.norm(light.point(t) - x) > tol


def _shade(light, x, n, view, t0, t1, ks=0.5, phong=30.0):
    scene = point_scene(light, (Material("m", np.full(3, 1 - ks), np.full(3, ks), phong),))
    gb = points_gbuffer(x, n, view)
    return shade_segments(scene, gb, Segments.from_arrays(1, [0], [t0], [t1]))


@given(vec3, vec3, vec3, vec3, unit_interval, unit_interval, unit_interval)
def test_split_additivity_and_swap(a, b, x, n, u, v, w):
    light = _light(a, b)
    if light is None or np.linalg.norm(n) < 1e-3 or not _far_from(light, x):
        return
    t0, c, t1 = sorted((u, v, w))
    view = n + np.array([0.1, 0.2, 0.3])
    whole = _shade(light, x, n, view, t0, t1)
    parts = [_shade(light, x, n, view, t0, c), _shade(light, x, n, view, c, t1)]
    assert np.allclose(parts[0].radiance + parts[1].radiance, whole.radiance, rtol=1e-9, atol=1e-12)
    swapped = _shade(Light(light.end1, light.end0, light.intensity), x, n, view, 1 - t1, 1 - t0)
    assert np.allclose(swapped.radiance, whole.radiance, rtol=1e-9, atol=1e-12)


@given(vec3, vec3, vec3, vec3, st.floats(0.0, 1e4))
# x on the light's line below it, normal along the axis: E = 0 exactly, computed 7e-16
@example(np.array([3.0, 0.0, 3.0]), np.array([3.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), 0.0)
def test_bounded_energy(a, b, x, n, phong):
    """Normalized Phong reflects at most what it receives: with cos^n <= 1,
    L <= (kd / pi + ks (n + 2) / (2 pi)) E at every point, for every n.
    Up to rounding, relative to the irradiance's scale ``|I| length / d^2``
    (d: distance to the light): where E is 0 in exact arithmetic (x on the
    light's line, seen along the axis, sin(phi) = 0) both E and L are
    rounding noise (~1e-16 of that scale) and their ratio is anything."""
    light = _light(a, b)
    if light is None or np.linalg.norm(n) < 1e-3 or not _far_from(light, x):
        return
    s = _shade(light, x, n, n, 0.0, 1.0, ks=0.5, phong=phong)
    E = s.irradiance[0, 0]
    coef = 0.5 / np.pi + 0.5 * (phong + 2) / (2 * np.pi)
    t = np.clip((x - light.end0) @ light.axis / light.length, 0, 1)
    scale = light.length / np.linalg.norm(light.point(t) - x) ** 2
    assert s.radiance[0, 0] <= coef * (E * (1 + 1e-9) + 1e-12 * scale)
    assert np.all(np.isfinite(s.radiance)) and E >= 0


@given(vec3, vec3, vec3, st.floats(0, 2 * np.pi), st.floats(0.1, 10.0), vec3)
# x on the light's end (h = 1e-12): the old code gave 0.503 and, moved, 0
@example(np.array([0.0, 1e-12, 0.0]), np.zeros(3), np.zeros(3), 0.0, 0.37, np.array([1.0, -1.0, 1.0]))
def test_clipping_rigid_motion_and_scale(a, b, x, angle, k, shift):
    """Clipping commutes with rotation, uniform scale and translation, up to
    the conditioning of the copy: moving rounds every coordinate by about
    ``eps (k |p| + |shift|)``, i.e. by ``eps Q`` in the original's units with
    ``Q = max |p| + |shift| / k``, which shifts the visibility by about
    ``eps Q / h`` for a point at distance h from the light's line (a
    projection through the strip of width h), times the lever ``S / L``
    (S: the point's distance to the farther end, L: the light's length).
    Below the near-line switch (``H_EPS S``, methods/clipping.py) the point
    gets the on-line limit, conditioned like a ray-triangle intersection:
    h is replaced by S there."""
    light = _light(a, b)
    if light is None:
        return
    rng = np.random.default_rng(int(angle * 1000))
    tris = rng.normal(size=(5, 3, 3)) + np.array([0, 0, 1.5])
    c, s_ = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]])
    f = lambda p: k * p @ rot.T + shift  # noqa: E731
    pp = np.repeat([0], 5)
    pt = np.arange(5)
    seg, _ = visible_segments_from_pairs(light, x[None], tris, pp, pt)
    moved = Light(f(light.end0), f(light.end1), light.intensity)
    seg2, _ = visible_segments_from_pairs(moved, f(x)[None], f(tris), pp, pt)
    h, reach = _line_distance(light, x)
    q = max(np.abs(tris).max(), np.abs(x).max(), np.abs(light.end0).max(), np.abs(light.end1).max())
    q += np.abs(shift).max() / k
    cond = h if h >= H_EPS * reach else reach
    tol = 1e-9 + 64 * EPS * q / cond * reach / light.length
    assert abs(seg.visible_fraction()[0] - seg2.visible_fraction()[0]) < tol


@given(vec3, vec3, st.lists(vec3, min_size=1, max_size=4))
def test_no_occluder_visibility_is_one(a, b, points):
    light = _light(a, b)
    if light is None:
        return
    x = np.array(points)
    x[:, 2] = np.minimum(x[:, 2], 0.0)
    # a triangle beyond the light, and one below every point: neither is between
    tris = np.array([[[-9, -9, 20.0], [9, -9, 20.0], [0, 9, 20.0]], [[-9, -9, -5.0], [9, -9, -5.0], [0, 9, -5.0]]])
    pp = np.repeat(np.arange(len(x)), 2)
    pt = np.tile(np.arange(2), len(x))
    seg, occluding = visible_segments_from_pairs(light, x, tris, pp, pt)
    assert occluding == 0 and np.all(seg.visible_fraction() == 1.0)
