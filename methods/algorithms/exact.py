"""Exact light clipping (report §3.2, "the perfect solution"): clip the light
by every triangle, for every point. The noise-free analytic reference.
The clipping runs as Dr.Jit kernels (``methods.kernels.clipping``)."""

from __future__ import annotations

from ..clipping import exact_visible_segments
from ..interface import MAX_CHUNK_PAIRS, Context, Method, Param
from ..registry import register
from ..shading import Shading, shade_segments


@register
class ExactClipping(Method):
    name = "exact"
    title = "exact light clipping"
    citation = "report §3.2 (perfect solution); Nishita, Okamura & Nakamae 1985"
    analytic = True
    reference_for = ("line",)
    render_stages = ("rendering", "shading")
    params = (
        Param("chunk_pairs", 1 << 20, "render", "point x triangle pairs clipped per vectorized block "
              "(memory against speed; no effect on the result)", int, minimum=1,
              maximum=MAX_CHUNK_PAIRS),
    )

    def render(self, ctx: Context, chunk_pairs: int) -> Shading:
        scene, gb = ctx.scene, ctx.gbuffer
        with ctx.stage(self.render_stage) as stage:
            visible, counts = exact_visible_segments(scene.light, gb.position, scene.triangles, gb.triangle,
                                                     chunk_pairs)
            stage.bytes = visible.nbytes
            stage.detail = counts | {"visible_segments": int(len(visible.point))}
        with ctx.stage("shading"):  # the shared shading apart: "rendering" is the visibility work alone
            return shade_segments(scene, gb, visible)
