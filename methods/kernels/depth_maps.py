"""Kernel: light-aligned depth maps (``methods.shadow_maps``) and every
lookup into them: the maps' first-hit casts, the depth test of point shadow
maps and view interpolation, PCF's filter and PCSS's blocker search and
filter.

The frame's formulas, per lane in float64 (``q = p - E(s)``):

    depth = q.w,  col = ((q.u / depth) - x0) / (x1 - x0) R,  row likewise with e
    bias  = cells (dz_u + dz_e) + world,  dz_a = min(|n.a| |q| / |n.q|, 20) (c_a depth) (depth / |q|)
            (per_direction; slope: cells texel(depth) (1 + min(tan theta, 20)) + world)
    lit   = compared <= stored + bias

(``shadow_maps.DepthBias`` derives the per-direction rule.)

``compared`` is the point's depth, or with the receiver-plane comparison
(Isidoro 2006) the depth of its tangent plane where the ray through the tap
cell's centre meets it, capped at ``MAX_TAN`` times the tap's lateral
distance (a tap with no offset compares the point's own depth). A tap
outside the map, or a cell of the point's own triangle (``self_test =
id``), reads ``inf``: lit.

Lane layouts:

- ``render_depth_maps``: one lane a cell of one map, ``lane = k R^2 + cell``
  over N maps, in blocks of ``LANES``; the cell's direction is formed in
  float64 and rounded to Mitsuba's float32 ray (``RayCaster.first_hit_dr``,
  ``scene.ray_intersect_preliminary`` inside the kernel), the planar depth
  ``t (d.w)`` in float64 and stored in float32, as the numpy code did.
- ``map_visibility``: one lane a point, a symbolic loop over the N maps
  (held in one float32 array) scattering each test into a point-major
  ``[P x N]`` mask, in blocks of ``LANES / N`` points (measured 1.2-1.4x
  faster than lanes = points x maps, which gathers the point every lane).
- ``filter_fraction`` (PCF) and ``pcss_fraction``: one lane a point, a
  symbolic loop (``dr.while_loop``) over the taps keeps the sums in
  registers; PCSS runs its search loop and its filter loop in one kernel,
  each lane leaving the loop as soon as it has nothing to search or filter.

Work counts (``methods.work``): ``texels`` R^2 a map written, the caster's
rays, and ``texel_reads``: every map cell a lane reads (a lookup, a filter
or blocker-search tap that lands in the map), counted in the kernel.

Every scene-dependent number enters as an opaque value, so one compiled
kernel serves every frame, scene and image size."""

from __future__ import annotations

import numpy as np

from ..shadow_maps import MAX_BIAS_SLOPE, MAX_TAN, MIN_DEPTH, DepthBias, MapFrame
from ..work import count
from . import LANES, backend, block_samples, download, opaque, opaque3, upload


def _dot(a, b):
    return a.x * b.x + a.y * b.y + a.z * b.z


