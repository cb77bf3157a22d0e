"""The polygonal shadow map (the report's method, §4).

1. Two multi-level shadow maps, at end 0 and end 1, in the shared
   light-aligned frame: row i of both is the same plane through the light's
   line, and a fixed point's column moves linearly with the light position.
2. Critical points (§4.2): along each row, where a primitive's run of cells
   begins (entering, at the run's left cell edge) and ends (leaving, at its
   right edge). A critical line joins a critical point of map 0 to the one of
   the same primitive, row and kind in map 1: pairing by primitive keeps
   crossed orders (Fig. 17) right. Points seen in one map only are counted
   as unmatched and dropped (the sampling problem of §5).
3. Rendering (§4.4): a point's row i and columns p0, p1 in the two maps; its
   line (p0, p1) crosses the critical line (a0, a1) at
   ``s = (a0 - p0) / ((a0 - p0) + (p1 - a1))`` (Step 3). Only critical lines
   nearer the light than the point (depth < point depth - bias) count: at
   the crossing, the primitive's edge, the point and E(s) are collinear, so
   a nearer edge lies between them. Each crossing enters or leaves one
   primitive's shadow; starting from the number of map-0 records in front of
   the point (Step 2), the light is visible where the count is zero
   (Step 4); the visible segments go to the shared shading (Step 5).

Depth test and bias: a record or critical line occludes a point when its
planar depth is below the point's by more than ``bias`` cells of depth
(slope-scaled: ``bias * texel(depth) * (1 + tan incidence)``) and it is not
the point's own triangle. Rows between samples: ``rows = nearest`` (the
row whose cell contains the point, the report's way) or ``interpolate``
(the shading from the two rows whose centres bracket the point, blended
linearly: twice the rendering work). Points outside either map (Step 1) fall back
to exact clipping, counted in ``info['fallback_points']``.
"""

from __future__ import annotations

import numpy as np

from ..clipping import exact_visible_segments
from ..interface import Context, Method, Param
from ..registry import register
from ..segments import Segments, expand_ranges
from ..shading import Shading, shade_segments
from ..shadow_maps import MultiLevelMap, fit_frame, receiver_texel, render_multilevel_map, slope_scaled_bias

ENTER, LEAVE = 0, 1
# Share of critical points without a partner in the other map above which
# the result carries a warning (the two ends see different objects, §5).
UNMATCHED_WARNING = 0.05


def critical_points(mlm: MultiLevelMap, resolution: int) -> dict[str, np.ndarray]:
    """Per row and primitive: the entering edge (first cell of its run) and
    the leaving edge (one past its last cell), with the depth there."""
    r = resolution
    cell = np.repeat(np.arange(r * r), np.diff(mlm.offsets))
    row, col = cell // r, cell % r
    tri = mlm.triangle.astype(np.int64)
    order = np.lexsort((col, tri, row))
    row, col, tri, depth = row[order], col[order], tri[order], mlm.depth[order].astype(np.float64)
    if row.size == 0:
        empty = np.zeros(0)
        return {"row": empty.astype(np.int64), "tri": empty.astype(np.int64), "kind": empty.astype(np.int64),
                "col": empty, "depth": empty}
    first = np.ones(row.size, dtype=bool)
    first[1:] = (row[1:] != row[:-1]) | (tri[1:] != tri[:-1])
    last = np.ones(row.size, dtype=bool)
    last[:-1] = first[1:]
    return {
        "row": np.concatenate([row[first], row[last]]),
        "tri": np.concatenate([tri[first], tri[last]]),
        "kind": np.concatenate([np.full(first.sum(), ENTER), np.full(last.sum(), LEAVE)]),
        "col": np.concatenate([col[first].astype(np.float64), col[last] + 1.0]),
        "depth": np.concatenate([depth[first], depth[last]]),
    }


def critical_lines(cp0: dict, cp1: dict, triangles: int) -> tuple[dict, int, int]:
    """Pair map-0 and map-1 critical points by (row, primitive, kind)."""
    key0 = (cp0["row"] * triangles + cp0["tri"]) * 2 + cp0["kind"]
    key1 = (cp1["row"] * triangles + cp1["tri"]) * 2 + cp1["kind"]
    common, i0, i1 = np.intersect1d(key0, key1, assume_unique=True, return_indices=True)
    order = np.argsort(cp0["row"][i0], kind="stable")
    i0, i1 = i0[order], i1[order]
    lines = {"row": cp0["row"][i0], "tri": cp0["tri"][i0], "kind": cp0["kind"][i0], "a0": cp0["col"][i0],
             "a1": cp1["col"][i1], "depth": 0.5 * (cp0["depth"][i0] + cp1["depth"][i1])}
    unmatched = len(key0) + len(key1) - 2 * len(common)
    return lines, unmatched, len(key0) + len(key1)


