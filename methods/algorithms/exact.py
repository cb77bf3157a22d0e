"""Exact light clipping (report §3.2, "the perfect solution"): clip the light
by every triangle, for every point. The noise-free analytic reference."""

from __future__ import annotations

from ..clipping import bounding_spheres, candidate_pairs, concatenate, visible_segments_from_pairs
from ..interface import Context, Method, Param
from ..registry import register
from ..shading import Shading, shade_segments


@register
class ExactClipping(Method):
    name = "exact"
    title = "exact light clipping"
    citation = "report §3.2 (perfect solution); Nishita, Okamura & Nakamae 1985"
    analytic = True
    params = (
        Param("chunk_pairs", 1 << 20, "render", "point x triangle pairs clipped per vectorized block "
              "(memory against speed; no effect on the result)", int, minimum=1),
    )

    def render(self, ctx: Context, chunk_pairs: int) -> Shading:
        scene, gb = ctx.scene, ctx.gbuffer
        with ctx.stage(self.render_stage) as stage:
            block = max(1, chunk_pairs // max(1, scene.triangle_count))
            centre, radius = bounding_spheres(scene.triangles)
            parts, occluding, candidates = [], 0, 0
            for start in range(0, gb.count, block):
                stop = min(gb.count, start + block)
                pp, pt = candidate_pairs(scene.light, gb.position[start:stop], centre, radius,
                                         gb.triangle[start:stop])
                candidates += len(pp)
                seg, found = visible_segments_from_pairs(scene.light, gb.position[start:stop], scene.triangles,
                                                         pp, pt, chunk_pairs)
                parts.append((start, seg))
                occluding += found
            visible = concatenate(parts, gb.count)
            shading = shade_segments(scene, gb, visible)
            stage.bytes = visible.nbytes
            stage.detail = {"candidate_pairs": candidates, "occluding_pairs": occluding, "visible_segments": int(len(visible.point))}
        return shading
