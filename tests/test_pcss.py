"""Percentage-closer soft shadows adapted to a line light (methods/algorithms/pcss.py)."""

import copy
import tomllib

import numpy as np
import pytest

from methods.algorithms.pcss import stratified
from methods.interface import Context, ParameterError, StageRecorder
from methods.run import build_method, prepare, run_method
from methods.scene_file import load_scene, scene_from_dict
from methods.shading import horizon_interval
from methods.shadow_maps import fit_frame
from methods.visibility import shadow_ray_visibility
from conftest import SCENES, add_decoy


LIGHT_HEIGHT = 2.0  # the knife scene's light: z = 2, x in [-1, 1]


def knife_scene(height: float, size: int = 96):
    """The stress scene's half-plane (x <= 0) moved to height ``height``
    between the floor and the light: exact clipping's visibility is linear
    across the penumbra, ``w = l h / (H - h)`` wide on the floor."""
    with open(SCENES / "stress" / "knife_perpendicular.toml", "rb") as f:
        d = tomllib.load(f)
    d["camera"]["resolution"] = [size, size]
    blocker = d["objects"][1]
    blocker["points"] = [[x, y, height] for x, y, _ in blocker["points"]]
    prepared = prepare(scene_from_dict(d, "knife_perpendicular.toml"))
    return prepared, run_method("exact", prepared).images


@pytest.fixture(scope="module")
def knife():
    return knife_scene(1.0)


def _per_point(prepared, images):
    return images["visibility"].reshape(-1)[prepared.gbuffer.pixel].astype(np.float64)


def _knife_tolerance(prepared, resolution, search_samples, filter_samples, height=1.0):
    """Per floor point, the visibility error PCSS may make on the knife edge
    at ``height``, from the geometry alone (no code of the method).

    In a point's row (the plane of the point and the light's line) a point
    at height h on a ray from the light (depth 0, height H) to the floor
    point (depth d) sits at depth ``d (H - h) / H``: the blocker's depth
    ``d_b``. The light's projection through the point onto the blocker then
    spans ``W = l (1/d_b - 1/d) = l h / ((H - h) d)`` in tangent, times the
    map's columns per tangent in cells, and the share of it the blocker
    covers is exact clipping's occluded share. PCSS differs from that by:

    - the edge's snapping to a cell boundary: half a cell of W;
    - the taps' count: the filter's stratified taps place the edge within
      one stratum (1/filter_samples); where the search's taps all miss the
      blocker (the point is lit), the blocker covers less than one search
      stratum (1/search_samples): the larger of the two;
    - the depth the map stores for the blocker, on the plane through the
      centre of the point's map row instead of the point's own:
      ``d_row (H - h) / H`` with d_row the floor's depth along that row
      centre's ray, which makes the filter ``W'`` wide; its ends move by at
      most ``|W' - W|``, a share ``|W' - W| / W`` of it.

    Returns ``(tolerance, W in cells, floor points inside the map)``."""
    gb = prepared.gbuffer
    frame = fit_frame(prepared.scene.light, gb.position, resolution)
    col, row, depth = frame.project(gb.position, 0.5)
    inside = frame.in_range(col, row, depth)
    floor = inside & (np.abs(gb.position[:, 2]) < 1e-9)
    cells_per_tangent = resolution / (frame.x_range[1] - frame.x_range[0])
    length, share = frame.length, (LIGHT_HEIGHT - height) / LIGHT_HEIGHT
    with np.errstate(divide="ignore", invalid="ignore"):
        width = length * (1.0 / (share * depth) - 1.0 / depth) * cells_per_tangent
        k = np.clip(np.floor(np.where(inside, row, 0)).astype(np.int64), 0, resolution - 1)
        ray = frame.cell_directions(k * resolution)  # the centre of column 0 of the point's row
        centre = frame.light_position(0.5)
        d_row = -centre[2] / ray[:, 2] * (ray @ frame.w)  # the floor's depth along it
        widened = length * (1.0 / (share * d_row) - 1.0 / depth) * cells_per_tangent
        tol = max(1.0 / search_samples, 1.0 / filter_samples) + 0.5 / width + np.abs(widened - width) / width
    return tol, width, floor


