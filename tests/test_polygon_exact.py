"""polygon_exact (issue 26, item 2): the Phong term of a polygon light by Arvo's irradiance tensors
(``methods.kernels.polygon_phong``), S = \\int max(0, n.w) max(0, r.w)^e dw, against 2-D quadrature
over the clipped polygon (``tests/polygon_quadrature.py``: float64 Gauss-Legendre in the fast tests,
mpmath in the slow ones, which also check that the two agree) on random convex and star
polygons, e = 1 ... 1000, clipped by the horizon and by r.w = 0; against the closed form of a
disc seen from its axis; and invariances. Then the method: its images by the model, its work
counts, its refusal of non-integer exponents and its compiled-once kernels."""

import numpy as np
import pytest

from methods import registry
from methods.algorithms.polygon_exact import non_integer_exponents
from methods.kernels.polygon_lambert import lambert
from methods.kernels.polygon_phong import phong
from methods.polygon_light import PolygonLight
from methods.run import prepare, run_method
from methods.scene_file import scene_from_dict
from polygon_quadrature import phong_integral
from test_polygon_light import polygon_scene_dict, star


def _rotation(seed):
    q = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))[0]
    return q * np.sign(np.linalg.det(q))


def convex(k, seed, radius=1.0):
    """A convex k-gon (points of an ellipse at sorted random angles) in the plane z = 0, counter-clockwise."""
    rng = np.random.default_rng(seed)
    a = np.sort(rng.uniform(0, 2 * np.pi, k))
    return np.stack([radius * np.cos(a) * (1 + 0.5 * rng.uniform()), radius * np.sin(a), np.zeros(k)], axis=1)


def placed(v2, seed, centre):
    """The z = 0 polygon ``v2`` rotated at random and moved to ``centre``."""
    return v2 @ _rotation(seed).T + centre


def mirror_case(v, x, n_tilt, toward, seed):
    """(n, r) at x: n the direction to the polygon's centroid tilted by ``n_tilt`` (radians, a random
    way), r the unit direction to the polygon point ``toward`` (the lobe's peak on the light: S is
    not tiny there)."""
    rng = np.random.default_rng(seed)
    c = v.mean(axis=0) - x
    c /= np.linalg.norm(c)
    t = np.cross(c, rng.normal(size=3))
    t /= np.linalg.norm(t)
    n = np.cos(n_tilt) * c + np.sin(n_tilt) * t
    r = toward - x
    return n, r / np.linalg.norm(r)


def S_of(v, x, n, r, e, sides="both"):
    return phong(PolygonLight(v, np.ones(3), sides), x[None], n[None], r[None], np.array([float(e)]))[0]


def _clipped(v, x, m):
    """Whether the plane through x with normal m cuts the polygon."""
    return np.ptp(np.sign((v - x) @ m)) == 2


def tilt(theta, phi):
    return np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])


# (name, vertices, n, r, exponents, the planes that cut the polygon) for x at the origin, before a
# random rigid motion of everything: a polygon whole; one that dips below the horizon; a wide one
# close to x whose far side is beyond 90 degrees from r; a wide star cut by both
CASES = [
    ("convex7", convex(7, 1) + [0.2, 0.1, 2.0], tilt(0.3, 1.0), tilt(0.1, 2.0), (2, 7), ""),
    ("star5-horizon", star(5, 1.0, 0.4, 1.0, 0.3) + [0.3, 0, 0], tilt(1.2, 0.3), tilt(0.3, 0.2), (3,), "n"),
    ("convex6-rplane", convex(6, 3, 3.0) + [0, 0, 0.5], tilt(0.05, np.pi), tilt(0.6, np.pi), (1, 2), "r"),
    ("star6-both", star(6, 3.0, 1.2, 0.5, 0.1), tilt(1.0, 0.0), tilt(0.7, np.pi), (1, 2), "nr"),
]


