"""Claims 5 and 13: render times against the light buffer's (36 sections,
Table 2's), as ratios with bootstrap 95% intervals, from interleaved
samples where the store has them."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .fits import ratio_of
from .records import groups, method_cells, report_way, with_timings
from .registry import claim
from .setup import SETUP, ClaimSetup
from .verdicts import Judgement, clean, g3, group, in_band, iv, judge_groups, not_measured

PSM_LB_BELOW = 1.0  # claim 5: "the rendering time is less than the light buffer algorithm": ratio < 1
PSM_LB_RATIO = 0.68  # claim 5: the seed's text ("about 68%"), printed beside, not a band
TABLE2_RATIOS = [2.6 / 3.06, 9.95 / 11.7, 22.48 / 26.4, 40.18 / 49.39, 68.45 / 77.72, 248.87 / 292.31]
TT_SPEEDUP = 10.0  # claim 13: "over 10 times faster"


def _light_buffer_table2(df: pd.DataFrame, s: ClaimSetup = SETUP) -> pd.DataFrame:
    lb = with_timings(method_cells(df, s.light_buffer))
    return lb[[x.get("sectors") == s.light_buffer_sectors for x in lb["setting"]]] if len(lb) else lb


def _paired_for(paired: list[dict], a_method: str, b_method: str, scene: str, size: str) -> dict | None:
    for p in paired or []:
        w, h = (p.get("image_size") or [0, 0])[:2]
        if p.get("method_a") == a_method and p.get("method_b") == b_method and p.get("scene") == scene \
                and f"{w}x{h}" == size:
            return p
    return None


@claim(5, "Moreover, the rendering time is less than the light buffer algorithm. Table 2 shows that the "
       "rendering time with a polygonal shadow map algorithm is about 68% of the rendering time of the "
       "light buffer algorithm. The resolution of the light buffer has 36 sections.",
       "§5 / Table 2",
       rule=lambda s: (
           f"{s.psm} (report's setting) against {s.light_buffer} with sectors={s.light_buffer_sectors} on the "
           "same scene and image size (Table 2's scene and sizes in the claims matrix): the ratio of median "
           "render times with its bootstrap 95% interval, from the two timed interleaved in one process (A B A "
           "B ..., per-pair ratios; bench.claim_inputs) where the store has them, else from the two cells' "
           "samples resampled apart, else unknown. Per pair: confirmed if the whole interval lies below "
           f"{PSM_LB_BELOW:g}; refuted if it lies wholly above; inconclusive otherwise (an unknown interval "
           "included). All pairs confirm: confirmed; any refutes: refuted. The visibility-stage ratio (the "
           "shared shading timed apart) is given beside with its own verdict. The measured ratio is printed "
           f"beside both of the seed's numbers: its text's {PSM_LB_RATIO:.0%} and its Table 2's "
           f"{min(TABLE2_RATIOS):.2f}-{max(TABLE2_RATIOS):.2f}."),
       reading="The seed disagrees with itself: \"about 68%\" in the text, 0.81-0.88 in its own Table 2 "
               "(2.6/3.06 ... 248.87/292.31). Its substance, \"the rendering time is less than the light "
               "buffer algorithm\", is tested; 68% is one implementation's constant on a 1995 machine.")
def claim_psm_vs_light_buffer(df: pd.DataFrame, s: ClaimSetup = SETUP, paired: list[dict] | None = None) -> Judgement:
    psm, lb = with_timings(report_way(method_cells(df, s.psm))), _light_buffer_table2(df, s)
    found = []
    for label, g in groups(psm, ("scene", "size")):
        scene, size = g["scene"].iloc[0], g["size"].iloc[0]
        other = lb[(lb["scene"] == scene) & (lb["size"] == size)]
        if other.empty:
            continue
        pair = _paired_for(paired, s.psm, s.light_buffer, scene, size)
        render = ratio_of(g, other, pair)
        vis = ratio_of(g, other, pair, "visibility_samples")
        verdict = in_band(render["ci"], 0.0, PSM_LB_BELOW)
        because = f"render-time ratio {g3(render['ratio'])}, 95% interval {iv(render['ci'])} ({render['timing']})"
        found.append(group(label, verdict, because, ratio_render=render["ratio"], ratio_render_ci=render["ci"],
                           timing=render["timing"], ratio_visibility=vis["ratio"], ratio_visibility_ci=vis["ci"],
                           verdict_visibility=in_band(vis["ci"], 0.0, PSM_LB_BELOW),
                           psm_render_seconds=g["render_seconds"].median(),
                           light_buffer_render_seconds=other["render_seconds"].median()))
    if not found:
        return not_measured(f"no {s.psm} (report's setting) and {s.light_buffer} with sectors={s.light_buffer_sectors} on the same scene and "
                            "image size")
    judged = judge_groups(found, "(scene, size) pairs")
    ratios = [g["ratio_render"] for g in found if g.get("ratio_render") is not None]
    measured = float(np.median(ratios)) if ratios else np.nan
    judged.numbers.update({"median_ratio_render": clean(measured), "seed_text_ratio": PSM_LB_RATIO,
                           "seed_table2_ratios": clean([min(TABLE2_RATIOS), max(TABLE2_RATIOS)])})
    judged.why += (f" Measured ratio {g3(measured)} (median over {len(found)}) beside the seed's two numbers: its text "
                   f"says about {PSM_LB_RATIO:.0%}, its own Table 2 gives {min(TABLE2_RATIOS):.2f}-"
                   f"{max(TABLE2_RATIOS):.2f}: the seed disagrees with itself, so the substance (\"less than the "
                   "light buffer\") is what is tested.")
    return judged


@claim(13, "The overall improvement makes the technique achieve over 10 times faster than the linear light "
       "buffer algorithm.",
       "§3.2, of Tanaka-Takahashi",
       rule=lambda s: (
           f"{s.tanaka_takahashi} against {s.light_buffer} with sectors={s.light_buffer_sectors} on the "
           f"complexity and clutter series, same scene and image size: the render-time speed-up with its "
           f"bootstrap 95% interval; confirmed if it lies wholly ≥ {TT_SPEEDUP:g}, refuted if wholly below; "
           f"not measured without {s.tanaka_takahashi} records (the method is not implemented yet)."),
       reading="A speed-up that must hold as scenes grow: measured on the complexity and clutter series, "
               "not on one 20-triangle scene.")
def claim_tanaka_takahashi(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    tt, lb = method_cells(df, s.tanaka_takahashi), _light_buffer_table2(df, s)
    family = lambda name: any(name.startswith(f + "_") for f in s.complexity_families)  # noqa: E731
    tt = tt[tt["scene"].map(family)] if len(tt) else tt
    if tt.empty:
        return not_measured(f"no {s.tanaka_takahashi} records on the complexity and clutter series (the "
                            "Tanaka-Takahashi buffer is not implemented yet)")
    tt = with_timings(tt)
    found = []
    for label, g in groups(tt, ("scene", "size")):
        other = lb[(lb["scene"] == g["scene"].iloc[0]) & (lb["size"] == g["size"].iloc[0])]
        if other.empty:
            continue
        r = ratio_of(other, g, None)  # light buffer over Tanaka-Takahashi: the speed-up
        verdict = in_band(r["ci"], TT_SPEEDUP, math.inf)
        found.append(group(label, verdict, f"speed-up {g3(r['ratio'])}, 95% interval {iv(r['ci'])}",
                           speedup_render=r["ratio"], speedup_ci=r["ci"], timing=r["timing"]))
    if not found:
        return not_measured(f"no {s.light_buffer} with sectors={s.light_buffer_sectors} on a scene and size "
                            f"{s.tanaka_takahashi} ran on")
    return judge_groups(found, "(scene, size) pairs")