@pytest.mark.parametrize("resolution, search_samples, filter_samples", [(256, 16, 32), (128, 16, 32),
                                                                          (512, 8, 64)])
def test_knife_edge_penumbra_matches_exact_clipping(knife, resolution, search_samples, filter_samples):
    """On the knife edge PCSS's penumbra is exact clipping's, per point,
    within the tolerance above: on a linear ramp W cells wide a visibility
    error e is a shift of e W cells, so every point of the penumbra (its
    edges included, hence its position and its width) lies within half a
    cell + W / taps (+ the row's depth step) of exact clipping's."""
    prepared, exact = knife
    params = {"resolution": resolution, "search_samples": search_samples, "filter_samples": filter_samples}
    r = run_method("pcss", prepared, params)
    tol, width, floor = _knife_tolerance(prepared, resolution, search_samples, filter_samples)
    v, ve = _per_point(prepared, r.images), _per_point(prepared, exact)
    penumbra = floor & (ve > 0.0) & (ve < 1.0)
    assert penumbra.sum() > 2000  # the visible floor is the lit half of the penumbra, x in [0, 1]
    err = np.abs(v - ve)
    assert np.all(err[floor] <= tol[floor]), (err / tol)[floor].max()


@pytest.mark.parametrize("height", [0.5, 1.0, 1.25])
def test_penumbra_widens_with_the_gap_to_the_blocker(height):
    """w = l (d_r - d_b) / d_b: the knife at height h gives a floor penumbra
    ``2 h / (2 - h)`` wide (0.67, 2, 3.3): PCSS follows it, per point within
    the knife's tolerance, and its mean filter width over the points that
    found a blocker is the predicted W of those points."""
    prepared, exact = knife_scene(height)
    r = run_method("pcss", prepared)
    tol, width, floor = _knife_tolerance(prepared, 256, 16, 32, height)
    v, ve = _per_point(prepared, r.images), _per_point(prepared, exact)
    assert np.all(np.abs(v - ve)[floor] <= tol[floor])
    # the points that find a blocker are those whose exact visibility is below 1, less some whose blocker
    # covers under one search stratum (1/16): compare with the points below 15/16 (measured within 1.5%)
    found = floor & (ve < 15 / 16)
    assert r.info["mean_filter_cells"] == pytest.approx(width[found].mean(), rel=0.05)


def test_fully_lit_scene_is_exactly_the_unshadowed_shading(base_scene_dict):
    # a decoy above the light: the scene has a possible occluder (the method runs in full), nothing shadows
    prepared = prepare(scene_from_dict(add_decoy(base_scene_dict)))
    assert prepared.any_occluder
    r = run_method("pcss", prepared)
    exact = run_method("exact", prepared).images
    assert [s.name for s in r.stages] == ["shadow map", "rendering", "shading"]
    assert r.info["blocker_points"] == 0 and r.info["filter_taps"] == 0
    gb = prepared.gbuffer
    lo, hi = horizon_interval(prepared.scene, gb.position, gb.normal)
    assert np.array_equal(_per_point(prepared, r.images), (hi - lo).astype(np.float32).astype(np.float64))
    for key in ("visibility", "irradiance", "radiance"):
        assert np.array_equal(r.images[key], exact[key]), key


