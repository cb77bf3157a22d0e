"""Claims 8 and 9: where the seed says its technique does not apply: curved
surfaces (Fig. 20) and very long lights."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .fits import rank_correlation, safe_ratio
from .records import (MIN_SWEEP, RMSE_VISIBILITY_EXACT, groups, is_report_way, method_cells, per_value, scored,
                      setting_key, unmatched_share)
from .registry import claim
from .setup import PSM_DEFAULTS, REPORT_WAY_RULE, SETUP, ClaimSetup
from .verdicts import (CONFIRMED, INCONCLUSIVE, REFUTED, Judgement, g3, group, judge_groups, judge_report_way,
                       not_measured)

CURVED_FACTOR, CURVED_NONE = 3.0, 1.5  # claim 8: curved error over flat error
LONG_RANK, LONG_FACTOR, LONG_NONE = 0.8, 3.0, 1.2  # claim 9
LONG_CONTROL = 1.5  # claim 9: the error's growth over that of primitive pairing on the same scenes


def _error_by_group(cells: pd.DataFrame) -> dict[tuple, pd.Series]:
    """Per (image size, setting): one cell's row with the median error of the group."""
    keyed = cells.assign(_key=[setting_key(s) for s in cells["setting"]])
    out = {}
    for k, g in keyed.groupby(["size", "_key"]):
        row = g.iloc[0].copy()
        row[RMSE_VISIBILITY_EXACT] = g[RMSE_VISIBILITY_EXACT].median()
        out[k] = row
    return out


@claim(8, "With this technique, non-polygonal objects are allowed but curved surfaces cannot be rendered. [...] "
       "If there are no common critical points, the polygonal shadow map cannot be derived. (Figure 20)",
       "§5 / Fig. 20",
       rule=lambda s: (
           f"{s.psm} {RMSE_VISIBILITY_EXACT} on {s.curved_scene} (a curved sphere blocker) over {s.flat_scene} "
           "(a flat square of the sphere's "
           f"cross-section area), same image size and setting: confirmed if ≥ {CURVED_FACTOR}x in every setting; "
           f"refuted if < {CURVED_NONE}x in any; inconclusive otherwise. {s.box_scene} (a cube of the same "
           "cross-section) beside: whether the failure is curvature's or any outline that differs between the "
           "ends. Unmatched critical-point shares beside. " + REPORT_WAY_RULE),
       reading="Errors against exact clipping are deterministic: no interval.")
