"""PCF's kernel in the light's own terms, its receiver-plane depth, and the
report's Fig. 9 point (the same footprint, the same penumbra)."""

import copy

import numpy as np
import pytest

from methods.run import prepare, run_method
from methods.scene_file import load_scene
from conftest import BASE_SCENE, SCENES
from test_self_test import GRAZING, receiver_scene


def floor_points(prepared, images):
    gb = prepared.gbuffer
    pos = np.full(images["valid"].shape + (3,), np.nan)
    pos.reshape(-1, 3)[gb.pixel] = gb.position
    return pos, images["valid"] & (np.abs(pos[..., 2]) < 1e-9)


@pytest.fixture(scope="module")
def knife():
    prepared = prepare(load_scene(SCENES / "stress" / "knife_perpendicular.toml").with_resolution(64, 64))
    return prepared


@pytest.mark.parametrize("resolution", [128, 512])
@pytest.mark.parametrize("filter_size", [0.25, 1.0])
def test_light_kernel_is_a_ramp_of_its_world_length_at_every_resolution(knife, resolution, filter_size):
    # The knife's edge (x = 0, z = 1) projects from the light's centre to one
    # map column for every row; a tap u in [-1/2, 1/2) of a floor point at x
    # passes when x + u W > 0, W = filter_size * L, whatever the point's depth:
    # the passing fraction is clamp((x + W/2) / W, 0, 1). Resolution enters
    # only through the edge's cell and the 32 regular taps: at most one tap
    # step (1/32) plus the taps in the edge's cell (cell width over W).
    r = run_method("pcf", knife, {"resolution": resolution, "filter_size": filter_size})
    pos, floor = floor_points(knife, r.images)
    light = knife.scene.light
    width = filter_size * light.length
    near = floor & (np.abs(pos[..., 0]) < 2.0)  # the kernel stays on the blocker's 3-wide half-plane
    x = pos[..., 0][near]
    want = np.clip((x + width / 2) / width, 0.0, 1.0)
    got = r.images["visibility"][near]
    frame_cell = 2.0 * r.info["texel_size"]  # a cell's world size at the floor, with margin for depth spread
    assert np.max(np.abs(got - want)) <= 1 / 32 + frame_cell / width + 1e-6
    assert np.mean((got > 0) & (got < 1)) > 0.05  # the ramp is sampled


def test_cell_kernel_penumbra_shrinks_with_resolution(knife):
    # Reeves et al.'s kernel in cells: 9 cells at 4x the resolution is a
    # quarter of the world length, so the ramp is steeper (the reason the
    # light kernel is the default)
    partial = []
    for resolution in (128, 512):
        r = run_method("pcf", knife, {"resolution": resolution, "kernel": "cells", "filter": 9})
        _, floor = floor_points(knife, r.images)
        v = r.images["visibility"][floor]
        partial.append(np.mean((v > 0) & (v < 1)))
    assert partial[1] < 0.5 * partial[0], partial


@pytest.fixture(scope="module")
def grazing():
    prepared = receiver_scene(copy.deepcopy(BASE_SCENE), GRAZING)
    return prepared, run_method("exact", prepared).images


@pytest.mark.parametrize("filter_size", [0.5, 2.0])
def test_receiver_plane_keeps_a_tilted_receiver_lit_under_a_wide_kernel(grazing, filter_size):
    prepared, exact = grazing
    valid = exact["valid"]
    assert np.all(exact["visibility"][valid] == 1.0)  # nothing shadows the plane
    plane = run_method("pcf", prepared, {"filter_size": filter_size}).images["visibility"][valid]
    assert np.all(plane == 1.0)
    # the original comparison (the point's own depth at every tap): the
    # plane's depth changes across the kernel by more than the bias, and
    # the receiver shadows itself (measured 73% and 100% of the points)
    own = run_method("pcf", prepared, {"filter_size": filter_size, "receiver_plane": False}).images["visibility"]
    assert np.mean(own[valid] < 1.0) > 0.5


@pytest.fixture(scope="module")
def fig09():
    prepared = prepare(load_scene(SCENES / "fig09.toml").with_resolution(128, 128))
    exact = run_method("exact", prepared).images
    pos, floor = floor_points(prepared, exact)
    # the 0.6 x 0.6 cores of the two shadows (their centre-projected squares
    # are 1.2 x 1.2, centred (-1.6, 1) and (1.6, 1))
    high = floor & (np.abs(pos[..., 0] + 1.6) < 0.3) & (np.abs(pos[..., 1] - 1.0) < 0.3)
    low = floor & (np.abs(pos[..., 0] - 1.6) < 0.3) & (np.abs(pos[..., 1] - 1.0) < 0.3)
    assert high.sum() > 50 and low.sum() > 50
    return prepared, exact, high, low


def test_fig09_exact_penumbrae_follow_the_blocker_distance(fig09):
    _, exact, high, low = fig09
    v = exact["visibility"]
    # low blocker (penumbra 0.35 wide): its core is in umbra; the high
    # one's penumbra (2.0 wide) covers its whole core: ~40% of the light
    assert v[low].mean() < 0.05 and v[high].mean() > 0.3


@pytest.mark.parametrize("filter_size", [0.18, 0.5, 1.0])
def test_fig09_pcf_gives_both_blockers_the_same_penumbra(fig09, filter_size):
    # one footprint in the centre's map, one kernel: the same visibility
    # under both cores (to the cores' sampling, a few taps), whatever the kernel
    prepared, exact, high, low = fig09
    v = run_method("pcf", prepared, {"filter_size": filter_size}).images["visibility"]
    assert abs(v[high].mean() - v[low].mean()) < 0.05
    e = exact["visibility"]
    assert abs(e[high].mean() - e[low].mean()) > 0.3


def test_each_kernel_keeps_only_the_parameters_it_reads():
    # a result's parameters (and so the report's labels) carry only what the
    # setting reads: filter_size with the light kernel, filter with cells
    from methods.registry import get_method
    from reports.settings import label

    pcf = get_method("pcf")
    light = pcf.resolve_params({})[1]
    cells = pcf.resolve_params({"kernel": "cells", "filter": 33})[1]
    assert "filter_size" in light and "filter" not in light
    assert "filter" in cells and "filter_size" not in cells
    assert label(light, ["filter_size", "filter", "kernel"]) == "filter_size=1.0, kernel=light"
    assert label(cells, ["filter_size", "filter", "kernel"]) == "filter=33, kernel=cells"
