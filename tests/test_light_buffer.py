"""The linear light buffer only prunes work: it equals exact clipping."""

import numpy as np
import pytest

from methods.algorithms.light_buffer import angles, sector_lists
from methods.clipping import occluded_intervals
from methods.run import prepare, run_method
from methods.scene import Light
from methods.scene_file import load_scene, scene_from_dict
from conftest import SCENES, add_decoy
from test_scene_file import REPORT_SCENES


@pytest.fixture(scope="module", params=REPORT_SCENES)
def prepared_report_scene(request):
    return prepare(load_scene(SCENES / f"{request.param}.toml").with_resolution(64, 64))


@pytest.mark.parametrize("sectors", [1, 8, 36])
def test_equals_exact_on_report_scenes(prepared_report_scene, sectors):
    exact = run_method("exact", prepared_report_scene).images
    for cull in (True, False):
        lb = run_method("light_buffer", prepared_report_scene, {"sectors": sectors, "sphere_cull": cull}).images
        assert np.abs(lb["visibility"] - exact["visibility"]).max() <= 1e-9
        assert np.allclose(lb["radiance"], exact["radiance"], rtol=1e-9, atol=0)


def test_sector_lists_hold_every_occluder(rng):
    """On a random soup, every (point, triangle) pair that occludes has the
    triangle in the point's sector list."""
    light = Light(np.array([-1.0, 0.3, 2.0]), np.array([1.2, -0.2, 2.1]), np.ones(3))
    tris = rng.uniform(-1, 1, (80, 1, 3)) * [2.5, 2.5, 1.5] + [0, 0, 1] + rng.normal(0, 0.3, (80, 3, 3))
    x = rng.uniform(-3, 3, (500, 3)) * [1, 1, 0.3]
    for sectors in (1, 8, 36, 360):
        offsets, cand = sector_lists(light, tris, sectors)
        sector = np.minimum((angles(light, x) / (2 * np.pi / sectors)).astype(int), sectors - 1)
        member = np.zeros((sectors, len(tris)), dtype=bool)
        member[np.repeat(np.arange(sectors), np.diff(offsets)), cand] = True
        pp = np.repeat(np.arange(len(x)), len(tris))
        pt = np.tile(np.arange(len(tris)), len(x))
        lo, hi = occluded_intervals(light, x[pp], tris[pt])
        occluding = (hi > lo) & (hi > 0) & (lo < 1)
        assert occluding.sum() > 100
        assert member[sector[pp[occluding]], pt[occluding]].all(), sectors
        if sectors >= 36:
            assert np.diff(offsets).mean() < 0.6 * len(tris)  # and the lists do prune


def test_soup_scene_equals_exact(base_scene_dict, rng):
    d = base_scene_dict
    for i in range(40):
        c = rng.uniform(-1.5, 1.5, 3) * [1, 1, 0.5] + [0, 0, 1.0]
        d["objects"].append({"type": "triangle", "points": (c + rng.normal(0, 0.25, (3, 3))).tolist(),
                             "material": "floor"})
    prepared = prepare(scene_from_dict(add_decoy(d)))
    exact = run_method("exact", prepared).images
    lb = run_method("light_buffer", prepared, {"sectors": 36}).images
    assert ((exact["visibility"] > 0) & (exact["visibility"] < 1)).sum() > 100
    assert np.abs(lb["visibility"] - exact["visibility"]).max() <= 1e-9


def test_no_blocker_visibility_one(base_scene_dict):
    r = run_method("light_buffer", prepare(scene_from_dict(add_decoy(base_scene_dict))))
    assert np.all(r.images["visibility"][r.images["valid"]] == 1.0)
    assert r.stages[0].name == "light buffer" and r.stages[0].bytes > 0
