"""Critical points and critical lines of the polygonal shadow map (report
§4.2, §5), in two ways each.

Where the critical points come from (``critical_points``):

- ``sampled``: from the two multi-level maps' cells, as the report builds
  them. With ``pairing = report`` a cell whose element count exceeds its
  left neighbour's is an *entering* critical point, one whose count exceeds
  its right neighbour's a *leaving* one (one point per element of
  difference); the point's element is the record without a counterpart in
  the neighbour cell (the one farthest in depth from all of the
  neighbour's). Nothing is known beyond the map's border, so its first and
  last columns make no critical points. With ``pairing = primitive`` each
  primitive's run of cells along a row gives its own two points.
- ``scanline`` (§5's future work): each row's plane is intersected with the
  triangles, so critical points lie where the silhouettes really are, not
  on cell edges, and both ends are done at once; no shadow map is stored.
  Per triangle a row plane cuts a segment; its ends are the triangle's
  entering and leaving points from each light end. With ``pairing =
  report`` coincident leaving/entering points of two triangles (a shared
  mesh edge, where the element count does not change) cancel, leaving the
  count's changes, as in the sampled case.

How map-0 and map-1 points become critical lines (``pairing``):

- ``report``: two points of the same row and kind are one silhouette point
  when their recorded 3-D intersection points lie within ``tolerance``
  cells (the cell's world size at their depth, so the allowed error grows
  as the resolution falls, §5) of each other; mutual nearest neighbours
  within that distance are paired, the rest are unmatched and dropped;
- ``primitive``: the same row, primitive and kind (our improvement).

Columns are continuous, in cells: an entering point sits on its cell's
left edge, a leaving one on its cell's right edge.

The sampled points and the scan-line cancellation are Dr.Jit kernels
(``kernels.psm``); the scan-line cuts and the pairing are numpy (README
"Kernels": their projections are numpy's matrix products, which no kernel
reproduces to the bit, and the pairing's greedy rounds are a few hundred
candidates).
"""

from __future__ import annotations

import numpy as np

from .multilevel_map import MultiLevelMap
from ...kernels.psm import cancel_coincident, count_changes, primitive_runs
from ...segments import blocks, expand_ranges
from ...shadow_maps import MIN_DEPTH, MapFrame
from ...work import count

ENTER, LEAVE = 0, 1
PAIRINGS = ("report", "primitive")
MODES = ("sampled", "scanline")
# pairs evaluated per vectorized block when matching or counting crossings
PAIR_BLOCK = 1 << 22
# a scan-line cut this close (in the edge's parameter) to a vertex is taken at the vertex
VERTEX_SNAP = 1e-12


def _take(cp: dict, index) -> dict:
    return {k: v[index] for k, v in cp.items()}


# ---------------------------------------------------------------- sampled


def _points(mlm: MultiLevelMap, frame: MapFrame, kind, cell, rec, depth, tri) -> dict:
    """The critical points of the kernels' ``(kind, cell, record, depth,
    triangle)``: an entering point on its cell's left edge, a leaving one
    on its right edge; the 3-D point from the map."""
    r = frame.resolution
    return {"row": cell // r, "kind": kind, "col": (cell % r).astype(np.float64) + kind, "depth": depth,
            "tri": tri if tri is not None else np.full(len(rec), -1, dtype=np.int64),
            "point": mlm.points(frame, rec)}


def sampled_runs(mlm: MultiLevelMap, frame: MapFrame, dmap, triangles: int) -> dict:
    """Per row and primitive: the entering edge (first cell of its run) and
    the leaving edge (one past its last cell), in (row, primitive) order
    (``kernels.psm.primitive_runs``, on ``dmap``, the map's ``DeviceMap``;
    ``triangles``: the scene's count). Needs triangle ids. Reads every
    cell's list (``texel_reads``: R x R)."""
    count(texel_reads=frame.resolution ** 2)
    return _points(mlm, frame, *primitive_runs(dmap, frame.resolution, triangles))


