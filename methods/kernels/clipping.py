"""Kernel: exact clipping of the light segment by triangles
(``methods.clipping``; its module docstring gives the geometry and every
rule kept here: the ``BETA_MIN`` strip, the ``H_EPS`` on-line limit, the
in-plane triangles that hide nothing).

One lane a point. A symbolic Dr.Jit loop (``dr.while_loop``) runs over the
point's candidate triangles (every triangle for ``exact``, the point's
sector list for the light buffer), so the point's frame (its distance h to
the light's line, the plane through it and the line) stays in registers:

1. the bounding-sphere cull (the triangle's sphere meets that plane inside
   the strip between the point and the line; the point's own triangle left
   out): a survivor is one ``pair_tests`` work count, counted in the lane;
2. the pair test: the occluded interval of the light, as
   ``methods.clipping.occluded_intervals`` defines it;
3. an occluding interval (``hi > lo``, overlapping ``[0, 1]``) is appended
   to one flat buffer with ``dr.scatter_inc`` (point, triangle, lo, hi;
   the union clips it to ``[0, 1]``), and counted in the lane.

2 and 3 sit in ``dr.if_stmt``: the LLVM back end branches, so a SIMD
packet in which no lane survives the cull skips them.

Float64 throughout (NUMERICS.md: clipping near the light's line). The
in-plane mask (``methods.in_plane.light_line_in_plane``) is computed once
per triangle, outside the kernel (O(T) numpy at the boundary), and read by
the pair test. Scene-dependent numbers are opaque, so one compiled kernel
serves every scene; the kernel is compiled once for the exact method's
"every triangle" loop, once for per-point lists given per point, and once
for the light buffer's sector lists (``SectorLists``: each lane finds its
sector about the light's axis and reads its list's bounds from the CSR
offsets, so no per-point array is formed in numpy).

The union of each point's intervals (``union_complement``) is the next
kernels, with no sort (its docstring; README "Kernels" for the options
measured). ``pair_intervals`` runs the same pair test with one lane a
given pair (``methods.clipping.occluded_intervals``)."""

from __future__ import annotations

import numpy as np

from . import LANES, backend, download, opaque, opaque3, upload

_EDGES = ((0, 1), (1, 2), (2, 0))


def _dot(a, b):
    return a.x * b.x + a.y * b.y + a.z * b.z


def _cross(mi, a, b):
    return mi.Vector3d(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x)


def _norm(dr, a):
    return dr.sqrt(_dot(a, a))


def frame(mi, dr, x, e0, e1, u, perp, h_eps):
    """The point's line-plane frame (``methods.clipping._line_plane_frame``):
    ``along`` (from end0), h, the unit v toward the line, the plane's normal
    m = u x v, and ``near`` (h below ``h_eps * S``; v a fixed perpendicular)."""
    rel = x - e0
    along = _dot(rel, u)
    w = along * u - rel
    h = _norm(dr, w)
    reach = dr.maximum(_norm(dr, rel), _norm(dr, x - e1))
    near = h < h_eps * reach
    v = dr.select(near, perp, w / h)
    return along, h, v, _cross(mi, u, v), near


