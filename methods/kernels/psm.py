"""Kernels of the polygonal shadow map: its multi-level maps' ray casting
(``multilevel_hits``), its critical points (``count_changes``,
``primitive_runs``, ``cancel_coincident``), Step 1's projections
(``step1_project``) and its Steps 2-3 per point (``step2_counts``,
``row_crossings``).

Multi-level map (``multilevel_hits``): lanes are the map's cells still
hitting something, one layer of hits per kernel. The cells' ray directions
(``MapFrame.cell_directions``, rewritten here: the same float64 operations
in the same order) stay on the device; each layer is one kernel (the ray's
restart point in float64, rounded to Mitsuba's float32 ray relative to the
geometry's centre as ``RayCaster.first_hit`` does, the BVH traversal, the
record's planar depth and 3-D point), then ``dr.compress`` keeps the lanes
that hit for the next layer (the numpy code's ``active[hit]``). A record's
place in the flat, cell-major list is known without sorting: a cell's
records come one per layer in increasing t, so record k of cell c goes to
``offsets[c] + k`` (``offsets`` by ``dr.prefix_sum`` over the per-cell
counts). The layers stay a Python loop (one kernel each, a few per scene)
rather than one symbolic loop over layers: a cell's record count is not
known before its loop ends, and a symbolic loop would need a second
traversal (doubling the rays) or a guessed buffer.

Steps 2-3 (``step2_counts``, ``row_crossings``): one lane a point, a
symbolic loop (``dr.while_loop``) over its map cell's records (Step 2: the
elements in front) or over its row's critical lines (Step 3: the
crossings), float64 throughout. Crossings are a variable-length list per
point: a first kernel counts them per point, ``dr.prefix_sum`` gives each
point its place, a second kernel writes them; sorting them by ``s`` and
turning them into lit segments (Step 4) stays numpy (README "Kernels":
measured).

Critical points (the build's ``polygonal s.m.`` stage): the report's
element-count changes (``count_changes``: one lane a cell, then one lane a
growing cell over its few records), a primitive's runs along a row
(``primitive_runs``: a stable ``dr.argsort`` of the records by (row,
triangle)) and the scan-line mode's cancellation of coincident points
(``cancel_coincident``: stable sorts by the points' bits), each the same
points in the same order as the numpy code it replaced (integer work and
the same float64 operations: ``tests/test_psm_kernels.py`` checks them
against loops written out).
"""

from __future__ import annotations

import numpy as np

from ..work import count
from . import LANES, backend, download, opaque, opaque3, upload

MISS = 0xFFFFFFFF


def cell_directions(frame):
    """Unit ray directions through the cell centres, ``Vector3d`` of ``R*R``
    lanes row-major: ``MapFrame.cell_directions`` as Dr.Jit code (the same
    float64 operations in the same order)."""
    mi, dr = backend()
    r = frame.resolution
    cells = dr.arange(mi.UInt32, r * r)
    r_u = opaque(r, "u32")
    r_f = opaque(float(r))
    row = cells // r_u
    col = cells - row * r_u
    x0, x1 = frame.x_range
    y0, y1 = frame.y_range
    xx = opaque(x0) + (mi.Float64(col) + 0.5) / r_f * opaque(float(x1 - x0))
    yy = opaque(y0) + (mi.Float64(row) + 0.5) / r_f * opaque(float(y1 - y0))
    d = xx * opaque3(frame.u) + yy * opaque3(frame.e) + opaque3(frame.w)
    norm = dr.sqrt(d.x * d.x + d.y * d.y + d.z * d.z)
    # component by component: Dr.Jit divides a vector by a scalar as one reciprocal and three
    # multiplies (1-ulp differences from numpy's d / |d| in a quarter of the lanes, measured)
    return mi.Vector3d(d.x / norm, d.y / norm, d.z / norm)


