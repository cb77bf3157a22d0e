"""Percentage-closer soft shadows (Fernando 2005, "Percentage-closer soft
shadows", SIGGRAPH sketch), adapted to a line light: PCF whose filter width
follows the penumbra width estimated, per point, from the average depth of
the blockers that a search over the map finds. Not in the report; the
filtering method most used today.

One ordinary depth map from the light's centre C, in the shared
light-aligned frame (``methods/shadow_maps.py``): depth ``(p - C) . w``,
columns along the light's axis u, rows across it. The light lies in the
plane depth = 0, from ``-l/2`` to ``+l/2`` along u about C.

Geometry, in the plane of a point x and the light's line. That plane is x's
map row (a row is a plane through the light's line), so every blocker of x
lies in x's own row: the search and the filter take one row, x's own (a
line light has no width; a wider row footprint could only add cells that
cannot block x, and a shadow edge parallel to the light is hard). Let x sit
at depth ``d_r`` and along-axis coordinate a (relative to C). The ray from
the light point ``e`` (along-axis coordinate, ``|e| <= l/2``) to x crosses
depth d at ``e + (d / d_r)(a - e)``, seen from C at the map's tangent
coordinate

    X(e, d) = a / d_r + e (1/d - 1/d_r).

So at depth d the light's projection through x, as the map sees it, is an
interval of columns centred on x's own column, of tangent width
``l (1/d - 1/d_r)``; a blocker at depth d occludes the light points e whose
X(e, d) it covers, and the covered share of that interval is the occluded
share of the light (exactly, for a blocker at one depth).

1. **Blocker search.** A blocker of x is nearer than x, and no nearer than
   the nearest record of x's row, ``d_near`` (per row, kept with the map: 4
   bytes per row). The interval above widens as d falls, so the one at
   ``d_near`` holds every cell that can block x: half-width
   ``l/2 (1/d_near - 1/d_r)`` in tangent, in cells times ``R / (x1 - x0)``
   (the search region of Fernando's PCSS, sized by similar triangles from the
   light and the nearest possible blocker instead of a camera near plane).
   Cut to the map's columns (nothing is known beyond them), it gets
   ``search_samples`` taps, stratified along the columns. The taps that the
   shared depth test finds in shadow (the same bias and comparison as the
   filter's) are blockers, and the depths they read are averaged: ``d_b``.
   No blocker (or ``d_near`` not nearer than x by the bias, so that nothing
   in the row can lie between x and the light): fully lit, no filter.
2. **Penumbra width** along the light's axis, from similar triangles between
   the light, the blocker and the receiver at depth ``d_r``:
   ``w = l (d_r - d_b) / d_b`` (the distance x moves along u while the
   blocker's edge sweeps the whole light across its view), in map cells at
   x: ``w / column_size(d_r)`` = ``l (1/d_b - 1/d_r) R / (x1 - x0)``, the
   interval above at the blocker's depth.
3. **Filter.** PCF with ``filter_samples`` taps over that width along the
   columns, centred on x's column (stratified, seeded); the passing fraction
   scales the unshadowed shading of the whole light, as in ``pcf``. Taps
   beyond the map count as lit (the shared depth test).

Every tap, search and filter, compares the stored depth with the depth of
x's tangent plane at the tap cell's centre (``receiver_plane = true``, the
receiver-plane depth bias of Isidoro 2006, as ``pcf`` does by default), not
with x's own depth (``false``, Fernando's original): the depth bias
is sized for one cell and the taps reach tens of cells away, so under a
light tilted against a receiver, whose depth then changes along its row,
the original comparison finds the receiver's own cells as blockers and the
receiver shadows itself. Where the receiver is parallel to the light (the
report's floors) the two give the same image.

For a blocker at one depth in x's row (a knife edge, any plate parallel to
the light) the filter is then the exact visible fraction, up to half a cell
and one tap's stratum (tested per point). Points outside the map get a hard
shadow ray from the centre (counted). Built as published but for the
receiver-plane comparison, with its known failures, which the benchmark shows:

- overlapping blockers at different depths in one row get one average depth
  that is wrong for both (stability case 17, fig19c, fig21);
- the centre's map sees a blocker's faces towards the centre only (a box's
  top and back), so their average depth can be far from the silhouette that
  shadows x: too wide a filter, the umbra lost, the contact shadow leaking
  as in ``pcf`` (stability case 5).

Steps 1-3 run in one Dr.Jit kernel (``kernels.depth_maps.pcss_fraction``):
one lane a point, the search loop and the filter loop symbolic, their sums
in registers; every tap that lands in the map, and the build's row minimum,
count as ``texel_reads``.
"""

from __future__ import annotations

import numpy as np