def sampled_counts(mlm: MultiLevelMap, frame: MapFrame, dmap) -> dict:
    """The report's critical points: where a row's element count changes
    (``kernels.psm.count_changes``, on ``dmap``, the map's ``DeviceMap``):
    a cell with ``extra`` more elements than its left (right) neighbour
    gives ``extra`` entering (leaving) points, its records farthest in
    relative depth from every record of the neighbour; entering points
    first, each kind in cell order. Reads (``texel_reads``) every cell's
    element count (R x R, from the offsets; both kinds compare the same
    counts) and the lists of each cell that grows and of its neighbour
    (two per such cell and kind)."""
    r = frame.resolution
    kind, cell, rec, depth, tri = count_changes(dmap, r)
    key = kind * (r * r) + cell
    grown = int(np.count_nonzero(key[1:] != key[:-1])) + (1 if len(key) else 0)  # a cell's points are consecutive
    count(texel_reads=r * r + 2 * grown)
    return _points(mlm, frame, kind, cell, rec, depth, tri)


# ---------------------------------------------------------------- scan-line


def row_planes(frame: MapFrame) -> np.ndarray:
    """``y`` of each row's plane (tan of its angle from w), ``[R]``."""
    r = frame.resolution
    return frame.y_range[0] + (np.arange(r) + 0.5) / r * (frame.y_range[1] - frame.y_range[0])


def scanline_segments(triangles: np.ndarray, frame: MapFrame) -> dict:
    """Every triangle cut by every row's plane: ``row, tri`` and the
    segment's ends ``a, b`` (3-D), sorted by row. Each cut edge's point is
    computed from its two vertices in a fixed order, so two triangles
    sharing the edge get the same point to the last bit."""
    r = frame.resolution
    ys = row_planes(frame)
    dy = (frame.y_range[1] - frame.y_range[0]) / r
    rel = triangles - frame.end0  # [T, 3, 3]
    qe = rel @ frame.e
    qw = rel @ frame.w
    front = qw > MIN_DEPTH * frame.length
    with np.errstate(divide="ignore", invalid="ignore"):
        yv = np.where(front, qe / qw, 0.0)
    all_front = front.all(axis=1)
    # a triangle crossing the maps' plane reaches the rows of its part in front: its front
    # vertices and where its edges cross the near plane (a row more each side for rounding);
    # a triangle wholly behind reaches none (every row, before: memory grew with T x R)
    near = MIN_DEPTH * frame.length
    y_lo = np.where(front, yv, np.inf).min(axis=1)
    y_hi = np.where(front, yv, -np.inf).max(axis=1)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        crossing = front[:, i] != front[:, j]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (near - qw[:, i]) / (qw[:, j] - qw[:, i])
            y = (qe[:, i] + t * (qe[:, j] - qe[:, i])) / near
        y_lo = np.where(crossing, np.minimum(y_lo, y), y_lo)
        y_hi = np.where(crossing, np.maximum(y_hi, y), y_hi)
    partial = ~all_front & front.any(axis=1)
    with np.errstate(invalid="ignore"):  # rows a hair outside the range too: the sign test below decides
        lo = np.ceil((y_lo - frame.y_range[0]) / dy - 0.5 - 1e-9) - np.where(all_front, 0, 1)
        hi = np.floor((y_hi - frame.y_range[0]) / dy - 0.5 + 1e-9) + np.where(all_front, 0, 1)
    lo = np.where(all_front | partial, lo, 0)
    hi = np.where(all_front | partial, hi, -1)
    lo, hi = np.clip(lo, 0, r - 1).astype(np.int64), np.clip(hi, -1, r - 1).astype(np.int64)
    tri, row = expand_ranges(lo, np.maximum(hi - lo + 1, 0))
    # each (row plane, triangle) pair tested is a pair test (methods.work): the scan-line
    # mode's build work, in place of the maps' rays
    count(pair_tests=len(tri))
    f = qe[tri] - ys[row][:, None] * qw[tri]  # [pairs, 3] signed side of each vertex
    pos = f >= 0.0
    cut = pos.any(axis=1) & ~pos.all(axis=1)
    tri, row, f, pos = tri[cut], row[cut], f[cut], pos[cut]
    ends = []
    for i, j in ((0, 1), (1, 2), (2, 0)):  # over the three edges, vectorized over pairs
        p, q = triangles[tri, i], triangles[tri, j]
        fp, fq = f[:, i], f[:, j]
        swap = (p[:, 0] > q[:, 0]) | ((p[:, 0] == q[:, 0]) & ((p[:, 1] > q[:, 1]) |
                                                              ((p[:, 1] == q[:, 1]) & (p[:, 2] > q[:, 2]))))
        p, q = np.where(swap[:, None], q, p), np.where(swap[:, None], p, q)
        fp, fq = np.where(swap, fq, fp), np.where(swap, fp, fq)
        with np.errstate(divide="ignore", invalid="ignore"):  # edges the plane does not cut: unused
            t = fp / (fp - fq)
            x = p + t[:, None] * (q - p)
        # a cut within rounding of a vertex is the vertex itself, whichever edge reaches it: every
        # triangle around a vertex on (or a rounding error off) the plane then ends its segment at
        # the same point to the bit, and the segments cancel (p + t (q - p) at t ~ 1 need not be
        # q, and a grid line lying in a row plane left dozens of points per row). The choice
        # depends on the edge's own t, so two triangles sharing an edge still agree.
        x = np.where((t <= VERTEX_SNAP)[:, None], p, np.where((t >= 1.0 - VERTEX_SNAP)[:, None], q, x))
        ends.append((pos[:, i] != pos[:, j], x))
    crosses = np.stack([c for c, _ in ends], axis=1)  # exactly two edges per cut triangle
    pts = np.stack([x for _, x in ends], axis=1)
    first = np.argmax(crosses, axis=1)
    second = 2 - np.argmax(crosses[:, ::-1], axis=1)
    k = np.arange(len(tri))
    a, b = pts[k, first], pts[k, second]
    # keep the part in front of the maps' plane (depth is the same from both ends)
    da, db = (a - frame.end0) @ frame.w, (b - frame.end0) @ frame.w
    near = MIN_DEPTH * frame.length
    keep = (da > near) | (db > near)
    a, b, da, db, tri, row = a[keep], b[keep], da[keep], db[keep], tri[keep], row[keep]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip((near - da) / (db - da), 0.0, 1.0)
    on_plane = a + t[:, None] * (b - a)  # where the segment leaves the half-space
    a = np.where((da <= near)[:, None], on_plane, a)
    b = np.where((db <= near)[:, None], on_plane, b)
    order = np.argsort(row, kind="stable")
    return {"row": row[order], "tri": tri[order].astype(np.int64), "a": a[order], "b": b[order],
            "a_cut": (da <= near)[order], "b_cut": (db <= near)[order]}


