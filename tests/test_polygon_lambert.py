"""The diffuse kernel of polygon lights (``methods.kernels.polygon_lambert``): D = \\int max(0, n.w) dw
over the polygon clipped to the horizon, and the visible area fraction, against closed forms (the
view factor of a parallel rectangle), 2-D quadrature over the clipped polygon (float64 in the fast tests, mpmath in the slow ones)
(``tests/polygon_quadrature.py``), and invariances (rigid motions, splitting, the emitting side)."""

import numpy as np
import pytest

from methods.kernels.polygon_lambert import lambert
from methods.polygon_light import PolygonLight
from polygon_quadrature import pieces, solid_angle_integral
from test_polygon_light import star


def _rotation(seed):
    q = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))[0]
    return q * np.sign(np.linalg.det(q))


def corner_view_factor(a, b, h):
    """D of the rectangle [0, a] x [0, b] at height h over the origin, normal up (Howell's catalogue,
    'differential element to a parallel rectangle, normal through a corner', times pi)."""
    A, B = a / h, b / h
    return 0.5 * (A / np.hypot(1, A) * np.arctan(B / np.hypot(1, A)) + B / np.hypot(1, B) * np.arctan(A / np.hypot(1, B)))


def rectangle(x0, x1, y0, y1, z):
    return np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float)


@pytest.mark.parametrize("x0, x1, y0, y1, h", [(-1, 1, -1, 1, 2), (0.3, 2.0, -0.5, 1.5, 0.7), (1.0, 3.0, 2.0, 2.5, 1.3)])
def test_parallel_rectangle_closed_form(x0, x1, y0, y1, h):
    # the corner formula is signed in a and b (odd in each), so inclusion-exclusion over the four
    # corner rectangles covers points under the rectangle or beside it
    expect = sum(sx * sy * corner_view_factor(abs(x), abs(y), h) * np.sign(x) * np.sign(y)
                 for x, sx in ((x1, 1), (x0, -1)) for y, sy in ((y1, 1), (y0, -1)))
    # the rectangle is counter-clockwise from +z: it emits down toward the point from its back side
    light = PolygonLight(rectangle(x0, x1, y0, y1, h), np.ones(3), "back")
    d, vis = lambert(light, np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))
    assert d[0] == pytest.approx(expect, rel=1e-13)
    assert vis[0] == pytest.approx(1.0, abs=1e-14)


def numpy_lambert(vertices, x, n):
    """Lambert's formula by numpy for a polygon wholly above the horizon: 1/2 |sum Theta_e n.unit(a x b)|."""
    a = vertices - x
    b = np.roll(a, -1, axis=0)
    c = np.cross(a, b)
    theta = np.arccos(np.clip((a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1), -1, 1))
    return abs(0.5 * np.sum(theta * (c @ n) / np.linalg.norm(c, axis=1)))


def test_unclipped_polygons_match_lambert_by_numpy():
    rng = np.random.default_rng(5)
    for seed in range(6):
        rot = _rotation(seed)
        v = star(4 + seed % 3, 1.0, 0.3 + 0.1 * (seed % 4), 0.0, phase=seed) @ rot.T + rot[:, 2] * 3.0
        light = PolygonLight(v, np.ones(3), "front")
        x = rng.normal(size=(20, 3)) * 0.5 + rot[:, 2] * 6.0  # in front of the light (it faces rot[:, 2])
        n = -rot[:, 2] + rng.normal(size=(20, 3)) * 0.1  # tilted a little, the light stays above the horizon
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        assert np.all(((v[None] - x[:, None]) * n[:, None]).sum(-1) > 0)
        d, vis = lambert(light, x, n)
        expect = np.array([numpy_lambert(v, x[i], n[i]) for i in range(20)])
        assert np.allclose(d, expect, rtol=1e-12, atol=0) and np.allclose(vis, 1.0, atol=1e-13)


CLIPPED = [  # (vertices, x, n): polygons cut by the horizon, once or several times (the star's spikes)
    (star(5, 1.0, 0.4, 2.0), [0.3, -0.2, 0.0], [np.sin(1.3), 0.2, np.cos(1.3)]),
    (star(6, 1.2, 0.5, 1.0, phase=0.1), [0.1, 0.05, 0.0], [np.sin(1.45), 0.0, np.cos(1.45)]),
    (rectangle(-1, 2, -1, 1, 0.5)[:, [0, 2, 1]] * [1, 1, -1], [0.2, -1.0, 0.3], [0.3, 0.4, -0.8]),
]


@pytest.mark.parametrize("case", range(len(CLIPPED)))
def test_clipped_by_the_horizon_against_quadrature(case):
    v, x, n = (np.asarray(c, float) for c in CLIPPED[case])
    n /= np.linalg.norm(n)
    light = PolygonLight(v, np.ones(3), "both")
    assert np.ptp(np.sign((v - x) @ n)) == 2  # the horizon cuts it
    d, vis = lambert(light, x[None], n[None])
    expect = solid_angle_integral(v, x, lambda a, b, c: n[0] * a + n[1] * b + n[2] * c, [n], method="float64")
    assert d[0] == pytest.approx(expect, rel=1e-10)
    tris, _ = pieces(v, x, [n])
    area = sum(0.5 * abs((B[0] - A[0]) * (C[1] - A[1]) - (B[1] - A[1]) * (C[0] - A[0])) for A, B, C in tris)
    assert 0 < vis[0] < 1 and vis[0] == pytest.approx(area / light.area, rel=1e-12)


