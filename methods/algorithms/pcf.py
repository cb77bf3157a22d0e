"""Percentage-closer filtering (Reeves, Salesin & Cook 1987): one ordinary
shadow map from the light's centre; a point's shadow value is the fraction
of depth comparisons that pass over a filter region, elongated along the
light's direction (the map's columns), and that fraction scales the
unshadowed shading of the whole light.

The filter's length is by default in the light's own terms: a fraction of
the light's length, in world units in the plane parallel to the light
through the shaded point, so one setting means one penumbra at every map
resolution (by similar triangles, the penumbra of an edge at depth
``d / (1 + filter_size)`` above a point at depth ``d``); ``kernel = cells``
is Reeves et al.'s fixed count of cells. Each tap is compared with the
depth of the point's tangent plane there (receiver-plane depth bias,
Isidoro 2006), so a wide filter does not shadow a tilted receiver itself;
``receiver_plane = false`` is the original comparison. Either way PCF does
not compute exact penumbrae (report §4.1, Fig. 9): the same kernel gives
the same penumbra whatever the blocker's distance; the ``fig09`` scene
shows it.

The taps run in a Dr.Jit kernel (``kernels.depth_maps.filter_fraction``):
one lane a point, a symbolic loop over the taps counting the passes in a
register; every tap that lands in the map is a ``texel_reads``."""

from __future__ import annotations

import numpy as np

from ..interface import Context, Method, Param, ParameterError
from ..kernels import depth_maps
from ..registry import register
from ..segments import Segments
from ..shading import Shading, shade_segments
from ..shadow_maps import BIAS_PARAMS, DepthBias, CAST_BYTES_PER_CELL, map_cell_bytes, RECEIVER_PLANE, SELF_TEST, centre_map, receiver_texel
from ..visibility import shadow_ray_visibility

CENTRE = 0.5
KERNELS = ("light", "cells")
LIGHT_TAPS = 32  # comparisons along the light kernel when samples = 0
# the parameters that only one kernel reads: giving one to the other is an error
KERNEL_ONLY = {"light": ("filter_size",), "cells": ("filter",)}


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


def light_kernel_taps(samples: int, rows: int, jitter: bool, seed: int) -> np.ndarray:
    """Tap positions ``[samples * rows, 2]``: along the light's axis as a
    fraction of the kernel's length in ``[-1/2, 1/2)`` (stratum centres, or
    one jittered position per stratum), across it in cells (a regular
    ``rows`` grid)."""
    k = np.arange(samples)
    u = (k + (np.random.default_rng(seed).random(samples) if jitter else 0.5)) / samples - 0.5
    rs = np.arange(rows) - (rows - 1) / 2.0
    uu, rr = np.meshgrid(u, rs)
    return np.stack([uu.ravel(), rr.ravel()], axis=1)