def occluded_interval(mi, dr, d0, d1, d2, u, v, m, h, near, can_hide, beta_min_rel):
    """The occluded interval ``[lo, hi]`` of the light, in signed distance
    along u from the foot of x, of the triangle ``d0, d1, d2`` (vertices
    relative to x); ``lo >= hi`` for none (``methods.clipping``)."""
    inf = float("inf")
    ds = (d0, d1, d2)
    delta = [_dot(d, m) for d in ds]
    alpha = [_dot(d, u) for d in ds]
    beta = [_dot(d, v) for d in ds]
    qa, qb, ok = [], [], []
    for i, j in _EDGES:  # where the plane through x and the line cuts each edge
        di, dj = delta[i], delta[j]
        valid = (((di <= 0.0) & (dj >= 0.0)) | ((di >= 0.0) & (dj <= 0.0))) & (di != dj)
        lam = dr.select(valid, di / (di - dj), 0.0)
        qa.append(alpha[i] + lam * (alpha[j] - alpha[i]))
        qb.append(beta[i] + lam * (beta[j] - beta[i]))
        ok.append(valid)
    beta_min = beta_min_rel * h
    lo, hi = mi.Float64(inf), mi.Float64(-inf)
    off_line = ~near & can_hide
    for e1, e2 in _EDGES:  # the cut's segment between two cut edges, Liang-Barsky on beta in [beta_min, h]
        valid = ok[e1] & ok[e2] & off_line
        a1, b1, a2, b2 = qa[e1], qb[e1], qa[e2], qb[e2]
        db = b2 - b1
        l_min = (beta_min - b1) / db
        l_max = (h - b1) / db
        flat = db == 0.0
        inside = (b1 >= beta_min) & (b1 < h)
        l_enter = dr.select(flat, dr.select(inside, 0.0, inf), dr.maximum(0.0, dr.minimum(l_min, l_max)))
        l_leave = dr.select(flat, dr.select(inside, 1.0, -inf), dr.minimum(1.0, dr.maximum(l_min, l_max)))
        valid &= l_leave > l_enter
        s1 = (a1 + l_enter * (a2 - a1)) * h / (b1 + l_enter * (b2 - b1))
        s2 = (a1 + l_leave * (a2 - a1)) * h / (b1 + l_leave * (b2 - b1))
        lo = dr.select(valid, dr.minimum(lo, dr.minimum(s1, s2)), lo)
        hi = dr.select(valid, dr.maximum(hi, dr.maximum(s1, s2)), hi)
    # the on-line limit (methods.clipping._on_line_intervals): the line through x along u
    vol = [_dot(_cross(mi, ds[i], ds[j]), u) for i, j in _EDGES]
    crosses = (((vol[0] >= 0.0) & (vol[1] >= 0.0) & (vol[2] >= 0.0))
               | ((vol[0] <= 0.0) & (vol[1] <= 0.0) & (vol[2] <= 0.0))) \
        & ((vol[0] != 0.0) | (vol[1] != 0.0) | (vol[2] != 0.0))
    n_u = vol[0] + vol[1] + vol[2]
    a = _dot(_cross(mi, d1 - d0, d2 - d0), d0) / n_u
    crosses &= (a != 0.0) & near & can_hide
    far = a / beta_min_rel
    lo = dr.select(near, dr.select(crosses, dr.minimum(a, far), inf), lo)
    hi = dr.select(near, dr.select(crosses, dr.maximum(a, far), -inf), hi)
    return lo, hi


class LightFrame:
    """The light's constants as opaque Dr.Jit values (one kernel for every scene)."""

    def __init__(self, light, h_eps: float, beta_min: float):
        mi, dr = backend()
        u = np.asarray(light.axis, np.float64)
        a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        perp = np.cross(u, a)
        perp /= np.linalg.norm(perp)  # methods.clipping._perpendicular
        self.e0, self.e1 = opaque3(light.end0), opaque3(light.end1)
        self.u, self.perp = opaque3(u), opaque3(perp)
        self.length = opaque(float(light.length))
        self.h_eps, self.beta_min = opaque(h_eps), opaque(beta_min)

    def frame(self, x):
        mi, dr = backend()
        return frame(mi, dr, x, self.e0, self.e1, self.u, self.perp, self.h_eps)


def _cull(dr, c, r, v, m, h, mx, vx):
    """The bounding-sphere test (``methods.clipping.candidate_pairs``):
    ``r`` the sphere's radius padded by 2 h for points near the line."""
    off_plane = dr.abs(_dot(m, c) - mx)
    beta = _dot(v, c) - vx
    return (off_plane <= r) & (beta + r > 0.0) & (beta - r < h)


