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
nearest row neighbours' depths.

The morph (every position's warps of both end maps, the nearer warp per
cell, the hole filling) is the Dr.Jit kernel
``methods.kernels.view_interpolation``, all positions in one set of
kernels; ``warp_map`` and ``fill_holes`` are that kernel on one map. The
render's depth tests are ``methods.visibility.map_visibility``'s."""

from __future__ import annotations

import numpy as np

from ..interface import Context, Method, Param
from ..kernels import download, upload
from ..kernels import view_interpolation as vi_kernels
from ..registry import register
from ..segments import Segments
from ..shading import Shading, shade_point_samples, shade_segments
from ..shadow_maps import BIAS_PARAMS, DepthBias, SELF_TEST, map_cell_bytes, MapFrame, fit_frame, receiver_texel, render_depth_map
from ..visibility import map_visibility


# Peak memory of warping one end map to an in-between position, per cell (the float64 depths and shifts,
# the candidate records of both warps and their ray-cast end maps). Measured (peak RSS, fig15, views = 2):
# 280 B per cell between 1024^2 and 2048^2 cells.
WARP_BYTES_PER_CELL = 300


def warp_map(frame: MapFrame, depth: np.ndarray, s_src: float, s: float, connect: float,
             ids: np.ndarray | None = None):
    """Forward-warp one end map to light position s: ``(depth, covered,
    warped_ids)``, ``[r, r]`` float64, bool and int32 (the kernel
    ``methods.kernels.view_interpolation.warp`` for one map and one
    position). ``warped_ids`` is None unless the end map's triangle ``ids``
    are given (``self_test = id``); then each target cell carries the id of
    the record whose depth wins it. A span joins texels of one surface,
    possibly of two triangles (neighbours of one mesh): the cell takes the
    id of the endpoint whose warped centre is closer to it, so the triangle
    boundary lands halfway between the two texels, as a nearest-cell
    reading of the end map would put it. (The nearer-depth endpoint would
    give the whole span to whichever triangle is nearer the light; on the
    paper scenes it disagrees with a map rendered at s in more cells.)
    Background spans: -1."""
    r = frame.resolution
    dx = (frame.x_range[1] - frame.x_range[0]) / r
    out, covered, out_ids = vi_kernels.warp(np.asarray(depth)[None], np.array([float(s_src)]), np.array([float(s)]),
                                            frame.length, dx, connect, None if ids is None else np.asarray(ids)[None])
    return (download(out).reshape(r, r), download(covered).reshape(r, r),
            None if out_ids is None else download(out_ids).reshape(r, r).astype(np.int32))


def fill_holes(depth: np.ndarray, covered: np.ndarray, ids: np.ndarray | None = None):
    """Each uncovered cell takes the farther of its nearest covered row
    neighbours' depths (background fill): ``(depth, ids)``; with triangle
    ``ids`` a filled cell takes the id of the neighbour whose depth it took
    (``ids`` stays None without them). The kernel
    ``methods.kernels.view_interpolation.fill`` on one map."""
    rows, r = depth.shape
    filled, filled_ids = vi_kernels.fill(upload(depth), upload(covered, "bool"),
                                         None if ids is None else vi_kernels.upload_ids(ids), rows, r)
    return (download(filled).reshape(rows, r),
            None if filled_ids is None else download(filled_ids).reshape(rows, r).astype(np.int32))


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
        *BIAS_PARAMS,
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
        ends = []
        for name, s in (("shadow map 0", 0.0), ("shadow map 1", 1.0)):
            with ctx.stage(name) as st:
                if s == 0.0:  # the frame fitted to the points is part of the first map's work (timed)
                    self.frame = fit_frame(ctx.scene.light, ctx.gbuffer.position, p["resolution"])
                if with_ids:
                    end = render_depth_map(ctx.caster, self.frame, s, with_ids=True)
                else:
                    end = render_depth_map(ctx.caster, self.frame, s), None
                st.bytes = end[0].nbytes + (0 if end[1] is None else end[1].nbytes)
                st.detail = {"bytes_per_cell": bytes_per_cell}
                ends.append(end)
        (self.map0, ids0), (self.map1, ids1) = ends
        self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)  # a diagnostic: not timed
        self.positions, self.weights = light_positions(p["views"] + 2, p["quadrature"])
        morphed = self.positions if p["quadrature"] == "midpoint" else self.positions[1:-1]
        with ctx.stage("interpolated maps") as st:
            # every in-between position at once (the kernel's lanes: position x end map x texel)
            dx = (self.frame.x_range[1] - self.frame.x_range[0]) / self.frame.resolution
            maps, map_ids, holes = vi_kernels.morph(self.map0, self.map1, ids0, ids1, morphed, self.frame.length,
                                                    dx, p["connect"], p["holes"])
            ctx.count(texels=len(maps) * self.frame.resolution ** 2)  # the morphed maps written (methods.work)
            if p["quadrature"] == "midpoint":
                self.maps, self.ids = maps, (map_ids if with_ids else None)
            else:
                self.maps = [self.map0, *maps, self.map1]
                self.ids = [ids0, *map_ids, ids1] if with_ids else None
            st.bytes = sum(m.nbytes for m in maps) + (sum(i.nbytes for i in map_ids) if with_ids else 0)
            st.detail = {"hole_texels": holes, "bytes_per_cell": bytes_per_cell}
        self.info["hole_texels"] = holes
        self.info["hole_filling"] = p["holes"]

    def render(self, ctx: Context, combine: str, bias_rule: str, bias: float, bias_world: float) -> Shading:
        gb = ctx.gbuffer
        depth_bias = DepthBias.of(ctx.scene, bias_rule, bias, bias_world)
        with ctx.stage(self.render_stage) as stage:
            # out of the maps: shadow rays to those positions (counted)
            lit, fallback = map_visibility(ctx, self.frame, self.maps, self.positions, depth_bias, self.ids)
            self.info["fallback_points"] = fallback
            stage.bytes = lit.nbytes
        with ctx.stage("shading"):  # the shared shading apart: "rendering" is the depth tests alone
            if combine == "visibility":
                fraction = lit.astype(np.float64) @ self.weights
                return shade_segments(ctx.scene, gb, Segments.full(gb.count)).scale(fraction)
            return shade_point_samples(ctx.scene, gb, self.positions, self.weights, lit)
