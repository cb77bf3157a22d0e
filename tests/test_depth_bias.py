"""The map methods' shared depth bias (``methods.shadow_maps.DepthBias``):
the per-direction rule against the depth change of a tilted plane across a
map cell computed apart (ray-plane intersections in float64), its cap at
grazing incidence, the constant, and one definition in every map method."""

import numpy as np
import pytest

from conftest import SCENES
from methods.registry import available, get_method
from methods.run import prepare, run_method
from methods.scene_file import load_scene
from methods.shadow_maps import (BIAS, BIAS_PARAMS, BIAS_RULE, BIAS_WORLD, MAX_BIAS_SLOPE, DepthBias, MapFrame,
                                 depth_bias, larger_end_bias, slope_scaled_bias)

# a frame looking down -z from E(0) = origin, columns along x (the light's axis), rows along y;
# tangent cells of 0.01 x 0.02 (x in [-1, 1], y in [-2, 2], 200 cells a side)
FRAME = MapFrame(np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, -1.0]),
                 1.0, (-1.0, 1.0), (-2.0, 2.0), 200)
CELL = (0.01, 0.02)


def plane_depth(n, p, x, y):
    """Planar depth z (along w) where the ray E + z (x u + y e + w) meets the plane through p with normal n."""
    d = x[..., None] * FRAME.u + y[..., None] * FRAME.e + FRAME.w
    return (p @ n) / (d @ n)


def tilted_points(angle_deg: float, axis: np.ndarray, rng, count: int = 200, incidence_deg: float = 75.0):
    """Points of a plane whose normal is w's opposite tilted by ``angle_deg`` towards ``axis``, seen
    within 35 degrees of the maps' axis (a depth of 1..5 on the axis), those whose incidence (normal
    against the ray) is at most ``incidence_deg``."""
    a = np.radians(angle_deg)
    n = -np.cos(a) * FRAME.w + np.sin(a) * axis
    x, y = rng.uniform(-0.5, 0.5, count), rng.uniform(-0.5, 0.5, count)
    ray = x[:, None] * FRAME.u + y[:, None] * FRAME.e + FRAME.w
    keep = np.abs(ray @ n) / np.linalg.norm(ray, axis=1) >= np.cos(np.radians(incidence_deg))
    x, y, ray = x[keep], y[keep], ray[keep]
    centre = np.array([0.0, 0.0, -rng.uniform(1.0, 5.0)])
    z = (centre @ n) / (ray @ n)
    return z[:, None] * ray, np.broadcast_to(n, (len(z), 3)).copy(), x, y, z


@pytest.mark.parametrize("axis", [np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0]),
                                  np.array([0.6, -0.8, 0.0])], ids=["columns", "rows", "both"])
@pytest.mark.parametrize("angle", [0.0, 20.0, 45.0, 60.0, 70.0])
def test_per_direction_bias_bounds_the_depth_change_within_a_cell(axis, angle):
    """With one cell (``bias = 1``) and no constant, the per-direction bias
    is twice the largest depth change between a point and the plane half a
    cell away in each axis (where its cell centre's sample can sit): first
    order that change is half the sum of the two axes' one-cell changes;
    the plane's depth is not linear in x, measured 1.92-2.00 up to 70
    degrees of tilt and 75 of incidence (slopes below the cap), asserted in
    [1.8, 2.05]: the default 1.5 cells covers it three times. A plane that
    faces the eye gets none."""
    rng = np.random.default_rng(7)
    p, n, x, y, z = tilted_points(angle, axis, rng)
    assert len(z) > 50
    got = depth_bias(FRAME, p, n, 0.0, z, DepthBias("per_direction", 1.0, 0.0))
    change = np.zeros(len(p))
    for sx in (-0.5, 0.5):
        for sy in (-0.5, 0.5):
            change = np.maximum(change, np.abs(plane_depth(n[0], p[0], x + sx * CELL[0], y + sy * CELL[1]) - z))
    if angle == 0.0:
        assert np.all(got <= 1e-12 * z)  # normal along w: the slopes are zero up to rounding
        return
    ratio = got / change
    assert np.all(ratio >= 1.8) and np.all(ratio <= 2.05), (ratio.min(), ratio.max())
    # the factor scales it, the constant adds to it
    assert np.allclose(depth_bias(FRAME, p, n, 0.0, z, DepthBias("per_direction", 1.5, 0.25)), 1.5 * got + 0.25,
                       rtol=1e-12)


def test_grazing_planes_are_capped_and_finite():
    """A plane through the eye (n.q = 0): each slope term is capped at
    ``MAX_BIAS_SLOPE``, the bias is finite, ``MAX_BIAS_SLOPE`` times the
    cells' widths along the axes the normal leans on."""
    p = np.array([[0.2, 0.1, -2.0], [0.0, 0.3, -3.0]])
    n = np.array([np.cross(p[0], [0.0, 1.0, 0.0]), np.cross(p[1], [1.0, 0.0, 0.0])])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.allclose(np.einsum("ij,ij->i", n, p), 0.0, atol=1e-15)
    z = -p[:, 2]
    got = depth_bias(FRAME, p, n, 0.0, z, DepthBias("per_direction", 1.0, 0.0))
    along = z * z / np.linalg.norm(p, axis=1)
    slope_u = np.minimum(np.abs(n @ FRAME.u) * 1e300, MAX_BIAS_SLOPE)
    slope_e = np.minimum(np.abs(n @ FRAME.e) * 1e300, MAX_BIAS_SLOPE)
    want = along * (CELL[0] * slope_u + CELL[1] * slope_e)
    assert np.all(np.isfinite(got)) and np.allclose(got, want, rtol=1e-12)


