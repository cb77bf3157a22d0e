"""Point sampling (Verbeck & Greenberg 1984): N point lights on the segment,
each seen or not through one Mitsuba shadow ray per point."""

from __future__ import annotations

from ..interface import Context, Method, Param
from ..light_samples import PLACEMENTS, light_samples
from ..registry import register
from ..shading import Shading, shade_point_samples
from ..visibility import shadow_ray_mask

@register
class PointSampling(Method):
    name = "point_sampling"
    quality_param = "points"
    segment_shading = False  # shades point samples: no specular rule (methods.interface.SHADING_PARAMS)
    render_stages = ("rendering", "shading")
    title = "point sampling (shadow rays)"
    citation = "Verbeck & Greenberg 1984; report §2.1, §4.1"
    params = (
        Param("points", 16, "render", "number of point lights N on the segment", int, minimum=1, maximum=4096),
        Param("placement", "uniform", "render", "uniform (centres) | stratified (one random pattern) | "
              "jittered (per point)", str, choices=PLACEMENTS),
        Param("seed", 0, "render", "random seed for stratified and jittered placement", int, minimum=0),
    )

    def render(self, ctx: Context, points: int, placement: str, seed: int) -> Shading:
        with ctx.stage(self.render_stage) as stage:
            t, weight = light_samples(points, placement, seed, ctx.gbuffer.count)
            lit = shadow_ray_mask(ctx, t)  # evaluated, left on the device for the shading kernel
            stage.bytes = lit.nbytes + t.nbytes
            stage.detail = {"shadow_rays": lit.points * lit.samples}
        with ctx.stage("shading"):  # the shared shading apart: "rendering" is the shadow rays alone
            return shade_point_samples(ctx.scene, ctx.gbuffer, t, weight, lit)
