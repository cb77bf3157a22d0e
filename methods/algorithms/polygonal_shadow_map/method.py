"""The polygonal shadow map (the report's method, §4), as the report writes
it by default, with its §5 future work and our pairing as options.

1. Two multi-level shadow maps, at end 0 and end 1, in the shared
   light-aligned frame (``methods.shadow_maps``): row i of both is the same
   plane through the light's line, and a fixed point's column moves
   linearly with the light position.
2. Critical points and critical lines (``methods.algorithms.polygonal_shadow_map.critical_points``): by
   default where a row's element count changes, paired across the maps when
   their recorded 3-D intersection points agree within ``tolerance`` cells
   (§4.2, §5); unmatched points are counted and dropped. Options: pairing by
   primitive, and scan-line critical points (no maps stored).
3. Rendering (§4.4): a point's row i and columns p0, p1 in the two maps; its
   line (p0, p1) crosses the critical line (a0, a1) at
   ``s = (a0 - p0) / ((a0 - p0) + (p1 - a1))`` (Step 3). Only critical lines
   nearer the light than the point count: at the crossing, the edge, the
   point and E(s) are collinear, so a nearer edge lies between them. Each
   crossing enters or leaves a shadow; starting from the number of map-0
   elements in front of the point (the report's Step 2 counts crossings as
   n0 - n1; testing every line of the row finds the same crossings), the
   light is visible where the count is zero (Step 4); the visible segments
   go to the shared shading (Step 5), timed as its own stage ``shading``.

Where the report pairing cannot work: a silhouette point must be the same
3-D point seen from both ends. That holds for a polygon's edges, but not on
a curved surface (§5, Fig. 20), nor on a solid whose side faces one end
sees and the other does not (a box under a light that crosses the planes of
its side faces: its outline from end 0 is one edge, from end 1 another, as
far apart as the box is tall), nor for objects only one end sees (a long
light, §5). Those points stay unmatched (``info['unmatched_share']``, over
the points the other map's field of view reaches) and their shadows are
lost; ``pairing = primitive`` keeps them.

The point's columns p0, p1 are continuous (sub-cell); ``columns =
snapped`` puts them on their cells' centres, the report's integer indices.
Rows: ``rows = nearest`` (the row whose cell holds the point, the report's
way) or ``interpolate`` (shade from the two rows whose centres bracket the
point, blended linearly: twice the rendering work). Step 1's fallback for
points outside a map: ``fallback = rays`` (the report's "shooting random
rays towards the linear light": ``fallback_rays`` jittered strata of the
light, each visible when its shadow ray is unoccluded) or ``exact`` (exact
clipping, a labelled oracle). The fallback share is in ``info``.

Kernels (``methods.kernels.psm``): the maps' ray casting, the sampled
critical points (``count_changes``, ``primitive_runs``, on the maps'
``DeviceMap``), the scan-line mode's count cancellation
(``cancel_coincident``), Step 2's count of the records in front (sampled
mode) and Steps 3-4 (crossings, their order along the light, the running
count and the lit segments) run as Dr.Jit code, and so do Step 1's
projections (``step1_project``, numpy's to the ulp) and depth bias; the
pairing of the critical points, the scan-line mode's row-plane cuts and
its Step 2 stay numpy (README "Kernels").
Work: ``pair_tests`` = Step 2's point-record pairs + Step 3's point-line
tests, ``crossings``, and ``texel_reads`` = one map cell a point for Step 2
(the untimed end-1 diagnostic is not counted).

Self-test (``self_test``, shared by every map method): ``bias`` compares
depths with the shared depth bias (``shadow_maps.DepthBias``: ``bias_rule``,
``bias``, ``bias_world``; a record counts in front of the point when it is
nearer by more than the larger of the bias seen from the two ends); ``id``
also skips records and critical lines of the point's own triangle.
"""

from __future__ import annotations

import numpy as np

from ...clipping import exact_visible_segments
from .critical_points import (ENTER, MODES, PAIRINGS, crossed_line_pairs, in_view_of, pair_by_points,
                              pair_by_primitive, sampled_counts, sampled_runs, scanline_count_in_front,
                              scanline_points, scanline_segments, segment_coordinates)
