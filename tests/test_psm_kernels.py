"""The polygonal shadow map's kernels (``methods.kernels.psm``) against
independent float64 numpy oracles written here, and invariant under the
block sizes that bound their memory: the multi-level map's every-hit ray
casting (against brute-force ray-triangle intersection), Step 2's count of
the records in front (against a loop over the cell's list), and Steps 3-4's
crossings and lit segments (against a per-point sort and sweep)."""

import types

import numpy as np
import pytest

from methods.kernels import download
from methods.kernels import backend
from methods.kernels.psm import (DeviceLines, DeviceMap, cancel_coincident, cell_directions, count_changes,
                                  multilevel_hits,
                                  primitive_runs, row_segments, step1_project, step2_counts)
from methods.algorithms.polygonal_shadow_map.multilevel_map import render_multilevel_map
from methods.raycast import RayCaster
from methods.segments import blocks
from methods.shadow_maps import MapFrame
from methods.work import Work, counting

# three stacked plates (two triangles each, at z = 0.5, 1, 1.5) over a floor, and a tilted triangle
PLATES = [np.array([[-0.5, -0.5, z], [0.5, -0.5, z], [0.5, 0.5, z]]) for z in (0.5, 1.0, 1.5)] + \
         [np.array([[-0.5, -0.5, z], [0.5, 0.5, z], [-0.5, 0.5, z]]) for z in (0.5, 1.0, 1.5)]
TRIANGLES = np.array(PLATES + [np.array([[-3.0, -3.0, 0.0], [3.0, -3.0, 0.0], [3.0, 3.0, 0.0]]),
                               np.array([[-3.0, -3.0, 0.0], [3.0, 3.0, 0.0], [-3.0, 3.0, 0.0]]),
                               np.array([[-1.3, 0.1, 0.2], [0.4, -1.1, 1.9], [0.9, 1.2, 0.7]])])
# a map looking down from (0.03, 0.02, 2.5) along -z, its columns along x: every cell's ray hits the floor
FRAME = MapFrame(np.array([0.03, 0.02, 2.5]), np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0]),
                 np.array([0.0, 0.0, -1.0]), 0.4, (-0.9, 0.8), (-0.85, 0.95), 23)


def _brute_force_hits(origin, d, tris):
    """Every (t, triangle) along each ray, float64 Moeller-Trumbore, sorted by t."""
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    out = []
    for dk in d:
        pv = np.cross(dk, e2)
        det = np.einsum("ij,ij->i", e1, pv)
        tv = origin - v0
        u = np.einsum("ij,ij->i", tv, pv) / det
        qv = np.cross(tv, e1)
        v = (qv @ dk) / det
        t = np.einsum("ij,ij->i", e2, qv) / det
        hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        # margins: how far each hit is from a triangle's edge (float32 may side either way on a graze)
        margin = np.minimum(np.minimum(u, v), 1 - u - v)
        k = np.nonzero(hit)[0]
        k = k[np.argsort(t[k])]
        out.append((t[k], k, margin[k] if k.size else np.zeros(0), np.min(np.abs(margin))))
    return out


def test_multilevel_hits_match_brute_force_intersection():
    caster = RayCaster(TRIANGLES)
    d = FRAME.cell_directions()
    origin = FRAME.light_position(0.0)
    truth = _brute_force_hits(origin, d, TRIANGLES)
    with counting(Work()) as work:
        offsets, depth, tri, point, layers = multilevel_hits(caster, FRAME, 0.0, 256)
    depth, tri, point = download(depth), download(tri), download(point)
    checked = 0
    for k, (t, ids, _, closest_edge) in enumerate(truth):
        if closest_edge < 1e-5:  # a ray grazing some edge: float32 may record it or not
            continue
        lo, hi = offsets[k], offsets[k + 1]
        assert np.array_equal(tri[lo:hi], ids), k
        # Mitsuba's float32 ray: t to float32 rounding of the scene's magnitude (about 1e-7 x 3)
        assert np.allclose(depth[lo:hi], t * (d[k] @ FRAME.w), rtol=1e-5, atol=1e-6)
        assert np.allclose(point[lo:hi], origin + d[k] * t[:, None], atol=1e-5)
        checked += 1
    assert checked > 0.9 * len(d)
    # a ray per cell per layer while it still hits: (records + 1) per cell, the last one a miss
    assert work.rays == int(np.sum(np.diff(offsets) + 1))
    assert layers == int(np.diff(offsets).max()) + 1


