"""The exact method end to end: G-buffer points, self-occlusion, invariances."""

import copy

import numpy as np
import pytest

from methods.raycast import RayCaster
from methods.run import prepare, run_method
from methods.scene import Light
from methods.scene_file import load_scene, scene_from_dict
from conftest import SCENES, add_decoy


def test_no_blocker_visibility_is_exactly_one(base_scene_dict):
    scene = scene_from_dict(add_decoy(base_scene_dict))
    r = run_method("exact", prepare(scene))
    valid = r.images["valid"]
    assert valid.sum() > 1000
    assert np.all(r.images["visibility"][valid] == 1.0)
    assert r.stages[0].detail["occluding_pairs"] == 0 and r.stages[0].detail["candidate_pairs"] >= 0


@pytest.mark.parametrize("name", ["fig15", "fig21", "fig18b"])
def test_gbuffer_points_against_shadow_rays(name, rng):
    scene = load_scene(SCENES / f"{name}.toml")
    scene = scene.with_resolution(64, 64)
    prepared = prepare(scene)
    r = run_method("exact", prepared)
    gb = prepared.gbuffer
    pick = rng.choice(gb.count, 60, replace=False)
    vis = r.images["visibility"].reshape(-1)[gb.pixel[pick]]
    rays = 20000
    t = (np.arange(rays) + 0.5) / rays
    targets = scene.light.point(t)
    caster = RayCaster(scene.triangles)
    brute = []
    for i in pick:
        # start just off the surface on the lit side, as a ray tracer does
        o = gb.position[i] + gb.normal[i] * 1e-5
        d = targets - o
        dist = np.linalg.norm(d, axis=1)
        above = (d @ gb.normal[i]) > 0
        occ = caster.occluded(o[None, :], d / dist[:, None], dist * (1 - 1e-5))
        brute.append(np.mean(above & ~occ))
    # boundaries flip at most one ray each; the 1e-5 offset moves them by
    # far less than one ray's spacing on these unit-scale scenes
    assert np.abs(np.array(brute) - vis).max() <= 2 * scene.triangle_count / rays + 2e-4


def test_swapping_light_ends_changes_nothing():
    scene = load_scene(SCENES / "fig19d.toml")
    swapped = scene.with_light(Light(scene.light.end1, scene.light.end0, scene.light.intensity))
    a = run_method("exact", prepare(scene)).images
    b = run_method("exact", prepare(swapped)).images
    assert np.allclose(a["radiance"], b["radiance"], rtol=1e-5, atol=1e-9)
    assert np.allclose(a["visibility"], b["visibility"], atol=1e-6)


@pytest.mark.parametrize("k, shift", [(1.0, (1e3, -2e3, 5e2)), (1e-3, (0.0, 0.0, 0.0)), (1e3, (10.0, 0.0, 0.0))])
def test_uniform_scaling_and_translation(k, shift):
    """Radiance scales as 1/k under x -> k x + shift (I_lin per unit length
    fixed). The G-buffer is cast in float32 by Mitsuba, so hit points move by
    float32 rounding: compare pixels on the same triangle, to 1e-4."""
    base = load_scene(SCENES / "fig15.toml")
    moved = base.transformed(scale=k, translate=shift)
    a = run_method("exact", prepare(base)).images
    pm = prepare(moved)
    b = run_method("exact", pm).images
    same = a["valid"] & b["valid"]
    assert same.mean() > 0.5
    ra, rb = a["radiance"][same], b["radiance"][same] * k
    close = np.isclose(ra, rb, rtol=1e-4, atol=1e-4 * ra.max())
    assert close.all(axis=1).mean() > 0.999
    assert np.abs(a["visibility"][same] - b["visibility"][same]).max() < 1e-2
