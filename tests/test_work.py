"""Machine-independent work counts (``methods.work``): closed forms where
the count has one, independent recomputations where it does not, and the
counter's own rules."""

import numpy as np
import pytest

from methods.registry import available
from methods.run import prepare, run_method
from methods.scene_file import load_scene
from methods.work import COUNTS, Work, count, counting, describe
from conftest import SCENES


@pytest.fixture(scope="module")
def fig15():
    return prepare(load_scene(SCENES / "fig15.toml").with_resolution(32, 32))


@pytest.fixture(scope="module")
def far_floor():
    """A quarter of its points lie outside a map: the fallbacks are exercised."""
    return prepare(load_scene(SCENES / "extra" / "far_floor.toml").with_resolution(32, 32))


def _stage(result, name):
    return next(s for s in result.stages if s.name == name)


def _stage_sum(result) -> Work:
    total = Work()
    for s in result.stages:
        total = total.plus(s.work)
    return total


# ------------------------------------------------------------------ the counter


def test_counters_nest_and_none_means_not_counted():
    outer, inner = Work(), Work()
    count(rays=5)  # no counter open: charged to nobody
    with counting(outer):
        count(rays=2)
        with counting(inner):
            count(rays=3, texels=4)
            count(shading_evaluations=None)
        count(shading_evaluations=7)  # None stays None once set
    assert inner == Work(rays=3, texels=4, shading_evaluations=None)
    assert outer == Work(rays=5, texels=4, shading_evaluations=None)
    with pytest.raises(ValueError, match="unknown work count 'ray'"):
        Work().add(ray=1)
    assert "shading evaluations not counted" in describe(outer.as_dict())


@pytest.mark.parametrize("bad, message", [
    ({"rays": 1}, "missing pair_tests"),
    ({**dict.fromkeys(COUNTS, 0), "rays": -1}, "'rays' must be an integer >= 0"),
    ({**dict.fromkeys(COUNTS, 0), "texels": 1.5}, "'texels' must be"),
    ({**dict.fromkeys(COUNTS, 0), "flops": 1}, "unknown flops"),
    ([], "expected a dict"),
])
def test_stored_counts_are_checked(bad, message):
    with pytest.raises(ValueError, match=message):
        Work.from_dict(bad)


# ------------------------------------------------------------------ closed forms


def test_point_sampling_casts_p_times_n_rays(fig15):
    gb = fig15.gbuffer
    n = 16
    r = run_method("point_sampling", fig15, {"points": n})
    assert r.work.rays == gb.count * n  # one shadow ray per point and light point, no fallback
    assert (r.work.pair_tests, r.work.crossings, r.work.texels) == (0, 0, 0)
    # ks = 0: one evaluation per point light seen (lit, above the horizon); the
    # visibility output is that count over N (1/16 is exact in binary)
    seen = np.rint(r.images["visibility"].reshape(-1)[gb.pixel].astype(np.float64) * n).sum()
    assert r.work.shading_evaluations == int(seen)
    # the stages split the work: the shadow rays in rendering, the shading in shading
    assert _stage(r, "rendering").work == Work(rays=gb.count * n)
    assert _stage(r, "shading").work == Work(shading_evaluations=int(seen))


def test_shared_gbuffer_rays_are_never_charged(fig15):
    r = run_method("exact", fig15)
    assert r.work.rays == 0  # the G-buffer's primary rays were cast in prepare, before any counter
    assert r.work.texels == 0 and r.work.crossings == 0


@pytest.mark.parametrize("resolution", [16, 48])
def test_pcf_writes_r_squared_texels(far_floor, resolution):
    r = run_method("pcf", far_floor, {"resolution": resolution})
    assert r.work.texels == resolution ** 2
    # one ray per cell, and one hard shadow ray per point outside the map
    assert r.info["fallback_points"] > 0
    assert r.work.rays == resolution ** 2 + r.info["fallback_points"]
    assert _stage(r, "shadow map").work.rays == resolution ** 2


@pytest.mark.parametrize("points", [1, 5])
def test_point_shadow_maps_write_n_maps(far_floor, points):
    res = 24
    r = run_method("point_shadow_maps", far_floor, {"points": points, "resolution": res})
    assert r.work.texels == points * res ** 2
    # N maps of R x R rays, then N shadow rays for each point outside a map
    assert r.info["fallback_points"] > 0
    assert r.work.rays == points * res ** 2 + points * r.info["fallback_points"]


@pytest.mark.parametrize("quadrature, morphed", [("midpoint", 5), ("trapezoid", 3)])
def test_view_interpolation_counts_its_maps(far_floor, quadrature, morphed):
    res, views = 24, 3
    r = run_method("view_interpolation", far_floor, {"resolution": res, "views": views, "quadrature": quadrature})
    # two end maps rendered, `morphed` maps warped (midpoint: all K + 2 positions; trapezoid: the K between)
    assert r.work.texels == (2 + morphed) * res ** 2
    assert _stage(r, "interpolated maps").work.texels == morphed * res ** 2
    assert r.work.rays == 2 * res ** 2 + (views + 2) * r.info["fallback_points"]


def test_polygonal_shadow_map_counts(far_floor):
    res, rays_per_point = 40, 4
    r = run_method("polygonal_shadow_map", far_floor, {"resolution": res, "fallback_rays": rays_per_point})
    assert r.work.texels == 2 * res ** 2
    for name in ("shadow map 0", "shadow map 1"):
        st = _stage(r, name)
        # every cell's ray once, and once more past each hit it records (a hit seen twice at
        # rounding is cast again but not recorded), in at most `layers` layers of R x R
        assert res ** 2 + st.detail["records"] <= st.work.rays <= res ** 2 * st.detail["layers"]
    rendering = _stage(r, "rendering").work
    assert r.info["fallback_points"] > 0
    assert rendering.rays == r.info["fallback_points"] * rays_per_point
    assert rendering.pair_tests == r.info["step2_pairs"] + r.info["line_tests"]
    assert rendering.crossings == r.info["crossings"]
    assert r.work == _stage_sum(r)  # nothing outside the stages