def multilevel_hits(caster, frame, s: float, max_layers: int, restart: float = 1e-5, lanes: int = LANES):
    """Every intersection of every cell's ray from ``E(s)``: ``(offsets,
    depth, triangle, point, layers)`` with ``offsets`` numpy int64
    ``[R*R + 1]`` and the records (Dr.Jit ``Float64`` planar depth,
    ``UInt32`` triangle, ``Vector3f`` point: the float64 point rounded
    once) cell-major, each cell's in
    increasing distance; ``layers`` is the most layers any block cast.
    Cells go in blocks of at most ``lanes``. Counts the rays cast
    (``methods.work``): a ray per cell still active per layer, as the
    numpy ``RayCaster.all_hits`` this replaced.

    Restart rule: each layer starts at ``t (1 + restart) + restart *
    scale`` past the previous hit, ``scale`` the magnitude float32 rounds
    at (the origin's and the geometry's largest local coordinate), with no
    absolute unit in it, so that a scaled copy of a scene records the same
    hits; a triangle hit again at once (rounding) is not recorded twice."""
    mi, dr = backend()
    scene = caster._scene
    r = frame.resolution
    n = r * r
    origin = frame.light_position(s)
    scale = max(float(np.abs(origin - caster.origin_shift).max()), caster.extent) or 1.0
    d_all = cell_directions(frame)
    dr.eval(d_all)
    origin_dr = opaque3(origin)
    shift = opaque3(caster.origin_shift)
    w = opaque3(frame.w)
    one_plus, offset = opaque(1.0 + restart), opaque(restart * scale)
    counts = dr.zeros(mi.UInt32, n)
    layer_records = []
    layers = 0
    for c0 in range(0, n, lanes):
        # the active lanes' state, compacted after every layer
        m = min(lanes, n - c0)
        cell = dr.arange(mi.UInt32, m) + opaque(c0, "u32")
        t_done = dr.zeros(mi.Float64, m)
        last = dr.full(mi.UInt32, MISS, m)
        rank = dr.zeros(mi.UInt32, m)
        layer = 0
        while dr.width(cell) and layer < max_layers:
            count(rays=dr.width(cell))
            d = dr.gather(mi.Vector3d, d_all, cell)
            start = origin_dr + d * t_done
            pi = scene.ray_intersect_preliminary(mi.Ray3f(mi.Point3f(start - shift), mi.Vector3f(d)))
            hit = dr.isfinite(pi.t)
            tri = pi.prim_index
            fresh = hit & (tri != last)
            t_abs = t_done + mi.Float64(pi.t)
            new_rank = rank + dr.select(fresh, 1, 0)
            # a cell whose ray missed has all its records: its count is final
            dr.scatter(counts, new_rank, cell, ~hit)
            depth = t_abs * (d.x * w.x + d.y * w.y + d.z * w.z)
            point = mi.Vector3f(origin_dr + d * t_abs)  # stored as float32 (the records layout's)
            next_t = t_abs * one_plus + offset
            dr.eval(fresh, hit, t_abs, tri, new_rank, depth, point, next_t, counts)
            keep = dr.compress(fresh)
            layer_records.append(tuple(dr.gather(type(a), a, keep) for a in (cell, rank, depth, tri, point)))
            alive = dr.compress(hit)
            cell, t_done, last, rank = (dr.gather(type(a), a, alive) for a in (cell, next_t, tri, new_rank))
            dr.eval(*layer_records[-1], cell, t_done, last, rank)
            layer += 1
        if dr.width(cell):  # max_layers reached: the cells still hitting keep what they have
            dr.scatter(counts, rank, cell)
        layers = max(layers, layer)
    offsets_dr = dr.prefix_sum(counts)
    dr.eval(offsets_dr)
    counts_np = download(counts).astype(np.int64)
    total = int(counts_np.sum())
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts_np, out=offsets[1:])
    depth = dr.zeros(mi.Float64, total)
    tri = dr.zeros(mi.UInt32, total)
    point = dr.zeros(mi.Vector3f, total)
    for rec_cell, rec_rank, rec_depth, rec_tri, rec_point in layer_records:
        if dr.width(rec_cell) == 0:
            continue
        place = dr.gather(mi.UInt32, offsets_dr, rec_cell) + rec_rank
        dr.scatter(depth, rec_depth, place)
        dr.scatter(tri, rec_tri, place)
        dr.scatter(point, rec_point, place)
    dr.eval(depth, tri, point)
    return offsets, depth, tri, point, layers