class Triangles:
    """A scene's triangles on the device: vertices, bounding spheres and the
    in-plane mask (``can_hide``), one entry a triangle."""

    def __init__(self, triangles: np.ndarray, centre: np.ndarray, radius: np.ndarray, can_hide: np.ndarray):
        mi, dr = backend()
        self.count = len(centre)
        self.centre, self.radius = upload(centre, "v3"), upload(radius)
        dr.eval(self.centre, self.radius)
        if triangles is not None:  # None: the cull alone
            self.v = [upload(triangles[:, i], "v3") for i in range(3)]
            self.can_hide = upload(can_hide, "bool")
            dr.eval(*self.v, self.can_hide)

    def vertices(self, tri):
        mi, dr = backend()
        return [dr.gather(mi.Vector3d, v, tri) for v in self.v]


def pair_intervals(lf: LightFrame, x: np.ndarray, tris: np.ndarray, can_hide: np.ndarray,
                   block: int = LANES) -> tuple[np.ndarray, np.ndarray]:
    """The pair test with one lane a given pair (``x [K, 3]``, ``tris [K, 3,
    3]``, ``can_hide [K]``): the occluded light-parameter interval of each,
    ``lo >= hi`` for none, as numpy (``methods.clipping.occluded_intervals``)."""
    mi, dr = backend()
    lo_out, hi_out = np.empty(len(x)), np.empty(len(x))
    for k0 in range(0, len(x), block):
        k1 = min(len(x), k0 + block)
        xp = upload(x[k0:k1], "v3")
        d0, d1, d2 = (upload(tris[k0:k1, i], "v3") - xp for i in range(3))
        along, h, v, m, near = lf.frame(xp)
        lo, hi = occluded_interval(mi, dr, d0, d1, d2, lf.u, v, m, h, near, upload(can_hide[k0:k1], "bool"),
                                   lf.beta_min)
        t_foot = along / lf.length
        lo, hi = t_foot + lo / lf.length, t_foot + hi / lf.length
        dr.eval(lo, hi)
        lo_out[k0:k1], hi_out[k0:k1] = download(lo), download(hi)
    return lo_out, hi_out


# The hit buffer's size per point, learnt from the last block (clip_block).
_hint = {"hits_per_point": 4.0}


class Hits:
    """Occluding intervals on the device, in no particular order: ``point``
    (index within the block), ``lo``, ``hi`` (light parameters, unclipped),
    ``found`` of them; ``per_point`` counts them per point (``[lanes]``);
    ``visited``, where the block's loop gave it, the candidates its lanes
    visited (the loop's trips summed over the lanes, culled ones included)."""

    def __init__(self, point, tri, lo, hi, found: int, per_point, lanes: int, visited: int | None = None):
        self.point, self.tri, self.lo, self.hi = point, tri, lo, hi
        self.found, self.per_point, self.lanes, self.visited = found, per_point, lanes, visited


class HitBuffer:
    """Where a block's pair tests append their occluding intervals: one
    atomic counter and four arrays of ``capacity`` records (point, triangle,
    lo, hi). A lane past the capacity still counts, so the caller sees how
    many there were and runs the block again with room for them all."""

    def __init__(self, mi, dr, capacity: int, p):
        self.dr, self.p = dr, p
        self.counter = dr.zeros(mi.UInt32, 1)
        self.point, self.tri = dr.zeros(mi.UInt32, capacity), dr.zeros(mi.UInt32, capacity)
        self.lo, self.hi = dr.zeros(mi.Float64, capacity), dr.zeros(mi.Float64, capacity)
        self.capacity = opaque(capacity, "u32")
        self.mi = mi

    def emit(self, tri, lo_t, hi_t, emit):
        dr = self.dr
        slot = dr.scatter_inc(self.counter, self.mi.UInt32(0), emit)
        keep = emit & (slot < self.capacity)
        dr.scatter(self.point, self.p, slot, keep)
        dr.scatter(self.tri, tri, slot, keep)
        dr.scatter(self.lo, lo_t, slot, keep)
        dr.scatter(self.hi, hi_t, slot, keep)

    def arrays(self) -> tuple:
        return self.counter, self.point, self.tri, self.lo, self.hi

    def hits(self, found: int, per_point, lanes: int, visited: int | None = None) -> Hits:
        return Hits(self.point, self.tri, self.lo, self.hi, found, per_point, lanes, visited)


