"""Claims 10 and 11: the seed's hard cases: crossed critical-point orders
(Fig. 19(c), against a control without crossings) and view
interpolation's holes (Fig. 21, on the hole pixels only)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .fits import safe_ratio
from .records import HOLE_COLUMN, groups, method_cells, per_value, report_way, with_param
from .registry import claim
from .setup import REPORT_WAY_RULE, SETUP, ClaimSetup
from .verdicts import CONFIRMED, INCONCLUSIVE, REFUTED, Judgement, g3, group, judge_groups, not_measured

# claim 10's error: the 99th percentile of |visibility error| against exact. The RMSE at one map resolution
# is decided by whether an image row falls in the sliver of a map row at a shadow edge parallel to the light
# (one full-width line of pixels, rows = nearest: fig19c 0.0039 at map 300, 0.0220 at 310); at 256x256 one
# image row is under 0.5% of fig19c's pixels, so the 99th percentile leaves one or two such lines out and
# keeps an error over an area (what mispaired crossings would give: wrong light positions wherever the
# lines cross).
CROSSED_COLUMN = "p99_visibility_exact"
CROSSED_FACTOR, CROSSED_FAIL = 2.0, 3.0  # claim 10: fig19c's error over its control's (no crossings)
CROSSED_MIN_RESOLUTION = 200  # claim 10 is judged where the seed deems the maps adequate (claim 6: < 200 aliases)
HOLE_FACTOR = 2.0  # claim 11: view interpolation's hole error over point shadow maps' at its positions


@claim(10, "As the scene becomes more complicated, critical points in the two shadow maps might have different "
       "orders. At this moment, care must be taken to properly pair the light positions found in Step 3. "
       "[...] Figure 19(c) is a case where the order of some critical points are crossed as explained in "
       "Figure 17.",
       "§4.4-4.5 / Fig. 17, 19(c)",
       rule=lambda s: (
           f"{s.psm} (report's setting) on {s.crossed_scene} against its control {s.crossed_control} (the same "
           "floor and blockers, moved apart so that no plane through the light meets both: none of their critical "
           "lines cross), per image size, over the map resolutions >= "
           f"{CROSSED_MIN_RESOLUTION} both scenes have: the crossed scene must have more crossed line pairs than "
           "the control at each (info['crossed_line_pairs']; the control keeps only the high blocker's crossings "
           "with the floor's edges, which shade no point; else inconclusive); then the median over those "
           f"resolutions of {CROSSED_COLUMN} (the 99th percentile of the visibility error against exact) on "
           f"{s.crossed_scene} over the control's median: confirmed if ≤ {CROSSED_FACTOR}; refuted if > "
           f"{CROSSED_FAIL}; inconclusive otherwise. " + REPORT_WAY_RULE),
       reading="The method handles crossed orders if the same blockers with their orders crossed cost "
               "little more error than without: a control with the same floor and blockers, only placed "
               "apart (scenes/fig19c_control.toml says why each choice). The 99th percentile, not the "
               "RMSE: at one map resolution the RMSE is decided by whether an image row falls in the "
               "sliver of a map row at a shadow edge parallel to the light (one line of pixels; fig19c "
               "0.0039 at map 300, 0.0220 at 310), which crossings do not cause; mispaired crossings "
               "would err over an area. Resolutions below 200 are left out: there the seed itself says "
               "the aliasing is obvious (claim 6): at map 100 the control too is banded along the map's rows "
               "(mean visibility error against exact 0.0054 at 256x256, 0.0018 at map 200), an error "
               "crossings do not cause.",
       columns=(CROSSED_COLUMN,))
def claim_crossed_orders(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = with_param(report_way(method_cells(df, s.psm)), "resolution")
    psm = psm[psm[CROSSED_COLUMN].notna() & (psm["resolution"] >= CROSSED_MIN_RESOLUTION)] if len(psm) else psm
    found = []
    for label, g in groups(psm[psm["scene"].isin((s.crossed_scene, s.crossed_control))], ("size",),
                           without=("resolution",)):
        crossed, control = g[g["scene"] == s.crossed_scene], g[g["scene"] == s.crossed_control]
        shared = sorted(set(crossed["resolution"]) & set(control["resolution"]))
        if not shared:
            continue
        per_crossed = per_value(crossed[crossed["resolution"].isin(shared)], "resolution", [CROSSED_COLUMN])[CROSSED_COLUMN]
        per_control = per_value(control[control["resolution"].isin(shared)], "resolution", [CROSSED_COLUMN])[CROSSED_COLUMN]
        e, c = float(per_crossed.median()), float(per_control.median())
        ratio = safe_ratio(e, c)

        def pairs_at(cells, r):
            return cells[cells["resolution"] == r]["info"].iloc[0].get("crossed_line_pairs")

        pairs = [pairs_at(crossed, r) for r in shared]
        control_pairs = [pairs_at(control, r) for r in shared]
        because = (f"{CROSSED_COLUMN} at map " + ", ".join(
            f"{int(r)}: {g3(per_crossed[r])} against {g3(per_control[r])}" for r in shared)
            + f"; median {g3(e)} is {g3(ratio)}x the control's {g3(c)}; crossed line pairs "
            + ", ".join(f"{g3(a)} against {g3(b)}" for a, b in zip(pairs, control_pairs)))
        counted = all(isinstance(x, (int, float)) for x in pairs + control_pairs)
        if not counted or not all(a > b for a, b in zip(pairs, control_pairs)):
            verdict = INCONCLUSIVE
            because += " (the crossed scene must have more crossed line pairs than the control at every resolution)"
        else:
            verdict = CONFIRMED if ratio <= CROSSED_FACTOR else REFUTED if ratio > CROSSED_FAIL else INCONCLUSIVE
        found.append(group(label, verdict, because, resolutions=shared, error_crossed=per_crossed.to_numpy(),
                           error_control=per_control.to_numpy(), crossed_line_pairs=pairs,
                           control_crossed_line_pairs=control_pairs, median_crossed=e, median_control=c,
                           ratio=ratio))
    if not found:
        return not_measured(f"no {s.psm} cells (report's setting) with {CROSSED_COLUMN} on both {s.crossed_scene} and "
                            f"its control {s.crossed_control} at the same image size and a map resolution >= "
                            f"{CROSSED_MIN_RESOLUTION}")
    return judge_groups(found, "image sizes")


@claim(11, "Comparing to view interpolation, this technique uses a multiple-level shadow map data structure. "
       "This avoids the problems with holes [...] This technique solves the hole problem. An example is "
       "shown in Figure 21.",
       "§5 / Fig. 21",
       rule=lambda s: (
           f"{s.holes_scene}, per image size, on the hole pixels only: exact visibility with and without the "
           "hidden blocker differs there (the mask is stored with the scene's reference, bench.claim_inputs); "
           f"{HOLE_COLUMN} of {s.psm} (report's setting), of {s.view_interpolation} (best of its cells) and of "
           f"{s.point_shadow_maps} at the same light positions (points = views + 2: computed maps, no holes). "
           f"Confirmed if the PSM's is at most the point maps' and view interpolation's is > {HOLE_FACTOR:g}x the "
           "point maps' (its error there is the hole, not its quadrature); without point maps, if the PSM's is "
           f"below 1/{HOLE_FACTOR:g} of view interpolation's; refuted if the PSM's is at or above view "
           "interpolation's; inconclusive otherwise."),
       reading="The hole problem is the shadow of an object neither end sees (§3: \"invisible from the two "
               "end-points, but ... visible from an in-between point\"): measured on exactly the pixels that "
               "object shadows, not on the whole image, whose error is mostly quadrature.",
       columns=(HOLE_COLUMN,))
def claim_holes(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    scene = df[df["scene"] == s.holes_scene]
    if HOLE_COLUMN not in scene:
        scene = scene.assign(**{HOLE_COLUMN: np.nan})
    scene = scene[scene[HOLE_COLUMN].notna()]
    psm, vi = report_way(method_cells(scene, s.psm)), method_cells(scene, s.view_interpolation)
    points = method_cells(scene, s.point_shadow_maps)
    found = []
    for size in sorted(set(psm["size"]) & set(vi["size"])):
        e_psm = float(psm[psm["size"] == size][HOLE_COLUMN].median())
        v, p = vi[vi["size"] == size], points[points["size"] == size]
        views = [x.get("views") for x in v["setting"]]
        same = p[[x.get("points") in {k + 2 for k in views if isinstance(k, int)} for x in p["setting"]]] \
            if len(p) else p
        e_vi = float(v[HOLE_COLUMN].min())
        e_points = float(same[HOLE_COLUMN].median()) if len(same) else np.nan
        n_holes = psm[psm["size"] == size]["hole_pixels"].iloc[0] if "hole_pixels" in psm else np.nan
        because = (f"on the {int(n_holes) if math.isfinite(n_holes) else 'n/a'} hole pixels: {s.psm} {g3(e_psm)}, "
                   f"{s.view_interpolation} {g3(e_vi)} (best of {len(v)}), {s.point_shadow_maps} at the same "
                   f"positions {g3(e_points)}")
        if e_psm >= e_vi:
            verdict = REFUTED
        elif math.isfinite(e_points) and e_psm <= e_points and e_vi > HOLE_FACTOR * e_points:
            verdict = CONFIRMED
        elif not math.isfinite(e_points) and e_psm * HOLE_FACTOR < e_vi:
            verdict = CONFIRMED
        else:
            verdict = INCONCLUSIVE
        found.append(group(f"{s.holes_scene} {size}", verdict, because, psm_hole_error=e_psm,
                           view_interpolation_hole_errors=v[HOLE_COLUMN].to_numpy(), view_interpolation_views=views,
                           point_shadow_maps_hole_error=e_points,
                           point_shadow_maps_points=[x.get("points") for x in same["setting"]] if len(same) else []))
    if not found:
        return not_measured(f"no {s.psm} (report's setting) and {s.view_interpolation} cells on {s.holes_scene} with "
                            f"{HOLE_COLUMN} (the store's hole mask, bench.claim_inputs) at the same image size")
    return judge_groups(found, "image sizes")