@register
class PercentageCloserFiltering(Method):
    name = "pcf"
    quality_param = "filter_size"
    title = "percentage-closer filtering"
    citation = "Reeves, Salesin & Cook 1987; receiver-plane depth bias: Isidoro 2006; report §4.1, Fig. 9"
    params = (
        Param("resolution", 256, "build", "shadow-map cells per side", int, minimum=8, maximum=8192),
        Param("kernel", "light", "render", "light: the filter's length is a fraction of the light's length, in "
              "world units at the shaded point (the same at every map resolution) | cells: a fixed number of "
              "map cells, as Reeves et al.", str, choices=KERNELS),
        Param("filter_size", 1.0, "render", "kernel=light: filter length along the light's axis at the shaded "
              "point, as a fraction of the light's length L (the penumbra width a blocker at depth "
              "d / (1 + filter_size) of a point at depth d casts)", float, minimum=0.0, maximum=64.0),
        Param("filter", 9, "render", "kernel=cells: filter length in cells along the light's direction", int,
              minimum=1, maximum=1025),
        Param("filter_rows", 1, "render", "filter width in cells across the light", int, minimum=1, maximum=257),
        Param("samples", 0, "render", "comparisons along the light's axis: kernel=light, regular unless jitter "
              f"(0: {LIGHT_TAPS}); kernel=cells, with jitter=true only (0: filter x filter_rows)",
              int, minimum=0, maximum=4096),
        Param("jitter", False, "render", "stochastic comparison positions, as Reeves et al. used", bool),
        Param("seed", 0, "render", "seed of the jittered positions", int, minimum=0),
        RECEIVER_PLANE,
        *BIAS_PARAMS,
        SELF_TEST,
    )
    build_stages = ("shadow map",)
    render_stages = ("rendering", "shading")

    @classmethod
    def resolve_params(cls, given: dict | None) -> tuple[dict, dict]:
        build, render = super().resolve_params(given)
        kernel = render["kernel"]
        other = [name for k, names in KERNEL_ONLY.items() if k != kernel for name in names if name in (given or {})]
        if other:
            raise ParameterError(f"method {cls.name!r}, parameter {other[0]!r}: not read with kernel={kernel!r} "
                                 f"(kernel=light reads filter_size, kernel=cells reads filter)")
        if kernel == "cells" and render["samples"] and not render["jitter"]:
            # without jitter the taps are the regular filter x filter_rows grid
            # and `samples` would be silently ignored: refuse, do not guess a
            # sub-grid the report never describes
            raise ParameterError(f"method {cls.name!r}, parameter 'samples': samples={render['samples']} needs "
                                 "jitter=true with kernel='cells' (without jitter the taps are the regular "
                                 "filter x filter_rows grid; set samples=0 or jitter=true)")
        for name in (n for k, names in KERNEL_ONLY.items() if k != kernel for n in names):
            del render[name]  # not read with this kernel: not in the result's parameters or its labels
        return build, render

    @classmethod
    def estimated_bytes(cls, scene, params: dict) -> int:
        """One map from the light's centre, and its ray casting."""
        return params["resolution"] ** 2 * (CAST_BYTES_PER_CELL + map_cell_bytes(params["self_test"]))

    def build(self, ctx: Context) -> None:
        with ctx.stage("shadow map") as stage:
            self.frame, self.map, self.ids = centre_map(ctx.caster, ctx.scene.light, ctx.gbuffer.position,
                                                        self.build_params["resolution"], self.build_params["self_test"])
            id_bytes = 0 if self.ids is None else self.ids.nbytes
            stage.bytes = self.map.nbytes + id_bytes
            stage.detail = {"cells": self.map.size, "bytes_per_cell": 4 + id_bytes // self.map.size}
        self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)  # a diagnostic: not timed

    def render(self, ctx: Context, kernel: str, filter_rows: int, samples: int, jitter: bool, seed: int,
               receiver_plane: bool, bias_rule: str, bias: float, bias_world: float, filter_size: float = 0.0,
               filter: int = 0) -> Shading:
        gb = ctx.gbuffer
        depth_bias = DepthBias.of(ctx.scene, bias_rule, bias, bias_world)
        with ctx.stage(self.render_stage) as stage:
            # (column, row) tap offsets in cells: kernel=cells, the offsets themselves; kernel=light,
            # columns as a fraction of the kernel's world length, which the kernel turns into cells per
            # point (the length over the column's width at the point's depth)
            if kernel == "cells":
                taps = filter_taps(filter, filter_rows, samples or filter * filter_rows, jitter, seed)
                light_length = None
            else:
                taps = light_kernel_taps(samples or LIGHT_TAPS, filter_rows, jitter, seed)
                light_length = filter_size * self.frame.length
            # one lane a point, a symbolic loop over the taps (methods.kernels.depth_maps)
            passed, inside, length_cells = depth_maps.filter_fraction(
                self.frame, self.map, gb.position, gb.normal, CENTRE, depth_bias, taps[:, 0], taps[:, 1],
                light_length, self.ids, gb.triangle, receiver_plane)
            if kernel == "light":
                self.info["filter_cells_median"] = float(np.median(length_cells)) if length_cells.size else 0.0
            fraction = passed / len(taps)
            outside = np.nonzero(~inside)[0]
            if outside.size:  # out of the map: a hard shadow ray from the centre (counted)
                sub = Context(ctx.scene, gb.subset(outside), ctx.caster, ctx.recorder)
                fraction[outside] = shadow_ray_visibility(sub, np.array([CENTRE]))[:, 0]
            self.info["fallback_points"] = int(outside.size)
            stage.bytes = fraction.nbytes
            stage.detail = {"taps": len(taps)}
        with ctx.stage("shading"):  # the whole light's shading, scaled by the passing fraction
            return shade_segments(ctx.scene, gb, Segments.full(gb.count)).scale(fraction)