def test_rigid_motion_invariance():
    rng = np.random.default_rng(11)
    v = star(5, 1.0, 0.4, 2.0)
    x = rng.normal(size=(200, 3)) * [1.5, 1.5, 0.5]
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d0, vis0 = lambert(PolygonLight(v, np.ones(3), "both"), x, n)
    assert np.count_nonzero((vis0 > 0) & (vis0 < 1)) > 30  # many points clipped by their horizon
    for seed, shift in ((1, [0.0, 0.0, 0.0]), (2, [30.0, -12.0, 5.0])):
        rot = _rotation(seed)
        d, vis = lambert(PolygonLight(v @ rot.T + shift, np.ones(3), "both"), x @ rot.T + shift, n @ rot.T)
        assert np.allclose(d, d0, rtol=1e-10, atol=1e-13) and np.allclose(vis, vis0, rtol=1e-10, atol=1e-12)


def test_splitting_the_polygon_adds_up():
    # the chord from an outer tip (vertex 0) through the centre to the opposite inner vertex (5)
    # lies inside the 5-star and cuts it into two simple polygons
    v = star(5, 1.0, 0.4, 2.0)
    halves = [PolygonLight(v[:6], np.ones(3), "both"), PolygonLight(np.vstack([v[5:], v[:1]]), np.ones(3), "both")]
    whole = PolygonLight(v, np.ones(3), "both")
    rng = np.random.default_rng(4)
    x = rng.normal(size=(300, 3)) * [1.5, 1.5, 0.6]
    n = rng.normal(size=(300, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d, vis = lambert(whole, x, n)
    parts = [lambert(h, x, n) for h in halves]
    assert np.allclose(d, parts[0][0] + parts[1][0], rtol=1e-11, atol=1e-14)
    assert np.allclose(vis * whole.area, parts[0][1] * halves[0].area + parts[1][1] * halves[1].area,
                       rtol=1e-11, atol=1e-13)


def test_emitting_side():
    v = star(5, 1.0, 0.4, 2.0)  # counter-clockwise from +z: front emits up
    x = np.array([[0.2, 0.1, 0.0], [0.2, 0.1, 4.0], [3.0, 0.1, 2.0]])  # below, above, beside it in its plane
    n = np.array([[0, 0, 1.0], [0, 0, -1.0], [0, 0, 1.0]])
    front = lambert(PolygonLight(v, np.ones(3), "front"), x, n)
    back = lambert(PolygonLight(v, np.ones(3), "back"), x, n)
    both = lambert(PolygonLight(v, np.ones(3), "both"), x, n)
    assert front[0][0] == 0 and front[1][0] == 0 and front[0][1] > 0 and front[1][1] == pytest.approx(1)
    assert back[0][1] == 0 and back[1][1] == 0 and back[0][0] > 0 and back[1][0] == pytest.approx(1)
    assert np.array_equal(both[0][:2], [back[0][0], front[0][1]])
    # edge-on (in the plane, within the normal's rounding): nothing, whichever side the rounding picks
    assert all(abs(r[0][2]) < 1e-15 for r in (front, back, both))
    # the reversed vertex order swaps the sides, not the values
    rev = lambert(PolygonLight(v[::-1], np.ones(3), "back"), x, n)
    assert np.allclose(rev[0], front[0], rtol=1e-14) and np.allclose(rev[1], front[1], rtol=1e-14)


def test_light_below_the_horizon_gives_zero():
    v = star(5, 1.0, 0.4, 2.0)
    d, vis = lambert(PolygonLight(v, np.ones(3), "both"), np.zeros((2, 3)), np.array([[0, 0, -1.0], [0, 0, 1.0]]))
    assert d[0] == 0 and vis[0] == 0 and d[1] > 0 and vis[1] == pytest.approx(1)


def test_the_float64_quadrature_gives_a_triangles_solid_angle():
    """The fast tests' oracle on an integral it shares no code with: f = 1 over a triangle seen from a
    point off its plane is the triangle's solid angle (Van Oosterom & Strackee's closed form)."""
    tri = np.array([[0.3, -0.2, 1.5], [1.4, 0.4, 1.1], [-0.5, 1.2, 0.9]])
    x = np.array([0.1, 0.2, -0.3])
    a, b, c = tri - x
    la, lb, lc = (np.linalg.norm(q) for q in (a, b, c))
    closed = abs(2 * np.arctan2(a @ np.cross(b, c), la * lb * lc + (a @ b) * lc + (a @ c) * lb + (b @ c) * la))
    got = solid_angle_integral(tri, x, lambda p, q, r: np.ones_like(p), method="float64")
    assert got == pytest.approx(closed, rel=1e-13)


@pytest.mark.slow
@pytest.mark.parametrize("case", range(len(CLIPPED)))
def test_the_float64_quadrature_agrees_with_mpmath(case):
    v, x, n = (np.asarray(c, float) for c in CLIPPED[case])
    n /= np.linalg.norm(n)
    mp = float(solid_angle_integral(v, x, lambda a, b, c: n[0] * a + n[1] * b + n[2] * c, [n], dps=20,
                                    method="gauss-legendre"))
    got = solid_angle_integral(v, x, lambda a, b, c: n[0] * a + n[1] * b + n[2] * c, [n], method="float64")
    assert got == pytest.approx(mp, rel=1e-12)