def test_the_slope_rule_is_the_rule_before_and_a_number_means_it():
    """``bias_rule = slope`` with no constant is the rule before, ``bias x
    the larger cell side x depth x (1 + min(tan theta, 20))``; a bare number
    given to the kernels is that rule."""
    rng = np.random.default_rng(3)
    p, n, _, _, z = tilted_points(50.0, np.array([0.6, -0.8, 0.0]), rng, 20)
    cos_t = np.abs(np.einsum("ij,ij->i", n, p)) / np.linalg.norm(p, axis=1)
    want = 1.5 * max(CELL) * z * (1.0 + np.minimum(np.tan(np.arccos(cos_t)), 20.0))
    assert np.allclose(depth_bias(FRAME, p, n, 0.0, z, DepthBias("slope", 1.5, 0.0)), want, rtol=1e-10)
    assert np.array_equal(depth_bias(FRAME, p, n, 0.0, z, 1.5), slope_scaled_bias(FRAME, p, n, 0.0, z, 1.5))
    assert np.allclose(depth_bias(FRAME, p, n, 0.0, z, DepthBias("slope", 1.5, 0.1)), want + 0.1, rtol=1e-10)


@pytest.mark.parametrize("rule", ["slope", "per_direction"])
def test_the_larger_end_bias_is_the_larger_of_the_two_ends_bit_for_bit(rule):
    """The polygonal shadow map's one-kernel margin is ``max`` of the two ends' biases, exactly (the same
    float64 operations in one kernel instead of two), and each end is the larger somewhere (E(0) and E(1)
    see the two tilted planes at different slopes)."""
    rng = np.random.default_rng(7)
    planes = [tilted_points(55.0, np.array([sign, 0.0, 0.0]), rng, 300) for sign in (1.0, -1.0)]
    p, n, z = (np.concatenate([plane[k] for plane in planes]) for k in (0, 1, 4))
    bias = DepthBias(rule, 2.0, 0.01)
    b0, b1 = depth_bias(FRAME, p, n, 0.0, z, bias), depth_bias(FRAME, p, n, 1.0, z, bias)
    assert np.array_equal(larger_end_bias(FRAME, p, n, z, bias), np.maximum(b0, b1))
    assert (b0 > b1).any() and (b1 > b0).any()
    assert larger_end_bias(FRAME, p[:0], n[:0], z[:0], bias).shape == (0,)


def test_the_constant_is_a_fraction_of_the_scene_scale():
    scene = load_scene(SCENES / "fig15.toml")
    b = DepthBias.of(scene, "per_direction", 1.5, 1e-3)
    assert b == DepthBias("per_direction", 1.5, 1e-3 * scene.scale)
    assert DepthBias.of(scene.transformed(1e3), "per_direction", 1.5, 1e-3).world == pytest.approx(1e3 * b.world,
                                                                                                   rel=1e-12)
    with pytest.raises(ValueError, match="not one of"):
        DepthBias("tangent", 1.0, 0.0)


MAP_METHODS = sorted(m for m in available() if "self_test" in get_method(m).param_map())


def test_every_map_method_shares_the_one_bias_definition():
    """Every method with a depth-map self-test takes the same three bias
    parameters (the same objects, one default for all)."""
    assert set(MAP_METHODS) >= {"pcf", "pcss", "point_shadow_maps", "view_interpolation",
                                "multilayer_view_interpolation", "polygonal_shadow_map"}
    for m in MAP_METHODS:
        params = {p.name: p for p in get_method(m).params}
        assert all(params[p.name] is p for p in BIAS_PARAMS), m
        assert all(p.kind == "render" for p in BIAS_PARAMS)
    assert BIAS_PARAMS == (BIAS_RULE, BIAS, BIAS_WORLD)


@pytest.fixture(scope="module")
def fig15():
    return prepare(load_scene(SCENES / "fig15.toml").with_resolution(24, 24))


@pytest.mark.parametrize("method", MAP_METHODS)
def test_every_map_method_renders_with_the_bias_it_is_given(method, fig15):
    """A constant of the scene's whole diagonal puts every record within the
    bias of every point, so every map test passes (all lit where no point
    falls back to shadow rays); the defaults shadow some points; both rules
    run, and the result records them."""
    exact = run_method("exact", fig15).images
    valid = exact["valid"]
    assert np.mean(exact["visibility"][valid] < 1.0) > 0.1
    params = {"points": 4} if method == "point_shadow_maps" else {}
    lit = run_method(method, fig15, {**params, "bias_world": 1.0})
    assert lit.info.get("fallback_points", 0) == 0
    assert np.all(lit.images["visibility"][valid] == 1.0)
    for rule in BIAS_RULE.choices:
        r = run_method(method, fig15, {**params, "bias_rule": rule})
        assert r.params["bias_rule"] == rule and r.params["bias_world"] == BIAS_WORLD.default
        assert np.mean(r.images["visibility"][valid] < 1.0) > 0.05, rule