def test_polygonal_shadow_map_crossings_are_its_step3_crossings(fig15):
    r = run_method("polygonal_shadow_map", fig15, {"resolution": 64})
    assert r.work.crossings == r.info["crossings"] > 0
    # every penumbra point (fig15's floor sees the whole light above its horizon) has a crossing
    vis = r.images["visibility"].reshape(-1)[fig15.gbuffer.pixel]
    assert int(((vis > 1e-9) & (vis < 1 - 1e-9)).sum()) <= r.work.crossings <= r.info["line_tests"]
    assert r.info["fallback_points"] == 0 and r.work.rays == _stage_sum(r).rays  # map rays only


def test_polygonal_shadow_map_scanline_casts_no_map_rays(far_floor):
    r = run_method("polygonal_shadow_map", far_floor, {"resolution": 40, "critical_points": "scanline",
                                                        "fallback": "exact"})
    assert r.work.texels == 0 and r.work.rays == 0  # no maps; the exact fallback clips, it casts nothing
    build = _stage(r, "polygonal s.m.").work
    assert build.pair_tests > 0  # the (row plane, triangle) pairs it tests
    assert _stage(r, "rendering").work.pair_tests > r.info["step2_pairs"] + r.info["line_tests"]  # + the fallback's


def _cull_survivors(scene, gb) -> int:
    """Independently of ``clipping.candidate_pairs``: the (point, triangle)
    pairs whose bounding sphere (centroid, farthest vertex, the same 1e-9
    relative pad) meets the plane through the point and the light's line
    inside the strip between the point and the line, the point's own
    triangle left out. One point at a time, planes from cross products."""
    light = scene.light
    tris = scene.triangles
    centre = tris.mean(axis=1)
    radius = np.linalg.norm(tris - centre[:, None, :], axis=2).max(axis=1) * (1 + 1e-9)
    axis = light.end1 - light.end0
    total = 0
    for x, own in zip(gb.position, gb.triangle):
        normal = np.cross(axis, x - light.end0)
        normal /= np.linalg.norm(normal)
        foot = light.end0 + axis * np.dot(x - light.end0, axis) / np.dot(axis, axis)
        h = np.linalg.norm(foot - x)
        toward = (foot - x) / h
        off_plane = np.abs((centre - x) @ normal)
        beta = (centre - x) @ toward
        keep = (off_plane <= radius) & (beta + radius > 0) & (beta - radius < h)
        keep[own] = False
        total += int(keep.sum())
    return total


@pytest.mark.parametrize("scene", ["fig15", "far_floor"])
def test_exact_pair_tests_are_what_its_cull_leaves(scene, request):
    prepared = request.getfixturevalue(scene)
    r = run_method("exact", prepared)
    assert r.work.pair_tests == _cull_survivors(prepared.scene, prepared.gbuffer) > 0
    # with one sector and the same cull the light buffer clips the same pairs
    lb = run_method("light_buffer", prepared, {"sectors": 1})
    assert lb.work.pair_tests == r.work.pair_tests
    assert lb.work.texels == 1


def test_light_buffer_without_cull_clips_every_other_triangle(far_floor):
    gb, tris = far_floor.gbuffer, far_floor.scene.triangle_count
    r = run_method("light_buffer", far_floor, {"sectors": 1, "sphere_cull": False})
    assert r.work.pair_tests == gb.count * (tris - 1)  # one sector lists every triangle; the own one is skipped
    r36 = run_method("light_buffer", far_floor, {"sectors": 36})
    assert r36.work.texels == 36 and r36.work.pair_tests < r.work.pair_tests


def test_path_traced_counts_its_mitsuba_rays(fig15):
    gb, cam = fig15.gbuffer, fig15.scene.camera
    spp = 3
    r = run_method("path_traced", fig15, {"spp": spp})
    pixels = cam.width * cam.height
    # one primary ray per pixel (its samples share it), two shadow rays per sample that hits a surface
    assert r.work.rays == pixels + 2 * spp * gb.count
    assert r.work.shading_evaluations is None  # Mitsuba's BSDF evaluations, not the shared shading
    assert (r.work.pair_tests, r.work.texels, r.work.crossings) == (0, 0, 0)
    independent = run_method("path_traced", fig15, {"spp": 2, "estimator": "independent"})
    assert independent.work.rays is None  # cast inside Mitsuba's direct integrator, not counted


def test_an_unoccluded_scene_does_only_the_shading(base_scene_dict):
    from methods.scene_file import scene_from_dict

    prepared = prepare(scene_from_dict(base_scene_dict))  # an open plane: no shadow work at all
    for method in ("pcf", "polygonal_shadow_map", "point_sampling"):
        w = run_method(method, prepared).work
        assert (w.rays, w.pair_tests, w.crossings, w.texels) == (0, 0, 0, 0)
        assert w.shading_evaluations == prepared.gbuffer.count  # one full segment per point above the horizon


@pytest.mark.parametrize("method", sorted(available("line")))
def test_every_method_counts_inside_its_stages_and_repeats_its_counts(far_floor, method):
    first = run_method(method, far_floor)
    if first.work is None:
        pytest.skip(first.reason)
    # the stages' counts add up to the cell's (no counted work outside a stage, which the README
    # promises), and a second run (the harness's warm repeats) does the same work
    assert first.work == _stage_sum(first)
    assert run_method(method, far_floor).work == first.work
    assert first.work.shading_evaluations is None or first.work.shading_evaluations > 0
