"""Mitsuba path tracing as a competitor: the truth's own estimator
(``reference.truth``, stratified by default) at a low sample count, with a
seed stream apart from the truth's (``lane_seed`` hashes the purpose
``path_traced``), scored and timed like every other method. This is the
curve every method must beat at equal time: if a shadow algorithm is not
faster than this at its own error, a path tracer would do.

Build: the Mitsuba scene (conversion and BVH). Rendering: the estimator;
drjit compiles its kernels on the first (cold) render, so the cold time
holds the compilation and the warm times do not. One replicate: no
variance is estimated, the spp are all spent on the image."""

from __future__ import annotations

import numpy as np

from ..in_plane import light_in_plane_warning
from ..interface import Context, Method, Param
from ..registry import register
from ..shading import Shading, ShadingWork


def mitsuba_rays(estimator: str, spp: int, hit: np.ndarray, light_kind: str = "line") -> int | None:
    """The Mitsuba rays one ``render_truth`` casts, from the estimator's
    code (``reference.truth``): with the ``stratified`` estimator one
    primary ray per pixel (``ray_intersect``, its intersection shared by the
    pixel's samples, since they all start on the pixel centre's ray), then
    per sample (a lane) that hits a surface (``hit``, per pixel) two shadow
    rays (``ray_test`` for the radiance and for the visibility). None for
    ``independent``: Mitsuba's ``direct`` integrator casts its rays (BSDF
    sampling's among them) where they cannot be counted."""
    if estimator != "stratified" or light_kind != "line":  # the polygon truth's BSDF rays hit the light's own
        return None                                          # scenes: Mitsuba's, uncounted
    pixels = int(hit.size)
    return pixels + 2 * spp * int(np.count_nonzero(hit))


@register
class PathTraced(Method):
    name = "path_traced"
    quality_param = "spp"
    segment_shading = False  # shades point samples: no specular rule (methods.interface.SHADING_PARAMS)
    light_kinds = ("line", "polygon")  # the truth's estimator of either kind (reference.truth.render_truth)
    title = "Mitsuba path tracing (the truth's estimator at low spp)"
    citation = "Mitsuba 3 (Jakob et al. 2022); not in the report"
    params = (
        Param("spp", 16, "render", "samples per pixel along the light", int, minimum=1, maximum=65536),
        Param("estimator", "stratified", "render", "stratified (jittered strata, lobe MIS) | independent "
              "(integrator.sample with Mitsuba's independent sampler)", str, choices=("stratified", "independent")),
        Param("seed", 1, "render", "seed (its stream is apart from the truth's whatever the number)", int,
              minimum=0, maximum=2 ** 32 - 1),
    )
    build_stages = ("mitsuba scene",)

    def build(self, ctx: Context) -> None:
        from reference.convert import mitsuba_scene

        caveat = light_in_plane_warning(ctx.scene) if ctx.scene.light_kind == "line" else None
        if caveat:
            self.warnings.append(caveat)
        with ctx.stage("mitsuba scene") as stage:
            if ctx.scene.light_kind == "polygon":
                from reference.polygon_truth import polygon_prebuilt

                self.prebuilt = polygon_prebuilt(ctx.scene)
            else:
                self.prebuilt = mitsuba_scene(ctx.scene, 1)
            stage.bytes = int(ctx.scene.triangles.size * 4)  # float32 vertices handed to Mitsuba
            stage.detail = {"layout": "one float32 mesh per material, Mitsuba's own BVH (not counted)"}

    def render(self, ctx: Context, spp: int, estimator: str, seed: int) -> Shading:
        from reference.truth import render_truth

        gb = ctx.gbuffer
        with ctx.stage(self.render_stage) as stage:
            truth = render_truth(ctx.scene, spp, seed, estimator=estimator, batches=1, purpose="path_traced",
                                 prebuilt=self.prebuilt)
            flat = {k: v.reshape((gb.width * gb.height,) + v.shape[2:]) for k, v in truth.mean.items()}
            shading = Shading(irradiance=flat["irradiance"][gb.pixel].astype(np.float64),
                              radiance=flat["radiance"][gb.pixel].astype(np.float64),
                              visibility=flat["visibility"][gb.pixel].astype(np.float64), work=ShadingWork())
            stage.detail = {"samples": int(spp) * gb.count, "shadow_rays": 2 * int(spp) * gb.count}
            # work counts (methods.work): not through ctx.caster, so counted here; its shading is
            # Mitsuba's BSDF evaluations inside the kernels, not the shared shading's: not counted
            ctx.count(rays=mitsuba_rays(estimator, spp, truth.valid, ctx.scene.light_kind), shading_evaluations=None)
            stage.bytes = int(sum(v.nbytes for v in truth.mean.values()))
        self.info["estimator"] = estimator
        return shading