class Frame:
    """A ``MapFrame``'s numbers as opaque Dr.Jit values."""

    def __init__(self, frame: MapFrame):
        r = frame.resolution
        x_span = frame.x_range[1] - frame.x_range[0]
        y_span = frame.y_range[1] - frame.y_range[0]
        self.resolution = r
        self.end0, self.u, self.e, self.w = (opaque3(v) for v in (frame.end0, frame.u, frame.e, frame.w))
        self.length = opaque(frame.length)
        self.x0, self.x_span = opaque(frame.x_range[0]), opaque(x_span)
        self.y0, self.y_span = opaque(frame.y_range[0]), opaque(y_span)
        self.res, self.res_u = opaque(float(r)), opaque(r, "u32")
        self.last = opaque(float(r - 1))
        self.min_depth = opaque(MIN_DEPTH * frame.length)
        self.dx = opaque(x_span / r)  # a column's tangent width: column_size(d) = dx d
        self.dy = opaque(y_span / r)  # a row's
        self.texel = opaque(max(x_span / r, y_span / r))  # texel_size(d) = texel d

    def light_position(self, s):
        return self.end0 + (s * self.length) * self.u

    def project(self, p, s):
        """``(col, row, depth)`` of points p seen from E(s) (``MapFrame.project``)."""
        q = p - self.light_position(s)
        depth = _dot(q, self.w)
        x = _dot(q, self.u) / depth
        y = _dot(q, self.e) / depth
        return (x - self.x0) / self.x_span * self.res, (y - self.y0) / self.y_span * self.res, depth

    def in_range(self, col, row, depth):
        return (depth > self.min_depth) & (col >= 0.0) & (col < self.res) & (row >= 0.0) & (row < self.res)

    def depth_bias(self, p, n, s, depth, bias: "KernelBias"):
        """The depth bias of points p (normals n, planar depth ``depth``)
        seen from E(s) (``shadow_maps.DepthBias``, which derives it): the
        rule is chosen in Python (one kernel a rule), its numbers are
        opaque."""
        _, dr = backend()
        q = p - self.light_position(s)
        q_len = dr.sqrt(_dot(q, q))
        n_q = dr.abs(_dot(n, q))
        if bias.rule == "slope":
            cos_t = n_q / q_len
            tan_t = dr.sqrt(dr.maximum(0.0, 1.0 - cos_t * cos_t)) / dr.maximum(cos_t, 1e-12)
            return bias.cells * (self.texel * depth) * (1.0 + dr.minimum(tan_t, 20.0)) + bias.world
        # the slopes |n.a| |q| / |n.q|, capped (a plane through the eye: n.q = 0, the cap)
        guard = dr.maximum(n_q, 1e-300)
        slope_u = dr.minimum(dr.abs(_dot(n, self.u)) * q_len / guard, MAX_BIAS_SLOPE)
        slope_e = dr.minimum(dr.abs(_dot(n, self.e)) * q_len / guard, MAX_BIAS_SLOPE)
        along = depth * depth / dr.maximum(q_len, 1e-300)  # d (d / |q|)
        return bias.cells * along * (self.dx * slope_u + self.dy * slope_e) + bias.world

    def receiver_plane_depth(self, p, n, s, depth, tap_c, tap_r):
        """Depth, seen from E(s), of the point's tangent plane on the ray
        through map position (tap_c, tap_r), clamped to ``depth +- MAX_TAN *
        lateral`` (grazed planes and planes behind the light: ``depth``)."""
        _, dr = backend()
        x = self.x0 + tap_c / self.res * self.x_span
        y = self.y0 + tap_r / self.res * self.y_span
        d = x * self.u + y * self.e + self.w  # depth component 1
        q = p - self.light_position(s)
        plane = _dot(q, n) / _dot(d, n)
        xp = _dot(q, self.u) / depth
        yp = _dot(q, self.e) / depth
        cap = MAX_TAN * (depth * dr.sqrt(dr.square(x - xp) + dr.square(y - yp)))
        plane = dr.select(dr.isfinite(plane) & (plane > 0.0), plane, depth)
        return dr.minimum(dr.maximum(plane, depth - cap), depth + cap)

    def cell(self, col, row, valid):
        """Flat index ``row R + col`` of the cell holding (col, row), clipped to the map."""
        mi, dr = backend()
        c = mi.UInt32(dr.clip(dr.floor(dr.select(valid, col, 0.0)), 0.0, self.last))
        r = mi.UInt32(dr.clip(dr.floor(dr.select(valid, row, 0.0)), 0.0, self.last))
        return r * self.res_u + c


class KernelBias:
    """A ``shadow_maps.DepthBias`` (or a number: the slope rule) for the
    kernels: the rule a Python string, the factor and constant opaque."""

    def __init__(self, bias):
        b = DepthBias.coerce(bias)
        self.rule = b.rule
        self.cells, self.world = opaque(b.cells), opaque(b.world)