def _setup(i):
    name, v, n, r, exps, clips = CASES[i]
    rot, shift = _rotation(10 + i), np.array([0.5, -1.0, 0.25]) * i
    return v @ rot.T + shift, shift, rot @ n, rot @ r, exps, clips


FAST = [(i, e) for i, case in enumerate(CASES) for e in case[4]]


@pytest.mark.parametrize("case, e", FAST, ids=[f"{CASES[i][0]}-e{e}" for i, e in FAST])
def test_against_quadrature(case, e):
    v, x, n, r, _, clips = _setup(case)
    assert _clipped(v, x, n) == ("n" in clips) and _clipped(v, x, r) == ("r" in clips)
    expect = phong_integral(v, x, n, r, e, method="float64")
    assert expect > 1e-4  # a lobe near the light, not a tail
    assert S_of(v, x, n, r, e) == pytest.approx(expect, rel=1e-10)


@pytest.mark.slow
def test_the_float64_quadrature_agrees_with_mpmath():
    """The fast tests' oracle against mpmath at 20 digits on every case and the e = 1000 lobe: measured
    <= 3e-15 relative on the cases and 7e-14 at e = 1000 (against mpmath at 15 digits)."""
    inputs = [(*_setup(case)[:4], e) for case, e in FAST] + [(*_peaked(1, "convex"), 1000)]
    for v, x, n, r, e in inputs:
        mp = float(phong_integral(v, x, n, r, e, dps=20))
        assert phong_integral(v, x, n, r, e, method="float64") == pytest.approx(mp, rel=1e-12), e


def _peaked(seed, kind):
    v2 = convex(8, seed) if kind == "convex" else star(5 + seed % 2, 1.0, 0.45, 0.0, seed)
    v = placed(v2, seed, [0.1 * seed, 0.0, 2.0])
    x = np.array([0.2, -0.1, 0.0])
    rng = np.random.default_rng(seed)
    toward = v.mean(axis=0) + 0.3 * rng.uniform() * (v[1] - v.mean(axis=0))
    n, r = mirror_case(v, x, 0.25, toward, seed)
    return v, x, n, r


def test_near_the_mirror_direction_e1000_against_quadrature():
    v, x, n, r = _peaked(1, "convex")
    expect = phong_integral(v, x, n, r, 1000, method="float64")
    got = S_of(v, x, n, r, 1000)
    # the recurrences' 500 steps lose about 3 digits (the module docstring): 1e-10 holds with room
    assert got == pytest.approx(expect, rel=1e-10)


@pytest.mark.slow
def test_lobe_tail_error_is_absolute():
    # r turned 0.3 rad off the light: S is 4e-5 of the lobe's scale at e = 1000, and the error is
    # bounded by the lobe's scale (the upward recurrences' rounding is relative to c^e), not by S
    v, x, n, r = _peaked(3, "star")
    axis = np.cross(r, n) / np.linalg.norm(np.cross(r, n))
    r = np.cos(0.3) * r + np.sin(0.3) * np.cross(axis, r)
    for e in (100, 1000):
        expect = float(phong_integral(v, x, n, r, e, dps=20))
        assert abs(S_of(v, x, n, r, e) - expect) <= 1e-12 * 2 * np.pi / (e + 2)


@pytest.mark.slow
@pytest.mark.parametrize("seed, kind", [(2, "convex"), (3, "star"), (4, "star")])
def test_exponent_sweep_against_mpmath(seed, kind):
    v, x, n, r = _peaked(seed, kind)
    for e in (1, 2, 5, 10, 33, 100, 333, 1000):
        expect = float(phong_integral(v, x, n, r, e, dps=15))
        assert S_of(v, x, n, r, e) == pytest.approx(expect, rel=1e-10), e


def disc_lobe(theta, e):
    """S of a disc of angular radius theta centred on r = n: 2 pi (1 - cos^{e+2} theta)/(e + 2)."""
    return 2 * np.pi * (1 - np.cos(theta) ** (e + 2)) / (e + 2)