class DeviceMap:
    """What the critical points (``primitive_runs``, ``count_changes``) and
    Step 2 read of a multi-level map, on the device: ``offsets``
    (``UInt32``, ``R*R + 1``), every record's planar depth (``Float64``,
    the map's own decoded values), triangle (``Int32``, or None) and cell
    (``record_cell``, ``UInt32``, when asked for)."""

    def __init__(self, mlm):
        mi, dr = backend()
        self.offsets = upload(mlm.offsets, "u32")
        stored = getattr(mlm, "depth_stored", None)
        if stored is not None and stored.dtype == np.float32:  # records layout: widened on the device, exactly
            self.depth = mi.Float64(upload(stored, "f32"))
        else:
            self.depth = upload(mlm.depth)
        self.triangle = None if mlm.triangle is None else upload(mlm.triangle, "i32")
        self.records = int(mlm.offsets[-1])
        self._record_cell = None
        dr.eval(self.offsets, self.depth, self.triangle)

    @property
    def record_cell(self):
        """Every record's cell (``UInt32``), made on first use (``primitive_runs``)."""
        if self._record_cell is None:
            _, dr = backend()
            self._record_cell = _record_cells(self.offsets, dr.width(self.offsets) - 1, self.records)
            dr.eval(self._record_cell)
        return self._record_cell


class DeviceLines:
    """The critical lines on the device (``Float64`` a0, a1, depth;
    ``Int32`` tri; ``Bool`` entering) and the rows' offsets into them."""

    def __init__(self, lines: dict, row_offsets: np.ndarray, enter_kind: int):
        mi, dr = backend()
        self.a0, self.a1, self.depth = (upload(lines[k])
                                        for k in ("a0", "a1", "depth"))
        self.tri = upload(lines["tri"], "i32")
        self.enter = upload(lines["kind"] == enter_kind, "bool")
        self.row_offsets = upload(row_offsets, "u32")
        dr.eval(self.a0, self.a1, self.depth, self.tri, self.enter, self.row_offsets)


def step2_counts(dmap: DeviceMap, cell: np.ndarray, limit: np.ndarray, own: np.ndarray | None,
                 lanes: int = LANES) -> np.ndarray:
    """Step 2: per point, the records of its map cell nearer than its
    ``limit`` (and not of its own triangle, with ``own``), int64. One lane a
    point, a symbolic loop over the cell's records."""
    mi, dr = backend()
    n = len(cell)
    out = np.zeros(n, dtype=np.int64)
    if n == 0:
        return out
    cell_dr, limit_dr = upload(cell, "u32"), upload(limit)
    own_dr = None if own is None else upload(own, "i32")
    dr.eval(cell_dr, limit_dr, own_dr)
    for q0 in range(0, n, lanes):
        m = min(lanes, n - q0)
        q = dr.arange(mi.UInt32, m) + opaque(q0, "u32")
        c = dr.gather(mi.UInt32, cell_dr, q)
        lim = dr.gather(mi.Float64, limit_dr, q)
        mine = None if own_dr is None else dr.gather(mi.Int32, own_dr, q)
        lo = dr.gather(mi.UInt32, dmap.offsets, c)
        hi = dr.gather(mi.UInt32, dmap.offsets, c + 1)

        def body(k, front):
            nearer = dr.gather(mi.Float64, dmap.depth, k) < lim
            if mine is not None:
                nearer &= dr.gather(mi.Int32, dmap.triangle, k) != mine
            return k + 1, front + dr.select(nearer, mi.UInt32(1), mi.UInt32(0))

        _, front = dr.while_loop((lo, dr.zeros(mi.UInt32, m)), lambda k, _: k < hi, body)
        dr.eval(front)
        out[q0:q0 + m] = download(front)
    return out


