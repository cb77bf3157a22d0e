"""The polygonal shadow map (report §4)."""

import numpy as np
import pytest

from methods.raycast import RayCaster
from methods.run import prepare, run_method
from methods.scene import Light
from methods.scene_file import load_scene, scene_from_dict
from methods.algorithms.polygonal_shadow_map.multilevel_map import render_multilevel_map
from methods.shadow_maps import fit_frame
from conftest import SCENES, add_decoy


def test_column_is_linear_in_light_position_and_row_is_fixed(rng):
    for _ in range(20):
        light = Light(rng.normal(size=3), rng.normal(size=3) + [0, 0, 3], np.ones(3))
        pts = rng.normal(size=(200, 3)) * [2, 2, 0.5]
        frame = fit_frame(light, pts, 64)
        s = np.linspace(0, 1, 7)
        cols = np.stack([frame.project(pts, si)[0] for si in s])
        rows = np.stack([frame.project(pts, si)[1] for si in s])
        depth = np.stack([frame.project(pts, si)[2] for si in s])
        ok = depth[0] > 0
        assert np.allclose(rows[:, ok], rows[0, ok], atol=1e-9 * np.abs(rows).max())
        assert np.allclose(depth[:, ok], depth[0, ok])
        # column moves by l / depth per unit s, in cells
        dx = (frame.x_range[1] - frame.x_range[0]) / frame.resolution
        slope = -light.length / depth[0, ok] / dx
        assert np.allclose(cols[:, ok], cols[0, ok] + s[:, None] * slope, rtol=1e-9, atol=1e-7)


def test_multilevel_map_keeps_every_intersection(base_scene_dict):
    d = base_scene_dict
    for z in (0.5, 1.0, 1.5):  # three stacked plates over the floor
        d["objects"].append({"type": "quad", "points": [[-0.5, -0.5, z], [0.5, -0.5, z], [0.5, 0.5, z],
                                                        [-0.5, 0.5, z]], "material": "floor"})
    scene = scene_from_dict(d)
    caster = RayCaster(scene.triangles)
    frame = fit_frame(scene.light, np.array([[0.0, 0.0, 0.0], [2.5, 2.5, 0.0], [-2.5, -2.5, 0.0]]), 32)
    mlm = render_multilevel_map(caster, frame, 0.5)
    counts = np.diff(mlm.offsets)
    # rays through the plates' footprint hit 3 plates + floor; others hit the floor only
    assert set(np.unique(counts)) <= {0, 1, 2, 3, 4}
    assert (counts == 4).sum() > 20 and (counts == 1).sum() > 100
    for k in np.nonzero(counts == 4)[0][:20]:
        dep = mlm.depth[mlm.offsets[k]:mlm.offsets[k + 1]]
        assert np.all(np.diff(dep) > 0)  # depth-ordered
    info = mlm.report_model_bytes()
    assert info["bytes_report_40"] == 40 * mlm.records and info["bytes_report_section5_4"] == 4 * mlm.records


@pytest.fixture(scope="module")
def fig15():
    prepared = prepare(load_scene(SCENES / "fig15.toml").with_resolution(128, 128))
    return prepared, run_method("exact", prepared).images


def test_fig15_error_falls_with_resolution(fig15):
    prepared, exact = fig15
    valid = exact["valid"]
    errs, bands = [], []
    for res in (100, 200, 400):
        r = run_method("polygonal_shadow_map", prepared, {"resolution": res})
        assert [s.name for s in r.stages] == ["shadow map 0", "shadow map 1", "polygonal s.m.", "rendering", "shading"]
        diff = np.abs(r.images["visibility"] - exact["visibility"])[valid]
        errs.append(diff.mean())
        bands.append((diff > 0.02).mean())  # pixels off by more than 2% of the light
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[2] < 0.6 * errs[1] and errs[1] < 0.6 * errs[0]  # about first order in the cell size
    assert bands[2] < bands[0], bands


@pytest.mark.parametrize("name", ["fig19c", "fig21", "fig18b"])
def test_crossed_orders_and_hidden_blocker(name):
    prepared = prepare(load_scene(SCENES / f"{name}.toml").with_resolution(96, 96))
    exact = run_method("exact", prepared).images
    r = run_method("polygonal_shadow_map", prepared, {"resolution": 400})
    valid = exact["valid"]
    diff = np.abs(r.images["visibility"] - exact["visibility"])[valid]
    # agreement everywhere except a thin band along shadow boundaries; a
    # boundary parallel to the light is a hard step across rows, so pixels
    # right on it can be wrong by the step (fig21: one image row sits on it)
    assert diff.mean() < 0.01, diff.mean()
    assert np.mean(diff > 0.1) < 0.02
    assert r.info["fallback_points"] == 0


def test_hidden_blocker_is_not_missed_unlike_view_interpolation():
    prepared = prepare(load_scene(SCENES / "fig21.toml").with_resolution(96, 96))
    exact = run_method("exact", prepared).images
    valid = exact["valid"]
    psm = run_method("polygonal_shadow_map", prepared, {"resolution": 300}).images
    vi = run_method("view_interpolation", prepared, {"resolution": 300, "views": 8}).images
    e_psm = np.abs(psm["visibility"] - exact["visibility"])[valid].mean()
    e_vi = np.abs(vi["visibility"] - exact["visibility"])[valid].mean()
    assert e_vi > 2 * e_psm, (e_vi, e_psm)


def test_no_blocker_visibility_exactly_one(base_scene_dict):
    r = run_method("polygonal_shadow_map", prepare(scene_from_dict(add_decoy(base_scene_dict))), {"resolution": 64})
    assert np.all(r.images["visibility"][r.images["valid"]] == 1.0)


def test_curved_surface_is_flagged():
    prepared = prepare(load_scene(SCENES / "fig20.toml").with_resolution(64, 64))
    r = run_method("polygonal_shadow_map", prepared, {"resolution": 128})
    assert r.warnings and "curved" in r.warnings[0]
    scene = prepared.scene
    sphere = [o for o in scene.objects if o.curved][0]
    on_sphere = np.zeros(scene.triangle_count, dtype=bool)
    on_sphere[sphere.first_triangle:sphere.first_triangle + sphere.triangle_count] = True
    gb = prepared.gbuffer
    flagged = r.images["psm_affected"].reshape(-1)[gb.pixel]
    assert flagged[on_sphere[gb.triangle]].all() and flagged.sum() > 0


def test_light_too_long_for_the_method_is_flagged():
    prepared = prepare(load_scene(SCENES / "stress" / "long_light_posts.toml"))
    r = run_method("polygonal_shadow_map", prepared, {"resolution": 200})
    assert any("different objects" in w for w in r.warnings)
    assert r.info["unmatched_critical_points"] > 0.05 * (2 * r.info["critical_lines"])
    assert r.images["psm_affected"][r.images["valid"]].any()


def test_row_interpolation_reduces_the_row_error(fig15):
    prepared, exact = fig15
    valid = exact["valid"]
    err = {}
    for rows in ("nearest", "interpolate"):
        r = run_method("polygonal_shadow_map", prepared, {"resolution": 300, "rows": rows})
        err[rows] = np.sqrt(np.mean((r.images["visibility"] - exact["visibility"])[valid] ** 2))
    # measured at 256x256: 0.0069 -> 0.0020; the band along edges parallel to the light narrows
    assert err["interpolate"] < 0.7 * err["nearest"], err