class SectorLists:
    """The light buffer's candidate lists on the device, looked up in the
    kernel: CSR ``offsets [S+1]`` and triangle ``ids`` by angular sector
    about the light's axis (``methods.algorithms.light_buffer.sector_lists``),
    and the axis frame (``origin``, the light's ``end0``; ``e1, e2``, the
    unit vectors across the axis, ``light_buffer.axis_frame``). A point's
    list is its sector's, the sector computed in the lane (the numpy formula
    is ``tests/test_light_buffer.py``'s oracle): ``phi = atan2(rel . e2, rel . e1)``
    wrapped to ``[0, 2 pi)`` (``np.mod``'s ``phi + 2 pi`` below 0), sector
    ``min(floor(phi / (2 pi / S)), S - 1)``. Dr.Jit's ``atan2`` is within a
    few ulps of numpy's (not always the same bits), so a point within that of
    a sector boundary may get the neighbouring sector; the lists' angular
    slack (``light_buffer.ANGLE_SLACK``, 1e-9) puts every triangle that can
    occlude it in both, so the clipping's result is the same. ``longest``:
    the longest list (bounds a block's pairs and its hit buffer)."""

    def __init__(self, offsets: np.ndarray, ids: np.ndarray, origin, e1, e2):
        mi, dr = backend()
        sectors = len(offsets) - 1
        self.sectors = sectors
        self.longest = int(np.diff(offsets).max()) if sectors else 0
        self.offsets, self.ids = upload(offsets, "u32"), upload(ids, "u32")
        dr.eval(self.offsets, self.ids)
        self.origin, self.e1, self.e2 = opaque3(origin), opaque3(e1), opaque3(e2)
        self.width = opaque(2 * np.pi / sectors)
        self.last = opaque(sectors - 1, "u32")

    def sector(self, x):
        """Each lane's sector (``UInt32``) for points ``x`` (``Vector3d``)."""
        mi, dr = backend()
        rel = x - self.origin
        phi = dr.atan2(_dot(rel, self.e2), _dot(rel, self.e1))
        phi = dr.select(phi < 0.0, phi + 2 * np.pi, phi)  # np.mod(phi, 2 pi) for phi in [-pi, pi]
        return dr.minimum(mi.UInt32(phi / self.width), self.last)

    def lookup(self, x):
        """``(first, count)`` of each lane's list in ``ids``."""
        mi, dr = backend()
        s = self.sector(x)
        first = dr.gather(mi.UInt32, self.offsets, s)
        return first, dr.gather(mi.UInt32, self.offsets, s + 1) - first


def sectors_of(lists: SectorLists, x: np.ndarray) -> np.ndarray:
    """The kernel's sector of each point ``x [P, 3]``, as numpy (for tests)."""
    s = lists.sector(upload(x, "v3"))
    _, dr = backend()
    dr.eval(s)
    return download(s).astype(np.int64)