from ..interface import Context, Method, Param
from ..kernels import depth_maps
from ..registry import register
from ..segments import Segments
from ..shading import Shading, shade_segments
from ..shadow_maps import BIAS_PARAMS, DepthBias, CAST_BYTES_PER_CELL, map_cell_bytes, RECEIVER_PLANE, SELF_TEST, centre_map, receiver_texel
from ..visibility import shadow_ray_visibility

CENTRE = 0.5
# seed streams of the two tap patterns: changing one count leaves the other's taps alone
SEARCH_STREAM, FILTER_STREAM = 0, 1


def stratified(samples: int, seed: int, stream: int) -> np.ndarray:
    """``samples`` positions in [0, 1), one uniformly jittered in each of
    ``samples`` equal strata, the same for every point (seeded)."""
    rng = np.random.default_rng([seed, stream])
    return (np.arange(samples) + rng.random(samples)) / samples


@register
class PercentageCloserSoftShadows(Method):
    name = "pcss"
    quality_param = "filter_samples"
    title = "percentage-closer soft shadows"
    citation = "Fernando 2005 (SIGGRAPH sketch); not in the report"
    params = (
        Param("resolution", 256, "build", "shadow-map cells per side", int, minimum=8, maximum=8192),
        Param("search_samples", 16, "render", "blocker-search taps along the light's direction, over the "
              "light's projection at the row's nearest depth", int, minimum=1, maximum=4096),
        Param("filter_samples", 32, "render", "PCF taps along the light's direction over the estimated "
              "penumbra width", int, minimum=1, maximum=4096),
        Param("seed", 0, "render", "seed of the stratified tap positions", int, minimum=0),
        RECEIVER_PLANE,
        *BIAS_PARAMS,
        SELF_TEST,
    )
    build_stages = ("shadow map",)
    render_stages = ("rendering", "shading")

    @classmethod
    def estimated_bytes(cls, scene, params: dict) -> int:
        """One map from the light's centre, and its ray casting."""
        return params["resolution"] ** 2 * (CAST_BYTES_PER_CELL + map_cell_bytes(params["self_test"]))

    def build(self, ctx: Context) -> None:
        with ctx.stage("shadow map") as stage:
            self.frame, self.map, self.ids = centre_map(ctx.caster, ctx.scene.light, ctx.gbuffer.position,
                                                        self.build_params["resolution"], self.build_params["self_test"])
            # the nearest record of each row: no blocker of a point in that row is nearer (inf: empty row)
            self.row_nearest = self.map.min(axis=1)
            ctx.count(texel_reads=self.map.size)  # every cell read once by the row minimum
            id_bytes = 0 if self.ids is None else self.ids.nbytes
            stage.bytes = self.map.nbytes + id_bytes + self.row_nearest.nbytes
            stage.detail = {"cells": self.map.size, "bytes_per_cell": 4 + id_bytes // self.map.size,
                            "row_nearest_bytes": self.row_nearest.nbytes}
        self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)  # a diagnostic: not timed

    def render(self, ctx: Context, search_samples: int, filter_samples: int, seed: int, receiver_plane: bool,
               bias_rule: str, bias: float, bias_world: float) -> Shading:
        gb, frame = ctx.gbuffer, self.frame
        depth_bias = DepthBias.of(ctx.scene, bias_rule, bias, bias_world)
        with ctx.stage(self.render_stage) as stage:
            # one lane a point: the search loop, the width and the filter loop in one kernel
            # (methods.kernels.depth_maps.pcss_fraction)
            out = depth_maps.pcss_fraction(frame, self.map, self.row_nearest, gb.position, gb.normal, depth_bias,
                                           stratified(search_samples, seed, SEARCH_STREAM),
                                           stratified(filter_samples, seed, FILTER_STREAM), self.ids, gb.triangle,
                                           receiver_plane)
            fraction, inside = out["fraction"], out["inside"]
            searched, found = int(out["search"].sum()), int(out["found"].sum())
            outside = np.nonzero(~inside)[0]
            if outside.size:  # out of the map: a hard shadow ray from the centre (counted)
                sub = Context(ctx.scene, gb.subset(outside), ctx.caster, ctx.recorder)
                fraction[outside] = shadow_ray_visibility(sub, np.array([CENTRE]))[:, 0]
            counts = {"search_points": searched, "search_taps": searched * search_samples,
                      "blocker_points": found, "filter_taps": found * filter_samples,
                      "fallback_points": int(outside.size),
                      "mean_filter_cells": float(out["width_cells"][out["found"]].mean()) if found else 0.0}
            self.info.update(counts)
            # the kernel's outputs per point (the fraction, the width, three masks) and the taps' positions;
            # the sums live in registers
            stage.bytes = int(fraction.nbytes + out["width_cells"].nbytes + 3 * gb.count
                              + (search_samples + filter_samples) * 8)
            stage.detail = counts
        with ctx.stage("shading"):  # the whole light's shading, scaled by the passing fraction
            return shade_segments(ctx.scene, gb, Segments.full(gb.count)).scale(fraction)
