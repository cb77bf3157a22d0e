"""Claims 5 and 13: render times against the light buffer's (36 sections,
Table 2's), as ratios with bootstrap 95% intervals, from interleaved
samples where the store has them. Claim 5 pools Table 2's sizes into one
ratio (``fits.pooled_ratio_ci``)."""

from __future__ import annotations

import math

import pandas as pd

from .fits import geometric_mean, pooled_ratio_ci, ratio_of, ratio_stratum
from .records import groups, method_cells, report_way, setting_key, with_timings
from .registry import claim
from .setup import SETUP, ClaimSetup
from .verdicts import VERDICTS, Judgement, clean, g3, group, in_band, iv, judge_groups, not_measured

PSM_LB_BELOW = 1.0  # claim 5: "the rendering time is less than the light buffer algorithm": ratio < 1
PSM_LB_RATIO = 0.68  # claim 5: the seed's text ("about 68%"), printed beside, not a band
# claim 5: the seed's Table 2, image size -> (polygonal shadow map, linear light buffer) rendering seconds
TABLE2 = {100: (2.6, 3.06), 200: (9.95, 11.7), 300: (22.48, 26.4), 400: (40.18, 49.39), 500: (68.45, 77.72),
          1000: (248.87, 292.31)}
TABLE2_RATIOS = [p / lb for p, lb in TABLE2.values()]
TT_SPEEDUP = 10.0  # claim 13: "over 10 times faster"


def _light_buffer_table2(df: pd.DataFrame, s: ClaimSetup = SETUP) -> pd.DataFrame:
    lb = with_timings(method_cells(df, s.light_buffer))
    return lb[[x.get("sectors") == s.light_buffer_sectors for x in lb["setting"]]] if len(lb) else lb


def _paired_for(paired: list[dict], a_cells: pd.DataFrame, b_cells: pd.DataFrame, a_method: str, b_method: str,
                scene: str, size: str) -> dict | None:
    """The interleaved timing of these two cells: the pair whose record keys
    are theirs where the table has keys, else the first of the two methods
    on the scene and size."""
    keys_a = set(a_cells["key"]) if "key" in a_cells else None
    keys_b = set(b_cells["key"]) if "key" in b_cells else None
    for p in paired or []:
        w, h = (p.get("image_size") or [0, 0])[:2]
        if p.get("method_a") == a_method and p.get("method_b") == b_method and p.get("scene") == scene \
                and f"{w}x{h}" == size:
            if keys_a is not None and keys_b is not None and "key_a" in p and "key_b" in p \
                    and (p["key_a"] not in keys_a or p["key_b"] not in keys_b):
                continue
            return p
    return None


def _table2_size(image_size) -> int | None:
    w, h = (list(image_size) + [0, 0])[:2]
    return int(w) if w == h and int(w) in TABLE2 else None


def _pairs(psm: pd.DataFrame, lb: pd.DataFrame, paired, s: ClaimSetup) -> list[dict]:
    """Per (scene, size, PSM setting) with a light-buffer cell of Table 2's
    setting beside it: both ratios (render, visibility) with their
    intervals and the samples they came from (``strata``)."""
    out = []
    for label, g in groups(psm, ("scene", "size")):
        scene, size = g["scene"].iloc[0], g["size"].iloc[0]
        other = lb[(lb["scene"] == scene) & (lb["size"] == size)]
        if other.empty:
            continue
        pair = _paired_for(paired, g, other, s.psm, s.light_buffer, scene, size)
        render, vis = ratio_of(g, other, pair), ratio_of(g, other, pair, "visibility_samples")
        verdict = in_band(render["ci"], 0.0, PSM_LB_BELOW)
        because = f"render-time ratio {g3(render['ratio'])}, 95% interval {iv(render['ci'])} ({render['timing']})"
        entry = group(label, verdict, because, ratio_render=render["ratio"], ratio_render_ci=render["ci"],
                      timing=render["timing"], ratio_visibility=vis["ratio"], ratio_visibility_ci=vis["ci"],
                      verdict_visibility=in_band(vis["ci"], 0.0, PSM_LB_BELOW),
                      psm_render_seconds=g["render_seconds"].median(),
                      light_buffer_render_seconds=other["render_seconds"].median())
        out.append({"entry": entry, "scene": scene, "table2_size": _table2_size(g["image_size"].iloc[0]),
                    "setting": setting_key(g["setting"].iloc[0]),
                    "setting_label": label[len(f"{scene} {size}"):].strip(),
                    "render": ratio_stratum(g, other, pair),
                    "visibility": ratio_stratum(g, other, pair, "visibility_samples"),
                    "points": (render["ratio"], vis["ratio"])})
    return out


