"""Visible light segments: parameter intervals ``[t0, t1]`` of the light
(``E(t) = end0 + t (end1 - end0)``), any number per shading point, stored
flat and sorted by point so that every operation is vectorized."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def expand_ranges(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The flat indices ``starts[k] .. starts[k] + counts[k] - 1`` for every k,
    with the owner k of each: ``(owner, index)``. The vectorized form of
    "for each k, for each of its counts[k] items"."""
    counts = np.asarray(counts, dtype=np.int64)
    owner = np.repeat(np.arange(len(counts)), counts)
    within = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, np.asarray(starts, dtype=np.int64)[owner] + within


def blocks(counts: np.ndarray, block: int):
    """Consecutive ranges ``(start, stop)`` of items whose ``counts`` sum to
    at most ``block`` (at least one item each): the vectorized work of a
    pairing loop is done a block at a time, to bound its memory."""
    ends = np.cumsum(np.asarray(counts, dtype=np.int64))
    start = 0
    while start < len(ends):
        done = int(ends[start - 1]) if start else 0
        stop = min(len(ends), max(start + 1, int(np.searchsorted(ends, done + block, side="right"))))
        yield start, stop
        start = stop


@dataclass(frozen=True)
class Segments:
    point: np.ndarray  # int64 [M], index of the shading point, non-decreasing
    t0: np.ndarray  # float64 [M]
    t1: np.ndarray  # float64 [M], t1 > t0
    count: int  # number of shading points P

    @staticmethod
    def full(count: int) -> "Segments":
        return Segments(np.arange(count, dtype=np.int64), np.zeros(count), np.ones(count), count)

    @staticmethod
    def from_arrays(count: int, point, t0, t1) -> "Segments":
        """Sorted by (point, t0); empty or inverted intervals dropped."""
        point = np.asarray(point, dtype=np.int64)
        t0 = np.asarray(t0, dtype=np.float64)
        t1 = np.asarray(t1, dtype=np.float64)
        keep = t1 > t0
        point, t0, t1 = point[keep], t0[keep], t1[keep]
        order = np.lexsort((t0, point))
        return Segments(point[order], t0[order], t1[order], count)

    @property
    def nbytes(self) -> int:
        return self.point.nbytes + self.t0.nbytes + self.t1.nbytes

    def visible_fraction(self) -> np.ndarray:
        """Sum of segment lengths per point, in units of the light's length."""
        return np.bincount(self.point, weights=self.t1 - self.t0, minlength=self.count)

    def clip(self, lo: np.ndarray, hi: np.ndarray) -> "Segments":
        """Intersect each point's segments with its own interval ``[lo_p, hi_p]``."""
        t0 = np.maximum(self.t0, lo[self.point])
        t1 = np.minimum(self.t1, hi[self.point])
        keep = t1 > t0
        return Segments(self.point[keep], t0[keep], t1[keep], self.count)

    def per_point_counts(self) -> np.ndarray:
        return np.bincount(self.point, minlength=self.count)


def complement_of_union(count: int, point: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> Segments:
    """``[0, 1]`` minus the union of the occluded intervals ``[lo, hi]`` of
    each point: the visible segments.

    A segmented running maximum of the interval ends finds the gaps. It runs
    on int64 keys ``point * M + rank(hi)`` so that no float offset trick
    costs precision: the result is exact to the input's rounding.
    """
    lo = np.clip(np.asarray(lo, dtype=np.float64), 0.0, 1.0)
    hi = np.clip(np.asarray(hi, dtype=np.float64), 0.0, 1.0)
    point = np.asarray(point, dtype=np.int64)
    keep = hi > lo
    point, lo, hi = point[keep], lo[keep], hi[keep]
    m = len(point)
    if m == 0:
        return Segments.full(count)
    order = np.lexsort((lo, point))
    point, lo, hi = point[order], lo[order], hi[order]
    hi_values = np.sort(hi)
    rank = np.searchsorted(hi_values, hi)
    key = np.maximum.accumulate(point * m + rank)
    running_hi = hi_values[key - point * m]  # max of hi over this point's intervals so far
    first = np.ones(m, dtype=bool)
    first[1:] = point[1:] != point[:-1]
    last = np.ones(m, dtype=bool)
    last[:-1] = first[1:]
    gap_start = np.where(first, 0.0, np.roll(running_hi, 1))
    gaps = (point, gap_start, lo)
    tails = (point[last], running_hi[last], np.ones(int(last.sum())))
    occluded_points = np.zeros(count, dtype=bool)
    occluded_points[point] = True
    free = np.nonzero(~occluded_points)[0]
    return Segments.from_arrays(
        count,
        np.concatenate([gaps[0], tails[0], free]),
        np.concatenate([gaps[1], tails[1], np.zeros(len(free))]),
        np.concatenate([gaps[2], tails[2], np.ones(len(free))]),
    )
