"""Claims 6, 7 and 12: what the map resolution does to the image and the
memory: aliasing below 200 (FLIP against exact), the bytes of a 500² map,
and artifacts that a higher resolution may show."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .records import (MIN_SWEEP, RMSE_VISIBILITY_EXACT, groups, is_report_way, method_cells, per_value, psm_sweeps,
                      scored, stage_named, with_param)
from .registry import claim
from .setup import REPORT_WAY_RULE, SETUP, ClaimSetup
from .verdicts import CONFIRMED, INCONCLUSIVE, REFUTED, Judgement, clean, g3, group, judge_report_way, not_measured

FLIP_COLUMN = "flip_radiance_exact_penumbra"  # claim 6: "obvious" is perceptual: FLIP against exact clipping
ALIAS_RESOLUTION = 200
# claim 6: "obvious". FLIP's paper and documentation state no value of the mean that marks a visible
# or an obvious difference (its authors recommend the mean as the one number: research.nvidia.com's FLIP
# page, "Hindsight"). The threshold is therefore a citable colour-difference convention, put through FLIP
# itself: one just-noticeable difference in CIELAB, Delta E*ab = 2.3 (Sharma, Digital Color Imaging
# Handbook, CRC 2003, after Mahy et al., Color Res. Appl. 19(2), 1994), as a uniform difference between
# two grey patches at this project's viewing condition (results.image_metrics.FLIP_PPD), scores LDR-FLIP
# 0.1031 (the same at L* 30, 50 and 70; tests/test_claims.py recomputes it). A penumbra whose mean FLIP
# is below that differs, on average, by less than a viewer can just notice, so not obviously.
JND_DELTA_E = 2.3
OBVIOUS_FLIP = 0.103
MEMORY_RESOLUTION = 500
MEMORY_BYTES = 10_000_000  # claim 7: "10 Mbytes" (decimal: 500^2 cells x 40 bytes is exactly 1e7)
HIGH_RESOLUTION, RISE_TOLERANCE, MONOTONE_SWEEP = 1000, 0.05, 5  # claim 12


def _rises(res: np.ndarray, err: np.ndarray) -> list[dict]:
    """Resolutions whose error exceeds the best error at any lower resolution
    by more than RISE_TOLERANCE."""
    best = np.minimum.accumulate(err)
    out = []
    for i in range(1, len(res)):
        if err[i] > (1 + RISE_TOLERANCE) * best[i - 1]:
            lower = int(res[:i][np.argmin(err[:i])])
            out.append({"from": lower, "to": int(res[i]), "ratio": clean(err[i] / best[i - 1])})
    return out


@claim(6, "For a 256*256 (pixels) image, when the resolution of the shadow map is less than 200*200, the "
       "aliasing problems are obvious.",
       "§4.5",
       rule=lambda s: (
           f"{s.psm} on {s.alias_image_size[0]}x{s.alias_image_size[1]} images, per scene and setting with map "
           f"resolutions below {ALIAS_RESOLUTION}: {FLIP_COLUMN} (LDR-FLIP against exact clipping, the mean over "
           f"penumbra pixels; deterministic). An error is obvious where it is ≥ {OBVIOUS_FLIP:g} (FLIP's score "
           f"for one just-noticeable difference, a uniform Delta E*ab of {JND_DELTA_E:g}). Confirmed if it "
           f"is obvious at every resolution below {ALIAS_RESOLUTION}; refuted if at none; inconclusive "
           f"otherwise. The smallest resolution ≥ {ALIAS_RESOLUTION} is given beside. All scenes confirm: "
           "confirmed; any refutes: refuted. " + REPORT_WAY_RULE),
       reading="\"obvious\" is perceptual, so a perceptual metric (FLIP, which scores the images as a viewer "
               "sees them) decides, on the penumbrae where aliasing shows, as its mean (the number "
               "FLIP's authors recommend: research.nvidia.com/publication/2020-07_FLIP, \"Hindsight\"). "
               "FLIP's paper and documentation tie no value of it to a visible or an obvious difference, "
               f"so the threshold {OBVIOUS_FLIP:g} is FLIP's score for one just-noticeable colour "
               f"difference, a uniform Delta E*ab = {JND_DELTA_E:g} (Sharma, Digital Color Imaging "
               "Handbook, 2003, after Mahy et al. 1994) between grey patches at this project's viewing "
               "condition: a penumbra below it differs on average by less than a viewer can just "
               "notice, so not obviously (a lower bound for \"obvious\"). No knee at 200 is asked for: "
               "the seed says only that below 200 it is obvious.",
       columns=(FLIP_COLUMN,))
def claim_aliasing_below_200(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = with_param(method_cells(df, s.psm), "resolution")
    psm = psm[[list(x) == list(s.alias_image_size) for x in psm["image_size"]]] if len(psm) else psm
    if FLIP_COLUMN not in psm:
        psm = psm.assign(**{FLIP_COLUMN: np.nan})
    psm = psm[psm[FLIP_COLUMN].notna()]
    found = []
    for label, g in groups(psm, ("scene", "size"), without=("resolution",)):
        per = per_value(g, "resolution", [FLIP_COLUMN])[FLIP_COLUMN]
        below, at = per[per.index < ALIAS_RESOLUTION], per[per.index >= ALIAS_RESOLUTION]
        if below.empty:
            continue
        obvious = below >= OBVIOUS_FLIP
        verdict = CONFIRMED if obvious.all() else REFUTED if not obvious.any() else INCONCLUSIVE
        because = (f"FLIP on penumbra pixels below {ALIAS_RESOLUTION}: "
                   + ", ".join(f"{int(r)}: {g3(v)}" for r, v in below.items())
                   + f" ({int(obvious.sum())}/{len(below)} ≥ {OBVIOUS_FLIP:g}, obvious)")
        if not at.empty:
            because += f"; at {int(at.index[0])}: {g3(at.iloc[0])} ({'obvious' if at.iloc[0] >= OBVIOUS_FLIP else 'not obvious'})"
        found.append(group(label, verdict, because, resolutions_below=below.index.to_numpy(), flip_below=below.to_numpy(),
                           resolutions_at_or_above=at.index.to_numpy(), flip_at_or_above=at.to_numpy(),
                           obvious_from=OBVIOUS_FLIP, report_way=is_report_way(g)))
    if not found:
        return not_measured(f"no {s.psm} cells with {FLIP_COLUMN} on {s.alias_image_size[0]}x{s.alias_image_size[1]} "
                            f"images at map resolutions below {ALIAS_RESOLUTION} (one scene and setting)")
    return judge_report_way(found, "scenes")


@claim(7, "For a 500*500 resolution shadow map, if each cell has more than one element, it requires at least "
       "10 Mbytes.",
       "§4.5",
       rule=f"The claim is arithmetic ({MEMORY_RESOLUTION}² cells x 40 bytes = {MEMORY_BYTES / 1e6:g} MB at one "
            f"element each); what is measured is whether the scenes' {MEMORY_RESOLUTION}² maps meet its premise "
            "(the 'shadow map 0' stage's records per cell, mean) and what a map takes in the 40-byte layout and in "
            f"ours. Confirmed if the maps with > 1 record per cell need ≥ {MEMORY_BYTES / 1e6:g} MB "
            f"({MEMORY_BYTES:,} bytes) in the 40-byte layout (the arithmetic makes a refutation impossible once the "
            "premise holds); inconclusive if no map meets the premise.",
       reading="Bytes are deterministic: no interval.")
def claim_memory_500(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = with_param(method_cells(df, s.psm), "resolution")
    cells = []
    for _, r in psm[psm["resolution"] == MEMORY_RESOLUTION].iterrows():
        detail = (stage_named(r["stages"], "shadow map 0") or {}).get("detail") or {}
        if not isinstance(detail.get("records"), (int, float)):
            continue
        cells.append({"cell": f"{r['scene']} {r['size']}", "records": detail["records"],
                      "records_per_cell": detail["records"] / MEMORY_RESOLUTION ** 2,
                      "bytes_report_40": detail.get("bytes_report_40", 40 * detail["records"]),
                      "bytes_ours": detail.get("bytes_ours")})
    if not cells:
        return not_measured(f"no {s.psm} cell at resolution {MEMORY_RESOLUTION} with the 'shadow map 0' stage's "
                            "record counts")
    numbers = {"maps": clean(cells), "threshold_bytes": MEMORY_BYTES}
    premise = [c for c in cells if c["records_per_cell"] > 1]
    if not premise:
        most = max(cells, key=lambda c: c["records_per_cell"])
        return Judgement(INCONCLUSIVE, f"no {MEMORY_RESOLUTION}² map holds more than one record per cell (most: "
                                       f"{most['records_per_cell']:.2f}, {most['bytes_report_40'] / 1e6:.2f} MB "
                                       f"in 40-byte records, {g3((most['bytes_ours'] or 0) / 1e6)} MB in ours), "
                                       "so the claim's premise "
                                       "is not met.", numbers)
    short = [c for c in premise if c["bytes_report_40"] < MEMORY_BYTES]
    if short:
        return Judgement(REFUTED, f"{short[0]['cell']} holds {short[0]['records_per_cell']:.2f} records per cell in "
                                  f"{short[0]['bytes_report_40'] / 1e6:.2f} MB of 40-byte records.", numbers)
    least = min(premise, key=lambda c: c["bytes_report_40"])
    ours = least["bytes_ours"]
    return Judgement(CONFIRMED, f"every one of {len(premise)} {MEMORY_RESOLUTION}² map(s) with > 1 record per cell "
                                f"needs ≥ {least['bytes_report_40'] / 1e6:.1f} MB in 40-byte records (ours: "
                                f"{g3(ours / 1e6 if ours else None)} MB).", numbers)


@claim(12, "Worst, even though a given resolution would give good results, another higher resolution may show "
       "other artifacts.",
       "§5",
       rule=lambda s: (
           f"{s.psm} resolution sweeps (≥ {MIN_SWEEP} resolutions): {RMSE_VISIBILITY_EXACT} against resolution. "
           "Confirmed if in "
           f"some sweep a higher resolution's error exceeds the best error at lower resolutions by > "
           f"{RISE_TOLERANCE:.0%} (the rises are listed); refuted if no sweep rises and one has ≥ "
           f"{MONOTONE_SWEEP} resolutions reaching {HIGH_RESOLUTION}; inconclusive otherwise. " + REPORT_WAY_RULE),
       reading="\"may show\": one counter-example confirms it; errors are deterministic.")
def claim_higher_resolution_artifacts(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in psm_sweeps(scored(df), "resolution", s=s):
        per = per_value(g, "resolution", [RMSE_VISIBILITY_EXACT])
        res, err = per.index.to_numpy(float), per[RMSE_VISIBILITY_EXACT].to_numpy()
        rises = _rises(res, err)
        found.append({"group": label, "resolutions": clean(res), "errors": clean(err), "rises": rises,
                      "report_way": is_report_way(g)})
    if not found:
        psm = with_param(method_cells(df, s.psm), "resolution")
        return not_measured(f"no {s.psm} resolution sweep with ≥ {MIN_SWEEP} resolutions",
                            highest_resolution=clean(psm["resolution"].max()) if len(psm) else None)
    mine = [g for g in found if g.pop("report_way")]  # the report's claim about its own method decides
    others = [g for g in found if g not in mine]
    if not mine:
        return not_measured(f"no {s.psm} resolution sweep with the report's own setting",
                            other_settings=others)
    numbers = {"sweeps": mine, "other_settings": others}
    found = mine
    rising = [g for g in found if g["rises"]]
    if rising:
        r = rising[0]["rises"][0]
        return Judgement(CONFIRMED, f"{len(rising)}/{len(found)} sweeps have a higher resolution with a larger "
                                    f"error, e.g. {rising[0]['group']}: {r['to']} is {r['ratio']:.3g}x the error "
                                    f"at {r['from']}.", numbers)
    if any(len(g["resolutions"]) >= MONOTONE_SWEEP and max(g["resolutions"]) >= HIGH_RESOLUTION for g in found):
        return Judgement(REFUTED, f"the error never rises by more than {RISE_TOLERANCE:.0%} with resolution in "
                                  f"{len(found)} sweep(s), one of ≥ {MONOTONE_SWEEP} resolutions.", numbers)
    return Judgement(INCONCLUSIVE, f"no rise in {len(found)} sweep(s), but none has ≥ {MONOTONE_SWEEP} "
                                   f"resolutions reaching {HIGH_RESOLUTION}.", numbers)
