"""Percentage-closer filtering (Reeves, Salesin & Cook 1987): one ordinary
shadow map from the light's centre; a point's shadow value is the fraction
of depth comparisons that pass over a filter region, elongated along the
light's direction (the map's columns), and that fraction scales the
unshadowed shading of the whole light. It does not compute exact penumbrae
(report §4.1, Fig. 9): the same footprint gives the same penumbra whatever
the distances. Built as published; the benchmark shows the consequence."""

from __future__ import annotations

import numpy as np

from ..interface import Context, Method, Param, ParameterError
from ..registry import register
from ..segments import Segments
from ..shading import Shading, shade_segments
from ..shadow_maps import BIAS, SELF_TEST, depth_test, fit_frame, receiver_texel, render_depth_map
from ..visibility import shadow_ray_visibility

CENTRE = 0.5


def filter_taps(columns: int, rows: int, samples: int, jitter: bool, seed: int) -> np.ndarray:
    """Tap offsets in cells, ``[samples, 2]`` (column, row): a regular grid
    over the ``columns x rows`` region, or ``samples`` jittered (stratified
    along the columns) positions in it."""
    if not jitter:
        cs = np.arange(columns) - (columns - 1) / 2.0
        rs = np.arange(rows) - (rows - 1) / 2.0
        cc, rr = np.meshgrid(cs, rs)
        return np.stack([cc.ravel(), rr.ravel()], axis=1)
    rng = np.random.default_rng(seed)
    k = np.arange(samples)
    c = (k + rng.random(samples)) / samples * columns - columns / 2.0
    r = (rng.random(samples) - 0.5) * rows
    return np.stack([c, r], axis=1)


@register
class PercentageCloserFiltering(Method):
    name = "pcf"
    title = "percentage-closer filtering"
    citation = "Reeves, Salesin & Cook 1987; report §4.1, Fig. 9"
    params = (
        Param("resolution", 256, "build", "shadow-map cells per side", int, minimum=8, maximum=8192),
        Param("filter", 9, "render", "filter length in cells along the light's direction", int, minimum=1,
              maximum=1025),
        Param("filter_rows", 1, "render", "filter width in cells across the light", int, minimum=1, maximum=257),
        Param("samples", 0, "render", "jittered comparisons, with jitter=true only (0: filter x filter_rows)",
              int, minimum=0, maximum=4096),
        Param("jitter", False, "render", "stochastic comparison positions, as Reeves et al. used", bool),
        Param("seed", 0, "render", "seed of the jittered positions", int, minimum=0),
        BIAS,
        SELF_TEST,
    )
    build_stages = ("shadow map",)
    render_stages = ("rendering", "shading")

    @classmethod
    def resolve_params(cls, given: dict | None) -> tuple[dict, dict]:
        build, render = super().resolve_params(given)
        if render["samples"] and not render["jitter"]:
            # without jitter the taps are the regular filter x filter_rows grid
            # and `samples` would be silently ignored: refuse, do not guess a
            # sub-grid the report never describes
            raise ParameterError(f"method {cls.name!r}, parameter 'samples': samples={render['samples']} needs "
                                 "jitter=true (without jitter the taps are the regular filter x filter_rows grid; "
                                 "set samples=0 or jitter=true)")
        return build, render

    def build(self, ctx: Context) -> None:
        with ctx.stage("shadow map") as stage:
            self.frame = fit_frame(ctx.scene.light, ctx.gbuffer.position, self.build_params["resolution"])
            self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)
            if self.build_params["self_test"] == "id":
                self.map, self.ids = render_depth_map(ctx.caster, self.frame, CENTRE, with_ids=True)
            else:
                self.map, self.ids = render_depth_map(ctx.caster, self.frame, CENTRE), None
            id_bytes = 0 if self.ids is None else self.ids.nbytes
            stage.bytes = self.map.nbytes + id_bytes
            stage.detail = {"cells": self.map.size, "bytes_per_cell": 4 + id_bytes // self.map.size}

    def render(self, ctx: Context, filter: int, filter_rows: int, samples: int, jitter: bool, seed: int,
               bias: float) -> Shading:
        gb = ctx.gbuffer
        with ctx.stage(self.render_stage) as stage:
            taps = filter_taps(filter, filter_rows, samples or filter * filter_rows, jitter, seed)
            passed = np.zeros(gb.count)
            inside = None
            for dc, dr in taps:  # over filter taps, vectorized over points
                lit, inside = depth_test(self.frame, self.map, gb.position, gb.normal, CENTRE, bias, (dc, dr),
                                         self.ids, gb.triangle)
                passed += lit
            fraction = passed / len(taps)
            outside = np.nonzero(~inside)[0]
            if outside.size:  # out of the map: a hard shadow ray from the centre (counted)
                sub = Context(ctx.scene, gb.subset(outside), ctx.caster, ctx.recorder)
                fraction[outside] = shadow_ray_visibility(sub, np.array([CENTRE]))[:, 0]
            self.info["fallback_points"] = int(outside.size)
            stage.bytes = fraction.nbytes + taps.nbytes
            stage.detail = {"taps": len(taps)}
        with ctx.stage("shading"):  # the whole light's shading, scaled by the passing fraction
            return shade_segments(ctx.scene, gb, Segments.full(gb.count)).scale(fraction)
