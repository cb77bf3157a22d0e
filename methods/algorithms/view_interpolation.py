"""View interpolation (Chen & Williams 1993): ordinary shadow maps at both
ends of the light; maps for in-between light positions morphed from them
with each texel's depth; a standard shadow test per position; the results
combined as a quadrature of the light's integral, each position shaded by
itself. ``quadrature = midpoint`` (default): K + 2 positions at the centres
of equal parts of the light, all morphed, equal weights, the point
sampling's rule, so that a fully lit pixel gets the same value as point
sampling with as many lights; ``trapezoid``: the two end maps themselves
and K morphed between them, end weights halved. (The report's "the
resulting shadow images are combined" leaves the weights open; equal
weights over positions that include both ends, what this method did,
over-weight the ends.) ``combine = visibility`` is the other reading of
"combined": the weighted visible fraction times the analytic shading of the
whole light. It is exact where nothing shadows, but forgets which part of
the light is seen, so its penumbrae are 1-5x worse in radiance (README).

In the light-aligned frame (``methods.shadow_maps``) a texel only moves
along its row: its column at light position s is ``x - (s - s_src) l / z``.
Each row is warped as a chain of spans between neighbouring texels of the
same surface (depth within ``connect`` of each other; 1/z interpolated), so
stretched surfaces leave no cracks. Target cells that no span of either end
map reaches are holes (report §4.1): what neither end sees. They are counted
per map and either left empty (lit) or filled with the farther of their
nearest row neighbours' depths."""

from __future__ import annotations

import numpy as np

from ..interface import Context, Method, Param
from ..registry import register
from ..segments import Segments, expand_ranges
from ..shading import Shading, shade_point_samples, shade_segments
from ..shadow_maps import BIAS, SELF_TEST, map_cell_bytes, MapFrame, fit_frame, receiver_texel, render_depth_map
from ..visibility import map_visibility


# Peak memory of warping one end map to an in-between position, per cell (the float64 depths and shifts,
# the candidate records of both warps and their ray-cast end maps). Measured (peak RSS, fig15, views = 2):
# 280 B per cell between 1024^2 and 2048^2 cells.
WARP_BYTES_PER_CELL = 300