def test_under_a_blocker_wider_than_the_penumbra_is_fully_dark(base_scene_dict):
    """A plate 4 wide (x in [-2, 2]) at z = 1 under the light (x in [-1, 1],
    z = 2): a floor point x sees the light through the plate's plane over
    x/2 +- 1/2, inside the plate for |x| <= 3; across the light the shadow
    edge is hard (the plate's rows end at y = +-1 on the floor). Every
    floor point at least 0.2 (about four map cells) inside that umbra is
    exactly 0: every search and filter tap reads the plate."""
    d = add_decoy(base_scene_dict)
    d["objects"].append({"type": "quad", "points": [[-2, -0.5, 1], [2, -0.5, 1], [2, 0.5, 1], [-2, 0.5, 1]],
                         "material": "floor", "name": "plate"})
    prepared = prepare(scene_from_dict(d).with_resolution(96, 96))
    r = run_method("pcss", prepared)
    gb = prepared.gbuffer
    p = gb.position
    umbra = (np.abs(p[:, 2]) < 1e-9) & (np.abs(p[:, 0]) < 2.8) & (np.abs(p[:, 1]) < 0.8)
    assert umbra.sum() > 100
    assert r.info["texel_size"] < 0.2 / 3  # the margin is more than three cells
    assert np.all(_per_point(prepared, r.images)[umbra] == 0.0)
    # exact clipping agrees, to its rounding (a few 1e-16 where the clipped intervals meet)
    assert np.all(_per_point(prepared, run_method("exact", prepared).images)[umbra] < 1e-12)


def test_parameters_are_validated(knife):
    prepared, _ = knife
    with pytest.raises(ParameterError, match=r"method 'pcss', parameter 'search_samples': must be >= 1"):
        run_method("pcss", prepared, {"search_samples": 0})
    with pytest.raises(ParameterError, match=r"method 'pcss', parameter 'filter_samples': must be <= 4096"):
        run_method("pcss", prepared, {"filter_samples": 5000})
    with pytest.raises(ParameterError, match=r"parameter 'filter_samples': cannot read 'many' as int"):
        run_method("pcss", prepared, {"filter_samples": "many"})
    with pytest.raises(ParameterError, match=r"parameter 'resolution': must be >= 8"):
        run_method("pcss", prepared, {"resolution": 4})
    with pytest.raises(ParameterError, match=r"parameter 'seed': must be >= 0"):
        run_method("pcss", prepared, {"seed": -1})
    with pytest.raises(ParameterError, match=r"parameter 'receiver_plane': cannot read 'maybe' as bool"):
        run_method("pcss", prepared, {"receiver_plane": "maybe"})
    with pytest.raises(ParameterError, match=r"parameter 'self_test'.*'triangle'"):
        run_method("pcss", prepared, {"self_test": "triangle"})
    with pytest.raises(ParameterError, match=r"method 'pcss': unknown parameter\(s\) \['filter'\]"):
        run_method("pcss", prepared, {"filter": 9})


def test_same_seed_same_image_other_seed_other_taps(knife):
    prepared, exact = knife
    a = run_method("pcss", prepared, {"seed": 3}).images
    b = run_method("pcss", prepared, {"seed": 3}).images
    c = run_method("pcss", prepared, {"seed": 4}).images
    for key in ("visibility", "radiance", "irradiance"):
        assert np.array_equal(a[key], b[key])
    valid = exact["valid"]
    assert not np.array_equal(a["visibility"], c["visibility"])  # the taps moved
    # both seeds are within the same tolerance of exact clipping
    tol, _, floor = _knife_tolerance(prepared, 256, 16, 32)
    for img in (a, c):
        assert np.all(np.abs(_per_point(prepared, img) - _per_point(prepared, exact))[floor] <= tol[floor])
    assert np.isfinite(c["radiance"][valid]).all()


def test_stratified_taps_one_per_stratum():
    for n in (1, 7, 32):
        for stream in (0, 1):
            t = stratified(n, 5, stream)
            assert np.array_equal(np.floor(t * n), np.arange(n))  # one tap in each stratum, in order
    assert not np.array_equal(stratified(16, 5, 0), stratified(16, 5, 1))  # search and filter apart
    assert not np.array_equal(stratified(16, 5, 0), stratified(16, 6, 0))  # the seed moves them