class Maps:
    """Depth maps on the device: ``depth`` float32 ``[N R^2]`` (map-major),
    ``ids`` the triangle per cell as ``UInt32`` (``-1`` wraps) or None."""

    def __init__(self, depth: np.ndarray, ids: np.ndarray | None = None):
        mi, dr = backend()
        depth = np.asarray(depth)
        self.resolution = depth.shape[-1]
        self.cells = self.resolution * self.resolution
        self.depth = upload(depth, "f32")
        self.ids = None if ids is None else upload(np.asarray(ids, np.int32).reshape(-1).view(np.uint32), "u32")
        dr.eval(self.depth, self.ids)

    def lookup(self, index, valid, own):
        """Stored depth (float64) of flat cell ``index`` where ``valid``, else
        ``inf``; a cell of the point's ``own`` triangle reads ``inf``."""
        mi, dr = backend()
        stored = dr.select(valid, mi.Float64(dr.gather(mi.Float32, self.depth, index, valid)), dr.inf)
        if self.ids is not None:
            stored = dr.select(valid & (dr.gather(mi.UInt32, self.ids, index, valid) == own), dr.inf, stored)
        return stored


def tap_test(fr: Frame, maps: Maps, base, p, n, s, col, row, depth, inside, margin, off_c, off_r, own,
             receiver_plane: bool):
    """One tap of the depth test, ``(off_c, off_r)`` cells from the point
    (``shadow_maps.depth_test``) in the map starting at flat cell ``base``:
    ``(lit, read, stored)``, ``read`` whether a cell was read."""
    _, dr = backend()
    tap_c, tap_r = col + off_c, row + off_r
    read = inside & (tap_c >= 0.0) & (tap_c < fr.res) & (tap_r >= 0.0) & (tap_r < fr.res)
    index = fr.cell(tap_c, tap_r, read)
    stored = maps.lookup(index if base is None else base + index, read, own)
    compared = depth
    # a tap with no offset compares the point's own depth (python numbers: the same for every lane)
    lane_moved = [o != 0.0 for o in (off_c, off_r) if not isinstance(o, (int, float))]
    if any(isinstance(o, (int, float)) and o != 0.0 for o in (off_c, off_r)):
        use = read
    elif lane_moved:
        use = read & (lane_moved[0] | lane_moved[1] if len(lane_moved) == 2 else lane_moved[0])
    else:
        use = None
    if receiver_plane and use is not None:  # at the tap cell's centre, where its stored depth was sampled
        centre_c = dr.floor(dr.select(read, tap_c, 0.0)) + 0.5
        centre_r = dr.floor(dr.select(read, tap_r, 0.0)) + 0.5
        plane = fr.receiver_plane_depth(p, n, s, dr.select(inside, depth, 1.0), centre_c, centre_r)
        compared = dr.select(use, plane, depth)
    return compared <= stored + margin, read, stored


def _points(position, normal, own, with_ids: bool):
    mi, dr = backend()
    x, nrm = upload(position, "v3"), upload(normal, "v3")
    own_dr = upload(np.asarray(own, np.int64).astype(np.int32).view(np.uint32), "u32") if with_ids else None
    dr.eval(x, nrm, own_dr)
    return x, nrm, own_dr


def _gather_point(x, nrm, own_dr, p):
    mi, dr = backend()
    return (dr.gather(mi.Vector3d, x, p), dr.gather(mi.Vector3d, nrm, p),
            None if own_dr is None else dr.gather(mi.UInt32, own_dr, p))


def _block_points(fr, x, nrm, own_dr, p0: int, lanes: int, s_dr, bias_dr):
    """A block's points ``p0 .. p0 + lanes - 1`` in one map: their indices, position, normal and own
    triangle, their cell ``(col, row)`` and depth, whether they lie in the map, and their depth bias
    (``bias_dr``, a ``KernelBias``): what the PCF and PCSS kernels both start from."""
    mi, dr = backend()
    p = dr.arange(mi.UInt32, lanes) + opaque(p0, "u32")
    xp, np_, own_p = _gather_point(x, nrm, own_dr, p)
    col, row, depth = fr.project(xp, s_dr)
    ins = fr.in_range(col, row, depth)
    return p, xp, np_, own_p, col, row, depth, ins, fr.depth_bias(xp, np_, s_dr, depth, bias_dr)