@pytest.mark.parametrize("e", [0, 1, 2, 7, 100, 1000])
def test_regular_polygon_on_its_axis_between_its_discs(e):
    # a regular 24-gon of circumradius R at height 1 over x, r = n = its axis: S lies between its
    # inscribed and circumscribed discs' closed forms (the integrand is positive and radial)
    k, R = 24, 0.8
    a = np.arange(k) * 2 * np.pi / k
    for seed in (0, 7):  # upright, and rotated with a shift (r = n then only to rounding: one clip)
        rot = _rotation(seed) if seed else np.eye(3)
        v = np.stack([R * np.cos(a), R * np.sin(a), np.ones(k)], axis=1) @ rot.T + seed
        x, n = np.zeros(3) @ rot.T + seed, rot[:, 2]
        got = S_of(v, x, n, n, e)
        lo, hi = disc_lobe(np.arctan(R * np.cos(np.pi / k)), e), disc_lobe(np.arctan(R), e)
        assert lo * (1 - 1e-13) < got < hi * (1 + 1e-13)
    if e == 1000:  # the lobe lies well inside: the hemisphere's value, 2 pi/(e + 2), to cos^1002 ~ 1e-99
        assert got == pytest.approx(2 * np.pi / 1002, rel=1e-12)


@pytest.mark.parametrize("e", [1, 2, 50])
def test_hemisphere_limit(e):
    # a square of half-side 1e4 at height 1 fills the hemisphere but for cos theta < 1e-4:
    # S = 2 pi/(e + 2) (1 - O(1e-4^(e+2)))
    big = 1e4
    v = np.array([[-big, -big, 1.0], [big, -big, 1.0], [big, big, 1.0], [-big, big, 1.0]])
    n = np.array([0.0, 0.0, 1.0])
    assert S_of(v, np.zeros(3), n, n, e) == pytest.approx(2 * np.pi / (e + 2), rel=1e-7)


def test_r_close_to_n_is_continuous():
    # r = n takes one clip plane; r a hair off takes two planes that nearly coincide, meeting at z
    v = placed(star(5, 1.0, 0.4, 0.0, 0.2), 3, [0.6, 0.0, 0.4])
    x = np.zeros(3)
    n = np.array([0.0, 0.0, 1.0])
    assert _clipped(v, x, n)
    for e in (0, 1, 2, 10):
        at = S_of(v, x, n, n, e)
        for delta in (1e-6, 1e-9, 1e-12, 1e-15):
            r = np.array([np.sin(delta), 0.0, np.cos(delta)])
            # |dS/dr| <= (e + 1) x the lobe's solid angle: a change O(e delta) (the clip's sliver
            # adds O(delta) at e = 0 only)
            assert S_of(v, x, n, r, e) == pytest.approx(at, rel=20 * (e + 1) * delta + 1e-13), (e, delta)


def test_e0_with_r_equal_n_is_lambert():
    v = placed(star(5, 1.0, 0.4, 0.0, 0.2), 3, [0.6, 0.0, 0.4])
    rng = np.random.default_rng(8)
    x = rng.normal(size=(50, 3)) * 0.3
    n = rng.normal(size=(50, 3)) * 0.3 + [0, 0, 1]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    light = PolygonLight(v, np.ones(3), "both")
    d, _ = lambert(light, x, n)
    s = phong(light, x, n, n, np.zeros(50))
    assert np.count_nonzero(d) > 40 and np.allclose(s, d, rtol=1e-13, atol=1e-16)


