"""Point sampling with one ordinary shadow map per point light: N depth
maps from N points of the segment, a depth test in each, shading weighted
per point light; the accumulation of shadow maps (as with an accumulation
buffer, Haeberli & Akeley 1990; Heckbert & Herf 1997). Not Brotman & Badler
1984, whose point lights are shadow volumes in a depth buffer, exact per
light (report §4.1 cites them for the idea of many point lights). Memory
grows with N. The N maps are cast in one Dr.Jit kernel
(``kernels.depth_maps.render_depth_maps``) and the depth tests are one more
over points x maps (``visibility.map_visibility``)."""

from __future__ import annotations

from ..interface import Context, Method, Param
from ..light_samples import light_samples
from ..registry import register
from ..shading import Shading, shade_point_samples
from ..shadow_maps import BIAS_PARAMS, DepthBias, CAST_BYTES_PER_CELL, SELF_TEST, map_cell_bytes, fit_frame, receiver_texel
from ..kernels.depth_maps import render_depth_maps
from ..visibility import map_visibility


@register
class PointShadowMaps(Method):
    name = "point_shadow_maps"
    quality_param = "points"
    segment_shading = False  # shades point samples: no specular rule (methods.interface.SHADING_PARAMS)
    title = "point sampling (one shadow map per point)"
    citation = "accumulated shadow maps (Haeberli & Akeley 1990; Heckbert & Herf 1997); report §4.1"
    params = (
        Param("points", 16, "build", "number of point lights N (one shadow map each)", int, minimum=1,
              maximum=1024),
        Param("placement", "uniform", "build", "uniform | stratified (jittered per point is not possible "
              "with shared maps)", str, choices=("uniform", "stratified")),
        Param("seed", 0, "build", "random seed for stratified placement", int, minimum=0),
        Param("resolution", 256, "build", "shadow-map cells per side", int, minimum=8, maximum=8192),
        *BIAS_PARAMS,
        SELF_TEST,
    )
    build_stages = ("shadow maps",)
    render_stages = ("rendering", "shading")

    @classmethod
    def estimated_bytes(cls, scene, params: dict) -> int:
        """N maps kept, twice while the depth tests run (the kernel's copy
        of them), and the ray casting of one map (``CAST_BYTES_PER_CELL``,
        measured for the numpy caster; the kernel keeps its outputs, 4-8 B a
        lane, for a block of up to ``LANES`` cells across maps: not
        re-measured)."""
        cells = params["resolution"] ** 2
        return cells * (CAST_BYTES_PER_CELL + 2 * params["points"] * map_cell_bytes(params["self_test"]))

    def build(self, ctx: Context) -> None:
        p = self.build_params
        with ctx.stage("shadow maps") as stage:
            self.t, self.weight = light_samples(p["points"], p["placement"], p["seed"], 0)
            self.frame = fit_frame(ctx.scene.light, ctx.gbuffer.position, p["resolution"])
            # every map in one Dr.Jit kernel launch per block of LANES cells
            if p["self_test"] == "id":
                self.maps, self.ids = render_depth_maps(ctx.caster, self.frame, self.t, with_ids=True)
            else:
                self.maps, self.ids = render_depth_maps(ctx.caster, self.frame, self.t), None
            id_bytes = 0 if self.ids is None else self.ids.nbytes
            stage.bytes = self.maps.nbytes + id_bytes
            stage.detail = {"maps": len(self.t), "cells_per_map": p["resolution"] ** 2,
                            "bytes_per_cell": 4 + id_bytes // self.maps.size}
        self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)  # a diagnostic: not timed

    def render(self, ctx: Context, bias_rule: str, bias: float, bias_world: float) -> Shading:
        gb = ctx.gbuffer
        depth_bias = DepthBias.of(ctx.scene, bias_rule, bias, bias_world)
        with ctx.stage(self.render_stage) as stage:
            # out of the maps' range: shadow rays for those points (counted)
            lit, fallback = map_visibility(ctx, self.frame, self.maps, self.t, depth_bias, self.ids)
            self.info["fallback_points"] = fallback
            stage.bytes = lit.nbytes
        with ctx.stage("shading"):  # the shared shading apart: "rendering" is the depth tests alone
            return shade_point_samples(ctx.scene, gb, self.t, self.weight, lit)