from ...interface import MAX_CHUNK_PAIRS, Context, Method, Param, ParameterError
from ...kernels.psm import DeviceLines, DeviceMap, row_segments, step1_project, step2_counts
from .multilevel_map import STORAGES, MultiLevelMap, render_multilevel_map
from ...registry import register
from ...segments import Segments, blocks
from ...shading import Shading, shade_point_samples, shade_segments
from ...shadow_maps import BIAS_PARAMS, SELF_TEST, DepthBias, fit_frame, larger_end_bias, receiver_texel
from ...visibility import shadow_ray_visibility

# Share of critical points without a partner in the other map above which
# the result carries a warning (the two ends see different objects, §5).
UNMATCHED_WARNING = 0.05
# A matched silhouette point is sampled within one cell of the true edge in
# each map, so its two recorded points lie about one cell's footprint apart,
# over the cosine of the surface's inclination to the rays: 2 cells admits
# inclinations up to 60 degrees. In cells (columns: both points lie in the
# row's plane), so the world tolerance grows as the resolution falls (§5).
# No tolerance pairs two different silhouettes (a box's edges a box's
# height apart): that failure is the method's, and is measured.
DEFAULT_TOLERANCE = 2.0


# Peak memory of the two multi-level maps of the sampled mode, per cell of each, at one record per cell
# (offsets, the record, the ray casting's buffers). Measured (peak RSS, fig15, a few layers): 99 B per cell of
# each map between 1024^2 and 2048^2 cells.
PSM_BYTES_PER_CELL = 100