def scanline_points(seg: dict, frame: MapFrame, s: float, pairing: str) -> dict:
    """The critical points of one light end from the rows' segments."""
    ca, _, za = frame.project(seg["a"], s)
    cb, _, zb = frame.project(seg["b"], s)
    a_first = ca <= cb
    enter = {"col": np.where(a_first, ca, cb), "depth": np.where(a_first, za, zb),
             "point": np.where(a_first[:, None], seg["a"], seg["b"])}
    leave = {"col": np.where(a_first, cb, ca), "depth": np.where(a_first, zb, za),
             "point": np.where(a_first[:, None], seg["b"], seg["a"])}
    m = len(seg["row"])
    # an end cut off at the maps' plane is no silhouette: the surface goes on
    # past the light's line, and no ray from the ends grazes it there
    enter["real"] = ~np.where(a_first, seg["a_cut"], seg["b_cut"])
    leave["real"] = ~np.where(a_first, seg["b_cut"], seg["a_cut"])
    cp = {"row": np.concatenate([seg["row"], seg["row"]]),
          "kind": np.concatenate([np.full(m, ENTER), np.full(m, LEAVE)]),
          "col": np.concatenate([enter["col"], leave["col"]]),
          "depth": np.concatenate([enter["depth"], leave["depth"]]),
          "tri": np.concatenate([seg["tri"], seg["tri"]]),
          "point": np.concatenate([enter["point"], leave["point"]])}
    cp = _take(cp, np.concatenate([enter["real"], leave["real"]]))
    if pairing == "primitive" or len(cp["row"]) == 0:
        return cp
    # element counts: a leaving and an entering point at one place cancel (kernels.psm.cancel_coincident)
    return _take(cp, cancel_coincident(cp["row"], cp["kind"], cp["tri"], cp["point"]))