@register
class PolygonalShadowMap(Method):
    name = "polygonal_shadow_map"
    title = "polygonal shadow map"
    citation = "report §4 (this method); Table 1"
    params = (
        Param("resolution", 300, "build", "cells per side of both shadow maps (Table 1: 100..500)", int,
              minimum=4, maximum=4096),
        Param("max_layers", 256, "build", "most intersections recorded per cell", int, minimum=1, maximum=4096),
        Param("bias", 1.5, "render", "depth bias in cells, scaled by 1 + tan(incidence)", float, minimum=0.0),
        Param("rows", "nearest", "render", "rows between samples: nearest (the row whose cell holds the point) | "
              "interpolate (shade from the two bracketing rows, weighted linearly)", str,
              choices=("nearest", "interpolate")),
        Param("chunk_pairs", 1 << 21, "render", "point x critical-line pairs per vectorized block "
              "(memory against speed; no effect on the result)", int, minimum=1),
    )
    build_stages = ("shadow map 0", "shadow map 1", "polygonal s.m.")

    def build(self, ctx: Context) -> None:
        p = self.build_params
        scene = ctx.scene
        r = p["resolution"]
        self.frame = fit_frame(scene.light, ctx.gbuffer.position, r)
        self.info["texel_size"] = receiver_texel(self.frame, ctx.gbuffer.position)
        with ctx.stage("shadow map 0") as st:
            self.map0 = render_multilevel_map(ctx.caster, self.frame, 0.0, p["max_layers"])
            st.bytes = self.map0.nbytes
            st.detail = self.map0.report_model_bytes() | {"layers": self.map0.layers}
        with ctx.stage("shadow map 1") as st:
            self.map1 = render_multilevel_map(ctx.caster, self.frame, 1.0, p["max_layers"])
            st.bytes = self.map1.nbytes
            st.detail = self.map1.report_model_bytes() | {"layers": self.map1.layers}
        with ctx.stage("polygonal s.m.") as st:
            cp0 = critical_points(self.map0, r)
            cp1 = critical_points(self.map1, r)
            self.lines, unmatched, total = critical_lines(cp0, cp1, scene.triangle_count)
            self.row_offsets = np.zeros(r + 1, dtype=np.int64)
            np.cumsum(np.bincount(self.lines["row"], minlength=r), out=self.row_offsets[1:])
            st.bytes = sum(a.nbytes for a in self.lines.values()) + self.row_offsets.nbytes
            st.detail = {"critical_lines": int(len(self.lines["row"])), "unmatched_critical_points": unmatched,
                         "critical_points": total}
        self.info.update({"critical_lines": int(len(self.lines["row"])), "unmatched_critical_points": unmatched})
        if scene.has_curved_surfaces:
            self.warnings.append("the scene has curved surfaces: the report's §5 says the polygonal shadow map "
                                 "does not apply to them (rays of one row from the two ends hardly meet the same "
                                 "points); pixels on a curved surface, and pixels whose light changes visibility in a row "
                                 "a curved object cuts, are marked in 'psm_affected'")
        self.ends_disagree = bool(total and unmatched / total > UNMATCHED_WARNING)
        if self.ends_disagree:
            self.warnings.append(f"{unmatched} of {total} critical points have no partner in the other map: the "
                                 "two ends see different objects (a light too long for the method, §5); "
                                 "affected pixels are marked in 'psm_affected'")
        self.unmatched_rows = np.zeros(r, dtype=bool)
        for cp, other in ((cp0, cp1), (cp1, cp0)):
            k = (cp["row"] * scene.triangle_count + cp["tri"]) * 2 + cp["kind"]
            ko = (other["row"] * scene.triangle_count + other["tri"]) * 2 + other["kind"]
            self.unmatched_rows[cp["row"][~np.isin(k, ko)]] = True

    def _records_in_front(self, mlm: MultiLevelMap, cell: np.ndarray, depth: np.ndarray, bias: np.ndarray,
                          own: np.ndarray) -> np.ndarray:
        point, rec = expand_ranges(mlm.offsets[cell], mlm.offsets[cell + 1] - mlm.offsets[cell])
        front = (mlm.depth[rec] < depth[point] - bias[point]) & (mlm.triangle[rec] != own[point])
        return np.bincount(point[front], minlength=len(cell))

    def _row_segments(self, row, p0, p1, zp, zbias, own, chunk_pairs):
        """Steps 2-4 for points in map row ``row``: their visible segments,
        the points with crossings, and how many disagree with map 1 at s = 1."""
        r = self.frame.resolution
        # Step 2: records in front of the point at end 0 (and end 1, as a check)
        cell0 = row * r + np.clip(np.floor(p0).astype(np.int64), 0, r - 1)
        cell1 = row * r + np.clip(np.floor(p1).astype(np.int64), 0, r - 1)
        count0 = self._records_in_front(self.map0, cell0, zp, zbias, own)
        count1 = self._records_in_front(self.map1, cell1, zp, zbias, own)
        # Step 3: crossings with the critical lines of the point's row
        m = len(row)
        n_lines = self.row_offsets[row + 1] - self.row_offsets[row]
        ends = np.cumsum(n_lines)
        ev_point, ev_s, ev_delta = [], [], []
        start = 0
        while start < m:
            stop = max(start + 1, int(np.searchsorted(ends, (ends[start - 1] if start else 0) + chunk_pairs,
                                                      side="right")))
            stop = min(stop, m)
            pt, ln = expand_ranges(self.row_offsets[row[start:stop]], n_lines[start:stop])
            pt = pt + start
            a0, a1 = self.lines["a0"][ln], self.lines["a1"][ln]
            nearer = (self.lines["depth"][ln] < zp[pt] - zbias[pt]) & (self.lines["tri"][ln] != own[pt])
            d0 = a0 - p0[pt]
            den = d0 + (p1[pt] - a1)
            with np.errstate(invalid="ignore", divide="ignore"):
                s = np.where(den != 0.0, d0 / den, np.nan)  # den -> 0: parallel, no crossing
            cross = nearer & (s > 0.0) & (s < 1.0)
            enter = self.lines["kind"][ln] == ENTER
            # crossing the left edge from its left, or the right edge from its right, enters the shadow
            delta = np.where(enter == (d0 > 0), 1, -1)
            ev_point.append(pt[cross])
            ev_s.append(s[cross])
            ev_delta.append(delta[cross])
            start = stop
        ev_point = np.concatenate(ev_point) if ev_point else np.zeros(0, np.int64)
        ev_s = np.concatenate(ev_s) if ev_s else np.zeros(0)
        ev_delta = np.concatenate(ev_delta) if ev_delta else np.zeros(0, np.int64)
        # Step 4: the light is visible where no primitive is in front
        order = np.lexsort((ev_s, ev_point))
        ev_point, ev_s, ev_delta = ev_point[order], ev_s[order], ev_delta[order]
        csum = np.cumsum(ev_delta)
        group_start = np.searchsorted(ev_point, ev_point, side="left")
        before = np.where(group_start > 0, csum[group_start - 1], 0)
        running = count0[ev_point] + csum - before  # count after each event
        nxt = np.ones(len(ev_s))
        same_next = np.zeros(len(ev_s), dtype=bool)
        same_next[:-1] = ev_point[1:] == ev_point[:-1]
        nxt[:-1] = np.where(same_next[:-1], ev_s[1:], 1.0)
        has_events = np.zeros(m, dtype=bool)
        has_events[ev_point] = True
        first_s = np.ones(m)
        firsts = np.ones(len(ev_point), dtype=bool)
        firsts[1:] = ev_point[1:] != ev_point[:-1]
        first_s[ev_point[firsts]] = ev_s[firsts]
        seg_point = np.concatenate([np.arange(m), ev_point])
        seg_t0 = np.concatenate([np.zeros(m), ev_s])
        seg_t1 = np.concatenate([np.where(has_events, first_s, 1.0), nxt])
        seg_count = np.concatenate([count0, running])
        final = np.where(has_events, 0, count0)
        last = np.ones(len(ev_point), dtype=bool)
        last[:-1] = ~same_next[:-1]
        final[ev_point[last]] = running[last]
        lit = seg_count <= 0
        segments = Segments.from_arrays(m, seg_point[lit], seg_t0[lit], seg_t1[lit])
        return segments, has_events, len(ev_s), int(np.sum((final > 0) != (count1 > 0)))

    def render(self, ctx: Context, bias: float, rows: str, chunk_pairs: int) -> Shading:
        scene, gb = ctx.scene, ctx.gbuffer
        frame, r = self.frame, self.frame.resolution
        with ctx.stage(self.render_stage) as stage:
            # Step 1: positions in both maps
            c0, row0, z = frame.project(gb.position, 0.0)
            c1, row1, _ = frame.project(gb.position, 1.0)
            inside = frame.in_range(c0, row0, z) & frame.in_range(c1, row1, z)
            ok = np.nonzero(inside)[0]
            p0, p1, zp = c0[ok], c1[ok], z[ok]
            own = gb.triangle[ok]
            b0 = slope_scaled_bias(frame, gb.position[ok], gb.normal[ok], 0.0, zp, bias)
            b1 = slope_scaled_bias(frame, gb.position[ok], gb.normal[ok], 1.0, zp, bias)
            zbias = np.maximum(b0, b1)
            if rows == "nearest":
                row_sets = [(np.floor(row0[ok]).astype(np.int64), np.ones(len(ok)))]
            else:  # linear between the two rows whose centres bracket the point
                below = np.floor(row0[ok] - 0.5)
                frac = (row0[ok] - 0.5) - below
                lo_row = np.clip(below, 0, r - 1).astype(np.int64)
                hi_row = np.clip(below + 1, 0, r - 1).astype(np.int64)
                row_sets = [(lo_row, 1.0 - frac), (hi_row, frac)]
            # Step 1's fallback: exact clipping for points outside the maps
            out = np.nonzero(~inside)[0]
            fallback = None
            if out.size:
                fallback, _ = exact_visible_segments(scene.light, gb.position[out], scene.triangles,
                                                     gb.triangle[out])
            shading, crossings, inconsistent = None, 0, 0
            touched = np.zeros(len(ok), dtype=bool)
            for row, weight in row_sets:  # one or two rows per point, each vectorized over points
                seg, has_events, n_events, bad = self._row_segments(row, p0, p1, zp, zbias, own, chunk_pairs)
                touched |= has_events
                crossings += n_events
                inconsistent += bad
                parts = [(ok[seg.point], seg.t0, seg.t1)]
                if fallback is not None:
                    parts.append((out[fallback.point], fallback.t0, fallback.t1))
                visible = Segments.from_arrays(gb.count, *[np.concatenate(x) for x in zip(*parts)])
                part = shade_segments(scene, gb, visible)
                w = np.ones(gb.count)
                w[ok] = weight
                if shading is None:
                    shading = part
                    shading.irradiance *= w[:, None]
                    shading.radiance *= w[:, None]
                    shading.visibility = shading.visibility * w
                else:
                    shading.irradiance += part.irradiance * w[:, None]
                    shading.radiance += part.radiance * w[:, None]
                    shading.visibility += part.visibility * w
                    shading.work.diffuse_segments += part.work.diffuse_segments
                    shading.work.specular_segments += part.work.specular_segments
                    shading.work.specular_evaluations += part.work.specular_evaluations
            row = row_sets[0][0]
            affected = np.zeros(gb.count, dtype=bool)
            if self.ends_disagree:
                affected[ok] = self.unmatched_rows[row]
            curved = np.zeros(scene.triangle_count, dtype=bool)
            for o in scene.objects:
                if o.curved:
                    curved[o.first_triangle:o.first_triangle + o.triangle_count] = True
            if curved.any():
                # on a curved surface, or with crossings in a row a curved object cuts
                affected[ok] |= curved[own]
                affected[ok] |= touched & np.isin(row, self.lines["row"][curved[self.lines["tri"]]])
            self.extra_images = {"psm_affected": affected}
            self.info.update({"fallback_points": int(out.size), "crossings": int(crossings),
                              "inconsistent_points": int(inconsistent), "affected_points": int(affected.sum()),
                              "rows": rows})
            stage.bytes = visible.nbytes * len(row_sets)
        return shading
