"""The polygonal shadow map as the report writes it (report pairing,
element-count critical points, random-ray fallback) and its §5 options
(scan-line critical points, the compact element)."""

import numpy as np
import pytest

from methods.interface import ParameterError
from methods.run import prepare, run_method
from methods.scene_file import load_scene, scene_from_dict
from conftest import SCENES, add_decoy


def _rmse(a, b, valid):
    return float(np.sqrt(np.mean((a - b)[valid] ** 2)))


@pytest.fixture(scope="module")
def fig15():
    prepared = prepare(load_scene(SCENES / "fig15.toml").with_resolution(80, 80))
    return prepared, run_method("exact", prepared).images


def far_floor_scene(base):
    """A floor reaching far past a long, low light: from one end many floor
    points lie beyond the maps' field of view (Step 1's fallback)."""
    d = base
    d["light"] = {"end0": [-3.0, 0.0, 0.8], "end1": [3.0, 0.0, 0.8], "intensity": [1.0, 1.0, 1.0]}
    d["camera"] = {"eye": [0.0, -9.0, 5.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0], "fov": 70.0,
                   "resolution": [48, 48]}
    d["objects"] = [
        {"type": "quad", "points": [[-14, -8, 0], [14, -8, 0], [14, 8, 0], [-14, 8, 0]], "material": "floor"},
        {"type": "quad", "points": [[-0.4, -0.4, 0.4], [0.4, -0.4, 0.4], [0.4, 0.4, 0.4], [-0.4, 0.4, 0.4]],
         "material": "floor"},
    ]
    return prepare(scene_from_dict(d))


@pytest.mark.parametrize("fallback", ["rays", "exact"])
def test_visibility_never_exceeds_one_with_fallback_points(base_scene_dict, fallback):
    """rows=interpolate shaded fallback points in both row passes (visibility 2)."""
    prepared = far_floor_scene(base_scene_dict)
    for rows in ("nearest", "interpolate"):
        r = run_method("polygonal_shadow_map", prepared, {"resolution": 64, "rows": rows, "fallback": fallback})
        vis = r.images["visibility"][r.images["valid"]]
        assert r.info["fallback_points"] > 50 and 0 < r.info["fallback_share"] < 1
        assert vis.max() <= 1.0 + 1e-12 and vis.min() >= 0.0, (rows, vis.max())


def test_fallback_rays_are_unbiased(base_scene_dict):
    """Jittered strata: each fallback point's ray estimate averages to the
    exact visibility; the mean difference over seeds is within 4 standard
    errors of zero (the spread estimated from the seeds themselves)."""
    prepared = far_floor_scene(base_scene_dict)
    exact = run_method("polygonal_shadow_map", prepared, {"resolution": 64, "fallback": "exact"}).images
    runs = np.stack([run_method("polygonal_shadow_map", prepared, {"resolution": 64, "fallback_rays": 4,
                                                                    "seed": seed}).images["visibility"]
                     for seed in range(12)])
    differs = np.abs(runs - exact["visibility"]).max(axis=0) > 0  # the fallback points
    assert differs.sum() > 20
    d = (runs - exact["visibility"])[:, differs]  # [seeds, points]
    per_seed = d.mean(axis=1)
    se = per_seed.std(ddof=1) / np.sqrt(len(per_seed))
    assert abs(per_seed.mean()) < 4 * se + 1e-12, (per_seed.mean(), se)


def test_report_pairing_agrees_with_primitive_on_a_polygon_blocker(fig15):
    prepared, exact = fig15
    valid = exact["valid"]
    rep = run_method("polygonal_shadow_map", prepared, {"resolution": 300})
    prim = run_method("polygonal_shadow_map", prepared, {"resolution": 300, "pairing": "primitive"})
    # unmatched: only the floor's own far edges, which one map sees and the other does not (12% measured)
    assert rep.params["pairing"] == "report" and rep.info["unmatched_share"] < 0.15
    e_rep = _rmse(rep.images["visibility"], exact["visibility"], valid)
    e_prim = _rmse(prim.images["visibility"], exact["visibility"], valid)
    assert e_rep < 1.1 * e_prim and e_rep < 0.02, (e_rep, e_prim)


def test_report_pairing_fails_on_a_curved_blocker_as_the_report_says():
    """Fig. 20: the two ends see different silhouette points of a sphere, so
    few critical points pair; pairing by primitive with scan-line points does not
    depend on it."""
    prepared = prepare(load_scene(SCENES / "fig20.toml").with_resolution(64, 64))
    exact = run_method("exact", prepared).images
    valid = exact["valid"]
    rep = run_method("polygonal_shadow_map", prepared, {"resolution": 200})
    prim = run_method("polygonal_shadow_map", prepared, {"resolution": 200, "pairing": "primitive",
                                                          "critical_points": "scanline"})
    assert rep.info["unmatched_share"] > 0.2
    assert _rmse(rep.images["visibility"], exact["visibility"], valid) > \
        3 * _rmse(prim.images["visibility"], exact["visibility"], valid)


def test_tolerance_zero_pairs_nothing_and_more_tolerance_pairs_more(fig15):
    prepared, _ = fig15
    unmatched = [run_method("polygonal_shadow_map", prepared, {"resolution": 100, "tolerance": t})
                 .info["unmatched_share"] for t in (0.0, 0.5, 2.0)]
    assert unmatched[0] == 1.0  # sampled points of two maps never coincide exactly
    assert unmatched[0] > unmatched[1] >= unmatched[2]