def segment_coordinates(seg: dict, frame: MapFrame) -> dict:
    """What Step 2 needs of the rows' segments, relative to end 0: each
    end's coordinate along the light (u) and depth (w), and the triangle."""
    ra, rb = seg["a"] - frame.end0, seg["b"] - frame.end0
    return {"ua": ra @ frame.u, "wa": ra @ frame.w, "ub": rb @ frame.u, "wb": rb @ frame.w,
            "tri": seg["tri"].astype(np.int32)}


def scanline_count_in_front(coords: dict, row_offsets: np.ndarray, frame: MapFrame, s: float,
                            point_row: np.ndarray, p: np.ndarray, depth_limit: np.ndarray,
                            own: np.ndarray | None, block: int = PAIR_BLOCK) -> tuple[np.ndarray, int]:
    """Step 2 without a map: how many of the row's segments the ray from
    E(s) to each point crosses nearer than ``depth_limit`` (what the map's
    cell would hold, without sampling along the row). Returns the counts
    and the number of point-segment pairs tested."""
    shift = s * frame.length  # coordinates along u are relative to end 0
    rel = p - frame.light_position(s)
    xp = (rel @ frame.u) / (rel @ frame.w)
    ua, wa = coords["ua"] - shift, coords["wa"]
    ub, wb = coords["ub"] - shift, coords["wb"]
    xa, xb = ua / wa, ub / wb
    counts = np.zeros(len(p), dtype=np.int64)
    n_seg = row_offsets[point_row + 1] - row_offsets[point_row]
    pairs = 0
    for start, stop in blocks(n_seg, block):  # blocks of points, each vectorized over its pairs
        pt, sg = expand_ranges(row_offsets[point_row[start:stop]], n_seg[start:stop])
        pt = pt + start
        x = xp[pt]
        between = (np.minimum(xa[sg], xb[sg]) <= x) & (x < np.maximum(xa[sg], xb[sg]))
        # where the segment meets the ray to the point: its depth at tan x
        den = (ub[sg] - ua[sg]) - x * (wb[sg] - wa[sg])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(den != 0.0, (x * wa[sg] - ua[sg]) / den, 0.0)
        hit_depth = wa[sg] + t * (wb[sg] - wa[sg])
        front = between & (hit_depth < depth_limit[pt])
        if own is not None:
            front &= coords["tri"][sg] != own[pt]
        counts += np.bincount(pt[front], minlength=len(p))
        pairs += len(pt)
    return counts, pairs


def in_view_of(cp: dict, frame: MapFrame, s: float) -> np.ndarray:
    """Which critical points the map of E(s) sees at all (inside its columns,
    in front of it): a point outside can have no partner there, so it is
    not counted as unmatched (e.g. a receiver's far edge that only one map's
    field of view reaches)."""
    col, _, depth = frame.project(cp["point"], s)
    return (depth > MIN_DEPTH * frame.length) & (col >= 0) & (col <= frame.resolution)


# ---------------------------------------------------------------- pairing


def _lines(cp0: dict, cp1: dict, i0: np.ndarray, i1: np.ndarray) -> dict:
    order = np.lexsort((cp0["col"][i0], cp0["row"][i0]))
    i0, i1 = i0[order], i1[order]
    return {"row": cp0["row"][i0], "kind": cp0["kind"][i0], "tri": cp0["tri"][i0], "a0": cp0["col"][i0],
            "a1": cp1["col"][i1], "depth": 0.5 * (cp0["depth"][i0] + cp1["depth"][i1])}