def clip_block(lf: LightFrame, tris: Triangles, x_dr, own_dr, p0: int, lanes: int, lists=None,
               sphere_cull: bool = True, test_pairs: bool = True, capacity: int | None = None,
               longest: int | None = None):
    """One kernel, one lane a point (points ``p0 .. p0 + lanes - 1`` of
    ``x_dr``): the loop over the point's candidates (every triangle;
    ``lists = (start, count, ids)`` on the device: the point's list is
    ``ids[start : start + count]``; or a ``SectorLists``, whose lookup the
    lane makes), the sphere cull (``sphere_cull``) and
    the pair test of each survivor (``test_pairs``; without it every
    survivor is emitted, with an empty interval); ``longest``, the longest
    list, bounds the hit buffer. Returns ``(Hits, pairs)``
    with ``pairs`` the number of pairs that survived the cull (tested);
    ``Hits.visited`` is the candidates visited (the loop's trips)."""
    mi, dr = backend()
    by_sector = isinstance(lists, SectorLists)
    if longest is None:  # the longest candidate list
        longest = tris.count if lists is None else lists.longest if by_sector else \
            int(download(dr.max(lists[1]))[0]) if lanes else 0
    # the buffer: hits <= lanes x longest; sized by the hits per point seen last (a hint, no effect on the result)
    capacity = capacity or min(lanes * longest, int(lanes * _hint["hits_per_point"])) + 1024
    while True:
        p = dr.arange(mi.UInt32, lanes)
        pg = p + opaque(p0, "u32")
        xp, ownp = dr.gather(mi.Vector3d, x_dr, pg), dr.gather(mi.UInt32, own_dr, pg)
        along, h, v, m, near = lf.frame(xp)
        pad = dr.select(near, 2.0 * h, 0.0)
        mx, vx = _dot(m, xp), _dot(v, xp)
        t_foot = along / lf.length
        ids = None
        if by_sector:  # the lane's sector, its list
            (first, n), ids = lists.lookup(xp), lists.ids
        elif lists is not None:
            first, n, ids = dr.gather(mi.UInt32, lists[0], pg), dr.gather(mi.UInt32, lists[1], pg), lists[2]
        else:
            first, n = mi.UInt32(0), opaque(tris.count, "u32")
        buffer = HitBuffer(mi, dr, capacity, p)
        emit_hit = buffer.emit

        def body(k, pairs, hits):
            tri = dr.gather(mi.UInt32, ids, first + k) if ids is not None else k
            test = tri != ownp
            if sphere_cull:
                c = dr.gather(mi.Vector3d, tris.centre, tri)
                r = dr.gather(mi.Float64, tris.radius, tri) + pad
                test &= _cull(dr, c, r, v, m, h, mx, vx)
            if test_pairs:
                def pair_test(tri, xp, v, m, h, near, t_foot):
                    d0, d1, d2 = (w - xp for w in tris.vertices(tri))
                    can_hide = dr.gather(mi.Bool, tris.can_hide, tri)
                    lo, hi = occluded_interval(mi, dr, d0, d1, d2, lf.u, v, m, h, near, can_hide, lf.beta_min)
                    lo_t, hi_t = t_foot + lo / lf.length, t_foot + hi / lf.length
                    emit = (hi_t > lo_t) & (hi_t > 0.0) & (lo_t < 1.0)
                    emit_hit(tri, lo_t, hi_t, emit)
                    return emit

                # a real branch: a SIMD packet in which no lane survives the cull skips the
                # pair test and the emission
                emit = dr.if_stmt((tri, xp, v, m, h, near, t_foot), test, pair_test,
                                  lambda *_: mi.Bool(False))
            else:
                emit = test
                emit_hit(tri, mi.Float64(0.0), mi.Float64(0.0), emit)
            one, zero = mi.UInt32(1), mi.UInt32(0)
            return k + 1, pairs + dr.select(test, one, zero), hits + dr.select(emit, one, zero)

        state = (mi.UInt32(0), dr.zeros(mi.UInt32, lanes), dr.zeros(mi.UInt32, lanes))
        _, pairs, per_point = dr.while_loop(state, lambda k, *_: k < n, body)
        dr.eval(*buffer.arrays(), pairs, per_point, *((n,) if ids is not None else ()))
        found = int(download(buffer.counter)[0])
        if found <= capacity:
            break
        capacity = found + 1024  # more than the buffer holds: this block again, with room for them all
    _hint["hits_per_point"] = max(4.0, 1.25 * found / max(1, lanes))
    pairs_total = int(download(pairs).sum(dtype=np.int64))
    visited = int(download(n).sum(dtype=np.int64)) if ids is not None else lanes * tris.count
    return buffer.hits(found, per_point, lanes, visited), pairs_total


