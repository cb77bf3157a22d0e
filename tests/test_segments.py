"""Interval algebra against a brute-force evaluation on a fine grid."""

import numpy as np

from methods.segments import Segments, complement_of_union


def covered(point, lo, hi, count, grid):
    mask = np.zeros((count, len(grid)), dtype=bool)
    for p, a, b in zip(point, lo, hi):
        mask[p] |= (grid >= a) & (grid <= b)
    return mask


def test_complement_of_union_matches_grid(rng):
    count = 50
    m = 400
    point = rng.integers(0, count - 5, m)  # the last points get no occluder
    lo = rng.uniform(-0.2, 1.0, m)
    hi = lo + rng.exponential(0.1, m)
    seg = complement_of_union(count, point, lo, hi)
    grid = (np.arange(20000) + 0.5) / 20000
    occ = covered(point, lo, hi, count, grid)
    vis = covered(seg.point, seg.t0, seg.t1, count, grid)
    # a grid cell can disagree only where it straddles an interval end
    both_or_neither = ~(occ ^ vis)
    assert both_or_neither.sum() <= 2 * m
    # visible lengths: exact complement of the union length
    union = 1.0 - occ.mean(axis=1)
    assert np.allclose(seg.visible_fraction(), union, atol=2 * 20 / 20000)
    assert np.all(seg.visible_fraction()[-5:] == 1.0)
    # sorted, disjoint, inside [0, 1]
    assert np.all(np.diff(seg.point) >= 0)
    same = seg.point[1:] == seg.point[:-1]
    assert np.all(seg.t0[1:][same] > seg.t1[:-1][same])
    assert seg.t0.min() >= 0.0 and seg.t1.max() <= 1.0


def test_exact_endpoints():
    seg = complement_of_union(2, np.array([0, 0, 0]), np.array([0.2, 0.25, 0.7]), np.array([0.3, 0.5, 1.5]))
    assert seg.point.tolist() == [0, 0, 1]
    assert seg.t0.tolist() == [0.0, 0.5, 0.0] and seg.t1.tolist() == [0.2, 0.7, 1.0]


def test_clip():
    seg = Segments.from_arrays(2, [0, 0, 1], [0.0, 0.5, 0.0], [0.2, 0.9, 1.0])
    c = seg.clip(np.array([0.1, 0.4]), np.array([0.6, 0.3]))
    assert c.point.tolist() == [0, 0] and c.t0.tolist() == [0.1, 0.5] and c.t1.tolist() == [0.2, 0.6]


def test_expand_ranges():
    from methods.segments import expand_ranges

    owner, index = expand_ranges(np.array([10, 0, 5]), np.array([2, 0, 3]))
    assert owner.tolist() == [0, 0, 2, 2, 2] and index.tolist() == [10, 11, 5, 6, 7]
    owner, index = expand_ranges(np.zeros(0, int), np.zeros(0, int))
    assert owner.size == 0 and index.size == 0


def test_blocks_cover_every_item_once_within_the_bound():
    from methods.segments import blocks
    rng = np.random.default_rng(5)
    for _ in range(50):
        counts = rng.integers(0, 20, size=rng.integers(0, 40))
        bound = int(rng.integers(1, 60))
        ranges = list(blocks(counts, bound))
        flat = [i for a, b in ranges for i in range(a, b)]
        assert flat == list(range(len(counts)))  # in order, each once
        for a, b in ranges:  # within the bound, unless one item alone exceeds it
            assert counts[a:b].sum() <= bound or b - a == 1
