"""Point sampling with shadow rays and with one shadow map per point."""

import numpy as np
import pytest

from methods.raycast import RayCaster
from methods.run import prepare, run_method
from methods.scene_file import load_scene, scene_from_dict
from conftest import SCENES, add_decoy


@pytest.fixture(scope="module")
def fig15():
    prepared = prepare(load_scene(SCENES / "fig15.toml").with_resolution(96, 96))
    return prepared, run_method("exact", prepared).images


def test_error_falls_as_points_grow(fig15):
    prepared, exact = fig15
    valid = exact["valid"]
    errors = []
    for n in (1, 4, 16, 64, 256):
        r = run_method("point_sampling", prepared, {"points": n}).images
        errors.append(np.abs(r["visibility"] - exact["visibility"])[valid].mean())
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    # midpoint rule on a piecewise-smooth visibility: error ~ 1/N
    assert errors[-1] < errors[0] / 100, errors
    # and radiance follows
    r = run_method("point_sampling", prepared, {"points": 256}).images
    assert np.abs(r["radiance"] - exact["radiance"])[valid].mean() < 1e-3 * exact["radiance"][valid].mean() * 10


def test_one_point_is_a_hard_shadow_from_the_centre(fig15):
    prepared, _ = fig15
    scene, gb = prepared.scene, prepared.gbuffer
    r = run_method("point_sampling", prepared, {"points": 1}).images
    centre = 0.5 * (scene.light.end0 + scene.light.end1)
    # independent hard shadow: shadow rays to the centre, point-light shading
    eps = 1e-5 * prepared.caster.extent
    o = gb.position + gb.normal * eps
    d = centre - o
    dist = np.linalg.norm(d, axis=1)
    occluded = RayCaster(scene.triangles).occluded(o, d / dist[:, None], dist - eps)
    w = (centre - gb.position)
    dd = np.linalg.norm(w, axis=1)
    w /= dd[:, None]
    cos_n = np.maximum(np.einsum("ij,ij->i", w, gb.normal), 0)
    sin_phi = np.linalg.norm(np.cross(w, scene.light.axis), axis=1)
    irr = np.where(occluded, 0.0, scene.light.length * sin_phi * cos_n / dd ** 2)
    got = r["irradiance"][..., 0].reshape(-1)[gb.pixel]
    assert np.allclose(got, irr, rtol=1e-5, atol=1e-7)
    vis = r["visibility"].reshape(-1)[gb.pixel]
    assert set(np.unique(vis)) <= {0.0, 1.0}
    assert np.array_equal(vis == 0.0, occluded | (cos_n <= 0))


@pytest.mark.parametrize("placement", ["uniform", "stratified", "jittered"])
def test_no_blocker_visibility_one(base_scene_dict, placement):
    prepared = prepare(scene_from_dict(add_decoy(base_scene_dict)))
    r = run_method("point_sampling", prepared, {"points": 8, "placement": placement}).images
    assert np.all(r["visibility"][r["valid"]] == 1.0)


def test_jittered_is_unbiased(fig15):
    """Averaged over seeds, jittered sampling converges to the exact
    visibility at the Monte Carlo rate (z-test on the mean error)."""
    prepared, exact = fig15
    valid = exact["valid"]
    runs = np.stack([run_method("point_sampling", prepared, {"points": 4, "placement": "jittered", "seed": s})
                     .images["visibility"][valid] for s in range(12)])
    diff = runs.mean(axis=0) - exact["visibility"][valid]
    sem = runs.std(axis=0, ddof=1) / np.sqrt(len(runs))
    noisy = sem > 0
    z = np.abs(diff[noisy]) / sem[noisy]
    # |z| < 4 for all but a small fraction (t-distribution with 11 d.o.f. tails)
    assert np.mean(z > 4) < 0.01
    # where all 12 runs agree, any occluded part they all missed is small:
    # a piece of length f within one stratum escapes 12 runs with chance
    # (1 - 4f)^12; over all pixels at 1% family-wise that bounds f by
    f_max = (1 - (0.01 / valid.sum()) ** (1 / 12)) / 4
    assert np.abs(diff[~noisy]).max() < f_max


def test_shadow_maps_converge_to_shadow_rays(fig15):
    prepared, exact = fig15
    valid = exact["valid"]
    rays = run_method("point_sampling", prepared, {"points": 8}).images["visibility"][valid]
    errs = []
    for res in (64, 256, 1024):
        r = run_method("point_shadow_maps", prepared, {"points": 8, "resolution": res})
        assert r.stages[0].name == "shadow maps" and r.stages[0].bytes == 8 * res * res * 4
        errs.append(np.abs(r.images["visibility"][valid] - rays).mean())
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[2] < 0.01


def test_shadow_maps_no_acne_on_open_plane(base_scene_dict):
    # light low over the plane: incidence up to ~85 degrees at the far points
    d = base_scene_dict
    d["light"] = {"end0": [-1.0, -3.5, 0.35], "end1": [1.0, -3.5, 0.35], "intensity": [1.0, 1.0, 1.0]}
    prepared = prepare(scene_from_dict(add_decoy(d)))
    r = run_method("point_shadow_maps", prepared, {"points": 4, "resolution": 128})
    v = r.images["visibility"][r.images["valid"]]
    assert np.all(v == 1.0), (v < 1).mean()