def _pooled(found: list[dict], s: ClaimSetup) -> dict:
    """One PSM setting's pairs on Table 2's scene at Table 2's sizes pooled
    into one ratio per measure: the geometric mean over the sizes, its
    interval resampling within each size (``fits.pooled_ratio_ci``)."""
    found = sorted(found, key=lambda f: f["table2_size"])
    sizes = [f["table2_size"] for f in found]
    out = {}
    for i, measure in enumerate(("render", "visibility")):
        ci = pooled_ratio_ci([f[measure] for f in found])
        point = ci[0] if ci else geometric_mean([f["points"][i] for f in found])
        out[measure] = (point, None if ci is None else [ci[1], ci[2]])
    (r, r_ci), (v, v_ci) = out["render"], out["visibility"]
    verdict = in_band(r_ci, 0.0, PSM_LB_BELOW)
    timings = sorted({f["entry"]["timing"] for f in found})
    because = (f"render-time ratio over Table 2's {len(sizes)} size(s) {', '.join(f'{n}²' for n in sizes)} "
               f"{g3(r)}, 95% interval {iv(r_ci)} (geometric mean of the per-size ratios, resampled within each "
               f"size; {'; '.join(timings)}); the rendering stage alone {g3(v)}, {iv(v_ci)}")
    setting = found[0]["setting_label"]
    label = f"{s.table2_scene} at Table 2's sizes" + (f" {setting}" if setting else "")
    return group(label, verdict, because, sizes=sizes, ratio_render=r, ratio_render_ci=r_ci, ratio_visibility=v,
                 ratio_visibility_ci=v_ci, verdict_visibility=in_band(v_ci, 0.0, PSM_LB_BELOW),
                 per_size=[f["entry"] for f in found])


@claim(5, "Moreover, the rendering time is less than the light buffer algorithm. Table 2 shows that the "
       "rendering time with a polygonal shadow map algorithm is about 68% of the rendering time of the "
       "light buffer algorithm. The resolution of the light buffer has 36 sections.",
       "§5 / Table 2",
       rule=lambda s: (
           f"{s.psm} (report's setting) against {s.light_buffer} with sectors={s.light_buffer_sectors} on Table 2's "
           f"scene ({s.table2_scene}) at Table 2's image sizes ({', '.join(f'{n}²' for n in TABLE2)}) the store "
           "has, per PSM setting: one ratio of render times (the whole render, shading included, as Table 2 "
           "times it) over those sizes, the geometric mean of the per-size ratios, with a bootstrap 95% interval "
           "that resamples within each size: per-pair ratios of the two timed interleaved in one process (A B A "
           "B ...; bench.claim_inputs) where the store has them, else the two cells' samples resampled apart; "
           "unknown without samples. Confirmed if the whole interval lies below "
           f"{PSM_LB_BELOW:g}; refuted if it lies wholly above; inconclusive otherwise (an unknown interval "
           "included). Several PSM settings: all confirm: confirmed; any refutes: refuted. Beside, not "
           "deciding: the same for the rendering stage alone (the shared shading timed apart), each size's own "
           "ratio and interval, and the pairs on other scenes and sizes (other_pairs). The measured ratio is "
           f"printed beside both of the seed's numbers: its text's {PSM_LB_RATIO:.0%} and its Table 2's "
           f"{min(TABLE2_RATIOS):.2f}-{max(TABLE2_RATIOS):.2f} ({geometric_mean(TABLE2_RATIOS):.2f} pooled the "
           "same way)."),
       reading=("\"Moreover, the rendering time is less than the light buffer algorithm\" is said of the "
                "method, and \"Table 2 shows that the rendering time with a polygonal shadow map algorithm is "
                "about 68% of the rendering time of the light buffer algorithm\" gives one number for the whole "
                "table, its six sizes together: so one ratio over Table 2's sizes decides, not each size apart. "
                "Table 2 is \"The rendering time of two algorithms\"; in Table 1 \"rendering\" is the one "
                "column after the three builds (\"after the shadow maps have been constructed, the rendering "
                "time of shadows ...\"), so it holds the whole render, shading included: the whole render "
                "decides and the rendering stage alone is given beside. The seed disagrees with itself: "
                "\"about 68%\" in the text, 0.81-0.88 in its own Table 2 (2.6/3.06 ... 248.87/292.31); its "
                "substance, \"less than the light buffer\", is tested; 68% is one implementation's constant "
                "on a 1995 machine."))