def test_cell_directions_are_the_frames_to_the_bit():
    assert np.array_equal(download(cell_directions(FRAME)), FRAME.cell_directions())


def _ulps(a, b):
    """Units in the last place between float64 arrays of finite values (the same sign or zero)."""
    ia, ib = a.view(np.int64), b.view(np.int64)
    ia = np.where(ia < 0, np.int64(-(2 ** 63)) - ia, ia)  # ordered as integers across the sign
    ib = np.where(ib < 0, np.int64(-(2 ** 63)) - ib, ib)
    return np.abs(ia - ib)


def test_step1_project_is_map_frame_project_within_an_ulp_or_two(rng):
    """Step 1's kernel against ``MapFrame.project`` at both ends and against the same projections in
    extended precision (``np.longdouble``, an independent computation). Each is a few float64 roundings of
    the exact value, so the kernel is within 4 ulps of numpy's (its dot products follow OpenBLAS's
    ``dgemv_t`` order, bit for bit numpy's on the machine it was written on, but numpy's BLAS picks its
    kernel by CPU, so no test may ask for its bits) and within 4 ulps of the extended one where the
    quotient is well conditioned; zeros, infinities and NaNs (a point at the light: 0/0) fall where
    numpy's do."""
    tilted = MapFrame(np.array([0.03, 0.02, 2.5]), *np.linalg.qr(rng.normal(size=(3, 3)))[0].T, 0.4,
                      (-0.9, 0.8), (-0.85, 0.95), 23)
    # an axis-aligned frame at the origin: products of exact zeros of both signs, a point at the light (0/0)
    axes = MapFrame(np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0]),
                    np.array([0.0, 0.0, -1.0]), 0.0, (-0.9, 0.8), (-0.85, 0.95), 23)
    grid = np.array(np.meshgrid(*[[-1.0, -0.0, 0.0, 1.0]] * 3)).reshape(3, -1).T
    for frame, points in ((FRAME, rng.normal(size=(20000, 3)) * 3.0), (tilted, rng.normal(size=(20000, 3))),
                          (axes, grid)):
        numpy_parts = (*frame.project(points, 0.0), *frame.project(points, 1.0)[:2])
        kernel_parts = step1_project(frame, points)
        for a, b in zip(numpy_parts, kernel_parts):
            finite = np.isfinite(a)
            assert np.array_equal(finite, np.isfinite(b)) and np.array_equal(np.isnan(a), np.isnan(b))
            assert np.array_equal(a[~finite & ~np.isnan(a)], b[~finite & ~np.isnan(b)])  # the same infinities
            assert np.array_equal(a == 0, b == 0)
            same_sign = finite & (np.sign(a) == np.sign(b))
            assert same_sign[finite & (a != 0)].all()
            assert _ulps(a[same_sign], b[same_sign]).max(initial=0) <= 4
        # extended precision: the projection as MapFrame.project defines it, each rounding float64's
        if frame is not axes:
            L = np.longdouble
            for s, parts in ((0.0, kernel_parts[:3]), (1.0, kernel_parts[3:])):
                q = points.astype(L) - frame.light_position(s).astype(L)
                depth = q @ frame.w.astype(L)
                col = ((q @ frame.u.astype(L)) / depth - L(frame.x_range[0])) / L(frame.x_range[1] - frame.x_range[0]) \
                    * L(frame.resolution)
                row = ((q @ frame.e.astype(L)) / depth - L(frame.y_range[0])) / L(frame.y_range[1] - frame.y_range[0]) \
                    * L(frame.resolution)
                # conditioned: |depth| away from 0 and the column not a near-cancellation of two large terms
                ok = (np.abs(depth) > 1e-3) & (np.abs(col) > 1e-3 * np.abs((q @ frame.u.astype(L)) / depth)) \
                    & (np.abs(row) > 1e-3 * np.abs((q @ frame.e.astype(L)) / depth))
                for got, want in zip(parts, (col, row, depth)):
                    rel = np.abs(got[ok].astype(L) - want[ok]) / np.abs(want[ok])
                    # a few roundings of 1.1e-16 each, amplified at most ~1e3 by the cancellation the mask admits
                    assert rel.max(initial=0) <= 2e-12


