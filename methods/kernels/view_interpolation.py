"""Kernel: view interpolation's morphing (``methods.algorithms.view_interpolation``):
end maps forward-warped to in-between light positions, the nearer of the
warps per cell, and the optional hole filling.

In the light-aligned frame a texel only moves along its row: at light
position s its warped centre is ``k + 1/2 + c / z / dx`` with ``c = -(s -
s_src) l``. A row is warped as a chain of spans between neighbouring texels
of one surface (depths within ``connect`` of each other, 1/z interpolated)
or of background, and every texel also lands in the cell of its own warped
centre; the nearest candidate per target cell wins.

Lane layout (``warp``): one lane a (view, end map, row, source column k),
``lane = ((v E + e) r + row) r + k``, in blocks of views of at most
``LANES`` lanes. A lane reads texels k and k + 1 of its row and walks, in a
symbolic loop (``dr.while_loop``), the destination cells of the span (k, k
+ 1) and the cell of texel k's own warped centre (next to the span's cells,
so one walk visits both), z-buffering with ``dr.scatter_reduce(Min)`` on
float64 depths (Dr.Jit's local pre-reduction of a packet's scatters is
turned off around it: slower here, where a packet's lanes mostly hit
distinct cells). Spans are variable-length (one or two cells for most,
tens where a surface is stretched); the loop runs per SIMD packet until
its longest walk is done. With triangle ids (``self_test = id``) the
winner's id must come along: a second walk keeps, per cell, the smallest
candidate order (``scatter_reduce(Min)`` on a UInt32 key among the
candidates whose depth equals the cell's minimum: spans in row-major span
order, then own texels in row-major order, the order in which the numpy
code's stable sort broke ties), a third writes the id of that candidate.
Each pass's scatters come from its one loop, evaluated before the next
pass reads them, into buffers created from numpy: with a scatter into the
z-buffer before the loop and another inside it, in one kernel, some runs
lost candidates (README "Kernels"). The lane indices are float64
quotients (``quotient``): LLVM divides integers lane by lane.

``combine``: one lane a (view, cell): the nearer of the two end maps'
warps (end 1 only where strictly nearer), covered where either warp
covers. ``fill``: one lane a (view, row), two scans along the row carrying
the last covered depth (and id) from the left and from the right; a hole
takes the farther of the two.

Precision: float64 throughout (the shift, the span's weight, the 1/z
interpolation), the same operations in the same order as the numpy code it
replaced (no fused multiply-adds on Dr.Jit's LLVM back end), so the morphed
maps are bit-identical; the maps are rounded to float32 at the boundary.
Work: ``texel_reads`` counts each source texel of each end map once per
morphed map (R x R per end and position)."""

from __future__ import annotations

import numpy as np

from ..work import count
from . import LANES, backend, download, opaque, upload

INF = float("inf")


def quotient(a, b):
    """``a // b`` for UInt32 ``a`` and a whole-number Float64 ``b`` (1 <= b
    <= 2^26, the cells of an 8192^2 map), through float64: ``floor((a +
    1/2) / b)`` is exact there (the quotient is at least ``1/(2b)`` from a whole number, far above float64's
    rounding), and a float64 division vectorizes where the integer one is
    done lane by lane (measured: see the README's "Kernels")."""
    mi, dr = backend()
    return mi.UInt32(dr.floor((mi.Float64(a) + 0.5) / b))


def upload_ids(ids: np.ndarray):
    """Triangle ids (any shape, flattened in C order) as a Dr.Jit ``Int32``."""
    return upload(ids, "i32")