def row_segments(dl: DeviceLines, row: np.ndarray, p0: np.ndarray, p1: np.ndarray, limit: np.ndarray,
                 own: np.ndarray | None, count0: np.ndarray, point_blocks):
    """Steps 3-4: each point's crossings of its line ``(p0, p1)`` with the
    critical lines of its row nearer than its ``limit`` (not of its own
    triangle, with ``own``), and the light's lit segments from them.
    Returns ``(point, t0, t1)`` of the lit, non-empty segments (numpy,
    sorted by point then t0), ``final`` (each point's count after its last
    crossing, int64), ``has_events`` (bool: the point's line crosses
    one) and the number of crossings. ``count0`` is Step 2's
    count (elements in front at end 0); ``point_blocks`` are ``(start,
    stop)`` ranges of points evaluated at once.

    Three kernels a block. (A) one lane a point, a symbolic loop over its
    row's lines: a crossing goes to the lane's slot ``base + j`` of a buffer
    with one slot per (point, line) pair (no atomics, the order fixed),
    compacted by ``dr.compress`` into the points' crossings in line order.
    (B) one lane a crossing, a loop over its point's crossings: its rank by
    ``(s, line order)`` (the stable sort the numpy code did), scattered to
    its place. (C) one lane a point, a loop over its sorted crossings: the
    running count (+1 entering a shadow, -1 leaving) from ``count0``, a
    segment between consecutive crossings lit where the count is 0 or
    less, written to the point's slots and compacted. Sorting a point's
    crossings by rank costs its crossings squared: a point with k crossings
    reads k^2 values (k is small: 64,245 crossings over 49,199 points on
    fig18b at 256^2)."""
    mi, dr = backend()
    n = len(row)
    ro = download(dl.row_offsets).astype(np.int64)
    n_lines_np = ro[row + 1] - ro[row] if n else np.zeros(0, np.int64)
    row_dr = upload(row, "u32")
    p0_dr, p1_dr, lim_dr = (upload(a) for a in (p0, p1, limit))
    own_dr = None if own is None else upload(own, "i32")
    count0_dr = upload(count0, "i32")
    dr.eval(row_dr, p0_dr, p1_dr, lim_dr, own_dr, count0_dr)
    final = np.asarray(count0, dtype=np.int64).copy()
    has_events = np.zeros(n, dtype=bool)
    seg_point, seg_t0, seg_t1 = [], [], []
    crossings = 0
    one = opaque(1.0)
    for start, stop in point_blocks:
        pairs = int(n_lines_np[start:stop].sum())
        if pairs == 0:  # no lines: the whole light, where nothing is in front
            lit = np.nonzero(final[start:stop] <= 0)[0] + start
            seg_point.append(lit)
            seg_t0.append(np.zeros(len(lit)))
            seg_t1.append(np.ones(len(lit)))
            continue
        m = stop - start
        base_np = np.zeros(m, dtype=np.int64)
        np.cumsum(n_lines_np[start:stop - 1], out=base_np[1:])
        base = upload(base_np, "u32")
        local = dr.arange(mi.UInt32, m)
        q = local + opaque(start, "u32")
        rw = dr.gather(mi.UInt32, row_dr, q)
        first = dr.gather(mi.UInt32, dl.row_offsets, rw)
        n_ln = dr.gather(mi.UInt32, dl.row_offsets, rw + 1) - first
        pp0, pp1, lim = (dr.gather(mi.Float64, a, q) for a in (p0_dr, p1_dr, lim_dr))
        mine = None if own_dr is None else dr.gather(mi.Int32, own_dr, q)
        flag = dr.zeros(mi.Bool, pairs)
        s_buf = dr.zeros(mi.Float64, pairs)
        enter_buf = dr.zeros(mi.Bool, pairs)
        pt_buf = dr.zeros(mi.UInt32, pairs)

        def crossing(j, k):
            ln = first + j
            a0, a1 = dr.gather(mi.Float64, dl.a0, ln), dr.gather(mi.Float64, dl.a1, ln)
            nearer = dr.gather(mi.Float64, dl.depth, ln) < lim
            if mine is not None:
                nearer &= dr.gather(mi.Int32, dl.tri, ln) != mine
            d0 = a0 - pp0
            den = d0 + (pp1 - a1)
            s = d0 / den  # den = 0: parallel, no crossing
            cross = nearer & (den != 0.0) & (s > 0.0) & (s < 1.0)
            # crossing the left edge from its left, or the right edge from its right, enters the shadow
            enters = dr.gather(mi.Bool, dl.enter, ln) == (d0 > 0.0)
            slot = base + j
            dr.scatter(flag, True, slot, cross)
            dr.scatter(s_buf, s, slot, cross)
            dr.scatter(enter_buf, enters, slot, cross)
            dr.scatter(pt_buf, local, slot, cross)
            return j + 1, k + dr.select(cross, mi.UInt32(1), mi.UInt32(0))

        _, k_pt = dr.while_loop((mi.UInt32(0), dr.zeros(mi.UInt32, m)), lambda j, k: j < n_ln, crossing)
        dr.eval(flag, s_buf, enter_buf, pt_buf, k_pt)
        keep = dr.compress(flag)
        events = dr.width(keep)
        crossings += events
        ev_start = dr.prefix_sum(k_pt)  # each point's crossings, consecutive, in line order
        dr.eval(ev_start)
        # (B) each crossing's rank among its point's by (s, line order)
        sorted_s = dr.zeros(mi.Float64, max(events, 1))
        sorted_enter = dr.zeros(mi.Bool, max(events, 1))
        if events:
            ev_s, ev_enter, ev_pt = (dr.gather(type(a), a, keep) for a in (s_buf, enter_buf, pt_buf))
            dr.eval(ev_s, ev_enter, ev_pt)
            e = dr.arange(mi.UInt32, events)
            lo = dr.gather(mi.UInt32, ev_start, ev_pt)
            hi = lo + dr.gather(mi.UInt32, k_pt, ev_pt)

            def rank_of(i, rank):
                s_i = dr.gather(mi.Float64, ev_s, i)
                before = (s_i < ev_s) | ((s_i == ev_s) & (i < e))
                return i + 1, rank + dr.select(before, mi.UInt32(1), mi.UInt32(0))

            _, rank = dr.while_loop((lo, dr.zeros(mi.UInt32, events)), lambda i, r: i < hi, rank_of)
            dr.scatter(sorted_s, ev_s, lo + rank)
            dr.scatter(sorted_enter, ev_enter, lo + rank)
            dr.eval(sorted_s, sorted_enter)
        # (C) the running count and the lit segments: point p's segments go to slots ev_start[p] + p + i
        slots = events + m
        lit_buf = dr.zeros(mi.Bool, slots)
        t0_buf = dr.zeros(mi.Float64, slots)
        t1_buf = dr.zeros(mi.Float64, slots)
        spt_buf = dr.zeros(mi.UInt32, slots)
        lo = ev_start
        hi = lo + k_pt
        out_base = lo + local

        def sweep(i, c, t0):
            more = i < hi
            t1 = dr.select(more, dr.gather(mi.Float64, sorted_s, i, more), one)
            slot = out_base + (i - lo)
            lit = (c <= 0) & (t1 > t0)
            dr.scatter(lit_buf, True, slot, lit)
            dr.scatter(t0_buf, t0, slot, lit)
            dr.scatter(t1_buf, t1, slot, lit)
            dr.scatter(spt_buf, q, slot, lit)
            step = dr.select(dr.gather(mi.Bool, sorted_enter, i, more), mi.Int32(1), mi.Int32(-1))
            return i + 1, dr.select(more, c + step, c), t1

        c_start = dr.gather(mi.Int32, count0_dr, q)
        # one pass a segment: k crossings make k + 1 segments (i runs to hi inclusive)
        _, c_end, _ = dr.while_loop((lo, c_start, dr.zeros(mi.Float64, m)), lambda i, c, t: i <= hi, sweep)
        dr.eval(lit_buf, t0_buf, t1_buf, spt_buf, c_end)
        keep = dr.compress(lit_buf)
        got = [dr.gather(type(a), a, keep) for a in (spt_buf, t0_buf, t1_buf)]
        dr.eval(*got)  # one kernel for the three, then plain copies out
        seg_point.append(download(got[0]).astype(np.int64))
        seg_t0.append(download(got[1]))
        seg_t1.append(download(got[2]))
        final[start:stop] = download(c_end)
        has_events[start:stop] = download(k_pt) > 0
    if not seg_point:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0), final, has_events, crossings
    return (np.concatenate(seg_point), np.concatenate(seg_t0), np.concatenate(seg_t1), final, has_events,
            crossings)


