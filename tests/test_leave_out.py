"""Leave out what a scene does not need, proved by counting the work done."""

import copy

import numpy as np
import pytest

from methods.registry import available
from methods.run import prepare, run_method
from methods.scene_file import scene_from_dict
from methods.shading import horizon_interval
from conftest import add_decoy


@pytest.mark.parametrize("method", sorted(available("line")))
def test_no_shadow_work_without_possible_occluders(base_scene_dict, method):
    prepared = prepare(scene_from_dict(base_scene_dict))  # an open plane: nothing above it
    assert not prepared.any_occluder
    r = run_method(method, prepared)
    assert [s.name for s in r.stages] == ["rendering"]  # no shadow-map or buffer stage
    assert "skipped" in r.info["shadow_work"]
    gb = prepared.gbuffer
    lo, hi = horizon_interval(prepared.scene, gb.position, gb.normal)
    assert np.allclose(r.images["visibility"].reshape(-1)[gb.pixel], hi - lo)


def test_bound_test_sees_a_possible_occluder(base_scene_dict):
    assert prepare(scene_from_dict(add_decoy(copy.deepcopy(base_scene_dict)))).any_occluder
    d = base_scene_dict
    d["objects"].append({"type": "triangle", "points": [[0, 0, -1], [1, 0, -1], [0, 1, -1]], "material": "floor"})
    assert not prepare(scene_from_dict(d)).any_occluder  # below the only receiver's plane: cannot occlude


def test_no_specular_work_where_ks_is_zero(base_scene_dict):
    d = add_decoy(base_scene_dict)
    r = run_method("exact", prepare(scene_from_dict(d)))
    w = r.shading_work
    assert w.specular_segments == 0 and w.specular_evaluations == 0 and w.diffuse_segments > 0
    d["materials"]["floor"] = {"kd": [0.5, 0.5, 0.5], "ks": [0.2, 0.2, 0.2], "n": 20.0}
    r = run_method("exact", prepare(scene_from_dict(d)))
    assert r.shading_work.specular_segments > 0
    p = run_method("point_sampling", prepare(scene_from_dict(d)))
    assert p.shading_work.specular_evaluations > 0


def test_unapplicable_stage_columns_absent():
    from methods.registry import get_method

    # the exact method has no build stage to report
    assert get_method("exact").build_stages == ()
    assert get_method("polygonal_shadow_map").build_stages == ("shadow map 0", "shadow map 1", "polygonal s.m.")