@register
class PolygonalShadowMap(Method):
    name = "polygonal_shadow_map"
    quality_param = "resolution"
    title = "polygonal shadow map"
    citation = "report §4 (this method); Table 1"
    params = (
        Param("resolution", 300, "build", "cells per side of both shadow maps (Table 1: 100..500)", int,
              minimum=4, maximum=4096),
        Param("max_layers", 256, "build", "most intersections recorded per cell", int, minimum=1, maximum=4096),
        Param("pairing", "report", "build", "report (critical points where a row's element count changes, "
              "paired by their 3-D intersection points within `tolerance`, §4.2) | primitive (per-primitive "
              "runs paired by row, primitive and kind: our improvement)", str, choices=PAIRINGS),
        Param("tolerance", DEFAULT_TOLERANCE, "build", "report pairing: largest distance between the two "
              "recorded 3-D points of one silhouette point, in cells at their depth (§5)", float,
              minimum=0.0, maximum=1e6),
        Param("critical_points", "sampled", "build", "sampled (from the maps' cells, the report's way) | "
              "scanline (rows intersected with the triangles, both ends at once, no maps stored: §5)", str,
              choices=MODES),
        Param("storage", "records", "build", "records (depth, 3-D point, id when needed) | compact (the "
              "4-byte integer depth of §5; points recomputed on demand)", str, choices=STORAGES),
        SELF_TEST,
        *BIAS_PARAMS,
        Param("rows", "nearest", "render", "rows between samples: nearest (the row whose cell holds the point) | "
              "interpolate (shade from the two bracketing rows, weighted linearly)", str,
              choices=("nearest", "interpolate")),
        Param("columns", "continuous", "render", "the point's columns in the maps: continuous (sub-cell) | "
              "snapped (cell centres, the report's indices)", str, choices=("continuous", "snapped")),
        Param("fallback", "rays", "render", "points outside a map (Step 1): rays (random rays toward the "
              "light, as the report says) | exact (exact clipping, an oracle)", str, choices=("rays", "exact")),
        Param("fallback_rays", 16, "render", "rays per fallback point (jittered strata of the light)", int,
              minimum=1, maximum=4096),
        Param("seed", 0, "render", "seed of the fallback rays", int, minimum=0),
        Param("chunk_pairs", 1 << 21, "render", "point x critical-line pairs per vectorized block "
              "(memory against speed; no effect on the result)", int, minimum=1,
              maximum=MAX_CHUNK_PAIRS),
    )
    build_stages = ("shadow map 0", "shadow map 1", "polygonal s.m.")  # scan-line mode: polygonal s.m. only
    render_stages = ("rendering", "shading")

    @classmethod
    def resolve_params(cls, given: dict | None) -> tuple[dict, dict]:
        build, render = super().resolve_params(given)
        where = f"method {cls.name!r}"
        if build["storage"] == "compact":
            if build["critical_points"] == "scanline":
                raise ParameterError(f"{where}, parameter 'storage': compact storage is a layout of the sampled "
                                     "maps; critical_points=scanline stores no maps")
            for name, needs in (("pairing", "primitive"), ("self_test", "id")):
                if build[name] == needs:
                    raise ParameterError(f"{where}, parameter 'storage': the compact 4-byte element keeps no "
                                         f"triangle id, which {name}={needs} needs (use storage=records)")
        if build["pairing"] == "primitive" and build["tolerance"] != DEFAULT_TOLERANCE:
            raise ParameterError(f"{where}, parameter 'tolerance': only pairing=report matches by distance")
        return build, render

    @classmethod
    def estimated_bytes(cls, scene, params: dict) -> int:
        """At least: two multi-level maps of one record per cell and their
        ray casting (sampled critical points); the scan-line mode stores no
        maps. More layers take more, by the scene's depth complexity."""
        if params["critical_points"] != "sampled":
            return 0
        return 2 * params["resolution"] ** 2 * PSM_BYTES_PER_CELL

    def build(self, ctx: Context) -> None:
        p = self.build_params
        scene = ctx.scene
        r = p["resolution"]

        def fitted():
            # the maps include all objects (§4.4 Step 1), so that both ends see each silhouette; the frame is
            # part of the first timed stage's work (map 0's, or the critical points' where no map is made)
            return fit_frame(scene.light, ctx.gbuffer.position, r, scene.triangles.reshape(-1, 3))

        self.frame = None
        ids = p["pairing"] == "primitive" or p["self_test"] == "id"
        self.map0 = self.map1 = None
        self.row_segments = None
        if p["critical_points"] == "sampled":
            for name, s in (("shadow map 0", 0.0), ("shadow map 1", 1.0)):
                with ctx.stage(name) as st:
                    if self.frame is None:
                        self.frame = fitted()
                    mlm = render_multilevel_map(ctx.caster, self.frame, s, p["max_layers"], p["storage"], ids)
                    st.bytes = mlm.nbytes
                    st.detail = mlm.report_model_bytes() | {"layers": mlm.layers}
                if s == 0.0:
                    self.map0 = mlm
                else:
                    self.map1 = mlm
        with ctx.stage("polygonal s.m.") as st:
            if self.frame is None:
                self.frame = fitted()
            # what the kernels read of the maps, on the device (the critical points here, Step 2's cells in
            # the render)
            self.device_maps = ({0.0: DeviceMap(self.map0), 1.0: DeviceMap(self.map1)} if self.map0 is not None
                                else {})
            if p["critical_points"] == "sampled":
                if p["pairing"] == "report":
                    cp0, cp1 = (sampled_counts(m, self.frame, self.device_maps[s])
                                for m, s in ((self.map0, 0.0), (self.map1, 1.0)))
                else:
                    cp0, cp1 = (sampled_runs(m, self.frame, self.device_maps[s], scene.triangle_count)
                                for m, s in ((self.map0, 0.0), (self.map1, 1.0)))
            else:
                seg = scanline_segments(scene.triangles, self.frame)
                cp0 = scanline_points(seg, self.frame, 0.0, p["pairing"])
                cp1 = scanline_points(seg, self.frame, 1.0, p["pairing"])
                self.row_segments = segment_coordinates(seg, self.frame)
                self.segment_offsets = _row_offsets(seg["row"], r)
            if p["pairing"] == "report":
                self.lines, matched0, matched1 = pair_by_points(cp0, cp1, self.frame, p["tolerance"])
            else:
                self.lines, matched0, matched1 = pair_by_primitive(cp0, cp1, scene.triangle_count)
            for k in ("row", "kind", "tri"):
                self.lines[k] = self.lines[k].astype(np.int32)
            self.row_offsets = _row_offsets(self.lines["row"], r)
            # what the render's kernels read, on the device (Step 3's lines)
            self.device_lines = DeviceLines(self.lines, self.row_offsets, ENTER)
            st.bytes = sum(a.nbytes for a in self.lines.values()) + self.row_offsets.nbytes
            if self.row_segments is not None:
                st.bytes += sum(a.nbytes for a in self.row_segments.values()) + self.segment_offsets.nbytes
            st.detail = {"critical_lines": int(len(self.lines["row"])),
                         "critical_points": int(len(cp0["row"]) + len(cp1["row"]))}
            if self.row_segments is not None:
                st.detail["row_segments"] = int(len(self.row_segments["tri"]))
        # diagnostics, outside the timed stages: the map cell's size at the points' median depth, and the
        # critical points unmatched (a point counts when the other map sees its place and holds no partner)
        self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)
        seen0, seen1 = in_view_of(cp0, self.frame, 1.0), in_view_of(cp1, self.frame, 0.0)
        lost0, lost1 = ~matched0 & seen0, ~matched1 & seen1
        total = int(seen0.sum() + seen1.sum())
        unmatched = int(lost0.sum() + lost1.sum())
        self.unmatched_rows = np.zeros(r, dtype=bool)
        self.unmatched_rows[cp0["row"][lost0]] = True
        self.unmatched_rows[cp1["row"][lost1]] = True
        self.info.update({
            "pairing": p["pairing"], "critical_point_mode": p["critical_points"], "storage": p["storage"],
            "critical_lines": int(len(self.lines["row"])), "critical_points_total": total,
            "unmatched_critical_points": unmatched, "unmatched_share": unmatched / total if total else 0.0,
            "out_of_view_critical_points": int((~seen0).sum() + (~seen1).sum()),
            "crossed_line_pairs": crossed_line_pairs(self.lines, self.row_offsets),
            "light_length": float(scene.light.length),
        })
        if scene.has_curved_surfaces:
            self.warnings.append("the scene has curved surfaces: the report's §5 says the polygonal shadow map "
                                 "does not apply to them (rays of one row from the two ends hardly meet the same "
                                 "points); pixels on a curved surface, and pixels whose light changes visibility "
                                 "in a row a curved object cuts, are marked in 'psm_affected'")
        self.ends_disagree = bool(total and unmatched / total > UNMATCHED_WARNING)
        if self.ends_disagree:
            self.warnings.append(f"{unmatched} of {total} critical points have no partner in the other map "
                                 f"(pairing={p['pairing']}): the two ends see different objects or silhouettes "
                                 "(curved surfaces, solids whose side faces only one end sees, a light too long "
                                 "for the method, §5); affected pixels are marked in 'psm_affected'")

    # ------------------------------------------------------------ Step 2

    def _in_front(self, s: float, mlm: MultiLevelMap | None, row, col, p, limit, own, work=None) -> np.ndarray:
        """Elements in front of each point seen from E(s): the records of the
        map cell (sampled: ``kernels.psm.step2_counts``, each cell's list one
        texel read), or the row's segments crossed (scan-line)."""
        r = self.frame.resolution
        counted = work is None
        work = self._work if work is None else work
        if mlm is None:
            counts, pairs = scanline_count_in_front(self.row_segments, self.segment_offsets, self.frame, s, row, p,
                                                    limit, own)
            work["step2_pairs"] += pairs
            return counts
        cell = row * r + np.clip(np.floor(col).astype(np.int64), 0, r - 1)
        counts = step2_counts(self.device_maps[s], cell, limit, own)
        work["step2_pairs"] += int(np.sum(mlm.offsets[cell + 1] - mlm.offsets[cell]))
        if counted:
            self._texel_reads += len(cell)
        return counts

    def _row_segments(self, row, p, p0, p1, limit, own, chunk_pairs):
        """Steps 2-4 for points in map row ``row``: their visible segments,
        the points with crossings, and each point's count at end 1.

        The report's Step 2 counts the critical points left of s0 and of s1
        (n0 - n1 is the number of crossings) and Step 3 then places each
        crossing; here every critical line of the row is tested (a line
        crosses the point's line exactly when s is in (0, 1)), which finds
        the same crossings, and the count starts from the map-0 elements in
        front of the point, so that lines of objects behind it never count."""
        count0 = self._in_front(0.0, self.map0, row, p0, p, limit, own)
        # Steps 3-4 (kernels.psm.row_segments): crossings with the critical lines of the point's row,
        # then the light is visible where no element is in front
        n_lines = self.row_offsets[row + 1] - self.row_offsets[row]
        point, t0, t1, final, has_events, crossings = row_segments(self.device_lines, row, p0, p1, limit, own,
                                                                   count0, blocks(n_lines, chunk_pairs))
        self._work["line_tests"] += int(n_lines.sum())
        self._work["crossings"] += crossings
        return Segments(point, t0, t1, len(row)), has_events, final

    # ------------------------------------------------------------ Step 1's fallback

    def _fallback(self, ctx: Context, out: np.ndarray, fallback: str, rays: int, seed: int):
        """Step 1's other technique for the points outside a map: exact
        clipping's visible segments (indexed 0..len(out)-1), or random rays
        toward the light: one jittered ray per stratum, ``(t, lit)``, shaded
        as point lights (an unbiased estimate of the shading, not only of the
        visibility)."""
        scene, gb = ctx.scene, ctx.gbuffer
        if fallback == "exact":
            seg, _ = exact_visible_segments(scene.light, gb.position[out], scene.triangles, gb.triangle[out])
            return seg, None
        rng = np.random.default_rng(seed)
        t = (np.arange(rays)[None, :] + rng.random((len(out), rays))) / rays
        lit = shadow_ray_visibility(Context(scene, gb.subset(out), ctx.caster, ctx.recorder), t)
        self._work["fallback_rays"] += int(lit.size)
        return None, (t, lit)

    def render(self, ctx: Context, bias_rule: str, bias: float, bias_world: float, rows: str, columns: str, fallback: str, fallback_rays: int,
               seed: int, chunk_pairs: int) -> Shading:
        scene, gb = ctx.scene, ctx.gbuffer
        frame, r = self.frame, self.frame.resolution
        self._work = {"step2_pairs": 0, "line_tests": 0, "crossings": 0, "fallback_rays": 0}
        self._texel_reads = 0  # multi-level map cells whose lists Step 2 reads
        with ctx.stage(self.render_stage) as stage:
            # Step 1: positions in both maps
            c0, row0, z, c1, row1 = step1_project(frame, gb.position)  # MapFrame.project at both ends
            inside = frame.in_range(c0, row0, z) & frame.in_range(c1, row1, z)
            ok = np.nonzero(inside)[0]
            p0, p1, zp = c0[ok], c1[ok], z[ok]
            if columns == "snapped":
                p0, p1 = np.floor(p0) + 0.5, np.floor(p1) + 0.5
            own = gb.triangle[ok] if self.build_params["self_test"] == "id" else None
            depth_bias = DepthBias.of(scene, bias_rule, bias, bias_world)
            position = gb.position[ok]  # the points inside both maps, gathered once
            limit = zp - larger_end_bias(frame, position, gb.normal[ok], zp, depth_bias)
            if rows == "nearest":
                row_sets = [(np.floor(row0[ok]).astype(np.int64), np.ones(len(ok)))]
            else:  # linear between the two rows whose centres bracket the point
                below = np.floor(row0[ok] - 0.5)
                frac = (row0[ok] - 0.5) - below
                lo_row = np.clip(below, 0, r - 1).astype(np.int64)
                hi_row = np.clip(below + 1, 0, r - 1).astype(np.int64)
                row_sets = [(lo_row, 1.0 - frac), (hi_row, frac)]
            out = np.nonzero(~inside)[0]
            fallback_seg, fallback_rays_lit = (self._fallback(ctx, out, fallback, fallback_rays, seed) if out.size
                                               else (None, None))
            visibles, weights, finals = [], [], []
            crossings_touched = np.zeros(len(ok), dtype=bool)
            for k, (row, weight) in enumerate(row_sets):  # one or two rows per point, vectorized over points
                seg, has_events, final = self._row_segments(row, position, p0, p1, limit, own, chunk_pairs)
                crossings_touched |= has_events
                finals.append(final)
                parts = [(ok[seg.point], seg.t0, seg.t1)]
                w = np.zeros(gb.count)
                w[ok] = weight
                if fallback_seg is not None and k == 0:  # fallback points are shaded once, at full weight
                    parts.append((out[fallback_seg.point], fallback_seg.t0, fallback_seg.t1))
                    w[out] = 1.0  # (fallback rays: these rows stay 0 here and are set below)
                if len(parts) == 1:  # already sorted by point (ok is increasing), each non-empty: no sort
                    visibles.append(Segments(*parts[0], gb.count))
                else:
                    visibles.append(Segments.from_arrays(gb.count, *[np.concatenate(x) for x in zip(*parts)]))
                weights.append(w)
            stage.bytes = sum(v.nbytes for v in visibles)
            stage.detail = dict(self._work)
            # the method's own work counts (methods.work); its fallback rays and exact-fallback
            # pairs are counted where they are cast and clipped
            ctx.count(pair_tests=self._work["step2_pairs"] + self._work["line_tests"],
                      crossings=self._work["crossings"], texel_reads=self._texel_reads)
        with ctx.stage("shading") as stage:
            shading = None
            for visible, w in zip(visibles, weights):
                part = shade_segments(scene, gb, visible)
                shading = part.scale(w) if shading is None else shading.add(part, w)
            if fallback_rays_lit is not None:
                t, lit = fallback_rays_lit
                shading.assign(out, shade_point_samples(scene, gb.subset(out), t,
                                                        np.full(t.shape[1], 1.0 / t.shape[1]), lit))
            stage.bytes = shading.radiance.nbytes + shading.irradiance.nbytes
        # diagnostic, not timed: points whose count after the last crossing
        # disagrees with the elements in front of them at end 1 (sampling)
        inconsistent = 0
        for (row, _), final in zip(row_sets, finals):
            count1 = self._in_front(1.0, self.map1, row, p1, position, limit, own, work={"step2_pairs": 0})
            inconsistent += int(np.sum((final > 0) != (count1 > 0)))
        self._mark_affected(scene, gb, ok, row_sets[0][0], crossings_touched)
        self.info.update({"fallback": fallback, "fallback_points": int(out.size),
                          "fallback_share": out.size / gb.count if gb.count else 0.0,
                          "inconsistent_points": int(inconsistent), "rows": rows, "columns": columns,
                          **self._work})
        return shading

    def _mark_affected(self, scene, gb, ok, row, touched) -> None:
        """Pixels the report's §5 limitations reach: in rows with unmatched
        critical points (when many are), on a curved surface, or with
        crossings in a row a curved object cuts."""
        affected = np.zeros(gb.count, dtype=bool)
        if self.ends_disagree:
            affected[ok] = self.unmatched_rows[row]
        curved = np.zeros(scene.triangle_count, dtype=bool)
        for o in scene.objects:
            if o.curved:
                curved[o.first_triangle:o.first_triangle + o.triangle_count] = True
        if curved.any():
            own = gb.triangle[ok]
            affected[ok] |= curved[own]
            lines_tri = self.lines["tri"]
            curved_rows = self.lines["row"][(lines_tri >= 0) & curved[np.maximum(lines_tri, 0)]]
            affected[ok] |= touched & np.isin(row, curved_rows)
        self.extra_images = {"psm_affected": affected}
        self.info["affected_points"] = int(affected.sum())


def _row_offsets(rows: np.ndarray, resolution: int) -> np.ndarray:
    offsets = np.zeros(resolution + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=resolution), out=offsets[1:])
    return offsets
