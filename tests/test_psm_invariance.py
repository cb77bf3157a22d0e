"""Invariances of the polygonal shadow map found by an adversarial pass:
scaled copies of a scene, and the cost of its pairing and diagnostics."""

import dataclasses

import numpy as np

from methods.raycast import RayCaster
from methods.run import prepare, run_method
from methods.scene_file import load_scene
from methods.multilevel_map import render_multilevel_map
from methods.shadow_maps import fit_frame
from conftest import SCENES


def _scaled(scene, a):
    cam = dataclasses.replace(scene.camera, eye=scene.camera.eye * a, target=scene.camera.target * a)
    light = dataclasses.replace(scene.light, end0=scene.light.end0 * a, end1=scene.light.end1 * a)
    return dataclasses.replace(scene, camera=cam, light=light, triangles=scene.triangles * a, _hash=[])


def test_multilevel_map_records_the_same_hits_in_a_scaled_scene():
    """The layer restart had an absolute 1e-5 in it: fig18b scaled by 1e-2
    lost a record (1e-4: 33) and a pixel's visibility moved by 0.72."""
    scene = load_scene(SCENES / "fig18b.toml").with_resolution(32, 32)
    base = prepare(scene)
    ref = run_method("polygonal_shadow_map", base, {"resolution": 96, "fallback": "exact"})
    for a in (1e-2, 1e-4):
        small = _scaled(scene, a)
        prepared = prepare(small)
        frame = fit_frame(small.light, prepared.gbuffer.position, 96, small.triangles.reshape(-1, 3))
        frame0 = fit_frame(scene.light, base.gbuffer.position, 96, scene.triangles.reshape(-1, 3))
        for s in (0.0, 1.0):
            m = render_multilevel_map(prepared.caster, frame, s)
            m0 = render_multilevel_map(base.caster, frame0, s)
            assert np.array_equal(m.counts, m0.counts), (a, s, m.records, m0.records)
        r = run_method("polygonal_shadow_map", prepared, {"resolution": 96, "fallback": "exact"})
        valid = ref.images["valid"] & r.images["valid"]
        diff = np.abs(r.images["visibility"] - ref.images["visibility"])[valid]
        assert diff.max() < 1e-4, (a, diff.max())


def test_layer_restart_has_no_absolute_unit():
    """Two plates 2e-6 apart in a scene of size 1e-4: both are recorded."""
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 0.02], [1, 0, 0.02], [0, 1, 0.02]]]) * 1e-4
    caster = RayCaster(tri)
    origin = np.array([0.2, 0.2, 1.0]) * 1e-4
    ray, t, tri_hit, _ = caster.all_hits(origin, np.array([[0.0, 0.0, -1.0]]))
    assert sorted(tri_hit.tolist()) == [0, 1]
