"""The shared ``self_test`` parameter of the depth-map methods (bias | id)."""

import copy

import numpy as np
import pytest

from methods.interface import ParameterError
from methods.run import prepare, run_method
from methods.scene_file import load_scene, scene_from_dict
from methods.shadow_maps import MapFrame, fit_frame, render_depth_map
from methods.algorithms.view_interpolation import fill_holes, warp_map
from conftest import BASE_SCENE, SCENES, add_decoy

# (method, extra parameters): every method that tests points against depth maps
# (polygonal_shadow_map gets the parameter in its own rewrite)
MAP_METHODS = [("pcf", {}), ("pcss", {}), ("point_shadow_maps", {"points": 4}), ("view_interpolation", {}),
               ("view_interpolation", {"holes": "nearest"})]


def receiver_scene(base, light, occluder=False):
    """One big triangle as the receiver, so that every receiver point's own
    triangle is the whole plane (a quad's two triangles meet at equal depth
    and the bias, not the id, is what keeps them apart)."""
    d = base
    d["light"] = {"end0": light[0], "end1": light[1], "intensity": [1.0, 1.0, 1.0]}
    d["objects"] = [{"type": "triangle", "points": [[-20, -6, 0], [20, -6, 0], [0, 20, 0]], "material": "floor"}]
    if occluder:
        d["objects"].append({"type": "quad", "points": [[-0.5, -0.5, 1], [0.5, -0.5, 1], [0.5, 0.5, 1],
                                                         [-0.5, 0.5, 1]], "material": "floor", "name": "blocker"})
    return prepare(scene_from_dict(add_decoy(d)))


# low and tilted against the plane: depth changes along the maps' rows and
# columns, so filter taps and warps are exercised; incidence 64 to 86 degrees
GRAZING = ([-1.0, -3.5, 0.3], [1.0, -3.0, 0.9])


@pytest.fixture(scope="module")
def grazing():
    prepared = receiver_scene(copy.deepcopy(BASE_SCENE), GRAZING)
    gb = prepared.gbuffer
    centre = 0.5 * (prepared.scene.light.end0 + prepared.scene.light.end1)
    to_light = centre - gb.position
    incidence = np.degrees(np.arccos(to_light[:, 2] / np.linalg.norm(to_light, axis=1)))
    assert incidence.min() > 60.0 and incidence.max() > 85.0
    return prepared, run_method("exact", prepared).images


@pytest.mark.parametrize("method, extra", MAP_METHODS)
def test_id_removes_acne_that_zero_bias_shows(grazing, method, extra):
    prepared, exact = grazing
    valid = exact["valid"]
    # nothing lies between the plane and the light (the decoy is behind it):
    # exact clipping sees the whole light everywhere
    assert np.all(exact["visibility"][valid] == 1.0)
    no_bias = {"bias": 0.0, "bias_world": 0.0}  # neither the cells' term nor the constant
    with_id = run_method(method, prepared, {**extra, "self_test": "id", **no_bias}).images["visibility"][valid]
    # the only record in front of a receiver point is its own triangle's,
    # which id skips: exactly lit, no tolerance needed
    assert np.all(with_id == 1.0), (with_id < 1).sum()
    by_depth = run_method(method, prepared, {**extra, "self_test": "bias", **no_bias}).images["visibility"][valid]
    # without a bias about half the points of a cell lie behind the depth
    # sampled at its centre, in every map (and tap): a quarter is a safe floor
    # (measured 82-100% of the 4096 points)
    assert np.mean(by_depth < 1.0) > 0.25, np.mean(by_depth < 1.0)


@pytest.mark.parametrize("method, extra", MAP_METHODS)
def test_id_and_bias_agree_when_nothing_shadows_itself(base_scene_dict, method, extra):
    # a blocker 1 above the receiver, the light 2 above: with the default bias
    # neither surface shadows itself, so skipping a point's own triangle
    # changes no comparison and the images are identical
    prepared = receiver_scene(base_scene_dict, ([-1.5, -1.0, 2.0], [1.5, 0.5, 2.5]), occluder=True)
    by_bias = run_method(method, prepared, {**extra, "self_test": "bias"})
    by_id = run_method(method, prepared, {**extra, "self_test": "id"})
    valid = by_bias.images["valid"]
    assert np.mean(by_bias.images["visibility"][valid] < 1.0) > 0.1  # the blocker does cast a shadow
    assert np.array_equal(by_id.images["visibility"], by_bias.images["visibility"])
    assert np.array_equal(by_id.images["radiance"], by_bias.images["radiance"])


@pytest.fixture(scope="module")
def fig15_prepared():
    return prepare(load_scene(SCENES / "fig15.toml").with_resolution(48, 48))


