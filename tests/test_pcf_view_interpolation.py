"""Percentage-closer filtering and view interpolation."""

import numpy as np
import pytest

from methods.run import prepare, run_method
from methods.scene_file import load_scene, scene_from_dict
from methods.shading import horizon_interval
from methods.shadow_maps import depth_test, fit_frame, render_depth_map
from conftest import SCENES, add_decoy


@pytest.fixture(scope="module")
def fig15():
    prepared = prepare(load_scene(SCENES / "fig15.toml").with_resolution(96, 96))
    return prepared, run_method("exact", prepared).images


def _hard(prepared, s, resolution, bias=1.5):
    frame = fit_frame(prepared.scene.light, prepared.gbuffer.position, resolution)
    depth = render_depth_map(prepared.caster, frame, s)
    lit, inside = depth_test(frame, depth, prepared.gbuffer.position, prepared.gbuffer.normal, s, bias)
    assert inside.all()
    return lit


def test_pcf_one_texel_is_a_hard_shadow_map(fig15):
    prepared, _ = fig15
    r = run_method("pcf", prepared, {"resolution": 128, "kernel": "cells", "filter": 1, "filter_rows": 1})
    gb = prepared.gbuffer
    lit = _hard(prepared, 0.5, 128)
    lo, hi = horizon_interval(prepared.scene, gb.position, gb.normal)
    vis = r.images["visibility"].reshape(-1)[gb.pixel]
    assert np.allclose(vis, lit * (hi - lo), atol=1e-7)
    assert (~lit).sum() > 100


def test_pcf_wider_filter_softens(fig15):
    prepared, exact = fig15
    valid = exact["valid"]
    v1 = run_method("pcf", prepared, {"kernel": "cells", "filter": 1}).images["visibility"][valid]
    v9 = run_method("pcf", prepared, {"kernel": "cells", "filter": 9}).images["visibility"][valid]
    partial = lambda v: np.mean((v > 0) & (v < 1))  # noqa: E731
    assert partial(v1) == 0.0 and partial(v9) > 0.01
    vj = run_method("pcf", prepared, {"kernel": "cells", "filter": 9, "samples": 16, "jitter": True}).images["visibility"][valid]
    assert np.abs(vj - v9).mean() < 0.05


def test_view_interpolation_zero_views_averages_the_ends(fig15):
    prepared, _ = fig15
    # the trapezoid rule with no in-between view: the two end maps, half weight each
    r = run_method("view_interpolation", prepared, {"resolution": 128, "views": 0, "quadrature": "trapezoid"})
    gb = prepared.gbuffer
    lit0, lit1 = _hard(prepared, 0.0, 128), _hard(prepared, 1.0, 128)
    vis = r.images["visibility"].reshape(-1)[gb.pixel]
    # the floor sees both ends above its horizon: the average of two hard shadows
    floor = gb.triangle < 2
    assert np.allclose(vis[floor], ((lit0.astype(float) + lit1) / 2)[floor], atol=1e-7)
    assert [s.name for s in r.stages] == ["shadow map 0", "shadow map 1", "interpolated maps", "rendering", "shading"]


def test_view_interpolation_error_falls_with_views(fig15):
    prepared, exact = fig15
    valid = exact["valid"]
    errs = [np.abs(run_method("view_interpolation", prepared, {"views": k}).images["visibility"]
                   - exact["visibility"])[valid].mean() for k in (0, 2, 6, 14)]
    assert all(b < a for a, b in zip(errs, errs[1:])), errs


def test_view_interpolation_misses_the_hidden_blocker():
    scene = load_scene(SCENES / "fig21.toml").with_resolution(96, 96)
    prepared = prepare(scene)
    exact = run_method("exact", prepared).images
    r = run_method("view_interpolation", prepared, {"views": 8})
    assert sum(r.info["hole_texels"]) > 0
    # points whose light the hidden blocker takes: exact with and without it differ
    hidden = [o for o in scene.objects if o.name == "hidden blocker"][0]
    keep = np.ones(scene.triangle_count, dtype=bool)
    keep[hidden.first_triangle:hidden.first_triangle + hidden.triangle_count] = False
    from methods.scene import Scene

    without = Scene(scene.name, scene.source, scene.camera, scene.light, scene.materials, scene.triangles[keep],
                    scene.material_index[keep], scene.objects)
    pw = prepare(without)
    no_hidden = run_method("exact", pw).images
    affected = exact["valid"] & no_hidden["valid"] & (no_hidden["visibility"] - exact["visibility"] > 0.05)
    assert affected.sum() > 20
    vi = r.images["visibility"][affected]
    # view interpolation sits near the image without the hidden blocker: its shadow is missed
    assert np.abs(vi - no_hidden["visibility"][affected]).mean() < np.abs(vi - exact["visibility"][affected]).mean()


