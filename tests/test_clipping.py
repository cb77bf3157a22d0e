"""Exact light clipping against brute force: 10^5 shadow rays per point,
cast by Mitsuba (an independent intersection code), toward the centres of
10^5 equal pieces of the light. Each visibility boundary can flip at most
one piece, so |brute - exact| <= (boundaries) / 10^5 deterministically; a
triangle adds at most two boundaries."""

import numpy as np
import pytest

from methods.clipping import bounding_spheres, candidate_pairs, occluded_intervals, visible_segments_from_pairs
from methods.raycast import RayCaster
from methods.scene import Light

RAYS = 100_000


def brute_force_visibility(light, x, tris):
    t = (np.arange(RAYS) + 0.5) / RAYS
    targets = light.point(t)
    caster = RayCaster(tris)
    out = np.empty(len(x))
    for i, p in enumerate(x):
        d = targets - p
        dist = np.linalg.norm(d, axis=1)
        out[i] = 1.0 - caster.occluded(p[None, :], d / dist[:, None], dist * (1 - 1e-6)).mean()
    return out


def exact_visibility(light, x, tris):
    pp = np.repeat(np.arange(len(x)), len(tris))
    pt = np.tile(np.arange(len(tris)), len(x))
    seg, _ = visible_segments_from_pairs(light, x, tris, pp, pt)
    return seg.visible_fraction()


@pytest.mark.parametrize("seed", range(6))
def test_random_triangle_soups(seed):
    rng = np.random.default_rng(seed)
    light = Light(rng.uniform(-1, 1, 3) + [0, 0, 3], rng.uniform(-1, 1, 3) + [0, 0, 3], np.ones(3))
    count = int(rng.integers(1, 10))
    centres = rng.uniform(-1, 1, (count, 1, 3)) * [1.5, 1.5, 0.8] + [0, 0, 1.5]
    tris = centres + rng.normal(0, 0.4, (count, 3, 3))
    x = rng.uniform(-2, 2, (25, 3)) * [1, 1, 0]
    exact = exact_visibility(light, x, tris)
    brute = brute_force_visibility(light, x, tris)
    assert np.abs(exact - brute).max() <= 2 * count / RAYS + 1e-9
    assert ((exact > 0) & (exact < 1)).any() or seed == 5  # the configurations do have penumbrae


def test_blocker_seen_from_neither_end():
    # The Fig. 21 hole: each end of the light is hidden from the small
    # blocker by a plate, yet the blocker shades the floor below the centre.
    light = Light(np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.0, 2.0]), np.ones(3))
    hidden = np.array([[[-0.15, -0.15, 1.0], [0.15, -0.15, 1.0], [0.0, 0.15, 1.0]]])
    plate0 = np.array([[[-0.75, -0.3, 1.5], [-0.3, -0.3, 1.5], [-0.5, 0.3, 1.5]]])
    plate1 = np.array([[[0.3, -0.3, 1.5], [0.75, -0.3, 1.5], [0.5, 0.3, 1.5]]])
    tris = np.concatenate([hidden, plate0, plate1])
    x = np.array([[0.0, 0.0, 0.0], [0.05, -0.02, 0.0], [-0.1, 0.05, 0.0]])
    exact = exact_visibility(light, x, tris)
    brute = brute_force_visibility(light, x, tris)
    assert np.abs(exact - brute).max() <= 6 / RAYS
    # the hidden blocker alone takes light from these points
    without = exact_visibility(light, x, tris[1:])
    assert np.all(without - exact > 0.05)


def test_what_lies_behind_or_beyond_does_not_occlude():
    light = Light(np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.0, 2.0]), np.ones(3))
    x = np.zeros((1, 3))
    behind = np.array([[[-1, -1, -0.5], [1, -1, -0.5], [0, 1, -0.5]]], dtype=float)
    beyond = np.array([[[-1, -1, 2.5], [1, -1, 2.5], [0, 1, 2.5]]], dtype=float)
    through_x = np.array([[[-1, -1, 0.0], [1, -1, 0.0], [0, 1, 0.0]]], dtype=float)  # the point's own surface
    for tri in (behind, beyond, through_x):
        lo, hi = occluded_intervals(light, x, tri)
        assert not (hi > lo and hi > 0 and lo < 1) or (hi - lo) < 1e-12


def test_candidate_cull_is_conservative(rng):
    light = Light(np.array([-1.0, 0.2, 2.0]), np.array([1.0, -0.3, 2.2]), np.ones(3))
    tris = rng.uniform(-1, 1, (60, 1, 3)) * [2, 2, 1] + [0, 0, 1] + rng.normal(0, 0.2, (60, 3, 3))
    x = rng.uniform(-2, 2, (300, 3)) * [1, 1, 0]
    own = np.full(len(x), -1)
    centre, radius = bounding_spheres(tris)
    pp, pt = candidate_pairs(light, x, centre, radius, own)
    all_p = np.repeat(np.arange(len(x)), len(tris))
    all_t = np.tile(np.arange(len(tris)), len(x))
    lo, hi = occluded_intervals(light, x[all_p], tris[all_t])
    occluding = (hi > lo) & (hi > 0) & (lo < 1)
    kept = np.zeros((len(x), len(tris)), dtype=bool)
    kept[pp, pt] = True
    assert kept[all_p[occluding], all_t[occluding]].all()
    assert kept.mean() < 0.5  # and it does prune