@pytest.mark.parametrize("method", ["pcf", "point_shadow_maps", "view_interpolation"])
def test_unknown_self_test_is_refused(method, fig15_prepared):
    with pytest.raises(ParameterError, match=rf"method '{method}', parameter 'self_test'.*'triangle'"):
        run_method(method, fig15_prepared, {"self_test": "triangle"})


@pytest.mark.parametrize("method, extra", [("pcf", {}), ("point_shadow_maps", {"points": 3}),
                                           ("view_interpolation", {"views": 2})])
def test_id_doubles_the_stored_bytes(fig15_prepared, method, extra):
    params = {**extra, "resolution": 64}
    by_bias = run_method(method, fig15_prepared, {**params, "self_test": "bias"}).stages
    by_id = run_method(method, fig15_prepared, {**params, "self_test": "id"}).stages
    render = {"rendering", "shading"}  # the render stages keep no map
    build_b = [s for s in by_bias if s.name not in render]
    build_i = [s for s in by_id if s.name not in render]
    assert [s.name for s in build_b] == [s.name for s in build_i] and build_b
    # view interpolation (midpoint rule): the two end maps and K + 2 = 4 maps morphed from them
    maps = {"pcf": 1, "point_shadow_maps": 3, "view_interpolation": 6}[method]
    assert sum(s.bytes for s in build_b) == maps * 64 * 64 * 4  # float32 depth only
    for b, i in zip(build_b, build_i):
        assert i.bytes == 2 * b.bytes  # + an int32 triangle id per cell
        assert b.detail["bytes_per_cell"] == 4 and i.detail["bytes_per_cell"] == 8


def test_warped_ids_follow_the_warped_depths(fig15_prepared):
    prepared = fig15_prepared
    frame = fit_frame(prepared.scene.light, prepared.gbuffer.position, 128)
    depth0, ids0 = render_depth_map(prepared.caster, frame, 0.0, with_ids=True)
    assert ids0.dtype == np.int32
    assert np.array_equal(depth0, render_depth_map(prepared.caster, frame, 0.0))
    assert np.array_equal(np.isfinite(depth0), ids0 >= 0)
    for s in (0.25, 0.5, 0.75):
        plain, plain_covered, none = warp_map(frame, depth0, 0.0, s, 0.05)
        depth, covered, ids = warp_map(frame, depth0, 0.0, s, 0.05, ids0)
        assert none is None
        # carrying ids changes no depth (sort-and-keep-first == np.minimum.at)
        assert np.array_equal(depth, plain) and np.array_equal(covered, plain_covered)
        assert np.array_equal(np.isfinite(depth), ids >= 0)
        # against a map rendered at s: the same triangle in nearly every cell
        # both see (measured 99.5%; misses are at triangle boundaries, where
        # the warped boundary lands up to a cell off)
        direct_depth, direct_ids = render_depth_map(prepared.caster, frame, s, with_ids=True)
        both = np.isfinite(depth) & np.isfinite(direct_depth)
        assert both.sum() > 0.3 * both.size
        assert np.mean(ids[both] == direct_ids[both]) > 0.98
        # hole filling takes the id with the depth it copies
        filled, filled_ids = fill_holes(depth, covered, ids)
        assert np.array_equal(filled, fill_holes(depth, covered)[0])
        assert np.array_equal(np.isfinite(filled), filled_ids >= 0)


def test_a_span_between_two_triangles_takes_the_nearer_warped_centres_id():
    # one row, texels 2 and 3 of one surface (depths within `connect`) but of
    # triangles 5 and 7, the rest background; warped to s = -3, texel 2
    # (z 1.5) moves 3/1.5 = 2 cells to centre 4.5, texel 3 (z 0.9) moves
    # 3.33 cells to centre 6.83: the span covers cells 4, 5 and 6
    frame = MapFrame(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), 1.0,
                     (0.0, 8.0), (0.0, 8.0), 8)
    depth = np.full((8, 8), np.inf, dtype=np.float32)
    ids = np.full((8, 8), -1, dtype=np.int32)
    depth[0, 2:4] = 1.5, 0.9
    ids[0, 2:4] = 5, 7
    warped, covered, warped_ids = warp_map(frame, depth, 0.0, -3.0, 0.7, ids)
    assert np.array_equal(np.isfinite(warped[0]), [False] * 4 + [True] * 3 + [False])
    # cell 5 (centre 5.5) is 1.0 from texel 2's warped centre and 1.33 from
    # texel 3's: texel 2's triangle, although texel 3 is the nearer depth;
    # cell 6 holds texel 3 itself (its own depth beats the span's)
    assert list(warped_ids[0, 4:7]) == [5, 5, 7]
    assert warped[0, 6] == np.float32(0.9)
    assert np.all(warped_ids[1:] == -1) and not covered[0, 2:4].any()