def claim_psm_vs_light_buffer(df: pd.DataFrame, s: ClaimSetup = SETUP, paired: list[dict] | None = None) -> Judgement:
    psm, lb = with_timings(report_way(method_cells(df, s.psm))), _light_buffer_table2(df, s)
    pairs = _pairs(psm, lb, paired, s)
    decides = [p["scene"] == s.table2_scene and p["table2_size"] is not None for p in pairs]
    table2 = [p for p, d in zip(pairs, decides) if d]
    others = [p["entry"] for p, d in zip(pairs, decides) if not d]
    if not table2:
        return not_measured(f"no {s.psm} (report's setting) and {s.light_buffer} with "
                            f"sectors={s.light_buffer_sectors} on Table 2's scene {s.table2_scene} at one of Table "
                            f"2's image sizes ({', '.join(f'{n}x{n}' for n in TABLE2)})", other_pairs=others)
    by_setting: dict[str, list[dict]] = {}
    for p in table2:
        by_setting.setdefault(p["setting"], []).append(p)
    judged = judge_groups([_pooled(found, s) for _, found in sorted(by_setting.items())], "PSM settings")
    measured = judged.numbers["groups"][0]["ratio_render"]
    judged.numbers.update({"other_pairs": others, "seed_text_ratio": PSM_LB_RATIO,
                           "seed_table2_ratios": clean([min(TABLE2_RATIOS), max(TABLE2_RATIOS)]),
                           "seed_table2_pooled": clean(geometric_mean(TABLE2_RATIOS))})
    judged.why += (f" Measured ratio {g3(measured)} beside the seed's two numbers: its text says about "
                   f"{PSM_LB_RATIO:.0%}, its own Table 2 gives {min(TABLE2_RATIOS):.2f}-{max(TABLE2_RATIOS):.2f} "
                   f"({geometric_mean(TABLE2_RATIOS):.2f} pooled the same way): the seed disagrees with itself, so "
                   "the substance (\"less than the light buffer\") is what is tested.")
    if others:
        tally = {v: sum(e["verdict"] == v for e in others) for v in VERDICTS}
        judged.why += (f" Other scenes and sizes (not Table 2's, not deciding): {len(others)} pair(s), "
                       + ", ".join(f"{n} {v}" for v, n in tally.items() if n) + ".")
    return judged


@claim(13, "The overall improvement makes the technique achieve over 10 times faster than the linear light "
       "buffer algorithm.",
       "§3.2, of Tanaka-Takahashi",
       rule=lambda s: (
           f"{s.tanaka_takahashi} against {s.light_buffer} with sectors={s.light_buffer_sectors} on the "
           f"complexity and clutter series, same scene and image size: the render-time speed-up with its "
           f"bootstrap 95% interval; confirmed if it lies wholly ≥ {TT_SPEEDUP:g}, refuted if wholly below; "
           f"not measured without {s.tanaka_takahashi} records on those series."),
       reading="A speed-up that must hold as scenes grow: measured on the complexity and clutter series, "
               "not on one 20-triangle scene.")
def claim_tanaka_takahashi(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    tt, lb = method_cells(df, s.tanaka_takahashi), _light_buffer_table2(df, s)
    family = lambda name: any(name.startswith(f + "_") for f in s.complexity_families)  # noqa: E731
    tt = tt[tt["scene"].map(family)] if len(tt) else tt
    if tt.empty:
        return not_measured(f"no {s.tanaka_takahashi} records on the complexity and clutter series")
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