def claim_curved_surfaces(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = scored(method_cells(df, s.psm))
    curved = _error_by_group(psm[psm["scene"] == s.curved_scene])
    flat = _error_by_group(psm[psm["scene"] == s.flat_scene])
    box = _error_by_group(psm[psm["scene"] == s.box_scene])
    found = []
    for key in sorted(set(curved) & set(flat)):
        c, f = curved[key], flat[key]
        ratio = safe_ratio(c[RMSE_VISIBILITY_EXACT], f[RMSE_VISIBILITY_EXACT])
        because = (f"curved error {g3(c[RMSE_VISIBILITY_EXACT])} is {g3(ratio)}x the flat blocker's "
                   f"{g3(f[RMSE_VISIBILITY_EXACT])}")
        b = box.get(key)
        box_ratio = safe_ratio(b[RMSE_VISIBILITY_EXACT], f[RMSE_VISIBILITY_EXACT]) if b is not None else np.nan
        if b is not None:
            because += f" (a box of the same extent: {g3(box_ratio)}x)"
        verdict = CONFIRMED if ratio >= CURVED_FACTOR else REFUTED if ratio < CURVED_NONE else INCONCLUSIVE
        setting = c["setting"]
        label = f"{key[0]} (pairing={setting.get('pairing')}, critical_points={setting.get('critical_points')}, " \
                f"resolution={setting.get('resolution')})"
        found.append(group(label, verdict, because, error_curved=c[RMSE_VISIBILITY_EXACT],
                           error_flat=f[RMSE_VISIBILITY_EXACT], ratio=ratio,
                           error_box=b[RMSE_VISIBILITY_EXACT] if b is not None else None, box_over_flat=box_ratio,
                           unmatched_share_curved=unmatched_share(c["info"], c["stages"]),
                           unmatched_share_flat=unmatched_share(f["info"], f["stages"]),
                           unmatched_share_box=unmatched_share(b["info"], b["stages"]) if b is not None else None,
                           report_way=all(setting.get(k) == v for k, v in PSM_DEFAULTS.items())))
    if not found:
        return not_measured(f"no {s.psm} cells on both {s.curved_scene} and {s.flat_scene} at the same setting")
    judged = judge_report_way(found, "settings")
    boxes = [g["box_over_flat"] for g in judged.numbers.get("groups", []) if g.get("box_over_flat") is not None]
    if judged.verdict == CONFIRMED and boxes and min(boxes) >= CURVED_FACTOR:
        judged.why += " The failure is not specific to curvature: a box of the same extent fails as well " \
                      f"({g3(min(boxes))}x the flat blocker's error), its outline from the two ends being " \
                      "different edges."
    return judged


@claim(9, "When a very long linear light source is used, the two end shadow maps may not see all the same "
       "objects. In this case, our technique does not apply.",
       "§5",
       rule=lambda s: (
           f"{s.psm} (the method's default setting) on {s.long_light_prefix}* scenes, per image size "
           f"(≥ {MIN_SWEEP} lengths from info['light_length']): {RMSE_VISIBILITY_EXACT} against length. "
           f"Confirmed if the rank correlation is ≥ {LONG_RANK}, "
           f"the longest light's error ≥ {LONG_FACTOR}x the shortest's and, where primitive pairing ran on the "
           f"same scenes (the control: a longer light widens every penumbra), that growth ≥ {LONG_CONTROL}x the "
           f"control's; refuted if the growth is ≤ {LONG_NONE}x; inconclusive otherwise. Unmatched shares per "
           "length beside."),
       reading="Errors against exact clipping are deterministic: no interval.")
def claim_long_lights(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = scored(method_cells(df, s.psm))
    psm = psm[psm["scene"].str.startswith(s.long_light_prefix)]
    psm = psm.assign(light_length=[i.get("light_length", np.nan) for i in psm["info"]],
                     unmatched=[unmatched_share(i, s) for i, s in zip(psm["info"], psm["stages"])])
    found, controls = [], []
    for label, g in groups(psm, ("size",)):
        per = per_value(g, "light_length", [RMSE_VISIBILITY_EXACT, "unmatched"])
        if len(per) < MIN_SWEEP:
            continue
        lengths, err = per.index.to_numpy(float), per[RMSE_VISIBILITY_EXACT].to_numpy()
        rho = rank_correlation(lengths, err)
        growth = safe_ratio(err[-1], err[0])
        entry = dict(light_lengths=lengths, errors=err, unmatched_shares=per["unmatched"].to_numpy(),
                     rank_correlation=rho, longest_over_shortest=growth)
        if is_report_way(g):
            found.append((label, g, entry))
        elif g["setting"].iloc[0].get("pairing") == "primitive":
            controls.append((g["size"].iloc[0], group(label, "control", f"error grows {g3(growth)}x", **entry),
                             growth))
    if not found:
        return not_measured(f"no {s.psm} cells (the method's default setting) on ≥ {MIN_SWEEP} {s.long_light_prefix}* "
                            "scenes with info['light_length'] (one image size)")
    judged_groups = []
    for label, g, entry in found:
        control = next((c for c in controls if c[0] == g["size"].iloc[0]), None)
        growth, rho = entry["longest_over_shortest"], entry["rank_correlation"]
        beyond = safe_ratio(growth, control[2]) if control else np.nan
        because = f"rank correlation of error with length {g3(rho)}, longest/shortest error {g3(growth)}x"
        if control:
            because += f" (primitive pairing, the control: {g3(control[2])}x)"
        grows = rho >= LONG_RANK and growth >= LONG_FACTOR
        # a longer light widens every penumbra, so errors grow for any method: the growth must exceed the
        # control's, where there is one
        verdict = CONFIRMED if grows and (not control or beyond >= LONG_CONTROL) else \
            REFUTED if growth <= LONG_NONE else INCONCLUSIVE
        judged_groups.append(group(label, verdict, because, **entry, growth_over_control=beyond,
                                   control=control[1] if control else None))
    return judge_groups(judged_groups, "length sweeps")
