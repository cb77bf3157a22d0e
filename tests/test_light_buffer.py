"""The linear light buffer only prunes work: it equals exact clipping."""

import numpy as np
import pytest

from methods.algorithms.light_buffer import ANGLE_SLACK, axis_frame, sector_lists
from methods.clipping import clip_visible_segments, occluded_intervals
from methods.kernels import clipping as kernel
from methods.run import prepare, run_method
from methods.scene import Light
from methods.scene_file import load_scene, scene_from_dict
from conftest import SCENES, add_decoy
from test_scene_file import REPORT_SCENES


def angles(light, points: np.ndarray) -> np.ndarray:
    """The numpy oracle of the light buffer's sector angle (the render finds it in the kernel's lane,
    ``methods.kernels.clipping.SectorLists``): the angle around the light's axis in [0, 2 pi)."""
    _, e1, e2 = axis_frame(light)
    rel = points - light.end0
    return np.mod(np.arctan2(rel @ e2, rel @ e1), 2 * np.pi)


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


def _soup(rng, points=400, triangles=60):
    light = Light(np.array([-1.0, 0.3, 2.0]), np.array([1.2, -0.2, 2.1]), np.ones(3))
    tris = rng.uniform(-1, 1, (triangles, 1, 3)) * [2.5, 2.5, 1.5] + [0, 0, 1] + rng.normal(0, 0.3, (triangles, 3, 3))
    x = rng.uniform(-3, 3, (points, 3)) * [1, 1, 0.3]
    own = np.where(rng.uniform(size=points) < 0.3, rng.integers(0, triangles, points), -1)
    return light, x, tris, own


def _device_lists(light, offsets, cand):
    _, e1, e2 = axis_frame(light)
    return kernel.SectorLists(offsets, cand, light.end0, e1, e2)


@pytest.mark.parametrize("sectors", [1, 4, 36, 360])
def test_kernel_sector_is_the_angles_sector(rng, sectors):
    """The kernel's sector lookup (``SectorLists``, Dr.Jit's atan2) is the
    numpy ``angles`` sector wherever the angle is not within 1e-12 of a
    sector boundary (the two atan2 differ by a few ulps), and at most the
    neighbouring sector there, which the lists' slack covers: points placed
    on the boundaries (0, the sector widths, 2 pi - 1e-16 ...) included."""
    light, x, tris, _ = _soup(rng, points=3000)
    _, e1, e2 = axis_frame(light)
    # points exactly at, and a few ulps either side of, every boundary angle (the first 64 at most)
    k = np.arange(min(sectors, 64))
    phi = np.concatenate([k * 2 * np.pi / sectors + d for d in (0.0, 1e-15, -1e-15)])
    r = rng.uniform(0.1, 3.0, len(phi))
    on = light.end0 + rng.uniform(-1, 2, (len(phi), 1)) * light.axis + r[:, None] * (
        np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    x = np.concatenate([x, on])
    width = 2 * np.pi / sectors
    a = angles(light, x)
    ref = np.minimum((a / width).astype(np.int64), sectors - 1)
    offsets, cand = sector_lists(light, tris, sectors)
    got = kernel.sectors_of(_device_lists(light, offsets, cand), x)
    frac = a / width - np.floor(a / width)
    near_boundary = (np.minimum(frac, 1 - frac) * width < 1e-12) | (a < 1e-12) | (2 * np.pi - a < 1e-12)
    assert np.array_equal(got[~near_boundary], ref[~near_boundary])
    assert np.all(np.minimum((got - ref) % sectors, (ref - got) % sectors) <= 1)
    assert (~near_boundary).sum() >= 3000 and near_boundary.sum() >= len(k)
    assert ANGLE_SLACK > 1e-12  # what lets a near-boundary point use either neighbour's list


@pytest.mark.parametrize("sectors", [1, 8, 36, 360])
def test_kernel_lookup_equals_per_point_lists(rng, sectors):
    """Clipping by the sector lists looked up in the kernel equals clipping
    by each point's list given per point (its numpy ``angles`` sector): the
    same segments to the bit and the same pair, hit and visited counts, with
    and without the sphere cull, in one block and in blocks of 7 lists."""
    light, x, tris, own = _soup(rng)
    offsets, cand = sector_lists(light, tris, sectors)
    sector = np.minimum((angles(light, x) / (2 * np.pi / sectors)).astype(np.int64), sectors - 1)
    per_point = (offsets[sector], np.diff(offsets)[sector], cand)
    device = _device_lists(light, offsets, cand)
    for cull in (True, False):
        ref, ref_counts = clip_visible_segments(light, x, tris, own, per_point, cull)
        assert ref_counts["visited"] == int(np.diff(offsets)[sector].sum())
        assert ref_counts["occluding_pairs"] > 50
        for chunk in (1 << 20, 7 * device.longest):
            seg, counts = clip_visible_segments(light, x, tris, own, device, cull, chunk)
            assert counts == ref_counts
            for a, b in zip((seg.point, seg.t0, seg.t1), (ref.point, ref.t0, ref.t1)):
                assert np.array_equal(a, b)


def test_points_order_changes_no_output(rng):
    """The lookup is per lane: the points in another order (and so other
    blocks and other SIMD packets) give each point the same segments to the
    bit and the same counts."""
    light, x, tris, own = _soup(rng)
    offsets, cand = sector_lists(light, tris, 36)
    device = _device_lists(light, offsets, cand)
    seg, counts = clip_visible_segments(light, x, tris, own, device, chunk_pairs=5 * device.longest)
    perm = rng.permutation(len(x))
    pseg, pcounts = clip_visible_segments(light, x[perm], tris, own[perm], device, chunk_pairs=5 * device.longest)
    assert pcounts == counts and counts["occluding_pairs"] > 50
    back = perm[pseg.point]  # each segment's point in the original order
    order = np.lexsort((pseg.t0, back))
    for a, b in zip((back[order], pseg.t0[order], pseg.t1[order]), (seg.point, seg.t0, seg.t1)):
        assert np.array_equal(a, b)