def pair_by_primitive(cp0: dict, cp1: dict, triangles: int):
    """Critical lines of the same row, primitive and kind. Returns the
    lines and, per side, which points found a partner."""
    key0 = (cp0["row"] * triangles + cp0["tri"]) * 2 + cp0["kind"]
    key1 = (cp1["row"] * triangles + cp1["tri"]) * 2 + cp1["kind"]
    _, i0, i1 = np.intersect1d(key0, key1, assume_unique=True, return_indices=True)
    matched0 = np.zeros(len(key0), dtype=bool)
    matched1 = np.zeros(len(key1), dtype=bool)
    matched0[i0] = True
    matched1[i1] = True
    return _lines(cp0, cp1, i0, i1), matched0, matched1


def mutual_nearest_rounds(i: np.ndarray, j: np.ndarray, dist: np.ndarray, n0: int, n1: int):
    """Greedy pairing, nearest first, of candidate pairs ``(i, j)`` at
    ``dist``: each round pairs the mutual nearest among the points still
    free (for distinct distances, the same pairs as taking the candidates in
    order of distance). Returns each side's partner, -1 for none."""
    partner0 = np.full(n0, -1)
    partner1 = np.full(n1, -1)
    while i.size:
        by_i = np.lexsort((dist, i))
        first = np.ones(len(by_i), dtype=bool)
        first[1:] = i[by_i][1:] != i[by_i][:-1]
        best_j = np.full(n0, -1)
        best_j[i[by_i][first]] = j[by_i][first]
        by_j = np.lexsort((dist, j))
        first = np.ones(len(by_j), dtype=bool)
        first[1:] = j[by_j][1:] != j[by_j][:-1]
        best_i = np.full(n1, -1)
        best_i[j[by_j][first]] = i[by_j][first]
        mutual = (best_j[i] == j) & (best_i[j] == i)
        partner0[i[mutual]] = j[mutual]
        partner1[j[mutual]] = i[mutual]
        free = (partner0[i] < 0) & (partner1[j] < 0)
        i, j, dist = i[free], j[free], dist[free]
    return partner0, partner1


def pair_by_points(cp0: dict, cp1: dict, frame: MapFrame, tolerance: float, block: int = PAIR_BLOCK):
    """Critical lines of the report: map-0 / map-1 points of the same row
    and kind whose 3-D points are within ``tolerance`` cells, paired
    greedily nearest first (rounds of mutual nearest neighbours among the
    points still free: two records of one cell, e.g. the front and back of
    a box's corner, each find their own partner). Nearest in cells, the
    measure the tolerance bounds: a higher tolerance then only adds
    candidates after every earlier one, so it never pairs fewer points
    (nearest in world units it could: a nearer pair at a smaller depth,
    admitted later, could take a point from a pair admitted before).

    Only pairs whose coordinates along the light's axis are within the
    largest distance the point could be paired at are measured (a window
    in the map-1 points sorted along the axis), so the cost grows with the
    candidates, not with the square of a row's points."""
    g0 = cp0["row"] * 2 + cp0["kind"]
    g1 = cp1["row"] * 2 + cp1["kind"]
    n0, n1 = len(g0), len(g1)
    k = frame.column_size(1.0)  # world width of a column per unit depth (the tolerance's cell)
    c0 = cp0["point"] @ frame.u
    c1 = cp1["point"] @ frame.u
    groups = int(max(g0.max(initial=-1), g1.max(initial=-1))) + 1
    deepest1 = np.full(groups, -np.inf)
    np.maximum.at(deepest1, g1, cp1["depth"])
    # |c0 - c1| <= dist <= tolerance * k * max(depth0, depth1): a superset window (padded for rounding)
    reach = tolerance * k * np.maximum(cp0["depth"], deepest1[g0])
    span = float(np.abs(np.concatenate([c0, c1])).max(initial=0.0))
    reach = np.where(reach >= 0, reach * (1 + 1e-9) + 1e-12 * span, -1.0)
    lo_value, hi_value = c0 - reach, c0 + reach
    # exact, tie-safe keys: (group, rank of the coordinate among all values)
    _, rank = np.unique(np.concatenate([c1, lo_value, hi_value]), return_inverse=True)
    rank = rank.ravel().astype(np.int64)
    m = np.int64(len(rank) + 1)
    key1 = g1.astype(np.int64) * m + rank[:n1]
    sort1 = np.argsort(key1, kind="stable")
    key1s = key1[sort1]
    lo = np.searchsorted(key1s, g0.astype(np.int64) * m + rank[n1:n1 + n0], side="left")
    hi = np.searchsorted(key1s, g0.astype(np.int64) * m + rank[n1 + n0:], side="right")
    n = np.where(reach >= 0, np.maximum(hi - lo, 0), 0)
    cand_i, cand_j, cand_d = [], [], []
    for start, stop in blocks(n, block):  # blocks of map-0 points, each vectorized over its candidates
        i, j = expand_ranges(lo[start:stop], n[start:stop])
        i = i + start
        j = sort1[j]
        dist = np.linalg.norm(cp0["point"][i] - cp1["point"][j], axis=1)
        # both points lie in the row's plane: the column width is the cell size that matters
        cell = frame.column_size(np.maximum(cp0["depth"][i], cp1["depth"][j]))
        with np.errstate(divide="ignore", invalid="ignore"):  # the distance in cells, what the tolerance bounds
            cells = np.where(cell > 0, dist / cell, np.inf)
        near = cells <= tolerance
        cand_i.append(i[near])
        cand_j.append(j[near])
        cand_d.append(cells[near])
    i = np.concatenate(cand_i) if cand_i else np.zeros(0, np.int64)
    j = np.concatenate(cand_j) if cand_j else np.zeros(0, np.int64)
    dist = np.concatenate(cand_d) if cand_d else np.zeros(0)
    order = np.lexsort((j, i))  # the candidates in (i, j) order: ties go the same way as measuring all pairs
    i, j, dist = i[order], j[order], dist[order]
    partner0, partner1 = mutual_nearest_rounds(i, j, dist, n0, n1)
    i0 = np.nonzero(partner0 >= 0)[0]
    return _lines(cp0, cp1, i0, partner0[i0]), partner0 >= 0, partner1 >= 0