def union_complement(hits: Hits):
    """``[0, 1]`` minus the union of each point's intervals
    (the result of a sort and a segmented running maximum, exactly, as
    ``tests/test_clipping_kernel.py``'s oracle checks: every end is one of
    the inputs; ``methods.segments.complement_of_union`` calls this for
    numpy intervals). Returns numpy ``(point, t0, t1)`` sorted by
    (point, t0), points as block indices.

    No sort: a visible segment starts at 0 or at an interval's ``hi`` and
    ends at the smallest ``lo`` above its start (or 1), and a start is one
    when no interval covers it (``lo <= g < hi``). So the candidates (one
    lane a point for g = 0, one a hit for g = hi) each loop over their
    point's intervals (grouped by point with ``dr.scatter_inc``): O(k^2)
    per point with k intervals; the same loop counts the hits with a
    smaller ``hi`` (ties by index), the candidate's rank, which places it
    in a dense (point, start)-ordered array that ``dr.compress`` reduces
    to the segments. A start shared by several hits counts once."""
    mi, dr = backend()
    lanes, found = hits.lanes, hits.found
    one, zero = mi.UInt32(1), mi.UInt32(0)
    offsets = dr.prefix_sum(hits.per_point)  # exclusive: the point's first interval
    csr_p = dr.zeros(mi.UInt32, max(found, 1))
    csr_lo, csr_hi = dr.zeros(mi.Float64, max(found, 1)), dr.zeros(mi.Float64, max(found, 1))
    if found:
        i = dr.arange(mi.UInt32, found)
        q = dr.gather(mi.UInt32, hits.point, i)
        fill = dr.zeros(mi.UInt32, lanes)
        slot = dr.gather(mi.UInt32, offsets, q) + dr.scatter_inc(fill, q)
        dr.scatter(csr_p, q, slot)
        dr.scatter(csr_lo, dr.clip(dr.gather(mi.Float64, hits.lo, i), 0.0, 1.0), slot)
        dr.scatter(csr_hi, dr.clip(dr.gather(mi.Float64, hits.hi, i), 0.0, 1.0), slot)
        dr.eval(csr_p, csr_lo, csr_hi)
    # candidates: c < lanes is point c's start 0; c = lanes + j is hit j's end hi_j
    total = lanes + found
    c = dr.arange(mi.UInt32, total)
    n_lanes = opaque(lanes, "u32")
    is_point = c < n_lanes
    j = dr.select(is_point, 0, c - n_lanes)
    q = dr.select(is_point, c, dr.gather(mi.UInt32, csr_p, j, ~is_point))
    g = dr.select(is_point, 0.0, dr.gather(mi.Float64, csr_hi, j, ~is_point))
    first = dr.gather(mi.UInt32, offsets, q)
    last = first + dr.gather(mi.UInt32, hits.per_point, q)

    def body(jj, covered, end, rank):
        lo_j, hi_j = dr.gather(mi.Float64, csr_lo, jj), dr.gather(mi.Float64, csr_hi, jj)
        covered |= (lo_j <= g) & (g < hi_j)
        end = dr.select(lo_j > g, dr.minimum(end, lo_j), end)
        before = (hi_j < g) | ((hi_j == g) & (jj < j))
        covered |= ~is_point & (hi_j == g) & (jj < j)  # the same start from an earlier hit
        return jj + 1, covered, end, rank + dr.select(before, one, zero)

    state = (mi.UInt32(first), dr.zeros(mi.Bool, total), dr.full(mi.Float64, 1.0, total), dr.zeros(mi.UInt32, total))
    _, covered, end, rank = dr.while_loop(state, lambda jj, *_: jj < last, body)
    valid = ~covered & (end > g)
    position = first + q + dr.select(is_point, zero, rank + 1)
    dense_valid = dr.zeros(mi.Bool, total)
    dense_p, dense_g, dense_e = dr.zeros(mi.UInt32, total), dr.zeros(mi.Float64, total), dr.zeros(mi.Float64, total)
    dr.scatter(dense_valid, valid, position)
    dr.scatter(dense_p, q, position)
    dr.scatter(dense_g, g, position)
    dr.scatter(dense_e, end, position)
    dr.eval(dense_valid, dense_p, dense_g, dense_e)
    keep = dr.compress(dense_valid)
    out = (dr.gather(mi.UInt32, dense_p, keep), dr.gather(mi.Float64, dense_g, keep),
           dr.gather(mi.Float64, dense_e, keep))
    dr.eval(*out)
    return download(out[0]).astype(np.int64), download(out[1]), download(out[2])