def test_multilevel_hits_are_invariant_under_the_block_size():
    caster = RayCaster(TRIANGLES)
    runs = []
    for lanes in (1 << 21, 37, 5):
        with counting(Work()) as work:
            offsets, depth, tri, point, layers = multilevel_hits(caster, FRAME, 1.0, 256, lanes=lanes)
        runs.append((offsets, download(depth), download(tri), download(point), layers, work.rays))
    for other in runs[1:]:
        for a, b in zip(runs[0], other):
            assert np.array_equal(a, b)


def test_max_layers_keeps_the_nearest_hits():
    caster = RayCaster(TRIANGLES)
    full = render_multilevel_map(caster, FRAME, 0.5)
    two = render_multilevel_map(caster, FRAME, 0.5, max_layers=2)
    assert two.layers == 2 and full.layers > 2
    for k in range(FRAME.resolution ** 2):  # each cell's first (at most) two records, the same ones
        n = min(2, full.counts[k])
        assert two.counts[k] == n
        assert np.array_equal(two.depth[two.offsets[k]:two.offsets[k] + n], full.depth[full.offsets[k]:full.offsets[k] + n])


@pytest.mark.parametrize("storage", ["records", "compact"])
def test_device_map_holds_the_maps_depths_and_cells(storage):
    mlm = render_multilevel_map(RayCaster(TRIANGLES), FRAME, 0.3, storage=storage, with_ids=storage == "records")
    dmap = DeviceMap(mlm)
    assert mlm.records > FRAME.resolution ** 2
    assert np.array_equal(download(dmap.depth), mlm.depth)
    assert np.array_equal(download(dmap.record_cell), np.repeat(np.arange(FRAME.resolution ** 2), mlm.counts))