def test_scanline_points_beat_sampled_points_on_polygons(fig15):
    prepared, exact = fig15
    valid = exact["valid"]
    errs = {mode: _rmse(run_method("polygonal_shadow_map", prepared, {"resolution": 100, "critical_points": mode})
                        .images["visibility"], exact["visibility"], valid) for mode in ("sampled", "scanline")}
    assert errs["scanline"] < errs["sampled"], errs


def _plate(n):
    """A flat square blocker as n x n quads (2 n^2 triangles)."""
    xs = np.linspace(-0.5, 0.5, n + 1)
    return [{"type": "quad", "points": [[xs[i], xs[j], 1.0], [xs[i + 1], xs[j], 1.0], [xs[i + 1], xs[j + 1], 1.0],
                                        [xs[i], xs[j + 1], 1.0]], "material": "floor"}
            for i in range(n) for j in range(n)]


def test_scanline_report_points_cancel_on_shared_edges(base_scene_dict):
    """Element counts do not change across an edge two triangles share: a
    plate cut into 32 triangles has the critical lines of one cut into 2, and
    the same image."""
    out = {}
    for n in (1, 4):
        d = dict(base_scene_dict)
        d["objects"] = base_scene_dict["objects"] + _plate(n)
        prepared = prepare(scene_from_dict(d))
        out[n] = run_method("polygonal_shadow_map", prepared, {"resolution": 128, "critical_points": "scanline"})
    assert out[1].info["critical_lines"] == out[4].info["critical_lines"]
    np.testing.assert_allclose(out[4].images["visibility"], out[1].images["visibility"], atol=1e-9)


def test_compact_storage_is_a_quarter_of_the_bytes_and_changes_nothing(fig15):
    prepared, _ = fig15
    full = run_method("polygonal_shadow_map", prepared, {"resolution": 200})
    compact = run_method("polygonal_shadow_map", prepared, {"resolution": 200, "storage": "compact"})
    s_full = {s.name: s for s in full.stages}["shadow map 0"]
    s_compact = {s.name: s for s in compact.stages}["shadow map 0"]
    records = s_full.detail["records"]
    offsets = 8 * (200 * 200 + 1)
    assert s_full.bytes == offsets + 16 * records  # float32 depth + 3 float32 coordinates
    assert s_compact.bytes == offsets + 4 * records  # the 4-byte element of §5
    # 32-bit fixed-point depth is finer than float32 here: the same image
    np.testing.assert_allclose(compact.images["visibility"], full.images["visibility"], atol=1e-6)


@pytest.mark.parametrize("params", [
    {"storage": "compact", "pairing": "primitive"},
    {"storage": "compact", "self_test": "id"},
    {"storage": "compact", "critical_points": "scanline"},
    {"pairing": "primitive", "tolerance": 3.0},
    {"pairing": "nearest"},
])
def test_conflicting_parameters_are_refused(fig15, params):
    with pytest.raises(ParameterError, match="polygonal_shadow_map"):
        run_method("polygonal_shadow_map", fig15[0], params)


def test_scanline_stores_no_maps(fig15):
    r = run_method("polygonal_shadow_map", fig15[0], {"resolution": 200, "critical_points": "scanline"})
    assert [s.name for s in r.stages] == ["polygonal s.m.", "rendering", "shading"]
    sampled = run_method("polygonal_shadow_map", fig15[0], {"resolution": 200})
    assert r.stages[0].bytes < 0.1 * sum(s.bytes for s in sampled.stages[:3])


def test_self_test_id_removes_acne_at_zero_bias(base_scene_dict):
    """One big triangle as the receiver under a low, tilted light: with bias 0
    the depth test alone shadows the receiver by itself; skipping the own
    triangle does not (exact: visibility 1 on every point)."""
    d = base_scene_dict
    d["light"] = {"end0": [-2.0, -3.0, 0.6], "end1": [2.0, -3.0, 1.4], "intensity": [1.0, 1.0, 1.0]}
    d["objects"] = [{"type": "triangle", "points": [[-6, -4, 0], [6, -4, 0], [0, 8, 0]], "material": "floor"}]
    prepared = prepare(scene_from_dict(add_decoy(d)))  # a decoy, so that the shadow work is not skipped
    vis = {}
    for test in ("bias", "id"):
        r = run_method("polygonal_shadow_map", prepared, {"resolution": 128, "bias": 0.0, "self_test": test,
                                                          "fallback": "exact"})
        vis[test] = r.images["visibility"][r.images["valid"]]
    assert np.all(vis["id"] == 1.0)
    assert np.mean(vis["bias"] < 1.0) > 0.05


def test_fallback_rays_shade_without_bias(base_scene_dict):
    """The random rays are point lights: their irradiance, not only their
    visibility, averages to exact clipping's over seeds (2 rays per point,
    where shading a whole stratum per ray was biased by 17%)."""
    prepared = far_floor_scene(base_scene_dict)
    exact = run_method("polygonal_shadow_map", prepared, {"resolution": 64, "fallback": "exact"}).images
    runs = np.stack([run_method("polygonal_shadow_map", prepared, {"resolution": 64, "fallback_rays": 2,
                                                                    "seed": seed}).images["irradiance"][..., 0]
                     for seed in range(16)])
    ref = exact["irradiance"][..., 0]
    differs = np.abs(runs - ref).max(axis=0) > 0
    rel = ((runs - ref)[:, differs]).sum(axis=1) / ref[differs].sum()  # relative bias per seed
    se = rel.std(ddof=1) / np.sqrt(len(rel))
    assert abs(rel.mean()) < 4 * se + 1e-12, (rel.mean(), se)