def _random_points(seed, count):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(count, 3)) * [1.5, 1.5, 0.6]
    n = rng.normal(size=(count, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    view = rng.normal(size=(count, 3))
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    view *= np.sign((view * n).sum(1))[:, None]
    r = 2 * (n * view).sum(1, keepdims=True) * n - view
    return x, n, r


def _aimed_points(seed, count, vertices):
    """Random points and normals with r aimed near a random point of the light's bounding box."""
    rng = np.random.default_rng(seed)
    x, n, _ = _random_points(seed, count)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    r = rng.uniform(lo, hi, size=(count, 3)) - x
    r = r / np.linalg.norm(r, axis=1, keepdims=True) + rng.normal(size=(count, 3)) * 0.2
    return x, n, r / np.linalg.norm(r, axis=1, keepdims=True)


@pytest.mark.parametrize("e", [0, 1, 4, 25])
def test_splitting_the_polygon_adds_up(e):
    # the 5-star cut along the chord from tip 0 through the centre to inner vertex 5: the clipped
    # pieces of the halves tile the clipped star, whatever the clip planes do (many points, both cuts)
    v = star(5, 1.0, 0.4, 0.3)  # close to the points: wide seen from many, so r.w = 0 cuts it too
    whole = PolygonLight(v, np.ones(3), "both")
    halves = [PolygonLight(v[:6], np.ones(3), "both"), PolygonLight(np.vstack([v[5:], v[:1]]), np.ones(3), "both")]
    x, n, r = _aimed_points(4, 1000, v)
    ex = np.full(len(x), float(e))
    s = phong(whole, x, n, r, ex)
    parts = phong(halves[0], x, n, r, ex) + phong(halves[1], x, n, r, ex)
    for plane in (n, r):
        cut = np.array([_clipped(v, x[i], plane[i]) for i in range(len(x))])
        assert np.count_nonzero(cut & (s > 1e-6)) > 20
    assert np.allclose(s, parts, rtol=1e-10, atol=1e-14 * 2 * np.pi / (e + 2))


def test_rigid_motion_invariance_and_energy():
    v = star(5, 1.0, 0.4, 2.0)
    x, n, r = _random_points(9, 300)
    e = np.random.default_rng(9).integers(0, 200, size=len(x)).astype(float)
    s0 = phong(PolygonLight(v, np.ones(3), "both"), x, n, r, e)
    assert np.all(s0 >= -1e-15) and np.all((e + 2) / (2 * np.pi) * s0 <= 1 + 1e-12)  # reflects no more than it gets
    assert np.count_nonzero(s0 > 1e-8) > 50
    for seed, shift in ((1, [0.0, 0.0, 0.0]), (2, [40.0, -10.0, 3.0])):
        rot = _rotation(seed)
        s = phong(PolygonLight(v @ rot.T + shift, np.ones(3), "both"), x @ rot.T + shift, n @ rot.T, r @ rot.T, e)
        assert np.allclose(s, s0, rtol=1e-9, atol=1e-15)


def test_emitting_side_and_orientation():
    v = star(5, 1.0, 0.4, 2.0)  # counter-clockwise from +z: front emits up
    x = np.array([[0.2, 0.1, 0.0], [0.2, 0.1, 4.0]])
    n = np.array([[0, 0, 1.0], [0, 0, -1.0]])
    r = np.array([[0.1, 0, 1.0], [0.1, 0, -1.0]]) / np.hypot(0.1, 1)
    e = np.array([3.0, 3.0])
    front = phong(PolygonLight(v, np.ones(3), "front"), x, n, r, e)
    back = phong(PolygonLight(v, np.ones(3), "back"), x, n, r, e)
    both = phong(PolygonLight(v, np.ones(3), "both"), x, n, r, e)
    assert front[0] == 0 and back[1] == 0 and front[1] > 0 and back[0] > 0
    assert np.array_equal(both, [back[0], front[1]]) and front[1] == pytest.approx(back[0], rel=1e-13)  # mirror images
    assert np.array_equal(phong(PolygonLight(v[::-1], np.ones(3), "back"), x, n, r, e), front)


def test_non_integer_exponents_are_refused():
    with pytest.raises(ValueError, match="integers"):
        phong(PolygonLight(star(), np.ones(3)), np.zeros((1, 3)), np.array([[0, 0, 1.0]]),
              np.array([[0, 0, 1.0]]), np.array([2.5]))


# --- the method ---------------------------------------------------------------------------------

def _scene(base, vertices=None, materials=None, size=32, sides="back"):
    d = polygon_scene_dict(base, star(5, 1.0, 0.4, 2.0) if vertices is None else vertices, sides=sides)
    d["materials"] = materials or {"floor": {"kd": [0.5, 0.4, 0.3], "ks": [0.3, 0.3, 0.3], "n": 40}}
    d["camera"]["resolution"] = [size, size]
    return scene_from_dict(d)


def test_method_is_the_polygon_reference_and_follows_the_model(base_scene_dict):
    assert registry.reference_method("polygon") == "polygon_exact"
    assert "polygon_exact" in registry.available("polygon") and "polygon_exact" not in registry.available("line")
    scene = _scene(base_scene_dict)
    prepared = prepare(scene)
    result = run_method("polygon_exact", prepared)
    assert result.reason is None
    gb = prepared.gbuffer
    d, vis = lambert(scene.light, gb.position, gb.normal)
    r = 2 * (gb.normal * gb.view).sum(1, keepdims=True) * gb.normal - gb.view
    s = phong(scene.light, gb.position, gb.normal, r, np.full(gb.count, 40.0))
    L = scene.light.radiance
    expect = np.array([0.5, 0.4, 0.3]) / np.pi * d[:, None] * L + 0.3 * 42 / (2 * np.pi) * s[:, None] * L
    img = result.images
    assert np.allclose(img["radiance"][gb.valid_mask()], expect.astype(np.float32), rtol=1e-6, atol=0)
    assert np.allclose(img["irradiance"][gb.valid_mask()], (d[:, None] * L).astype(np.float32), rtol=1e-6)
    assert np.allclose(img["visibility"][gb.valid_mask()], vis.astype(np.float32))
    lit = int(np.count_nonzero(d > 0))
    assert 0 < lit <= gb.count
    assert result.work.shading_evaluations == 2 * lit  # the floor is glossy: a diffuse and a specular sum each


def test_method_refuses_non_integer_exponents(base_scene_dict):
    scene = _scene(base_scene_dict, materials={"floor": {"kd": [0.5, 0.5, 0.5], "ks": [0.2, 0.2, 0.2], "n": 12.5}})
    assert non_integer_exponents(scene) == ["floor"]
    result = run_method("polygon_exact", prepare(scene))
    assert result.reason and "integer" in result.reason and "floor" in result.reason
    matte = _scene(base_scene_dict, materials={"floor": {"kd": [0.5, 0.5, 0.5], "n": 12.5}})
    assert non_integer_exponents(matte) == []  # an exponent without ks is never used
    spare = _scene(base_scene_dict, materials={"floor": {"kd": [0.5, 0.5, 0.5], "ks": [0.2, 0.2, 0.2], "n": 12},
                                               "spare": {"kd": [0.5, 0.5, 0.5], "ks": [0.2, 0.2, 0.2], "n": 0.5}})
    assert non_integer_exponents(spare) == []  # on no triangle


def test_second_polygon_scene_compiles_no_new_kernel(base_scene_dict):
    from test_kernel_reuse import _launched

    first = prepare(_scene(base_scene_dict, size=24))
    other = placed(star(5, 0.8, 0.3, 0.0, 1.0), 3, [0.3, 0.2, 1.7])  # another 10-gon, other sides
    second = prepare(_scene(base_scene_dict, vertices=other, size=28, sides="both",
                            materials={"floor": {"kd": [0.2, 0.5, 0.5], "ks": [0.1, 0.4, 0.2], "n": 7}}))
    assert first.gbuffer.count != second.gbuffer.count
    seen = _launched("polygon_exact", first, {})
    again = _launched("polygon_exact", second, {})
    assert seen and again <= seen