def warp_map(frame: MapFrame, depth: np.ndarray, s_src: float, s: float, connect: float,
             ids: np.ndarray | None = None):
    """Forward-warp one end map to light position s: ``(depth, covered,
    warped_ids)``. ``warped_ids`` is None unless the end map's triangle
    ``ids`` are given (``self_test = id``); then each target cell carries the
    id of the record whose depth wins it."""
    r = frame.resolution
    dx = (frame.x_range[1] - frame.x_range[0]) / r
    z = depth.astype(np.float64)
    finite = np.isfinite(z)
    with np.errstate(invalid="ignore", divide="ignore"):
        shift = np.where(finite, -(s - s_src) * frame.length / z / dx, 0.0)
    col = np.arange(r)[None, :] + 0.5 + shift  # warped centre, in cell units
    rows = np.broadcast_to(np.arange(r)[:, None], (r, r))
    # candidate records (target cell, depth, id); the nearest per cell wins
    cells, depths, tris = [], [], []
    # spans between neighbouring texels of one surface (or of background)
    za, zb = z[:, :-1], z[:, 1:]
    both_bg = ~finite[:, :-1] & ~finite[:, 1:]
    with np.errstate(invalid="ignore"):
        same = finite[:, :-1] & finite[:, 1:] & (np.abs(za - zb) <= connect * np.minimum(za, zb))
    ca, cb = col[:, :-1], col[:, 1:]
    lo = np.ceil(np.minimum(ca, cb) - 0.5).astype(np.int64)
    hi = np.floor(np.maximum(ca, cb) - 0.5).astype(np.int64)
    lo, hi = np.maximum(lo, 0), np.minimum(hi, r - 1)
    linked = (same | both_bg) & (hi >= lo)
    n = np.where(linked, hi - lo + 1, 0).ravel()
    if n.sum():
        pair, j = expand_ranges(lo.ravel(), n)
        row = rows[:, :-1].ravel()[pair]
        a, b = ca.ravel()[pair], cb.ravel()[pair]
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(b != a, (j + 0.5 - a) / (b - a), 0.0)
            inv = (1 - w) / za.ravel()[pair] + w / zb.ravel()[pair]
            zz = np.where(both_bg.ravel()[pair], np.inf, 1.0 / inv)
        cells.append(row * r + j)
        depths.append(zz)
        if ids is not None:
            # A span joins texels of one surface, possibly of two triangles
            # (neighbours of one mesh): the cell takes the id of the endpoint
            # whose warped centre is closer to it (w < 1/2: a), so the
            # triangle boundary lands halfway between the two texels, as a
            # nearest-cell reading of the end map would put it. (The
            # nearer-depth endpoint would give the whole span to whichever
            # triangle is nearer the light; on the paper scenes it disagrees
            # with a map rendered at s in more cells.) Background spans: -1.
            tris.append(np.where(w < 0.5, ids[:, :-1].ravel()[pair], ids[:, 1:].ravel()[pair]))
    # every texel also lands in the cell of its own warped centre
    c = np.floor(col).astype(np.int64)
    ok = (c >= 0) & (c < r)
    cells.append((rows * r + np.clip(c, 0, r - 1))[ok])
    depths.append(z[ok])
    if ids is not None:
        tris.append(ids[ok])
    cell, cand_depth = np.concatenate(cells), np.concatenate(depths)
    out = np.full(r * r, np.inf)
    covered = np.zeros(r * r, dtype=bool)
    covered[cell] = True
    if ids is None:  # depth only: the nearest candidate per cell
        np.minimum.at(out, cell, cand_depth)
        return out.reshape(r, r), covered.reshape(r, r), None
    # with ids the winner's id must come along: sort the candidates by (cell,
    # depth) and keep each cell's first (the same depths as np.minimum.at)
    order = np.lexsort((cand_depth, cell))
    sorted_cell = cell[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = sorted_cell[1:] != sorted_cell[:-1]
    winner = order[first]
    out[cell[winner]] = cand_depth[winner]
    warped_ids = np.full(r * r, -1, dtype=np.int32)
    warped_ids[cell[winner]] = np.concatenate(tris)[winner]
    warped_ids = warped_ids.reshape(r, r)
    return out.reshape(r, r), covered.reshape(r, r), warped_ids


def fill_holes(depth: np.ndarray, covered: np.ndarray, ids: np.ndarray | None = None):
    """Each uncovered cell takes the farther of its nearest covered row
    neighbours' depths (background fill): ``(depth, ids)``; with triangle
    ``ids`` a filled cell takes the id of the neighbour whose depth it took
    (``ids`` stays None without them)."""
    r = depth.shape[1]
    idx = np.where(covered, np.arange(r)[None, :], -1)
    left = np.maximum.accumulate(idx, axis=1)
    right_rev = np.maximum.accumulate(np.where(covered[:, ::-1], np.arange(r)[None, :], -1), axis=1)[:, ::-1]
    right = np.where(right_rev >= 0, r - 1 - right_rev, -1)
    rows = np.arange(depth.shape[0])[:, None]
    dl = np.where(left >= 0, depth[rows, np.maximum(left, 0)], -np.inf)
    dr_ = np.where(right >= 0, depth[rows, np.maximum(right, 0)], -np.inf)
    fill = np.maximum(dl, dr_)
    fill = np.where(np.isfinite(fill) | (fill > 0), fill, np.inf)
    filled = np.where(covered, depth, fill)
    if ids is None:
        return filled, None
    il = np.where(left >= 0, ids[rows, np.maximum(left, 0)], -1)
    ir = np.where(right >= 0, ids[rows, np.maximum(right, 0)], -1)
    return filled, np.where(covered, ids, np.where(dl >= dr_, il, ir)).astype(np.int32)


QUADRATURES = ("midpoint", "trapezoid")
COMBINES = ("lights", "visibility")


def light_positions(n: int, quadrature: str) -> tuple[np.ndarray, np.ndarray]:
    """``n`` light positions and their weights (summing to 1) for the
    integral over the light. Equal weights on ``linspace(0, 1, n)`` (what
    this method used) over-weight the ends: 3.7% irradiance error in fully
    lit pixels of fig15 at n = 6. The midpoint rule is the point sampling's
    (the same nodes and weights, so the two agree wherever nothing shadows);
    the trapezoid rule keeps the two real end maps at the nodes, with about
    twice the midpoint rule's error for a smooth integrand."""
    if quadrature == "midpoint":
        return (np.arange(n) + 0.5) / n, np.full(n, 1.0 / n)
    positions = np.linspace(0.0, 1.0, n)
    weights = np.full(n, 1.0 / (n - 1))
    weights[[0, -1]] *= 0.5
    return positions, weights


@register
class ViewInterpolation(Method):
    name = "view_interpolation"
    quality_param = "views"
    title = "view interpolation"
    citation = "Chen & Williams 1993; report §4.1 (the hole problem), Fig. 21"
    params = (
        Param("resolution", 256, "build", "shadow-map cells per side", int, minimum=8, maximum=8192),
        Param("views", 8, "build", "in-between light positions K: K + 2 light positions in all", int, minimum=0,
              maximum=1024),
        Param("quadrature", "midpoint", "build", "light positions and weights: midpoint (K + 2 positions at the "
              "centres of equal parts of the light, all morphed from both end maps, equal weights: the point "
              "sampling's rule) | trapezoid (the two end maps and K morphed between them, end weights halved)",
              str, choices=QUADRATURES),
        Param("holes", "none", "build", "hole filling: none (a hole is lit) | nearest (farther row neighbour)",
              str, choices=("none", "nearest")),
        Param("connect", 0.05, "build", "neighbouring texels whose depths differ by less than this fraction "
              "are one surface when warping", float, minimum=0.0, maximum=10.0),
        Param("combine", "lights", "render", "how the positions' shadow tests become the image: lights (each "
              "position shaded as a point light with its weight, the quadrature of the light's integral) | "
              "visibility (the weighted visible fraction times the analytic shading of the whole unshadowed "
              "light, as PCF combines)", str, choices=COMBINES),
        BIAS,
        SELF_TEST,
    )
    build_stages = ("shadow map 0", "shadow map 1", "interpolated maps")
    render_stages = ("rendering", "shading")

    @classmethod
    def estimated_bytes(cls, scene, params: dict) -> int:
        """K + 2 maps kept and the warps of one position."""
        maps = params["views"] + 2
        return params["resolution"] ** 2 * (WARP_BYTES_PER_CELL + maps * map_cell_bytes(params["self_test"]))

    def build(self, ctx: Context) -> None:
        p = self.build_params
        with_ids = p["self_test"] == "id"
        bytes_per_cell = 8 if with_ids else 4  # float32 depth (+ int32 triangle id)
        self.frame = fit_frame(ctx.scene.light, ctx.gbuffer.position, p["resolution"])
        self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)
        ends = []
        for name, s in (("shadow map 0", 0.0), ("shadow map 1", 1.0)):
            with ctx.stage(name) as st:
                if with_ids:
                    end = render_depth_map(ctx.caster, self.frame, s, with_ids=True)
                else:
                    end = render_depth_map(ctx.caster, self.frame, s), None
                st.bytes = end[0].nbytes + (0 if end[1] is None else end[1].nbytes)
                st.detail = {"bytes_per_cell": bytes_per_cell}
                ends.append(end)
        (self.map0, ids0), (self.map1, ids1) = ends
        self.positions, self.weights = light_positions(p["views"] + 2, p["quadrature"])
        morphed = self.positions if p["quadrature"] == "midpoint" else self.positions[1:-1]
        with ctx.stage("interpolated maps") as st:
            maps, map_ids, holes = [], [], []
            for s in morphed:  # over in-between positions; each warp is vectorized
                d0, c0, i0 = warp_map(self.frame, self.map0, 0.0, s, p["connect"], ids0)
                d1, c1, i1 = warp_map(self.frame, self.map1, 1.0, s, p["connect"], ids1)
                from1 = d1 < d0  # the nearer of the two warps wins, its id with it
                depth, covered = np.where(from1, d1, d0), c0 | c1
                ids = np.where(from1, i1, i0).astype(np.int32) if with_ids else None
                holes.append(int((~covered).sum()))
                if p["holes"] == "nearest":
                    depth, ids = fill_holes(depth, covered, ids)
                maps.append(depth.astype(np.float32))
                map_ids.append(ids)
                ctx.count(texels=depth.size)  # one morphed map written (methods.work)
            if p["quadrature"] == "midpoint":
                self.maps, self.ids = maps, (map_ids if with_ids else None)
            else:
                self.maps = [self.map0, *maps, self.map1]
                self.ids = [ids0, *map_ids, ids1] if with_ids else None
            st.bytes = sum(m.nbytes for m in maps) + (sum(i.nbytes for i in map_ids) if with_ids else 0)
            st.detail = {"hole_texels": holes, "bytes_per_cell": bytes_per_cell}
        self.info["hole_texels"] = holes
        self.info["hole_filling"] = p["holes"]

    def render(self, ctx: Context, combine: str, bias: float) -> Shading:
        gb = ctx.gbuffer
        with ctx.stage(self.render_stage) as stage:
            # out of the maps: shadow rays to those positions (counted)
            lit, fallback = map_visibility(ctx, self.frame, self.maps, self.positions, bias, self.ids)
            self.info["fallback_points"] = fallback
            stage.bytes = lit.nbytes
        with ctx.stage("shading"):  # the shared shading apart: "rendering" is the depth tests alone
            if combine == "visibility":
                fraction = lit.astype(np.float64) @ self.weights
                return shade_segments(ctx.scene, gb, Segments.full(gb.count)).scale(fraction)
            return shade_point_samples(ctx.scene, gb, self.positions, self.weights, lit)
