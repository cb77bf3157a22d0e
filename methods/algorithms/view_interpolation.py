"""View interpolation (Chen & Williams 1993): ordinary shadow maps at both
ends of the light; K in-between maps morphed from them with each texel's
depth; a standard shadow test per position; the K + 2 results averaged, each
weighted by its own shading.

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
from ..segments import expand_ranges
from ..shading import Shading, shade_point_samples
from ..shadow_maps import MapFrame, fit_frame, receiver_texel, render_depth_map
from .point_sampling import map_visibility


def warp_map(frame: MapFrame, depth: np.ndarray, s_src: float, s: float, connect: float):
    """Forward-warp one end map to light position s: ``(depth, covered)``."""
    r = frame.resolution
    dx = (frame.x_range[1] - frame.x_range[0]) / r
    z = depth.astype(np.float64)
    finite = np.isfinite(z)
    with np.errstate(invalid="ignore", divide="ignore"):
        shift = np.where(finite, -(s - s_src) * frame.length / z / dx, 0.0)
    col = np.arange(r)[None, :] + 0.5 + shift  # warped centre, in cell units
    out = np.full(r * r, np.inf)
    covered = np.zeros(r * r, dtype=bool)
    rows = np.broadcast_to(np.arange(r)[:, None], (r, r))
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
        np.minimum.at(out, row * r + j, zz)
        covered[row * r + j] = True
    # every texel also lands in the cell of its own warped centre
    c = np.floor(col).astype(np.int64)
    ok = (c >= 0) & (c < r)
    flat = (rows * r + np.clip(c, 0, r - 1))[ok]
    np.minimum.at(out, flat, z[ok])
    covered[flat] = True
    return out.reshape(r, r), covered.reshape(r, r)


def fill_holes(depth: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """Each uncovered cell takes the farther of its nearest covered row
    neighbours' depths (background fill)."""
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
    return np.where(covered, depth, fill)


@register
class ViewInterpolation(Method):
    name = "view_interpolation"
    title = "view interpolation"
    citation = "Chen & Williams 1993; report §4.1 (the hole problem), Fig. 21"
    params = (
        Param("resolution", 256, "build", "shadow-map cells per side", int, minimum=8, maximum=8192),
        Param("views", 8, "build", "in-between light positions K (morphed maps)", int, minimum=0, maximum=1024),
        Param("holes", "none", "build", "hole filling: none (a hole is lit) | nearest (farther row neighbour)",
              str, choices=("none", "nearest")),
        Param("connect", 0.05, "build", "neighbouring texels whose depths differ by less than this fraction "
              "are one surface when warping", float, minimum=0.0, maximum=10.0),
        Param("bias", 1.5, "render", "depth bias in cells, scaled by 1 + tan(incidence)", float, minimum=0.0),
    )
    build_stages = ("shadow map 0", "shadow map 1", "interpolated maps")

    def build(self, ctx: Context) -> None:
        p = self.build_params
        self.frame = fit_frame(ctx.scene.light, ctx.gbuffer.position, p["resolution"])
        self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)
        with ctx.stage("shadow map 0") as st:
            self.map0 = render_depth_map(ctx.caster, self.frame, 0.0)
            st.bytes = self.map0.nbytes
        with ctx.stage("shadow map 1") as st:
            self.map1 = render_depth_map(ctx.caster, self.frame, 1.0)
            st.bytes = self.map1.nbytes
        k = p["views"]
        self.positions = np.linspace(0.0, 1.0, k + 2)
        with ctx.stage("interpolated maps") as st:
            maps, holes = [], []
            for s in self.positions[1:-1]:  # over in-between positions; each warp is vectorized
                d0, c0 = warp_map(self.frame, self.map0, 0.0, s, p["connect"])
                d1, c1 = warp_map(self.frame, self.map1, 1.0, s, p["connect"])
                depth, covered = np.minimum(d0, d1), c0 | c1
                holes.append(int((~covered).sum()))
                if p["holes"] == "nearest":
                    depth = fill_holes(depth, covered)
                maps.append(depth.astype(np.float32))
            self.maps = [self.map0, *maps, self.map1]
            st.bytes = sum(m.nbytes for m in maps)
            st.detail = {"hole_texels": holes}
        self.info["hole_texels"] = holes
        self.info["hole_filling"] = p["holes"]

    def render(self, ctx: Context, bias: float) -> Shading:
        gb = ctx.gbuffer
        with ctx.stage(self.render_stage) as stage:
            n = len(self.positions)
            # out of the maps: shadow rays to those positions (counted)
            lit, fallback = map_visibility(ctx, self.frame, self.maps, self.positions, bias)
            self.info["fallback_points"] = fallback
            shading = shade_point_samples(ctx.scene, gb, self.positions, np.full(n, 1.0 / n), lit)
            stage.bytes = lit.nbytes
        return shading