def test_work_counts_follow_the_points_and_taps(knife):
    prepared, _ = knife
    r = run_method("pcss", prepared, {"search_samples": 5, "filter_samples": 11})
    info = r.info
    assert info["search_taps"] == 5 * info["search_points"]
    assert info["filter_taps"] == 11 * info["blocker_points"]
    assert 0 < info["blocker_points"] <= info["search_points"] <= prepared.gbuffer.count
    rendering = [s for s in r.stages if s.name == "rendering"][0]
    assert rendering.detail["filter_taps"] == info["filter_taps"]
    build = [s for s in r.stages if s.name == "shadow map"][0]
    assert build.bytes == 256 * 256 * 4 + 256 * 4  # float32 depth per cell, the nearest depth per row
    by_id = run_method("pcss", prepared, {"self_test": "id"}).stages[0]
    assert by_id.bytes == 256 * 256 * 8 + 256 * 4 and by_id.detail["bytes_per_cell"] == 8


def test_points_outside_the_map_get_a_shadow_ray_from_the_centre():
    prepared = prepare(load_scene(SCENES / "extra" / "far_floor.toml").with_resolution(64, 64))
    r = run_method("pcss", prepared, {"resolution": 128})
    gb = prepared.gbuffer
    frame = fit_frame(prepared.scene.light, gb.position, 128)
    col, row, depth = frame.project(gb.position, 0.5)
    outside = np.nonzero(~frame.in_range(col, row, depth))[0]
    assert outside.size > 50 and r.info["fallback_points"] == outside.size
    sub = Context(prepared.scene, gb.subset(outside), prepared.caster, StageRecorder())
    ray = shadow_ray_visibility(sub, np.array([0.5]))[:, 0]
    lo, hi = horizon_interval(prepared.scene, gb.position[outside], gb.normal[outside])
    v = _per_point(prepared, r.images)[outside]
    assert np.allclose(v, ray * (hi - lo), atol=1e-7)


def test_overlapping_blockers_at_different_depths_is_the_known_failure():
    """Stability case 17: each blocker alone, PCSS is within 0.02 of exact
    clipping (one blocker depth per row); together, where a row holds both,
    the one average depth is wrong for both and the error is several times
    larger (measured 0.002 and 0.012 alone, 0.136 together), while point
    shadow maps (one depth test per light point, no average) stay close."""
    with open(SCENES / "stress" / "crossed_depths.toml", "rb") as f:
        whole = tomllib.load(f)
    errors = {}
    for keep in ("both", "high bar across the light", "low plate along the light"):
        d = copy.deepcopy(whole)
        d["objects"] = [o for o in d["objects"] if keep == "both" or o["name"] in ("floor", keep)]
        prepared = prepare(scene_from_dict(d, "crossed_depths.toml"))
        exact = run_method("exact", prepared).images
        errors[keep] = {}
        for method, params in (("pcss", {}), ("point_shadow_maps", {"points": 16})):
            vis = run_method(method, prepared, params).images["visibility"]
            errors[keep][method] = float(np.abs(vis - exact["visibility"])[exact["valid"]].mean())
    alone = max(errors["high bar across the light"]["pcss"], errors["low plate along the light"]["pcss"])
    assert alone < 0.02, errors
    assert errors["both"]["pcss"] > 0.05 and errors["both"]["pcss"] > 5 * alone, errors
    assert errors["both"]["point_shadow_maps"] < 0.02, errors


def test_nothing_shadows_itself_at_grazing_light_without_acne(base_scene_dict):
    # light low over the open plane (incidence up to ~85 degrees): the slope-scaled bias keeps the
    # search from finding the plane itself, so every point is lit (as for pcf and view interpolation)
    d = base_scene_dict
    d["light"] = {"end0": [-1.0, -3.5, 0.35], "end1": [1.0, -3.5, 0.35], "intensity": [1.0, 1.0, 1.0]}
    prepared = prepare(scene_from_dict(add_decoy(d)))
    r = run_method("pcss", prepared)
    v = r.images["visibility"][r.images["valid"]]
    assert np.all(v == 1.0), (v < 1).mean()
    assert r.info["blocker_points"] == 0