def _fake_map(rng, cells, mean):
    counts = rng.poisson(mean, cells)
    offsets = np.zeros(cells + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    depth = rng.uniform(0.0, 2.0, offsets[-1])
    tri = rng.integers(0, 6, offsets[-1]).astype(np.int32)
    return types.SimpleNamespace(offsets=offsets, depth=depth, triangle=tri)


@pytest.mark.parametrize("with_own", [False, True])
def test_step2_counts_match_a_loop_over_the_cells(rng, with_own):
    mlm = _fake_map(rng, 400, 2.5)
    cell = rng.integers(0, 400, 3000)
    limit = rng.uniform(0.0, 2.0, 3000)
    limit[:50] = mlm.depth[mlm.offsets[cell[:50]]]  # ties: a record at the limit is not in front
    own = rng.integers(0, 6, 3000) if with_own else None
    expect = np.array([sum(1 for r in range(mlm.offsets[c], mlm.offsets[c + 1])
                           if mlm.depth[r] < lim and (own is None or mlm.triangle[r] != own[i]))
                       for i, (c, lim) in enumerate(zip(cell, limit))])
    dmap = DeviceMap(mlm)
    for lanes in (1 << 21, 7):
        assert np.array_equal(step2_counts(dmap, cell, limit, own, lanes=lanes), expect)


def _tied_map(rng, r, mean, triangles=6):
    """A fake map of ``r x r`` cells whose depths take a few values (equal
    depth gaps: the ties the ranking must break in record order), some
    cells empty."""
    mlm = _fake_map(rng, r * r, mean)
    mlm.depth = rng.integers(1, 6, len(mlm.depth)) * 0.25
    mlm.triangle = rng.integers(0, triangles, len(mlm.depth)).astype(np.int32)
    return mlm


def _oracle_count_changes(mlm, r, step):
    """Written out: each cell (not in the border column on the neighbour's
    side) with more records than its neighbour, its records ranked by their
    smallest relative depth gap to the neighbour's (largest first, ties in
    record order), the first ``extra`` kept."""
    cells, recs = [], []
    for row in range(r):
        for col in range(1, r) if step < 0 else range(r - 1):
            c, nb = row * r + col, row * r + col + step
            own = range(mlm.offsets[c], mlm.offsets[c + 1])
            other = range(mlm.offsets[nb], mlm.offsets[nb + 1])
            extra = len(own) - len(other)
            if extra <= 0:
                continue
            gap = {k: min((abs(mlm.depth[k] - mlm.depth[j]) / max(abs(mlm.depth[k]), 1e-300) for j in other),
                          default=np.inf) for k in own}
            for k in sorted(own, key=lambda k: -gap[k])[:extra]:  # sorted is stable: ties in record order
                cells.append(c)
                recs.append(k)
    return np.array(cells, dtype=np.int64), np.array(recs, dtype=np.int64)


@pytest.mark.parametrize("with_ids", [False, True])
def test_count_changes_match_a_loop_over_the_cells(rng, with_ids):
    r = 17
    mlm = _tied_map(rng, r, 1.8)
    if not with_ids:
        mlm.triangle = None
    kind, cell, rec, depth, tri = count_changes(DeviceMap(mlm), r)
    for k, step in ((0, -1), (1, 1)):  # entering points first, then leaving ones
        expect_cells, expect_recs = _oracle_count_changes(mlm, r, step)
        assert len(expect_recs) > 100
        mine = kind == k
        assert np.array_equal(cell[mine], expect_cells) and np.array_equal(rec[mine], expect_recs)
    assert np.all(np.diff(kind) >= 0)
    assert np.array_equal(depth, mlm.depth[rec])
    assert tri is None if not with_ids else np.array_equal(tri, mlm.triangle[rec])


@pytest.mark.parametrize("triangles", [9, 1 << 30])  # a 32-bit key, and a 64-bit one (row and triangle bits > 32)
def test_primitive_runs_match_a_loop_over_the_records(rng, triangles):
    r = 13
    mlm = _tied_map(rng, r, 2.2, triangles=9)
    # a triangle recurs along a row, with gaps and within a cell; large ids use the key's high bits
    mlm.triangle = (mlm.triangle * (triangles // 9)).astype(np.int32)
    first, last = {}, {}
    for c in range(r * r):
        for k in range(mlm.offsets[c], mlm.offsets[c + 1]):
            key = (c // r, int(mlm.triangle[k]))
            first.setdefault(key, k)  # cells and records in increasing order: the first seen is the first
            last[key] = k
    kind, cell, rec, depth, tri = primitive_runs(DeviceMap(mlm), r, triangles)
    expect = [first[k] for k in sorted(first)] + [last[k] for k in sorted(last)]
    assert np.array_equal(rec, expect)
    assert np.array_equal(kind, [0] * len(first) + [1] * len(last))
    assert np.array_equal(cell, np.searchsorted(mlm.offsets, rec, side="right") - 1)
    assert np.array_equal(depth, mlm.depth[rec]) and np.array_equal(tri, mlm.triangle[rec])


def test_cancel_coincident_matches_a_loop_over_the_groups(rng):
    """Scan-line points of one row at one point to the bit (0.0 and -0.0
    differ) cancel min(enter, leave) of each kind, lowest triangle first
    (ties: lowest index); written out with a dictionary."""
    n = 3000
    pool = rng.normal(size=(40, 3))
    pool[0] = [0.0, 0.5, 1.0]
    pool[1] = [-0.0, 0.5, 1.0]
    point = pool[rng.integers(0, len(pool), n)]
    row, kind, tri = rng.integers(0, 5, n), rng.integers(0, 2, n), rng.integers(0, 30, n)
    groups = {}
    for i in range(n):
        groups.setdefault((int(row[i]), point[i].tobytes()), []).append(i)
    expect = []
    for members in groups.values():
        by_kind = [sorted((m for m in members if kind[m] == k), key=lambda m: (tri[m], m)) for k in (0, 1)]
        cancel = min(len(by_kind[0]), len(by_kind[1]))
        expect += by_kind[0][cancel:] + by_kind[1][cancel:]
    got = cancel_coincident(row, kind, tri, point)
    assert len(got) < n - 500  # many cancel
    assert np.array_equal(got, sorted(expect))


def test_critical_point_kernels_compile_once_for_every_resolution(rng):
    """The resolution and the record count are kernel parameters, not
    literals: a second map of another size launches only kernels the first
    launched (Dr.Jit's kernel history, as ``test_kernel_reuse``)."""
    _, dr = backend()

    def launched(r):
        dmap = DeviceMap(_tied_map(rng, r, 1.5))
        before = dr.flag(dr.JitFlag.KernelHistory)
        dr.kernel_history()
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        try:
            count_changes(dmap, r)
            primitive_runs(dmap, r, 100)
            m = 7 * r  # scan-line points, as many as the map's size suggests
            cancel_coincident(rng.integers(0, r, m), rng.integers(0, 2, m), rng.integers(0, 9, m),
                              rng.integers(0, 3, (m, 3)) * 0.5)
            history = dr.kernel_history()
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, before)
        return {str(e["hash"]) for e in history if e.get("type") == dr.KernelType.JIT}

    first = launched(19)
    assert first and launched(23) <= first


def _oracle_segments(lines, row_offsets, row, p0, p1, limit, own, count0):
    """Per point, written out: the crossings of its line with its row's
    nearer lines, sorted by s (stable: ties in line order), and the sweep."""
    point, t0, t1, final, has_events = [], [], [], [], []
    crossings = 0
    for i in range(len(row)):
        ev = []
        for ln in range(row_offsets[row[i]], row_offsets[row[i] + 1]):
            if not lines["depth"][ln] < limit[i] or (own is not None and lines["tri"][ln] == own[i]):
                continue
            d0 = lines["a0"][ln] - p0[i]
            den = d0 + (p1[i] - lines["a1"][ln])
            if den == 0.0:
                continue
            s = d0 / den
            if 0.0 < s < 1.0:
                ev.append((s, 1 if (lines["kind"][ln] == 0) == (d0 > 0) else -1))
        ev.sort(key=lambda e: e[0])  # stable
        crossings += len(ev)
        c, start = count0[i], 0.0
        for s, delta in ev + [(1.0, 0)]:
            if c <= 0 and s > start:
                point.append(i), t0.append(start), t1.append(s)
            c, start = c + delta, s
        final.append(c)
        has_events.append(bool(ev))
    return (np.array(point, dtype=np.int64), np.array(t0), np.array(t1), np.array(final), np.array(has_events),
            crossings)


@pytest.mark.parametrize("with_own", [False, True])
def test_row_segments_match_a_per_point_sweep(rng, with_own):
    rows, n_points = 30, 2000
    n_lines = rng.integers(0, 12, rows)
    row_offsets = np.zeros(rows + 1, dtype=np.int64)
    np.cumsum(n_lines, out=row_offsets[1:])
    m = int(row_offsets[-1])
    # columns on a coarse grid, so that equal crossings (ties) and parallel lines (den = 0) occur
    lines = {"a0": rng.integers(0, 40, m) / 4.0, "a1": rng.integers(0, 40, m) / 4.0,
             "depth": rng.uniform(0, 1, m), "kind": rng.integers(0, 2, m), "tri": rng.integers(0, 5, m)}
    row = rng.integers(0, rows, n_points)
    p0, p1 = rng.integers(0, 40, n_points) / 4.0, rng.integers(0, 40, n_points) / 4.0
    p0[:100], p1[:100] = rng.uniform(0, 10, 100), rng.uniform(0, 10, 100)
    limit = rng.uniform(0, 1.2, n_points)
    own = rng.integers(0, 5, n_points) if with_own else None
    count0 = rng.integers(0, 3, n_points)
    expect = _oracle_segments(lines, row_offsets, row, p0, p1, limit, own, count0)
    assert len(expect[0]) > 100 and expect[4].sum() > 100
    dl = DeviceLines(lines, row_offsets, 0)
    per_point = row_offsets[row + 1] - row_offsets[row]
    for block in (1 << 21, 40, 1):  # one block, several, one point a block
        point, t0, t1, final, has_events, crossings = row_segments(dl, row, p0, p1, limit, own, count0,
                                                                   blocks(per_point, block))
        for a, b in zip((point, t0, t1, final, has_events), expect[:5]):
            assert np.array_equal(a, b), block
        assert crossings == expect[5]