def frame_points(points: np.ndarray):
    """``points`` on the device once, for ``frame_sums`` and ``frame_extents`` (None for no points)."""
    _, dr = backend()
    if len(points) == 0:
        return None
    x = upload(points, "v3")
    dr.eval(x)
    return x


def frame_sums(x, centre: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """``shadow_maps.fit_frame``'s preferred side: the sum over the points
    ``x`` (``frame_points``) of the unit vectors from the light's line (its
    ``centre`` and unit ``axis``) to each point, perpendicular to the line
    (0 for a point on the line), one lane a point, three reductions."""
    _, dr = backend()
    if x is None:
        return np.zeros(3)
    c, u = opaque3(centre), opaque3(axis)
    rel = x - c
    perp = rel - _dot(rel, u) * u
    unit = perp / dr.maximum(dr.sqrt(_dot(perp, perp)), 1e-300)
    dr.eval(unit)
    return np.array([float(dr.sum(unit[k])[0]) for k in range(3)])


def frame_extents(x, ends, u: np.ndarray, e: np.ndarray, w: np.ndarray, min_depth: float, max_tan: float):
    """``shadow_maps.fit_frame``'s view of the points ``x``
    (``frame_points``) from each of ``ends`` (the frame's axes ``u``,
    ``e``, ``w``), one lane a point, every end in one kernel: per end
    ``(kept, x_min, x_max, y_min, y_max, depth_max)``, the tangents ``x =
    q.u / q.w`` and ``y = q.e / q.w`` (``q = p - end``) of the points ahead
    (depth ``q.w > min_depth``) within ``max_tan``, their count, and the
    largest depth of all the points. Min and max are exact in any order."""
    mi, dr = backend()
    if x is None:
        return [(0, np.inf, -np.inf, np.inf, -np.inf, -np.inf) for _ in ends]
    uu, ee, ww = opaque3(u), opaque3(e), opaque3(w)
    limit, inf = opaque(max_tan), opaque(np.inf)
    per_end = []
    for end in ends:
        q = x - opaque3(end)
        depth = _dot(q, ww)
        ahead = depth > opaque(min_depth)
        tx = _dot(q, uu) / depth
        ty = _dot(q, ee) / depth
        keep = ahead & (dr.abs(tx) <= limit) & (dr.abs(ty) <= limit)
        per_end.append((dr.select(keep, mi.UInt32(1), mi.UInt32(0)), dr.select(keep, tx, inf),
                        dr.select(keep, tx, -inf), dr.select(keep, ty, inf), dr.select(keep, ty, -inf), depth))
    dr.eval(per_end)  # one kernel for every end, then a reduction a value
    out = []
    for kept, lo_x, hi_x, lo_y, hi_y, depth in per_end:
        out.append((int(dr.sum(kept)[0]), float(dr.min(lo_x)[0]), float(dr.max(hi_x)[0]), float(dr.min(lo_y)[0]),
                    float(dr.max(hi_y)[0]), float(dr.max(depth)[0])))
    return out


def _count_true(mask) -> int:
    mi, dr = backend()
    return int(dr.sum(dr.select(mask, mi.UInt32(1), mi.UInt32(0)))[0]) if dr.width(mask) else 0


def depth_bias(frame: MapFrame, position: np.ndarray, normal: np.ndarray, s: float, depth: np.ndarray,
               bias) -> np.ndarray:
    """``Frame.depth_bias`` for numpy callers (``shadow_maps.depth_bias``):
    ``bias`` a ``DepthBias`` or a number (the slope rule)."""
    _, dr = backend()
    if len(position) == 0:
        return np.zeros(0)
    out = Frame(frame).depth_bias(upload(position, "v3"), upload(normal, "v3"), opaque(s),
                                  upload(np.asarray(depth, np.float64)), KernelBias(bias))
    dr.eval(out)
    return download(out)


def larger_end_bias(frame: MapFrame, position: np.ndarray, normal: np.ndarray, depth: np.ndarray,
                    bias) -> np.ndarray:
    """The larger of ``Frame.depth_bias`` seen from E(0) and from E(1), per
    point, in one kernel: the points go up once (the polygonal shadow map's
    margin, which two ``depth_bias`` calls and a numpy maximum gave before,
    bit for bit the same)."""
    _, dr = backend()
    if len(position) == 0:
        return np.zeros(0)
    fr, kb = Frame(frame), KernelBias(bias)
    x, nrm, d = upload(position, "v3"), upload(normal, "v3"), upload(np.asarray(depth, np.float64))
    out = dr.maximum(fr.depth_bias(x, nrm, opaque(0.0), d, kb), fr.depth_bias(x, nrm, opaque(1.0), d, kb))
    dr.eval(out)
    return download(out)


def slope_scaled_bias(frame: MapFrame, position: np.ndarray, normal: np.ndarray, s: float, depth: np.ndarray,
                      bias: float) -> np.ndarray:
    """The slope rule with ``bias`` cells and no constant (``shadow_maps.slope_scaled_bias``)."""
    return depth_bias(frame, position, normal, s, depth, DepthBias("slope", float(bias), 0.0))


def render_depth_maps(caster, frame: MapFrame, s: np.ndarray, with_ids: bool = False):
    """Planar depth of the first hit per cell from each E(s_k): ``[N, R, R]``
    float32 (``inf`` where nothing is hit), and with ``with_ids`` the hit
    triangle per cell, int32 (``-1``). Counts R^2 texels a map; the caster
    counts the rays."""
    mi, dr = backend()
    s = np.atleast_1d(np.asarray(s, dtype=np.float64))
    r = frame.resolution
    cells = r * r
    total = len(s) * cells
    count(texels=total)
    depth = np.empty(total, dtype=np.float32)
    ids = np.empty(total, dtype=np.int32) if with_ids else None
    fr = Frame(frame)
    s_dr = upload(s)
    dr.eval(s_dr)
    cells_u = opaque(cells, "u32")
    for g0 in range(0, total, LANES):
        lanes = min(LANES, total - g0)
        g = dr.arange(mi.UInt32, lanes) + opaque(g0, "u32")
        k = g // cells_u
        cell = g - k * cells_u
        rows = cell // fr.res_u
        cols = mi.Float64(cell - rows * fr.res_u)
        xx = fr.x0 + (cols + 0.5) / fr.res * fr.x_span
        yy = fr.y0 + (mi.Float64(rows) + 0.5) / fr.res * fr.y_span
        d = xx * fr.u + yy * fr.e + fr.w
        d = d / dr.sqrt(_dot(d, d))
        t, prim, hit = caster.first_hit_dr(fr.light_position(dr.gather(mi.Float64, s_dr, k)), d)
        z = mi.Float32(dr.select(hit, mi.Float64(t) * _dot(d, fr.w), dr.inf))
        if with_ids:
            tri = dr.select(hit, mi.Int32(prim), -1)
            dr.eval(z, tri)
            ids[g0:g0 + lanes] = download(tri)
        else:
            dr.eval(z)
        depth[g0:g0 + lanes] = download(z)
    depth = depth.reshape(len(s), r, r)
    return (depth, ids.reshape(len(s), r, r)) if with_ids else depth


def map_visibility(frame: MapFrame, maps: np.ndarray, positions: np.ndarray, position: np.ndarray,
                   normal: np.ndarray, bias, ids: np.ndarray | None = None, own: np.ndarray | None = None):
    """The ordinary depth test of every point against each map (``maps[k]``
    seen from E(positions[k])): ``(lit [P, N], inside [P, N])``. Counts one
    texel read a lane in range."""
    mi, dr = backend()
    positions = np.asarray(positions, dtype=np.float64)
    points, n_maps = len(position), len(positions)
    lit = np.zeros((points, n_maps), dtype=bool)
    inside = np.zeros((points, n_maps), dtype=bool)
    if points == 0 or n_maps == 0:
        return lit, inside
    fr, dev = Frame(frame), Maps(np.asarray(maps), ids)
    x, nrm, own_dr = _points(position, normal, own, ids is not None)
    s_dr = upload(positions)
    dr.eval(s_dr)
    bias_dr, cells_u = KernelBias(bias), opaque(dev.cells, "u32")
    n_u = opaque(n_maps, "u32")
    block = block_samples(n_maps, points, LANES)  # points a block: block x N lanes of output
    for p0 in range(0, points, block):
        lanes = min(block, points - p0)
        local = dr.arange(mi.UInt32, lanes)
        xp, np_, own_p = _gather_point(x, nrm, own_dr, local + opaque(p0, "u32"))
        out_row = local * n_u
        ok_all, ins_all = dr.zeros(mi.Bool, lanes * n_maps), dr.zeros(mi.Bool, lanes * n_maps)

        def body(k):
            s = dr.gather(mi.Float64, s_dr, k)
            col, row, depth = fr.project(xp, s)
            ins = fr.in_range(col, row, depth)
            margin = fr.depth_bias(xp, np_, s, depth, bias_dr)
            ok, _, _ = tap_test(fr, dev, k * cells_u, xp, np_, s, col, row, depth, ins, margin, 0.0, 0.0, own_p,
                                False)
            dr.scatter(ok_all, ok, out_row + k)
            dr.scatter(ins_all, ins, out_row + k)
            return (k + 1,)

        dr.while_loop((mi.UInt32(0),), lambda k: k < n_u, body)
        dr.eval(ok_all, ins_all)
        lit[p0:p0 + lanes] = download(ok_all).reshape(lanes, n_maps)
        inside[p0:p0 + lanes] = download(ins_all).reshape(lanes, n_maps)
    reads = int(inside.sum(dtype=np.int64))
    count(texel_reads=reads)
    return lit, inside


def filter_fraction(frame: MapFrame, depth_map: np.ndarray, position: np.ndarray, normal: np.ndarray, s: float,
                    bias, tap_c: np.ndarray, tap_r: np.ndarray, light_length: float | None = None,
                    ids: np.ndarray | None = None, own: np.ndarray | None = None, receiver_plane: bool = False,
                    lanes_per_block: int | None = None):
    """PCF over K taps of one map from E(s), one lane a point:
    ``(passed [P] int, inside [P] bool, scale [P])``, ``passed`` the taps
    whose depth test passes. Tap k sits ``(tap_c[k] * scale, tap_r[k])``
    cells from the point: ``scale = 1`` (cells), or with ``light_length``
    (a world length along the light's axis, PCF's light kernel) ``scale =
    light_length / column_size(depth)``, 0 where that is not finite."""
    mi, dr = backend()
    points, taps = len(position), len(tap_c)
    lanes_per_block = lanes_per_block or LANES
    passed, inside, scale = np.zeros(points, np.int64), np.zeros(points, bool), np.ones(points)
    if points == 0:
        return passed, inside, scale
    fr, dev = Frame(frame), Maps(depth_map, ids)
    x, nrm, own_dr = _points(position, normal, own, ids is not None)
    tc, tr = upload(np.asarray(tap_c, np.float64)), upload(np.asarray(tap_r, np.float64))
    dr.eval(tc, tr)
    s_dr, bias_dr, n_taps = opaque(s), KernelBias(bias), opaque(taps, "u32")
    length_dr = None if light_length is None else opaque(light_length)
    reads = 0
    for p0 in range(0, points, lanes_per_block):
        lanes = min(lanes_per_block, points - p0)
        p, xp, np_, own_p, col, row, depth, ins, margin = _block_points(fr, x, nrm, own_dr, p0, lanes, s_dr,
                                                                         bias_dr)
        if length_dr is None:
            sc = dr.full(mi.Float64, 1.0, lanes)
        else:
            sc = length_dr / (fr.dx * dr.maximum(depth, 1e-300))
            sc = dr.select(dr.isfinite(sc), sc, 0.0)

        def body(k, ok, read_count):
            lit, read, _ = tap_test(fr, dev, None, xp, np_, s_dr, col, row, depth, ins, margin,
                                    dr.gather(mi.Float64, tc, k) * sc, dr.gather(mi.Float64, tr, k), own_p,
                                    receiver_plane)
            one, zero = mi.UInt32(1), mi.UInt32(0)
            return k + 1, ok + dr.select(lit, one, zero), read_count + dr.select(read, one, zero)

        state = (mi.UInt32(0), dr.zeros(mi.UInt32, lanes), dr.zeros(mi.UInt32, lanes))
        _, ok, read_count = dr.while_loop(state, lambda k, *_: k < n_taps, body)
        dr.eval(ok, read_count, ins, sc)
        passed[p0:p0 + lanes], inside[p0:p0 + lanes] = download(ok), download(ins)
        scale[p0:p0 + lanes] = download(sc)
        reads += int(download(read_count).sum(dtype=np.int64))
    count(texel_reads=reads)
    return passed, inside, scale


def depth_test(frame: MapFrame, depth_map: np.ndarray, position: np.ndarray, normal: np.ndarray, s: float,
               bias, offset=(0.0, 0.0), ids: np.ndarray | None = None, own: np.ndarray | None = None,
               receiver_plane: bool = False):
    """One tap per point, ``offset`` (scalars or per point) cells away:
    ``(lit [P], inside [P])`` (``shadow_maps.depth_test``)."""
    mi, dr = backend()
    points = len(position)
    if points == 0:
        return np.zeros(0, bool), np.zeros(0, bool)
    fr, dev = Frame(frame), Maps(depth_map, ids)
    x, nrm, own_dr = _points(position, normal, own, ids is not None)
    oc = upload(np.broadcast_to(np.asarray(offset[0], np.float64), (points,)))
    orow = upload(np.broadcast_to(np.asarray(offset[1], np.float64), (points,)))
    s_dr = opaque(float(s))
    col, row, depth = fr.project(x, s_dr)
    ins = fr.in_range(col, row, depth)
    margin = fr.depth_bias(x, nrm, s_dr, depth, KernelBias(bias))
    lit, read, _ = tap_test(fr, dev, None, x, nrm, s_dr, col, row, depth, ins, margin, oc, orow, own_dr,
                            receiver_plane)
    dr.eval(lit, read, ins)
    count(texel_reads=_count_true(read))
    return download(lit), download(ins)


def pcss_fraction(frame: MapFrame, depth_map: np.ndarray, row_nearest: np.ndarray, position: np.ndarray,
                  normal: np.ndarray, bias, search_t: np.ndarray, filter_t: np.ndarray,
                  ids: np.ndarray | None = None, own: np.ndarray | None = None, receiver_plane: bool = True,
                  lanes_per_block: int | None = None) -> dict:
    """PCSS from the map of the light's centre (``methods.algorithms.pcss``),
    one lane a point: the blocker search over ``search_t`` (stratified
    positions in [0, 1) across the search interval), the penumbra width,
    the filter over ``filter_t``. Returns numpy arrays per point:
    ``fraction`` (1 where nothing was searched or found; to be replaced
    where not ``inside``), ``inside``, ``search`` (the point was searched),
    ``found`` (blockers found) and ``width_cells`` (the filter's width)."""
    mi, dr = backend()
    points = len(position)
    lanes_per_block = lanes_per_block or LANES
    out = {"fraction": np.ones(points), "inside": np.zeros(points, bool), "search": np.zeros(points, bool),
           "found": np.zeros(points, bool), "width_cells": np.zeros(points)}
    if points == 0:
        return out
    res = frame.resolution
    fr, dev = Frame(frame), Maps(depth_map, ids)
    x, nrm, own_dr = _points(position, normal, own, ids is not None)
    near_dr = upload(row_nearest, "f32")
    ts, tf = upload(np.asarray(search_t, np.float64)), upload(np.asarray(filter_t, np.float64))
    dr.eval(near_dr, ts, tf)
    s_dr, bias_dr = opaque(0.5), KernelBias(bias)
    n_search, n_filter = opaque(len(search_t), "u32"), opaque(len(filter_t), "u32")
    n_filter_f = opaque(float(len(filter_t)))
    half_length = opaque(0.5 * frame.length)
    cells_per_tangent = opaque(res / (frame.x_range[1] - frame.x_range[0]))
    reads = 0
    for p0 in range(0, points, lanes_per_block):
        lanes = min(lanes_per_block, points - p0)
        p, xp, np_, own_p, col, row, depth, ins, margin = _block_points(fr, x, nrm, own_dr, p0, lanes, s_dr,
                                                                         bias_dr)
        row_index = mi.UInt32(dr.clip(dr.floor(dr.select(ins, row, 0.0)), 0.0, fr.last))
        near = mi.Float64(dr.gather(mi.Float32, near_dr, row_index))
        # a blocker must be nearer than the point by the bias; where the row holds none, nothing to search
        search = ins & (near < depth - margin)
        half = half_length * (1.0 / near - 1.0 / depth) * cells_per_tangent
        lo = dr.maximum(col - half, 0.0)
        hi = dr.minimum(col + half, fr.res)
        one, zero = mi.UInt32(1), mi.UInt32(0)

        def search_body(k, depth_sum, blockers, read_count):
            offset = lo + dr.gather(mi.Float64, ts, k) * (hi - lo) - col
            lit, read, stored = tap_test(fr, dev, None, xp, np_, s_dr, col, row, depth, ins, margin, offset, 0.0,
                                         own_p, receiver_plane)
            return (k + 1, depth_sum + dr.select(lit, 0.0, stored), blockers + dr.select(lit, zero, one),
                    read_count + dr.select(read, one, zero))

        state = (mi.UInt32(0), dr.zeros(mi.Float64, lanes), dr.zeros(mi.UInt32, lanes), dr.zeros(mi.UInt32, lanes))
        _, depth_sum, blockers, read_count = dr.while_loop(state, lambda k, *_: search & (k < n_search), search_body)
        found = search & (blockers > 0)
        blocker_depth = depth_sum / mi.Float64(dr.maximum(blockers, 1))
        # penumbra width along the light's axis at the receiver, then in map cells at x
        width_cells = dr.select(found, fr.length * (depth - blocker_depth) / blocker_depth / (fr.dx * depth), 0.0)

        def filter_body(k, passed, read_count):
            offset = (dr.gather(mi.Float64, tf, k) - 0.5) * width_cells
            lit, read, _ = tap_test(fr, dev, None, xp, np_, s_dr, col, row, depth, ins, margin, offset, 0.0,
                                    own_p, receiver_plane)
            return k + 1, passed + dr.select(lit, one, zero), read_count + dr.select(read, one, zero)

        _, passed, read_count = dr.while_loop((mi.UInt32(0), dr.zeros(mi.UInt32, lanes), read_count),
                                              lambda k, *_: found & (k < n_filter), filter_body)
        fraction = dr.select(found, mi.Float64(passed) / n_filter_f, 1.0)
        dr.eval(fraction, ins, search, found, width_cells, read_count)
        sl = slice(p0, p0 + lanes)
        out["fraction"][sl], out["inside"][sl] = download(fraction), download(ins)
        out["search"][sl], out["found"][sl] = download(search), download(found)
        out["width_cells"][sl] = download(width_cells)
        reads += int(download(read_count).sum(dtype=np.int64))
    count(texel_reads=reads)
    return out