def views_per_block(views: int, ends: int, resolution: int) -> int:
    """Positions per block: at most ``LANES`` lanes (at least one position),
    the blocks of about equal size."""
    most = max(1, LANES // max(1, ends * resolution * resolution))
    blocks = -(-max(views, 1) // most)
    return -(-max(views, 1) // blocks)


def warp(ends: np.ndarray, s_src: np.ndarray, positions: np.ndarray, length: float, dx: float, connect: float,
         ids: np.ndarray | None = None):
    """Forward-warp ``E`` end maps (``ends [E, r, r]``, taken at light
    positions ``s_src [E]``) to each of ``V`` positions: Dr.Jit arrays
    ``(depth, covered, warped_ids)`` of ``V * E * r * r`` lanes, index ``((v E
    + e) r + row) r + col``: float64 depth (``inf`` where nothing lands),
    whether any candidate lands, and the winner's triangle id (``None``
    without ``ids [E, r, r]``)."""
    mi, dr = backend()
    ends = np.asarray(ends)
    n_ends, r = ends.shape[0], ends.shape[-1]
    n_views = len(positions)
    total = n_views * n_ends * r * r
    if total >= 1 << 32:
        raise ValueError(f"{n_views} views x {n_ends} maps x {r}^2 cells exceed Dr.Jit's 32-bit lane index")
    count(texel_reads=n_views * n_ends * r * r)
    z_dr = upload(ends.astype(np.float64))
    ids_dr = None if ids is None else upload_ids(ids)
    # c = -(s - s_src) l per (view, end), as the numpy code formed it
    coeff = np.array([-(float(s) - float(s0)) * length for s in positions for s0 in s_src], dtype=np.float64)
    coeff_dr = upload(coeff)
    # (initialised from numpy, not dr.full: see the module's note on the evaluations)
    depth = upload(np.full(total, INF))
    covered = upload(np.zeros(total, dtype=bool), "bool")
    out_ids = None if ids is None else upload(np.full(total, -1, dtype=np.int32), "i32")
    dr.eval(z_dr, coeff_dr, depth, covered, ids_dr, out_ids)
    # Dr.Jit's local pre-reduction of a SIMD packet's scatter_reduce (on by
    # default) costs more than it saves here, where a packet's lanes mostly
    # write distinct cells (README "Kernels": measured)
    local = dr.flag(dr.JitFlag.ScatterReduceLocal)
    dr.set_flag(dr.JitFlag.ScatterReduceLocal, False)
    try:
        _warp_blocks(mi, dr, n_views, n_ends, r, z_dr, coeff_dr, depth, covered, ids_dr, out_ids, dx, connect)
    finally:
        dr.set_flag(dr.JitFlag.ScatterReduceLocal, local)
    return depth, covered, out_ids


def _warp_blocks(mi, dr, n_views, n_ends, r, z_dr, coeff_dr, depth, covered, ids_dr, out_ids, dx, connect):
    r_u, r_f = opaque(r, "u32"), opaque(float(r))
    dx_dr, connect_dr = opaque(dx), opaque(connect)
    cells = r * r
    block = views_per_block(n_views, n_ends, r)
    for v0 in range(0, n_views, block):
        lanes = min(block, n_views - v0) * n_ends * cells
        lane = dr.arange(mi.UInt32, lanes) + opaque(v0 * n_ends * cells, "u32")  # index into depth
        ve_row = quotient(lane, r_f)
        k = lane - ve_row * r_u
        ve = quotient(ve_row, r_f)
        row = ve_row - ve * r_u
        e = ve - quotient(ve, opaque(float(n_ends))) * opaque(n_ends, "u32")
        src = (e * r_u + row) * r_u + k
        has_b = k + 1 < r_u
        c = dr.gather(mi.Float64, coeff_dr, ve)
        za = dr.gather(mi.Float64, z_dr, src)
        zb = dr.gather(mi.Float64, z_dr, src + 1, has_b)
        fa, fb = dr.isfinite(za), dr.isfinite(zb) & has_b
        kf = mi.Float64(k)
        ca = kf + 0.5 + dr.select(fa, c / za / dx_dr, 0.0)
        cb = (kf + 1.0) + 0.5 + dr.select(fb, c / zb / dx_dr, 0.0)
        both_bg = ~fa & ~dr.isfinite(zb) & has_b
        same = fa & fb & (dr.abs(za - zb) <= connect_dr * dr.minimum(za, zb))
        lo = dr.maximum(dr.ceil(dr.minimum(ca, cb) - 0.5), 0.0)
        hi = dr.minimum(dr.floor(dr.maximum(ca, cb) - 0.5), r_f - 1.0)
        linked = (same | both_bg) & (hi >= lo)
        # the own texel's candidate: the cell of its warped centre, next to
        # the span's cells (floor(ca) is lo - 1 or lo where ca < cb, hi or
        # hi + 1 where ca > cb), so one walk over [first, last] visits both
        own_col = dr.floor(ca)
        own_ok = (own_col >= 0.0) & (own_col < r_f)
        own_u = mi.UInt32(dr.select(own_ok, own_col, 0.0))
        lo_u = mi.UInt32(dr.select(linked, lo, 0.0))
        hi_u = mi.UInt32(dr.select(linked, hi, 0.0))
        first = dr.select(linked, dr.select(own_ok, dr.minimum(lo_u, own_u), lo_u), own_u)
        last = dr.select(linked, dr.select(own_ok, dr.maximum(hi_u, own_u), hi_u), own_u)
        active = linked | own_ok
        row_base = lane - k  # the target row's first cell

        def walk(action):
            """``action(j, in_span, is_own, w, zz)`` for each destination cell j
            of the lane: its span's (``in_span``, weight w, depth zz) and its
            own texel's (``is_own``, depth za)."""
            def body(j):
                in_span = linked & (j >= lo_u) & (j <= hi_u)
                w = dr.select(cb != ca, (mi.Float64(j) + 0.5 - ca) / (cb - ca), 0.0)
                inv = (1.0 - w) / za + w / zb
                zz = dr.select(both_bg, INF, 1.0 / inv)
                action(j, in_span, own_ok & (j == own_u), w, zz)
                return (j + 1,)

            dr.while_loop((mi.UInt32(first),), lambda j: active & (j <= last), body)

        # pass 1: the nearest depth per cell, and coverage (inf candidates
        # change no depth: only their coverage is written)
        def nearest(j, in_span, is_own, w, zz):
            value = dr.select(in_span, zz, INF)
            value = dr.select(is_own, dr.minimum(value, za), value)
            dr.scatter_reduce(dr.ReduceOp.Min, depth, value, row_base + j, value < INF)
            dr.scatter(covered, True, row_base + j)

        walk(nearest)
        dr.eval(depth, covered)
        if ids_dr is None:
            continue
        # pass 2: among the candidates at the cell's depth, the first in the
        # numpy code's order; keys compare within one map: its spans first,
        # in row-major order, then its own texels
        key_base = opaque(v0 * n_ends * cells, "u32")
        winner = upload(np.full(lanes, 0xFFFFFFFF, dtype=np.uint32), "u32")
        dr.eval(winner)
        span_key = row * (r_u - 1) + k
        own_key = opaque(r * (r - 1), "u32") + row * r_u + k

        def earliest(j, in_span, is_own, w, zz):
            at = dr.gather(mi.Float64, depth, row_base + j)
            span_at = in_span & (zz == at)
            own_at = is_own & (za == at)
            dr.scatter_reduce(dr.ReduceOp.Min, winner, dr.select(span_at, span_key, own_key), row_base + j - key_base,
                              span_at | own_at)

        walk(earliest)
        dr.eval(winner)
        # pass 3: the winner writes its id (a span: the endpoint whose warped
        # centre is closer, w < 1/2: a)
        id_a = dr.gather(mi.Int32, ids_dr, src)
        id_b = dr.gather(mi.Int32, ids_dr, src + 1, has_b)

        def write(j, in_span, is_own, w, zz):
            won = dr.gather(mi.UInt32, winner, row_base + j - key_base)
            span_won, own_won = in_span & (won == span_key), is_own & (won == own_key)
            dr.scatter(out_ids, dr.select(span_won & (w >= 0.5), id_b, id_a), row_base + j, span_won | own_won)

        walk(write)
        dr.eval(out_ids)


def combine(depth, covered, ids, n_views: int, cells: int):
    """The nearer of two end maps' warps per (view, cell) (end 1 only where
    strictly nearer), covered where either is: ``(depth, covered, ids)``
    of ``V * cells`` lanes."""
    mi, dr = backend()
    lane = dr.arange(mi.UInt32, n_views * cells)
    cells_u = opaque(cells, "u32")
    v = quotient(lane, opaque(float(cells)))
    i0 = lane + v * cells_u  # (v * 2 + 0) * cells + cell
    i1 = i0 + cells_u
    d0, d1 = dr.gather(mi.Float64, depth, i0), dr.gather(mi.Float64, depth, i1)
    from1 = d1 < d0
    out = dr.select(from1, d1, d0)
    cov = dr.gather(mi.Bool, covered, i0) | dr.gather(mi.Bool, covered, i1)
    out_ids = None
    if ids is not None:
        out_ids = dr.select(from1, dr.gather(mi.Int32, ids, i1), dr.gather(mi.Int32, ids, i0))
    dr.eval(out, cov, out_ids)
    return out, cov, out_ids


def fill(depth, covered, ids, rows: int, r: int):
    """Hole filling: each uncovered cell takes the farther of its nearest
    covered row neighbours' depths (``inf`` where it has none), and with
    ``ids`` the id of the neighbour whose depth it took (the left one on a
    tie). ``rows`` rows of ``r`` cells: ``(depth, ids)``."""
    mi, dr = backend()
    r_u = opaque(r, "u32")
    base = dr.arange(mi.UInt32, rows) * r_u
    left_d = upload(np.full(rows * r, -INF))
    right_d = upload(np.full(rows * r, -INF))
    with_ids = ids is not None
    left_i = upload(np.full(rows * r, -1, dtype=np.int32), "i32") if with_ids else None
    right_i = upload(np.full(rows * r, -1, dtype=np.int32), "i32") if with_ids else None
    dr.eval(left_d, right_d, left_i, right_i)

    def scan(step_left: bool):
        d_out, i_out = (left_d, left_i) if step_left else (right_d, right_i)

        def body(j, last_d, last_i):
            idx = base + (j if step_left else r_u - 1 - j)
            here = dr.gather(mi.Bool, covered, idx)
            last_d = dr.select(here, dr.gather(mi.Float64, depth, idx), last_d)
            dr.scatter(d_out, last_d, idx)
            if with_ids:
                last_i = dr.select(here, dr.gather(mi.Int32, ids, idx), last_i)
                dr.scatter(i_out, last_i, idx)
            return j + 1, last_d, last_i

        state = (mi.UInt32(0), dr.full(mi.Float64, -INF, rows), dr.full(mi.Int32, -1, rows))
        dr.while_loop(state, lambda j, *_: j < r_u, body)

    scan(True)
    scan(False)
    dr.eval(left_d, right_d, left_i, right_i)
    fill_d = dr.maximum(left_d, right_d)
    fill_d = dr.select(dr.isfinite(fill_d) | (fill_d > 0.0), fill_d, INF)
    out = dr.select(covered, depth, fill_d)
    out_ids = None
    if with_ids:
        out_ids = dr.select(covered, ids, dr.select(left_d >= right_d, left_i, right_i))
    dr.eval(out, out_ids)
    return out, out_ids


def morph(map0: np.ndarray, map1: np.ndarray, ids0, ids1, positions: np.ndarray, length: float, dx: float,
          connect: float, holes: str):
    """The morphed maps at ``positions`` from the end maps at 0 and 1:
    ``(maps, ids, hole_texels)``, lists with one ``[r, r]`` float32 map (and
    int32 ids, or None), and one count of uncovered cells, a position."""
    mi, dr = backend()
    r = map0.shape[0]
    cells = r * r
    with_ids = ids0 is not None
    maps, map_ids, hole_texels = [], [], []
    block = views_per_block(len(positions), 2, r)
    for v0 in range(0, len(positions), block):
        pos = np.asarray(positions[v0:v0 + block], dtype=np.float64)
        n = len(pos)
        depth, covered, ids = warp(np.stack([map0, map1]), np.array([0.0, 1.0]), pos, length, dx, connect,
                                   np.stack([ids0, ids1]) if with_ids else None)
        depth, covered, ids = combine(depth, covered, ids, n, cells)
        cov = download(covered).reshape(n, cells)
        hole_texels += [int(h) for h in (cells - cov.sum(axis=1))]
        if holes == "nearest":
            depth, ids = fill(depth, covered, ids, n * r, r)
        d = download(depth).reshape(n, r, r).astype(np.float32)
        maps += list(d)
        map_ids += list(download(ids).reshape(n, r, r).astype(np.int32)) if with_ids else [None] * n
    return maps, map_ids, hole_texels