@pytest.mark.parametrize("method, params", [("pcf", {}), ("view_interpolation", {})])
def test_no_blocker_no_acne_at_grazing_light(base_scene_dict, method, params):
    # light low over the open plane: incidence up to ~85 degrees
    d = base_scene_dict
    d["light"] = {"end0": [-1.0, -3.5, 0.35], "end1": [1.0, -3.5, 0.35], "intensity": [1.0, 1.0, 1.0]}
    prepared = prepare(scene_from_dict(add_decoy(d)))
    gb = prepared.gbuffer
    to_light = 0.5 * (prepared.scene.light.end0 + prepared.scene.light.end1) - gb.position
    incidence = np.degrees(np.arccos(to_light[:, 2] / np.linalg.norm(to_light, axis=1)))
    assert incidence.max() > 84.0
    r = run_method(method, prepared, params)
    v = r.images["visibility"][r.images["valid"]]
    assert np.all(v == 1.0), (v < 1).mean()


def test_view_interpolation_quadrature_matches_point_sampling_where_nothing_shadows():
    """Midpoint positions and equal weights are the point sampling's rule: in
    fully lit pixels the two give the same irradiance (equal weights on
    positions that included both ends were 3.7% off at K = 4 on fig15)."""
    prepared = prepare(load_scene(SCENES / "fig15.toml").with_resolution(64, 64))
    exact = run_method("exact", prepared).images
    lit = exact["valid"] & (exact["visibility"] >= 1.0)
    assert lit.sum() > 500
    for views in (0, 4):
        vi = run_method("view_interpolation", prepared, {"views": views}).images
        ps = run_method("point_sampling", prepared, {"points": views + 2}).images
        np.testing.assert_allclose(vi["irradiance"][lit], ps["irradiance"][lit], rtol=1e-12, atol=0)
        trap = run_method("view_interpolation", prepared, {"views": views, "quadrature": "trapezoid"}).images
        err = lambda img: np.abs(img["irradiance"][lit] - exact["irradiance"][lit]).sum()
        # the trapezoid rule's error on a smooth integrand is about twice the midpoint rule's
        assert err(vi) < err(trap)


def test_view_interpolation_where_its_maps_say_lit_matches_point_sampling_and_combine_visibility_is_exact():
    """The lit-pixel claim as stated: wherever the method's own maps call a
    pixel fully lit, its irradiance is point sampling's with K + 2 lights
    (a map's false shadow next to an edge is a depth-map error, not the
    quadrature's). ``combine = visibility`` scales the analytic shading of
    the whole light, so there it equals exact clipping to rounding."""
    prepared = prepare(load_scene(SCENES / "fig19d.toml").with_resolution(48, 48))
    exact = run_method("exact", prepared).images
    ps = run_method("point_sampling", prepared, {"points": 6}).images
    vi = run_method("view_interpolation", prepared, {"views": 4}).images
    lit = exact["valid"] & (exact["visibility"] >= 1.0) & (vi["visibility"] >= exact["visibility"])
    assert lit.sum() > 300
    np.testing.assert_allclose(vi["irradiance"][lit], ps["irradiance"][lit], rtol=1e-12, atol=0)
    by_vis = run_method("view_interpolation", prepared, {"views": 4, "combine": "visibility"}).images
    np.testing.assert_allclose(by_vis["irradiance"][lit], exact["irradiance"][lit], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(by_vis["visibility"], vi["visibility"])  # the same tests, combined otherwise


def test_light_positions_are_quadratures_of_the_light():
    from methods.algorithms.view_interpolation import light_positions
    for n in (2, 3, 6, 18):
        for rule in ("midpoint", "trapezoid"):
            s, w = light_positions(n, rule)
            assert len(s) == n and np.isclose(w.sum(), 1.0) and np.all((s >= 0) & (s <= 1))
            assert np.isclose((w * s).sum(), 0.5)  # exact for linear integrands
        s, w = light_positions(n, "trapezoid")
        assert s[0] == 0.0 and s[-1] == 1.0 and np.isclose(w[0], 0.5 / (n - 1))
        s, w = light_positions(n, "midpoint")  # ∫ s² = 1/3: the midpoint rule's error is -1/(12 n²)
        assert np.isclose((w * s * s).sum(), 1 / 3 - 1 / (12 * n * n))