# ---------------------------------------------------------------- critical points (sampled)


def _record_cells(offsets, cells: int, records: int):
    """The cell of every record (``UInt32``) from a map's ``offsets``: one
    lane a cell, a loop over its records writing the cell's index."""
    mi, dr = backend()
    out = dr.zeros(mi.UInt32, max(records, 1))
    c = dr.arange(mi.UInt32, cells)
    lo = dr.gather(mi.UInt32, offsets, c)
    hi = dr.gather(mi.UInt32, offsets, c + 1)

    def body(k):
        dr.scatter(out, c, k)
        return (k + 1,)

    dr.while_loop((lo,), lambda k: k < hi, body)
    return out


def primitive_runs(dmap: DeviceMap, resolution: int, triangles: int):
    """Per row and primitive, its first and last record along the row
    (``critical_points.sampled_runs``; the map needs triangle ids, below
    ``triangles``): every record's key ``(row, triangle)`` packed in an
    integer (``UInt32`` where both fit, else ``UInt64``) and sorted by a
    stable ``dr.argsort``, so that each key's records stay in record order,
    i.e. by column (the records are cell-major), as numpy's ``lexsort`` by
    (row, triangle, column); a record is first (last) where the key differs
    from the previous (next) one. Returns numpy ``(kind, cell, record,
    depth, triangle)``: the firsts (kind 0) in key order, then the lasts
    (1)."""
    mi, dr = backend()
    n = dmap.records
    if n == 0:
        empty = np.zeros(0, np.int64)
        return empty, empty, empty, np.zeros(0), empty
    tri_bits = max(1, int(triangles - 1).bit_length())
    wide = tri_bits + max(1, int(resolution - 1).bit_length()) > 32
    key_t = mi.UInt64 if wide else mi.UInt32
    row = key_t(dmap.record_cell // opaque(resolution, "u32"))
    key = (row << key_t(opaque(tri_bits, "u32"))) | key_t(mi.UInt32(dmap.triangle))
    dr.eval(key)
    order = dr.argsort(key)
    group = dr.gather(key_t, key, order)
    dr.eval(order, group)
    # one lane a (kind, sorted position): kind 0 asks whether it starts a group, 1 whether it ends one
    n_u = opaque(n, "u32")
    lane = dr.arange(mi.UInt32, 2 * n)
    leave = lane >= n_u
    i = dr.select(leave, lane - n_u, lane)
    edge = dr.select(leave, i + 1 == n_u, i == 0)
    j = dr.select(leave, i + 1, i - 1)
    ends = edge | (dr.gather(key_t, group, i) != dr.gather(key_t, group, j, ~edge))
    dr.eval(ends)
    sel = dr.compress(ends)  # the firsts, then the lasts, each in key order
    is_leave = sel >= n_u
    rec = dr.gather(mi.UInt32, order, dr.select(is_leave, sel - n_u, sel))
    cell = dr.gather(mi.UInt32, dmap.record_cell, rec)
    depth = dr.gather(mi.Float64, dmap.depth, rec)
    tri = dr.gather(mi.Int32, dmap.triangle, rec)
    dr.eval(is_leave, rec, cell, depth, tri)
    return (download(is_leave).astype(np.int64), download(cell).astype(np.int64), download(rec).astype(np.int64),
            download(depth), download(tri).astype(np.int64))


def count_changes(dmap: DeviceMap, resolution: int):
    """The report's critical points (``critical_points.sampled_counts``):
    the cells with more elements than their left neighbour (entering) or
    their right one (leaving) and, per such cell, its ``extra`` records
    farthest in relative depth from every record of the neighbour (ties in
    record order). (A) One lane a cell: the counts of the cell and its two
    neighbours, each kind's ``extra`` (0 in the border column on the
    neighbour's side), and ``dr.compress`` to the cells that grow (a few
    thousand of R x R); their output slots are the running sums of their
    extras, all entering points first (numpy over those cells). (B) One
    lane a growing cell, per kind a loop over its records: each record's
    gap ``min |d - d'| / max(|d|, 1e-300)`` over the neighbour's records
    (float64, numpy's operations) and its rank in the cell by (gap
    descending, record order), the gaps of the others recomputed (a cell
    holds a few records); a record whose rank is below ``extra`` goes to
    slot ``first + rank``. Returns numpy ``(kind, cell, record, depth,
    triangle)`` in (kind, cell, rank) order (``triangle`` None without
    ids)."""
    mi, dr = backend()
    r = resolution
    empty = np.zeros(0, np.int64)
    none = (empty, empty, empty, np.zeros(0), None if dmap.triangle is None else empty)
    if dmap.records == 0:
        return none
    r_u = opaque(r, "u32")
    # (A) one lane a cell
    c = dr.arange(mi.UInt32, r * r)
    col = c - (c // r_u) * r_u
    has_left, has_right = col > 0, col + 1 < r_u
    o_c, o_next = dr.gather(mi.UInt32, dmap.offsets, c), dr.gather(mi.UInt32, dmap.offsets, c + 1)
    n_c = o_next - o_c
    n_left = o_c - dr.gather(mi.UInt32, dmap.offsets, c - 1, has_left)
    n_right = dr.gather(mi.UInt32, dmap.offsets, c + 2, has_right) - o_next
    extras = (dr.select(has_left & (n_c > n_left), n_c - n_left, 0),
              dr.select(has_right & (n_c > n_right), n_c - n_right, 0))
    grows = (extras[0] > 0) | (extras[1] > 0)
    dr.eval(*extras, grows)
    cell = dr.compress(grows)
    m = dr.width(cell)
    if m == 0:
        return none
    ext = [dr.gather(mi.UInt32, e, cell) for e in extras]
    dr.eval(*ext)
    ext_np = [download(e).astype(np.int64) for e in ext]
    total0 = int(ext_np[0].sum())
    n_out = total0 + int(ext_np[1].sum())
    first = [np.cumsum(e) - e + base for e, base in zip(ext_np, (0, total0))]  # each kind's slots, in cell order
    first = [upload(f, "u32") for f in first]
    # (B) one lane a growing cell
    lo, hi = dr.gather(mi.UInt32, dmap.offsets, cell), dr.gather(mi.UInt32, dmap.offsets, cell + 1)
    tiny = opaque(1e-300)
    out_cell, out_rec = dr.zeros(mi.UInt32, n_out), dr.zeros(mi.UInt32, n_out)
    out_depth = dr.zeros(mi.Float64, n_out)
    out_tri = None if dmap.triangle is None else dr.zeros(mi.Int32, n_out)
    for kind, nb in ((0, cell - 1), (1, cell + 1)):
        nlo, nhi = dr.gather(mi.UInt32, dmap.offsets, nb), dr.gather(mi.UInt32, dmap.offsets, nb + 1)
        grown = ext[kind] > 0
        nlo, nhi = dr.select(grown, nlo, 0), dr.select(grown, nhi, 0)  # the other kind's cells: no loop

        def gap_of(i, nlo=nlo, nhi=nhi):
            d = dr.gather(mi.Float64, dmap.depth, i)
            scale = dr.maximum(dr.abs(d), tiny)

            def body(k, gap):
                return k + 1, dr.minimum(gap, dr.abs(d - dr.gather(mi.Float64, dmap.depth, k)) / scale)

            _, gap = dr.while_loop((mi.UInt32(nlo), dr.full(mi.Float64, dr.inf, m)), lambda k, g: k < nhi, body)
            return d, gap

        def record(i, gap_of=gap_of, kind=kind):
            d, gap = gap_of(i)

            def rank_body(j, rank):
                _, g = gap_of(j)
                before = (g > gap) | ((g == gap) & (j < i))
                return j + 1, rank + dr.select(before, mi.UInt32(1), mi.UInt32(0))

            _, rank = dr.while_loop((mi.UInt32(lo), dr.zeros(mi.UInt32, m)), lambda j, k: j < hi, rank_body)
            keep = rank < ext[kind]
            slot = first[kind] + rank
            dr.scatter(out_cell, cell, slot, keep)
            dr.scatter(out_rec, i, slot, keep)
            dr.scatter(out_depth, d, slot, keep)
            if out_tri is not None:
                dr.scatter(out_tri, dr.gather(mi.Int32, dmap.triangle, i, keep), slot, keep)
            return (i + 1,)

        dr.while_loop((dr.select(grown, lo, hi),), lambda i: i < hi, record)
    dr.eval(out_cell, out_rec, out_depth, out_tri)
    kind = (np.arange(n_out) >= total0).astype(np.int64)
    tri = None if out_tri is None else download(out_tri).astype(np.int64)
    return (kind, download(out_cell).astype(np.int64), download(out_rec).astype(np.int64), download(out_depth),
            tri)


# ---------------------------------------------------------------- critical points (scan-line)


def cancel_coincident(row: np.ndarray, kind: np.ndarray, tri: np.ndarray, point: np.ndarray) -> np.ndarray:
    """The scan-line points that survive the element count
    (``critical_points.scanline_points``, pairing = report): points of one
    row at the same 3-D point to the bit form a group, and its ``min(enter,
    leave)`` lowest-triangle points of each kind cancel (a shared mesh edge,
    where the count does not change). The points are sorted by ``(x, y, z
    bits, row, kind, triangle)`` with stable ``dr.argsort`` passes, least
    significant first (ties in index order, as numpy's ``lexsort``); one lane
    a sorted point loops over its group (a few points) for the counts and
    its rank among its kind. Returns the survivors' indices, increasing."""
    mi, dr = backend()
    n = len(row)
    if n == 0:
        return np.zeros(0, np.int64)
    # (row, kind, triangle) in one word, sorted first: the point's bits sorted after it make each
    # (row, point) group contiguous (groups in any order), within it by (kind, triangle, index)
    words = [mi.UInt64(upload(row, "u32")) << 33 | mi.UInt64(upload(kind, "u32")) << 32 |
             mi.UInt64(upload(tri, "u32"))]
    words += [dr.reinterpret_array(mi.UInt64, upload(np.ascontiguousarray(point[:, k]))) for k in (2, 1, 0)]
    dr.eval(*words)
    perm = dr.arange(mi.UInt32, n)
    for w in words:  # least significant first
        perm = dr.gather(mi.UInt32, perm, dr.argsort(dr.gather(type(w), w, perm)))
        dr.eval(perm)
    sorted_words = [dr.gather(type(w), w, perm) for w in words]
    dr.eval(*sorted_words)
    p = dr.arange(mi.UInt32, n)
    n_u = opaque(n, "u32")
    edge = p == 0
    differs = edge
    row_bits = opaque(33, "u32")
    differs |= dr.gather(mi.UInt64, sorted_words[0], p - 1, ~edge) >> row_bits != sorted_words[0] >> row_bits
    for w in sorted_words[1:]:  # the group: the row and the point's bits
        differs |= dr.gather(type(w), w, p - 1, ~edge) != w
    dr.eval(differs)
    starts = dr.compress(differs)
    groups = opaque(dr.width(starts), "u32")
    gid = dr.cumsum(mi.UInt32(differs)) - 1
    lo = dr.gather(mi.UInt32, starts, gid)
    hi = dr.select(gid + 1 < groups, dr.gather(mi.UInt32, starts, gid + 1, gid + 1 < groups), n_u)
    kind_bit = opaque(32, "u32")
    my_kind = mi.UInt32(sorted_words[0] >> kind_bit) & 1

    def body(q, enter, leave, rank):
        k = mi.UInt32(dr.gather(mi.UInt64, sorted_words[0], q) >> kind_bit) & 1
        one, zero = mi.UInt32(1), mi.UInt32(0)
        return (q + 1, enter + dr.select(k == 0, one, zero), leave + dr.select(k != 0, one, zero),
                rank + dr.select((k == my_kind) & (q < p), one, zero))

    z = dr.zeros(mi.UInt32, n)
    _, enter, leave, rank = dr.while_loop((mi.UInt32(lo), z, z, z), lambda q, *_: q < hi, body)
    survive = dr.zeros(mi.Bool, n)
    dr.scatter(survive, rank >= dr.minimum(enter, leave), perm)
    dr.eval(survive)
    return download(dr.compress(survive)).astype(np.int64)


def _gemv_dot(q, v):
    """``q . v`` as numpy's ``[n, 3] @ [3]`` gives it here (OpenBLAS's
    ``dgemv_t`` kernel for three columns, ``y = 0 + (q0 v0 + q1 v1 + q2
    v2)`` as GCC contracts it): ``fma(q2, v2, fma(q0, v0, q1 v1))``, then a
    zero's sign made positive (``0 + t``). Bit for bit numpy's on every one
    of 2.4 M products tested on the machine it was written on (fig18b and
    fig20 at 256^2 and 512^2, random normals); numpy's BLAS picks its kernel
    by CPU, so elsewhere it may differ from numpy's by an ulp
    (``tests/test_psm_kernels.py`` bounds it)."""
    _, dr = backend()
    t = dr.fma(q.z, v.z, dr.fma(q.x, v.x, q.y * v.y))
    return dr.select(t == 0.0, 0.0, t)


def step1_project(frame, position: np.ndarray):
    """Step 1: every point's ``(col0, row0, depth0, col1, row1)`` in the
    maps of E(0) and E(1), ``MapFrame.project`` at both ends in one kernel
    (the same float64 operations in the same order, the light's ends
    computed by numpy as there, the dot products in numpy's BLAS order:
    ``_gemv_dot``). One upload of the points, no numpy temporaries (their
    BLAS calls ran threaded at 512^2 and grew faster than the points)."""
    mi, dr = backend()
    n = len(position)
    if n == 0:
        return tuple(np.zeros(0) for _ in range(5))
    x = upload(position, "v3")
    u, e, w = (opaque3(v) for v in (frame.u, frame.e, frame.w))
    x0, y0 = opaque(frame.x_range[0]), opaque(frame.y_range[0])
    x_span = opaque(frame.x_range[1] - frame.x_range[0])
    y_span = opaque(frame.y_range[1] - frame.y_range[0])
    res = opaque(float(frame.resolution))
    out = []
    for s in (0.0, 1.0):
        q = x - opaque3(frame.light_position(s))
        depth = _gemv_dot(q, w)
        col = (_gemv_dot(q, u) / depth - x0) / x_span * res
        row = (_gemv_dot(q, e) / depth - y0) / y_span * res
        out += [col, row] if s else [col, row, depth]
    dr.eval(*out)
    return tuple(download(a) for a in out)