def crossed_line_pairs(lines: dict, row_offsets: np.ndarray | None = None) -> int:
    """Pairs of critical lines of one row whose order differs between the
    two maps (Fig. 17): ``(a0_i - a0_j) (a1_i - a1_j) < 0``. Counted as the
    strict inversions of a1 along the lines sorted by (row, a0, a1), by a
    merge count in O(n log^2 n): a row with many lines (a fine mesh's
    primitive lines) is not measured pair by pair. ``row_offsets`` is not
    needed (kept for callers)."""
    m = len(lines["row"])
    if m < 2:
        return 0
    order = np.lexsort((lines["a1"], lines["a0"], lines["row"]))
    # one integer per line, ordered as (row, a1): a later line of a lower key is a crossed pair
    _, a1_rank = np.unique(lines["a1"], return_inverse=True)
    key = lines["row"].astype(np.int64) * (m + 1) + a1_rank.ravel().astype(np.int64)
    _, key = np.unique(key[order], return_inverse=True)
    return _strict_inversions(key.ravel().astype(np.int64))


def _strict_inversions(values: np.ndarray) -> int:
    """Pairs i < j with values[i] > values[j] (integers in 0..n-1), by
    bottom-up merging: at each level, each element of a right half counts
    the larger elements of its left half (searchsorted in the sorted half)."""
    n = len(values)
    v = values.copy()
    idx = np.arange(n, dtype=np.int64)
    width, total = 1, 0
    span = np.int64(n + 1)
    while width < n:
        block = idx // (2 * width)
        right = (idx // width) % 2 == 1
        # v is sorted within every block of ``width``; keys keep 2-width blocks apart
        left_keys = block[~right] * span + v[~right]
        left_end = np.searchsorted(left_keys, block[right] * span + span, side="left")
        not_larger = np.searchsorted(left_keys, block[right] * span + v[right], side="right")
        total += int(np.sum(left_end - not_larger))
        v = np.sort(block * span + v) - block * span  # merge: sorted within blocks of 2 width
        width *= 2
    return total