def test_one_build_serves_every_render_parameter(knife):
    """The taps' counts and seed, the comparison and the bias are render parameters:
    one build serves them all (the sweep's reuse); resolution rebuilds."""
    prepared, _ = knife
    method, render, records, reason = build_method("pcss", prepared, {"resolution": 64})
    assert reason is None and [s.name for s in records] == ["shadow map"]
    assert set(render) == {"search_samples", "filter_samples", "seed", "receiver_plane", "bias_rule", "bias",
                           "bias_world"}
    assert method.frame.resolution == 64 and method.map.shape == (64, 64)
    assert method.row_nearest.shape == (64,) and method.row_nearest.dtype == np.float32


def _one_triangle_receiver(light, occluder):
    """One big triangle as the receiver (a point's own triangle is the whole
    plane, so ``self_test = id`` leaves it nothing of its own to hit), a
    decoy above the light, and optionally a plate 1 above the receiver."""
    d = {"camera": {"eye": [0.0, -4.0, 3.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0], "fov": 40.0,
                    "resolution": [64, 64]},
         "light": {"end0": light[0], "end1": light[1], "intensity": [1.0, 1.0, 1.0]},
         "materials": {"floor": {"kd": [0.6, 0.6, 0.6]}},
         "objects": [{"type": "triangle", "points": [[-20, -6, 0], [20, -6, 0], [0, 20, 0]], "material": "floor"}]}
    if occluder:
        d["objects"].append({"type": "quad", "points": [[-0.5, -0.5, 1], [0.5, -0.5, 1], [0.5, 0.5, 1],
                                                         [-0.5, 0.5, 1]], "material": "floor", "name": "blocker"})
    return prepare(scene_from_dict(add_decoy(d)))


def test_receiver_plane_keeps_a_wide_filter_off_a_tilted_receiver():
    """The slope-scaled bias is sized for one cell and PCSS's filter spans
    the penumbra (tens of cells). Under a light tilted against the receiver
    the receiver's depth changes along the map's rows, so comparing every
    tap with the point's own depth (``receiver_plane = false``, Fernando's
    original) finds the receiver's own cells a penumbra away nearer than
    the point by more than the bias, and the receiver shadows itself. The
    default compares the tangent plane's depth at each tap (as pcf does),
    which removes that, as does ``self_test = id`` on this one-triangle
    receiver (measured RMSE 0.113 against 0.016 for both). With the light
    parallel to the receiver the rows hold it at one depth and both
    comparisons give the same image, bit for bit."""
    tilted = _one_triangle_receiver(([-1.5, -1.0, 2.0], [1.5, 0.5, 2.5]), occluder=True)
    exact = run_method("exact", tilted).images
    valid = exact["valid"]
    runs = {"original": {"receiver_plane": False}, "plane": {}, "id": {"receiver_plane": False, "self_test": "id"}}
    err = {k: float(np.sqrt(np.mean((run_method("pcss", tilted, prm).images["visibility"]
                                     - exact["visibility"])[valid] ** 2))) for k, prm in runs.items()}
    assert err["original"] > 3 * err["plane"] and err["original"] > 3 * err["id"], err
    # the receiver alone under a low tilted light (incidence 64-86 degrees): the plane comparison leaves
    # every point lit, the original shadows many
    grazing = _one_triangle_receiver(([-1.0, -3.5, 0.3], [1.0, -3.0, 0.9]), occluder=False)
    g_valid = run_method("exact", grazing).images["valid"]
    assert np.all(run_method("pcss", grazing).images["visibility"][g_valid] == 1.0)
    original = run_method("pcss", grazing, {"receiver_plane": False}).images["visibility"][g_valid]
    assert np.mean(original < 1.0) > 0.1, np.mean(original < 1.0)
    parallel = _one_triangle_receiver(([-1.5, -1.0, 2.0], [1.5, 0.5, 2.0]), occluder=True)
    by_plane = run_method("pcss", parallel).images
    by_depth = run_method("pcss", parallel, {"receiver_plane": False}).images
    assert np.mean(by_plane["visibility"][by_plane["valid"]] < 1.0) > 0.1  # the plate does cast a shadow
    assert np.array_equal(by_plane["visibility"], by_depth["visibility"])
    assert np.array_equal(by_plane["radiance"], by_depth["radiance"])
