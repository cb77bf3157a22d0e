"""The report's claims, each measured in the stored results and given a
verdict by a stated rule.

``evaluate(cells)`` takes the table ``reports.build`` reads from a store (one
row per recorded cell) and returns one entry per claim::

    {"id", "claim", "source", "numbers", "rule", "verdict", "why"}

``claim`` is the report's own words, ``numbers`` what the rule looked at,
``verdict`` one of ``VERDICTS`` and ``why`` one sentence on what in the
numbers gave it. Verdicts are computed from times, bytes, errors and the
counts methods record in ``info`` and in their stages' ``detail``, never
from a method's warning text. A claim whose data the store lacks is "not
measured", and ``why`` names what is missing.

Timings are warm medians on a shared machine and vary by 10-20% between
runs, so rules on time use fits over a sweep (log-log slopes, rank
correlations) with that much slack, not single points. Errors are
``rmse_visibility_exact``: against exact clipping, noise-free, so small
differences between cells are real. Where a claim is tested on several
groups (scenes, image sizes, settings) it is confirmed when every group
confirms it and refuted when any group refutes it (one counter-example
beyond the slack is enough); otherwise it is inconclusive. Claim 12 says
only that artifacts *may* appear, so there one rising step confirms it.

This module reads the table alone: no method code is imported."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pandas as pd

CONFIRMED, REFUTED, INCONCLUSIVE, NOT_MEASURED = "confirmed", "refuted", "inconclusive", "not measured"
VERDICTS = (CONFIRMED, REFUTED, INCONCLUSIVE, NOT_MEASURED)

PSM = "polygonal_shadow_map"
LIGHT_BUFFER = "light_buffer"
VIEW_INTERPOLATION = "view_interpolation"
TANAKA_TAKAHASHI = "tanaka_takahashi"
ERROR = "rmse_visibility_exact"
# The polygonal shadow map's default setting: the report's method (element-count critical points
# paired by 3-D points within the default tolerance, sampled maps of records, nearest row, random-ray
# fallback), with continuous point columns (the report's integer columns are `columns=snapped`, measured
# beside). PSM parameters that older records lack ran with these defaults.
PSM_DEFAULTS = {"pairing": "report", "critical_points": "sampled", "storage": "records", "rows": "nearest",
                "columns": "continuous", "fallback": "rays", "self_test": "bias", "tolerance": 2.0, "bias": 1.5,
                "max_layers": 256, "fallback_rays": 16}
REPORT_SCENES = ("fig15", "fig18a", "fig18b", "fig19a", "fig19b", "fig19d")  # claim 10's comparison scenes
MIN_SWEEP = 3  # values of a swept quantity a fit needs
# the numbers the claims read; a table without one (e.g. no exact reference) has it as NaN
NUMERIC_COLUMNS = ("render_seconds", "total_seconds", "pixels_total", "triangles", ERROR)

# how claims about the report's own method are decided (rules 1-4, 6, 8, 12)
REPORT_WAY_RULE = ("Decided on the cells run with the method's default setting, the report's method ("
                   + ", ".join(f"{k}={v}" for k, v in PSM_DEFAULTS.items())
                   + "); other settings are measured beside it, each with its own verdict, and do not decide.")

# --- thresholds (each rule's text below quotes them) -----------------------------------------------------------
GROW_RANK = 0.8  # claim 1: rank correlation of build time with resolution
GROW_SLOPE = 1.5  # claim 1: log-log slope of build time and bytes against resolution (Table 1: 2.04, per cell;
# fixed costs lower it at small maps)
NO_GROWTH_SLOPE = 0.1  # claims 1, 2, 4: |log-log slope| within this is flat given 15-20% timing noise
RISE_SLOPE = 0.25  # claims 2, 4: a slope beyond this is a clear dependence (x1.5 over a 5x sweep)
TIMING_SLACK = 1.2  # claim 2: max/min render time within 20% is noise
LINEAR_R2, LINEAR_R2_FAIL = 0.95, 0.8  # claim 3
LINEAR_SLOPE, LINEAR_SLOPE_FAIL = (0.8, 1.2), (0.6, 1.4)  # claim 3: log-log slope of time against pixels
COMPLEXITY_RANGE = 100.0  # claim 4: the triangle counts must span this factor
# claim 4's scene families: one surface cut ever finer (more triangles, the same silhouettes) and the same
# surface cut into separate tiles (more triangles and more silhouettes)
COMPLEXITY_FAMILIES = ("complexity", "clutter")
PSM_LB_RATIO = 0.68  # claim 5: the report's figure
PSM_LB_SLACK = 0.15
PSM_LB_LIMITS = (0.4, 1.0)
TABLE2_RATIOS = [2.6 / 3.06, 9.95 / 11.7, 22.48 / 26.4, 40.18 / 49.39, 68.45 / 77.72, 248.87 / 292.31]
ALIAS_RESOLUTION = 200
ALIAS_FACTOR, ALIAS_NONE = 1.5, 1.1  # claim 6: error below 200 over error at 200
ALIAS_KNEE = 1.25  # claim 6: that ratio over the fall from 200 to 400 (1 for steady convergence)
MEMORY_RESOLUTION = 500
MEMORY_BYTES = 10_000_000  # claim 7: "10 Mbytes" (decimal: 500^2 cells x 40 bytes is exactly 1e7)
CURVED_FACTOR, CURVED_NONE = 3.0, 1.5  # claim 8: curved error over flat error
LONG_RANK, LONG_FACTOR, LONG_NONE = 0.8, 3.0, 1.2  # claim 9
LONG_CONTROL = 1.5  # claim 9: the error's growth over that of primitive pairing on the same scenes
CROSSED_FACTOR, CROSSED_FAIL = 2.0, 3.0  # claim 10: fig19c error over the other scenes' median
HIGH_RESOLUTION, RISE_TOLERANCE, MONOTONE_SWEEP = 1000, 0.05, 5  # claim 12
TT_SPEEDUP, TT_SLACK, TT_FAIL = 10.0, 0.15, 5.0  # claim 13


@dataclass(frozen=True)
class ClaimSetup:
    """What the claims are measured on, by name: the methods, scenes and the
    one setting of the report's tables that a claim compares with. The
    defaults are this project's (``scenes/`` and ``bench/matrices/paper.toml``);
    a store with other names passes its own to ``evaluate``."""

    psm: str = PSM
    light_buffer: str = LIGHT_BUFFER
    light_buffer_sectors: int = 36  # claims 5 and 13: Table 2's light buffer has 36 sections
    view_interpolation: str = VIEW_INTERPOLATION
    tanaka_takahashi: str = TANAKA_TAKAHASHI
    complexity_families: tuple[str, ...] = COMPLEXITY_FAMILIES  # claim 4: scenes named <family>_<n>
    alias_image_size: tuple[int, int] = (256, 256)  # claim 6: "for a 256*256 (pixels) image"
    curved_scene: str = "fig20"  # claim 8: a curved blocker ...
    flat_scene: str = "fig20_flat"  # ... a flat one of the same cross-section ...
    box_scene: str = "fig20_box"  # ... and a box of the same extent
    long_light_prefix: str = "light_length_"  # claim 9: scenes whose info records light_length
    crossed_scene: str = "fig19c"  # claim 10: Figure 19(c)
    comparison_scenes: tuple[str, ...] = REPORT_SCENES  # claim 10: the scenes it is compared with
    holes_scene: str = "fig21"  # claim 11: Figure 21


SETUP = ClaimSetup()


@dataclass
class Judgement:
    verdict: str
    why: str
    numbers: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Claim:
    id: int
    claim: str  # the report's words
    source: str
    rule: str
    judge: Callable[[pd.DataFrame, "ClaimSetup"], Judgement]


def not_measured(missing: str, **numbers) -> Judgement:
    return Judgement(NOT_MEASURED, missing, numbers)


# --- the table ---------------------------------------------------------------------------------------------------


def prepare(cells: pd.DataFrame, s: ClaimSetup = SETUP) -> pd.DataFrame:
    """The scored cells (no reason, no failure), with the columns every claim
    reads made uniform: ``params``/``info`` dicts, ``stages`` lists, a
    ``size`` label, and ``setting``: the params with the polygonal shadow
    map's defaults (``PSM_DEFAULTS``) filled in for ``s.psm``'s cells."""
    df = cells.copy()
    for column, kind in (("params", dict), ("info", dict), ("stages", list)):
        values = df[column] if column in df else pd.Series([None] * len(df), index=df.index, dtype=object)
        df[column] = [v if isinstance(v, kind) else kind() for v in values]
    for column in ("reason", "failure"):
        if column in df:
            df = df[df[column].isna()]
    for column in NUMERIC_COLUMNS:
        if column not in df:
            df[column] = np.nan
    if "size" not in df:
        df["size"] = [f"{w}x{h}" for w, h in df["image_size"]]
    df["setting"] = [{**PSM_DEFAULTS, **p} if m == s.psm else dict(p) for m, p in zip(df["method"], df["params"])]
    return df


def method_cells(df: pd.DataFrame, method: str) -> pd.DataFrame:
    return df[df["method"] == method]


def report_way(df: pd.DataFrame) -> pd.DataFrame:
    """PSM cells built the report's way (``PSM_DEFAULTS``)."""
    keep = [all(s.get(k) == v for k, v in PSM_DEFAULTS.items()) for s in df["setting"]]
    return df[np.array(keep, dtype=bool)] if len(df) else df


def with_param(df: pd.DataFrame, name: str) -> pd.DataFrame:
    """``df`` with the setting's ``name`` as a column (NaN where absent)."""
    return df.assign(**{name: [s.get(name, np.nan) for s in df["setting"]]})


def _setting_key(setting: dict, without=()) -> str:
    return json.dumps({k: v for k, v in setting.items() if k not in without}, sort_keys=True, default=str)


def _varying(settings) -> list[str]:
    settings = list(settings)
    keys = sorted({k for s in settings for k in s})
    return [k for k in keys if len({json.dumps(s.get(k), sort_keys=True, default=str) for s in settings}) > 1]


def groups(df: pd.DataFrame, by: tuple[str, ...], without: tuple[str, ...] = ()) -> list[tuple[str, pd.DataFrame]]:
    """Cells grouped by the ``by`` columns and their setting less ``without``,
    each with a label: the ``by`` values and the setting's parameters that vary
    among ``df``'s cells."""
    if df.empty:
        return []
    vary = [k for k in _varying(df["setting"]) if k not in without]
    keyed = df.assign(_key=[_setting_key(s, without) for s in df["setting"]])
    out = []
    for parts, g in keyed.groupby([*by, "_key"], sort=True):
        setting = g["setting"].iloc[0]
        label = " ".join(str(p) for p in parts[:-1])
        if vary:
            label += " (" + ", ".join(f"{k}={setting.get(k)}" for k in vary) + ")"
        out.append((label.strip(), g.drop(columns="_key")))
    return out


# --- stages and info ----------------------------------------------------------------------------------------------


def build_sum(stages: list, field_name: str) -> float:
    return float(sum(s.get(field_name) or 0 for s in stages if s.get("kind") == "build"))


def stage_named(stages: list, name: str) -> dict | None:
    return next((s for s in stages if s.get("name") == name), None)


def visibility_seconds(stages: list) -> float:
    """The ``rendering`` stage's warm median where the shading is timed apart
    (a ``shading`` stage): the visibility work alone. NaN otherwise."""
    vis = stage_named(stages, "rendering")
    if vis is None or stage_named(stages, "shading") is None:
        return np.nan
    return float(vis.get("warm_median", np.nan))


def unmatched_share(info: dict, stages: list) -> float:
    """Critical points without a partner in the other map, over all of them:
    ``info['unmatched_share']``, else from the counts in ``info`` or the
    ``polygonal s.m.`` stage's detail. NaN where not recorded."""
    if isinstance(info.get("unmatched_share"), (int, float)):
        return float(info["unmatched_share"])
    detail = (stage_named(stages, "polygonal s.m.") or {}).get("detail") or {}
    unmatched = info.get("unmatched_critical_points", detail.get("unmatched_critical_points"))
    total = info.get("critical_points_total", detail.get("critical_points"))
    if isinstance(unmatched, (int, float)) and isinstance(total, (int, float)) and total > 0:
        return float(unmatched) / float(total)
    return np.nan


def fallback_share(info: dict, pixels) -> float:
    """Points shaded by the fallback over the shaded pixels:
    ``info['fallback_share']``, else ``fallback_points / pixels``."""
    if isinstance(info.get("fallback_share"), (int, float)):
        return float(info["fallback_share"])
    points = info.get("fallback_points")
    if isinstance(points, (int, float)) and isinstance(pixels, (int, float, np.integer)) and pixels > 0:
        return float(points) / float(pixels)
    return np.nan


def with_timings(df: pd.DataFrame) -> pd.DataFrame:
    """Columns ``build_s``, ``build_bytes`` (sums over build stages) and
    ``visibility_s``."""
    return df.assign(build_s=[build_sum(s, "warm_median") for s in df["stages"]],
                     build_bytes=[build_sum(s, "bytes") for s in df["stages"]],
                     visibility_s=[visibility_seconds(s) for s in df["stages"]])


# --- fits ---------------------------------------------------------------------------------------------------------


def loglog_slope(x, y) -> float:
    """Slope of the least-squares line through (log x, log y); NaN without
    two distinct positive x or with a non-positive y."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or not (np.all(x > 0) and np.all(y > 0)) or np.ptp(np.log(x)) == 0:
        return np.nan
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def rank_correlation(x, y) -> float:
    """Spearman's rank correlation (NaN where either side is constant)."""
    rx, ry = pd.Series(x).rank().to_numpy(float), pd.Series(y).rank().to_numpy(float)
    if len(rx) < 2 or np.ptp(rx) == 0 or np.ptp(ry) == 0:
        return np.nan
    return round(float(np.corrcoef(rx, ry)[0, 1]), 12)  # 0.8 from ranks is 0.8, not 0.7999999999999999


def linear_fit(x, y) -> tuple[float, float, float]:
    """Slope, intercept and R² of the least-squares line y = a x + b."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    a, b = np.polyfit(x, y, 1)
    ss = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum((a * x + b - y) ** 2)) / ss if ss > 0 else 1.0
    return float(a), float(b), r2


def per_value(g: pd.DataFrame, value: str, columns: list[str]) -> pd.DataFrame:
    """Median of ``columns`` per distinct ``value``, sorted by it."""
    return g.dropna(subset=[value]).groupby(value)[columns].median().sort_index()


def clean(x):
    """JSON-safe numbers: 4 significant digits, non-finite as None."""
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [clean(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if not math.isfinite(x):
            return None
        return int(x) if x.is_integer() and abs(x) < 1e15 else float(f"{x:.4g}")
    return x


def safe_ratio(a, b) -> float:
    """a / b, with 0 / 0 as 1 (equal) and a / 0 as inf; NaN if either is."""
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return np.nan
    if b > 0:
        return a / b
    return 1.0 if a == 0 else np.inf


def scored(df: pd.DataFrame) -> pd.DataFrame:
    """The cells with an error against exact clipping."""
    return df[df[ERROR].notna()]


def _g(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return "0" if abs(x) < 1e-9 else f"{x:.3g}"  # a fit's rounding noise reads as 0


def judge_groups(found: list[dict], noun: str) -> Judgement:
    """Confirmed if every group confirms, refuted if any refutes, else
    inconclusive; ``why`` names the deciding group and its numbers."""
    verdicts = [g["verdict"] for g in found]
    n = len(found)
    refuting = [g for g in found if g["verdict"] == REFUTED]
    if refuting:
        g = refuting[0]
        return Judgement(REFUTED, f"{len(refuting)}/{n} {noun} refute it, e.g. {g['group']}: {g['because']}.",
                         {"groups": found})
    if all(v == CONFIRMED for v in verdicts):
        shown = "; ".join(f"{g['group']}: {g['because']}" for g in found[:3]) + ("; ..." if n > 3 else "")
        return Judgement(CONFIRMED, f"{n}/{n} {noun} confirm it ({shown}).", {"groups": found})
    g = next(g for g in found if g["verdict"] != CONFIRMED)
    return Judgement(INCONCLUSIVE, f"{verdicts.count(CONFIRMED)}/{n} {noun} confirm it and none refutes it; "
                                   f"{g['group']}: {g['because']}.", {"groups": found})


def _group(label: str, verdict: str, because: str, **numbers) -> dict:
    return {"group": label, **clean(numbers), "verdict": verdict, "because": because}


def is_report_way(g: pd.DataFrame) -> bool:
    """Whether a group of PSM cells ran the report's method (``PSM_DEFAULTS``)."""
    return bool(len(g)) and all(g["setting"].iloc[0].get(k) == v for k, v in PSM_DEFAULTS.items())


def judge_report_way(found: list[dict], noun: str, judge=None) -> Judgement:
    """The claims are the report's about its own method: the verdict comes
    from the groups run the report's way (entries flagged ``report_way``);
    the other settings (our pairing, scan-line points, ...) are measured
    beside it, each with its own verdict, and do not decide."""
    judge = judge or judge_groups
    mine = [g for g in found if g.pop("report_way", False)]
    others = [g for g in found if g not in mine]
    if not mine:
        return not_measured(f"no {noun} with the report's own setting ({', '.join(f'{k}={v}' for k, v in PSM_DEFAULTS.items())})",
                            other_settings=others)
    judged = judge(mine, noun)
    if others:
        judged.numbers["other_settings"] = others
        tally = {v: sum(g["verdict"] == v for g in others) for v in VERDICTS}
        judged.why += " Other settings (not the report's method, not deciding): " + ", ".join(
            f"{n} {v}" for v, n in tally.items() if n) + "."
    return judged


def judge_median_ratio(found: list[dict], noun: str, confirm: float, refute: float, key: str = "ratio") -> Judgement:
    """Confirmed if the median of the groups' ``key`` is ≥ ``confirm``,
    refuted if below ``refute``: one scene where another error dominates does
    not decide a claim about most scenes."""
    values = [g[key] for g in found if g.get(key) is not None and math.isfinite(g[key])]
    if not values:
        return Judgement(INCONCLUSIVE, f"no finite {key} among {len(found)} {noun}", {"groups": found})
    median = float(np.median(values))
    verdict = CONFIRMED if median >= confirm else REFUTED if median < refute else INCONCLUSIVE
    lo, hi = min(found, key=lambda g: g[key]), max(found, key=lambda g: g[key])
    return Judgement(verdict, f"median {key} {_g(median)} over {len(values)} {noun} (lowest {lo['group']}: "
                              f"{_g(lo[key])}; highest {hi['group']}: {_g(hi[key])}).",
                     {"groups": found, f"median_{key}": clean(median)})


def _psm_sweeps(df: pd.DataFrame, value: str, by=("scene", "size"), s: ClaimSetup = SETUP) -> list[tuple[str, pd.DataFrame]]:
    """Polygonal-shadow-map groups (one ``by`` and setting) with ≥ MIN_SWEEP values of ``value``."""
    psm = with_timings(with_param(method_cells(df, s.psm), "resolution"))
    out = []
    for label, g in groups(psm, by, without=(value,) if value == "resolution" else ()):
        if g[value].dropna().nunique() >= MIN_SWEEP:
            out.append((label, g))
    return out


def _most_values(df: pd.DataFrame, value: str, by=("scene", "size"), s: ClaimSetup = SETUP) -> int:
    """The most distinct values of ``value`` in one polygonal-shadow-map group: what a
    sweep too short to fit did reach."""
    psm = with_param(method_cells(df, s.psm), "resolution")
    without = (value,) if value == "resolution" else ()
    return max((int(g[value].dropna().nunique()) for _, g in groups(psm, by, without)), default=0)


# --- the claims ---------------------------------------------------------------------------------------------------


def _no_resolution_sweep(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    return not_measured(f"no {s.psm} resolution sweep with ≥ {MIN_SWEEP} resolutions (one scene, image size and "
                        "setting)", most_resolutions_in_a_sweep=_most_values(df, "resolution", s=s))


def claim_build_growth(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in _psm_sweeps(df, "resolution", s=s):
        per = per_value(g, "resolution", ["build_s", "build_bytes"])
        res, t, b = per.index.to_numpy(float), per["build_s"].to_numpy(), per["build_bytes"].to_numpy()
        slope, rho = loglog_slope(res, t), rank_correlation(res, t)
        bytes_rise = bool(np.all(np.diff(b) > 0)) and loglog_slope(res, b) >= GROW_SLOPE
        because = f"build time log-log slope {_g(slope)}, rank correlation {_g(rho)}; bytes " \
                  f"{'rise at every step' if bytes_rise else 'do not rise at every step as fast'} " \
                  f"(x{_g(b[-1] / b[0] if b[0] else np.nan)} over the sweep)"
        if bytes_rise and rho >= GROW_RANK and slope >= GROW_SLOPE:
            verdict = CONFIRMED
        elif b[-1] <= b[0] or slope <= NO_GROWTH_SLOPE:
            verdict = REFUTED
        else:
            verdict = INCONCLUSIVE
        found.append(_group(label, verdict, because, resolutions=res, build_seconds=t, build_bytes=b,
                            build_time_loglog_slope=slope, build_time_rank_correlation=rho,
                            bytes_loglog_slope=loglog_slope(res, b), report_way=is_report_way(g)))
    return judge_report_way(found, "resolution sweeps") if found else _no_resolution_sweep(df, s)


def claim_render_flat_in_resolution(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in _psm_sweeps(df, "resolution", s=s):
        per = per_value(g, "resolution", ["render_seconds", "visibility_s"])
        res, t = per.index.to_numpy(float), per["render_seconds"].to_numpy()
        slope, spread = loglog_slope(res, t), float(t.max() / t.min()) if t.min() > 0 else np.nan
        because = f"render time log-log slope {_g(slope)}, max/min {_g(spread)}"
        if abs(slope) <= NO_GROWTH_SLOPE:
            verdict = CONFIRMED
        elif abs(slope) > RISE_SLOPE and spread > TIMING_SLACK:
            verdict = REFUTED
        else:
            verdict = INCONCLUSIVE
        found.append(_group(label, verdict, because, resolutions=res, render_seconds=t, render_loglog_slope=slope,
                            render_max_over_min=spread, report_way=is_report_way(g),
                            visibility_loglog_slope=loglog_slope(res, per["visibility_s"].to_numpy())))
    return judge_report_way(found, "resolution sweeps") if found else _no_resolution_sweep(df, s)


def claim_render_linear_in_pixels(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in _psm_sweeps(df, "pixels_total", by=("scene",), s=s):
        per = per_value(g, "pixels_total", ["render_seconds"])
        px, t = per.index.to_numpy(float), per["render_seconds"].to_numpy()
        per_pixel, intercept, r2 = linear_fit(px, t)
        slope = loglog_slope(px, t)
        because = f"R² {_g(r2)} of the linear fit, log-log slope {_g(slope)}"
        if r2 >= LINEAR_R2 and LINEAR_SLOPE[0] <= slope <= LINEAR_SLOPE[1]:
            verdict = CONFIRMED
        elif r2 < LINEAR_R2_FAIL or not LINEAR_SLOPE_FAIL[0] <= slope <= LINEAR_SLOPE_FAIL[1]:
            verdict = REFUTED
        else:
            verdict = INCONCLUSIVE
        found.append(_group(label, verdict, because, pixels=px, render_seconds=t, microseconds_per_pixel=per_pixel * 1e6,
                            intercept_seconds=intercept, r2=r2, loglog_slope=slope, report_way=is_report_way(g)))
    if not found:
        return not_measured(f"no {s.psm} image-size sweep with ≥ {MIN_SWEEP} sizes (one scene and setting)",
                            most_sizes_in_a_sweep=_most_values(df, "pixels_total", by=("scene",), s=s))
    return judge_report_way(found, "image-size sweeps")


def claim_render_flat_in_complexity(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = method_cells(df, s.psm)
    family = psm["scene"].map(lambda name: next((f for f in s.complexity_families if name.startswith(f + "_")), None))
    psm = with_timings(psm.assign(family=family)[family.notna()])
    found = []
    for label, g in groups(psm, ("family", "size")):
        per = per_value(g, "triangles", ["render_seconds", "visibility_s"])
        tri = per.index.to_numpy(float)
        if len(tri) < MIN_SWEEP or tri.max() < COMPLEXITY_RANGE * tri.min():
            continue
        whole = loglog_slope(tri, per["render_seconds"].to_numpy())
        visibility = loglog_slope(tri, per["visibility_s"].to_numpy())
        decisive, what = (visibility, "visibility") if math.isfinite(visibility) else (whole, "whole render")
        because = f"{what} log-log slope {_g(decisive)} over {_g(tri.min())}..{_g(tri.max())} triangles"
        verdict = CONFIRMED if abs(decisive) < NO_GROWTH_SLOPE else REFUTED if decisive > RISE_SLOPE else INCONCLUSIVE
        found.append(_group(label, verdict, because, triangles=tri, render_seconds=per["render_seconds"].to_numpy(),
                            visibility_seconds=per["visibility_s"].to_numpy(), render_loglog_slope=whole,
                            visibility_loglog_slope=visibility, report_way=is_report_way(g)))
    if not found:
        return not_measured(f"no {s.psm} cells on ≥ {MIN_SWEEP} scenes of one family ({', '.join(f + '_*' for f in s.complexity_families)}) spanning "
                            f"≥ {COMPLEXITY_RANGE:g}x in triangles (one image size and setting)")
    return judge_report_way(found, "complexity sweeps")


def _light_buffer_table2(df: pd.DataFrame, s: ClaimSetup = SETUP) -> pd.DataFrame:
    lb = with_timings(method_cells(df, s.light_buffer))
    return lb[[x.get("sectors") == s.light_buffer_sectors for x in lb["setting"]]] if len(lb) else lb


def claim_psm_vs_light_buffer(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm, lb = with_timings(report_way(method_cells(df, s.psm))), _light_buffer_table2(df, s)
    pairs = []
    for label, g in groups(psm, ("scene", "size")):
        other = lb[(lb["scene"] == g["scene"].iloc[0]) & (lb["size"] == g["size"].iloc[0])]
        if other.empty:
            continue
        pairs.append({"group": label, "psm_render_seconds": g["render_seconds"].median(),
                      "light_buffer_render_seconds": other["render_seconds"].median(),
                      "ratio_render": g["render_seconds"].median() / other["render_seconds"].median(),
                      "ratio_visibility": g["visibility_s"].median() / other["visibility_s"].median()})
    if not pairs:
        return not_measured(f"no {s.psm} (report's setting) and {s.light_buffer} with sectors={s.light_buffer_sectors} on the same scene and "
                            "image size")
    ratio = float(np.median([p["ratio_render"] for p in pairs]))
    vis = [p["ratio_visibility"] for p in pairs if math.isfinite(p["ratio_visibility"])]
    numbers = {"pairs": clean(pairs), "median_ratio_render": clean(ratio),
               "median_ratio_visibility": clean(float(np.median(vis))) if vis else
               "not measured (no separate shading stage)",
               "report_table2_ratio": clean([min(TABLE2_RATIOS), max(TABLE2_RATIOS)])}
    verdict, where = _ratio_verdict(ratio)
    because = (f"the median render-time ratio over {len(pairs)} (scene, size, setting) pair(s) is {ratio:.3f}, "
               f"{where}.")
    if vis:  # the same rule on the visibility work alone (the shared shading timed apart)
        vis_verdict, vis_where = _ratio_verdict(float(np.median(vis)))
        numbers["verdict_visibility"] = vis_verdict
        because += (f" On visibility time alone (rendering minus the shared shading) the median ratio is "
                    f"{float(np.median(vis)):.3f}, {vis_where}: {vis_verdict} by the same rule.")
    return Judgement(verdict, because, numbers)


def _ratio_verdict(ratio: float) -> tuple[str, str]:
    low, high = PSM_LB_RATIO - PSM_LB_SLACK, PSM_LB_RATIO + PSM_LB_SLACK
    if low <= ratio <= high:
        return CONFIRMED, f"within {low:.2f}..{high:.2f}"
    if ratio > PSM_LB_LIMITS[1]:
        return REFUTED, f"above {PSM_LB_LIMITS[1]:g}: the polygonal shadow map is the slower"
    if ratio < PSM_LB_LIMITS[0]:
        return REFUTED, f"below {PSM_LB_LIMITS[0]:g}: far faster than the report's 68%"
    return INCONCLUSIVE, f"outside {low:.2f}..{high:.2f} but within {PSM_LB_LIMITS[0]:g}..{PSM_LB_LIMITS[1]:g}"


def claim_aliasing_below_200(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = with_param(scored(method_cells(df, s.psm)), "resolution")
    psm = psm[[list(x) == list(s.alias_image_size) for x in psm["image_size"]]] if len(psm) else psm
    found = []
    for label, g in groups(psm, ("scene", "size"), without=("resolution",)):
        per = per_value(g, "resolution", [ERROR])[ERROR]
        below, at = per[per.index < ALIAS_RESOLUTION], per[per.index >= ALIAS_RESOLUTION]
        if below.empty or at.empty:
            continue
        ratio = safe_ratio(below.median(), at.iloc[0])
        # a threshold at 200 is a knee: the error falls faster below it than above it (steady first-order
        # convergence halves the error per doubling on both sides)
        doubled = int(at.index[0]) * 2
        above = safe_ratio(at.iloc[0], per[doubled]) if doubled in per.index else np.nan
        knee = safe_ratio(ratio, above) if math.isfinite(above) else np.nan
        because = f"error below {ALIAS_RESOLUTION} (median {_g(below.median())}) is {_g(ratio)}x the error at " \
                  f"{int(at.index[0])} ({_g(at.iloc[0])})" + \
                  (f"; from {int(at.index[0])} to {doubled} it falls {_g(above)}x" if math.isfinite(above) else "")
        verdict = CONFIRMED if ratio >= ALIAS_FACTOR else REFUTED if ratio < ALIAS_NONE else INCONCLUSIVE
        found.append(_group(label, verdict, because, resolutions_below=below.index.to_numpy(), errors_below=below.to_numpy(),
                            resolution_at_or_above=int(at.index[0]), error_at_or_above=at.iloc[0], ratio=ratio,
                            fall_above=above, knee=knee, report_way=is_report_way(g)))
    if not found:
        return not_measured(f"no {s.psm} cells on {s.alias_image_size[0]}x{s.alias_image_size[1]} images at map resolutions both below and at/above "
                            f"{ALIAS_RESOLUTION} (one scene and setting)")
    return judge_report_way(found, "scenes", judge_aliasing)


def judge_aliasing(mine: list[dict], noun: str) -> Judgement:
    """The median ratio below / at 200 decides, and a confirmation also needs
    the knee: the error falling faster below 200 than above it."""
    judged = judge_median_ratio(mine, noun, ALIAS_FACTOR, ALIAS_NONE)
    knees = [g["knee"] for g in mine if g.get("knee") is not None and math.isfinite(g["knee"])]
    judged.numbers["median_knee"] = clean(float(np.median(knees))) if knees else None
    if judged.verdict != CONFIRMED:
        return judged
    if not knees:
        judged.verdict = INCONCLUSIVE
        judged.why += " No scene has the error at twice that resolution, so a threshold at 200 cannot be told " \
                      "from steady convergence."
    elif np.median(knees) < ALIAS_KNEE:
        judged.verdict = INCONCLUSIVE
        judged.why += f" But the error falls about as fast above 200 (median knee {_g(float(np.median(knees)))} " \
                      f"< {ALIAS_KNEE}): steady convergence, no threshold at 200."
    else:
        judged.why += f" It falls {_g(float(np.median(knees)))}x faster below 200 than above (median knee)."
    return judged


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
                                       f"in 40-byte records, {_g((most['bytes_ours'] or 0) / 1e6)} MB in ours), "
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
                                f"{_g(ours / 1e6 if ours else None)} MB).", numbers)


def _error_by_group(cells: pd.DataFrame) -> dict[tuple, pd.Series]:
    """Per (image size, setting): one cell's row with the median error of the group."""
    keyed = cells.assign(_key=[_setting_key(s) for s in cells["setting"]])
    out = {}
    for k, g in keyed.groupby(["size", "_key"]):
        row = g.iloc[0].copy()
        row[ERROR] = g[ERROR].median()
        out[k] = row
    return out


def claim_curved_surfaces(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = scored(method_cells(df, s.psm))
    curved = _error_by_group(psm[psm["scene"] == s.curved_scene])
    flat = _error_by_group(psm[psm["scene"] == s.flat_scene])
    box = _error_by_group(psm[psm["scene"] == s.box_scene])
    found = []
    for key in sorted(set(curved) & set(flat)):
        c, f = curved[key], flat[key]
        ratio = safe_ratio(c[ERROR], f[ERROR])
        because = f"curved error {_g(c[ERROR])} is {_g(ratio)}x the flat blocker's {_g(f[ERROR])}"
        b = box.get(key)
        box_ratio = safe_ratio(b[ERROR], f[ERROR]) if b is not None else np.nan
        if b is not None:
            because += f" (a box of the same extent: {_g(box_ratio)}x)"
        verdict = CONFIRMED if ratio >= CURVED_FACTOR else REFUTED if ratio < CURVED_NONE else INCONCLUSIVE
        setting = c["setting"]
        label = f"{key[0]} (pairing={setting.get('pairing')}, critical_points={setting.get('critical_points')}, " \
                f"resolution={setting.get('resolution')})"
        found.append(_group(label, verdict, because, error_curved=c[ERROR], error_flat=f[ERROR], ratio=ratio,
                            error_box=b[ERROR] if b is not None else None, box_over_flat=box_ratio,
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
                      f"({_g(min(boxes))}x the flat blocker's error), its outline from the two ends being " \
                      "different edges."
    return judged


def claim_long_lights(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = scored(method_cells(df, s.psm))
    psm = psm[psm["scene"].str.startswith(s.long_light_prefix)]
    psm = psm.assign(light_length=[i.get("light_length", np.nan) for i in psm["info"]],
                     unmatched=[unmatched_share(i, s) for i, s in zip(psm["info"], psm["stages"])])
    found, controls = [], []
    for label, g in groups(psm, ("size",)):
        per = per_value(g, "light_length", [ERROR, "unmatched"])
        if len(per) < MIN_SWEEP:
            continue
        lengths, err = per.index.to_numpy(float), per[ERROR].to_numpy()
        rho = rank_correlation(lengths, err)
        growth = safe_ratio(err[-1], err[0])
        entry = dict(light_lengths=lengths, errors=err, unmatched_shares=per["unmatched"].to_numpy(),
                     rank_correlation=rho, longest_over_shortest=growth)
        if is_report_way(g):
            found.append((label, g, entry))
        elif g["setting"].iloc[0].get("pairing") == "primitive":
            controls.append((g["size"].iloc[0], _group(label, "control", f"error grows {_g(growth)}x", **entry),
                             growth))
    if not found:
        return not_measured(f"no {s.psm} cells (the method's default setting) on ≥ {MIN_SWEEP} {s.long_light_prefix}* "
                            "scenes with info['light_length'] (one image size)")
    judged_groups = []
    for label, g, entry in found:
        control = next((c for c in controls if c[0] == g["size"].iloc[0]), None)
        growth, rho = entry["longest_over_shortest"], entry["rank_correlation"]
        beyond = safe_ratio(growth, control[2]) if control else np.nan
        because = f"rank correlation of error with length {_g(rho)}, longest/shortest error {_g(growth)}x"
        if control:
            because += f" (primitive pairing, the control: {_g(control[2])}x)"
        grows = rho >= LONG_RANK and growth >= LONG_FACTOR
        # a longer light widens every penumbra, so errors grow for any method: the growth must exceed the
        # control's, where there is one
        verdict = CONFIRMED if grows and (not control or beyond >= LONG_CONTROL) else \
            REFUTED if growth <= LONG_NONE else INCONCLUSIVE
        judged_groups.append(_group(label, verdict, because, **entry, growth_over_control=beyond,
                                    control=control[1] if control else None))
    return judge_groups(judged_groups, "length sweeps")


def claim_crossed_orders(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = report_way(scored(method_cells(df, s.psm)))
    psm = psm[psm["scene"].isin((s.crossed_scene,) + tuple(s.comparison_scenes))]
    found, missing_count = [], False
    for label, g in groups(psm, ("size",)):
        crossed, others = g[g["scene"] == s.crossed_scene], g[g["scene"].isin(s.comparison_scenes)]
        if crossed.empty or others["scene"].nunique() < MIN_SWEEP:
            continue
        pairs = crossed["info"].iloc[0].get("crossed_line_pairs")
        if not isinstance(pairs, (int, float)):
            missing_count = True
            continue
        e, median = float(crossed[ERROR].median()), float(others[ERROR].median())
        ratio = safe_ratio(e, median)
        because = f"{int(pairs)} crossed line pairs; {s.crossed_scene} error {_g(e)} is {_g(ratio)}x the median " \
                  f"{_g(median)} of {others['scene'].nunique()} other report scenes"
        if pairs <= 0:
            verdict = INCONCLUSIVE
        else:
            verdict = CONFIRMED if ratio <= CROSSED_FACTOR else REFUTED if ratio > CROSSED_FAIL else INCONCLUSIVE
        found.append(_group(label, verdict, because, crossed_line_pairs=pairs, error_crossed=e,
                            median_error_others=median, ratio=ratio, others=sorted(others["scene"].unique())))
    if not found:
        return not_measured(f"no {s.psm} cells (report's setting) on {s.crossed_scene} recording info['crossed_line_pairs'] "
                            f"beside ≥ {MIN_SWEEP} of {', '.join(s.comparison_scenes)} at the same setting"
                            if missing_count else
                            f"no {s.psm} cells (report's setting) on {s.crossed_scene} beside ≥ {MIN_SWEEP} of "
                            f"{', '.join(s.comparison_scenes)} at the same setting")
    return judge_groups(found, "settings")


def claim_holes(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    scene = scored(df[df["scene"] == s.holes_scene])
    psm, vi = report_way(method_cells(scene, s.psm)), method_cells(scene, s.view_interpolation)
    found = []
    for size in sorted(set(psm["size"]) & set(vi["size"])):
        e_psm = float(psm[psm["size"] == size][ERROR].median())
        v = vi[vi["size"] == size]
        holes = np.array([sum(i.get("hole_texels") or []) for i in v["info"]], dtype=float)
        errors = v[ERROR].to_numpy(float)
        holed = errors[holes > 0]
        if holed.size == 0:
            verdict, because = INCONCLUSIVE, "no view-interpolation cell has holes"
        else:
            verdict = CONFIRMED if e_psm < holed.min() else REFUTED if e_psm >= np.median(holed) else INCONCLUSIVE
            because = f"{s.psm} error {_g(e_psm)} against {_g(holed.min())}..{_g(holed.max())} for the " \
                      f"{holed.size} view-interpolation cell(s) with holes"
        found.append(_group(f"{s.holes_scene} {size}", verdict, because, psm_error=e_psm, view_interpolation_errors=errors,
                            view_interpolation_hole_texels=holes,
                            view_interpolation_views=[x.get("views") for x in v["setting"]]))
    if not found:
        return not_measured(f"no {s.psm} (report's setting) and {s.view_interpolation} cells on {s.holes_scene} at the same "
                            "image size")
    return judge_groups(found, "image sizes")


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


def claim_higher_resolution_artifacts(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in _psm_sweeps(scored(df), "resolution", s=s):
        per = per_value(g, "resolution", [ERROR])
        res, err = per.index.to_numpy(float), per[ERROR].to_numpy()
        if res.max() < HIGH_RESOLUTION:
            continue
        rises = _rises(res, err)
        found.append({"group": label, "resolutions": clean(res), "errors": clean(err), "rises": rises,
                      "report_way": is_report_way(g)})
    if not found:
        psm = with_param(method_cells(df, s.psm), "resolution")
        return not_measured(f"no {s.psm} resolution sweep with ≥ {MIN_SWEEP} resolutions reaching {HIGH_RESOLUTION}",
                            highest_resolution=clean(psm["resolution"].max()) if len(psm) else None)
    mine = [g for g in found if g.pop("report_way")]  # the report's claim about its own method decides
    others = [g for g in found if g not in mine]
    if not mine:
        return not_measured(f"no {s.psm} resolution sweep reaching {HIGH_RESOLUTION} with the report's own setting",
                            other_settings=others)
    numbers = {"sweeps": mine, "other_settings": others}
    found = mine
    rising = [g for g in found if g["rises"]]
    if rising:
        r = rising[0]["rises"][0]
        return Judgement(CONFIRMED, f"{len(rising)}/{len(found)} sweeps have a higher resolution with a larger "
                                    f"error, e.g. {rising[0]['group']}: {r['to']} is {r['ratio']:.3g}x the error "
                                    f"at {r['from']}.", numbers)
    if any(len(g["resolutions"]) >= MONOTONE_SWEEP for g in found):
        return Judgement(REFUTED, f"the error never rises by more than {RISE_TOLERANCE:.0%} with resolution in "
                                  f"{len(found)} sweep(s), one of ≥ {MONOTONE_SWEEP} resolutions.", numbers)
    return Judgement(INCONCLUSIVE, f"no rise in {len(found)} sweep(s), but none has ≥ {MONOTONE_SWEEP} "
                                   "resolutions.", numbers)


def claim_tanaka_takahashi(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    tt, lb = method_cells(df, s.tanaka_takahashi), _light_buffer_table2(df, s)
    if tt.empty:
        return not_measured(f"no {s.tanaka_takahashi} records")
    pairs = []
    for (scene, size), g in tt.groupby(["scene", "size"]):
        other = lb[(lb["scene"] == scene) & (lb["size"] == size)]
        if not other.empty:
            pairs.append({"group": f"{scene} {size}", "speedup_render": other["render_seconds"].median() /
                          g["render_seconds"].median(), "speedup_total": other["total_seconds"].median() /
                          g["total_seconds"].median() if "total_seconds" in g else np.nan})
    if not pairs:
        return not_measured(f"no {s.light_buffer} with sectors={s.light_buffer_sectors} on a scene and size {s.tanaka_takahashi} ran on")
    speed = float(np.median([p["speedup_render"] for p in pairs]))
    numbers = {"pairs": clean(pairs), "median_speedup_render": clean(speed)}
    least = TT_SPEEDUP * (1 - TT_SLACK)
    verdict = CONFIRMED if speed >= least else REFUTED if speed < TT_FAIL else INCONCLUSIVE
    return Judgement(verdict, f"the median render-time speed-up over the light buffer is {speed:.3g}x over "
                              f"{len(pairs)} scene/size pair(s).", numbers)


def claims(s: ClaimSetup = SETUP) -> tuple[Claim, ...]:
    """The 13 claims, their rules stated for the setup's names."""
    return (
        Claim(1, "The computational time and required memory for constructing the shadow maps and polygonal shadow "
                 "maps are proportional to their resolutions.", "§5 / Table 1",
              f"Per {s.psm} resolution sweep (one scene, image size and setting, ≥ {MIN_SWEEP} resolutions; build = sum "
              f"of the build stages' warm medians and bytes): confirmed if the bytes rise at every step, with a log-log "
              f"slope ≥ {GROW_SLOPE}, and the build time's rank correlation with resolution is ≥ {GROW_RANK} and its "
              f"log-log slope ≥ {GROW_SLOPE} (\"proportional\" to the R² cells: Table 1's slope is 2.04; fixed costs "
              f"lower it at small maps); refuted if the bytes do not grow over the sweep or the time's slope is ≤ "
              f"{NO_GROWTH_SLOPE}; inconclusive otherwise. All sweeps confirm: confirmed; any refutes: refuted. "
              + REPORT_WAY_RULE,
              claim_build_growth),
        Claim(2, "Table 1: the rendering time is 17.26-19.45 s at every map resolution from 100 to 500 (the report's "
                 "column of rendering times, flat while the build times grow 27-fold)", "§4.5 / Table 1",
              f"Per {s.psm} resolution sweep (≥ {MIN_SWEEP} resolutions): log-log slope of render_seconds against "
              f"resolution. Confirmed if |slope| ≤ {NO_GROWTH_SLOPE}; refuted if |slope| > {RISE_SLOPE} and max/min "
              f"render time > {TIMING_SLACK} (beyond timing noise); inconclusive otherwise. All sweeps confirm: "
              "confirmed; any refutes: refuted. The visibility stage's slope is given beside. " + REPORT_WAY_RULE,
              claim_render_flat_in_resolution),
        Claim(3, "the rendering time of shadows is linear in the resolution of the image", "§5 / Table 2",
              f"Per {s.psm} image-size sweep (one scene and setting, ≥ {MIN_SWEEP} sizes): least-squares line of "
              f"render_seconds against pixels_total and log-log slope. Confirmed if R² ≥ {LINEAR_R2} and the slope is "
              f"in {LINEAR_SLOPE[0]}..{LINEAR_SLOPE[1]}; refuted if R² < {LINEAR_R2_FAIL} or the slope is outside "
              f"{LINEAR_SLOPE_FAIL[0]}..{LINEAR_SLOPE_FAIL[1]}; inconclusive otherwise. " + REPORT_WAY_RULE,
              claim_render_linear_in_pixels),
        Claim(4, "The obvious advantage is the rendering time is independent from the scene complexity.",
              "§4.5 / §5",
              f"{s.psm} on each scene family ({', '.join(f + '_*' for f in s.complexity_families)}: one plate cut into "
              f"ever more triangles, and into ever more separate tiles; ≥ {MIN_SWEEP} triangle counts spanning "
              f"≥ {COMPLEXITY_RANGE:g}x), per family, image size and setting: log-log slope of render time against triangles, decided on the visibility "
              f"stage alone (the 'rendering' stage, where shading is its own stage; else the whole render). "
              f"Confirmed if |slope| < {NO_GROWTH_SLOPE} for every family; refuted if slope > {RISE_SLOPE} for any "
              "(one family where the time grows is a counter-example); inconclusive otherwise. " + REPORT_WAY_RULE,
              claim_render_flat_in_complexity),
        Claim(5, "Table 2 shows that the rendering time with a polygonal shadow map algorithm is about 68% of the "
                 "rendering time of the light buffer algorithm. The resolution of the light buffer has 36 sections.",
              "§5 / Table 2",
              f"{s.psm} (report's setting) against {s.light_buffer} with sectors={s.light_buffer_sectors} on the same scene and image size: "
              f"median over those pairs of the render_seconds ratio (the report's Table 2 times include shading); "
              f"the same rule is stated on the visibility-stage ratio too (rendering minus the shared shading, "
              f"where both time it apart: the visibility algorithms alone). Confirmed if within {PSM_LB_RATIO} ± {PSM_LB_SLACK}; refuted if above "
              f"{PSM_LB_LIMITS[1]} (PSM slower) or below {PSM_LB_LIMITS[0]}; inconclusive otherwise. (The report's "
              f"own Table 2 gives {min(TABLE2_RATIOS):.2f}..{max(TABLE2_RATIOS):.2f}.)",
              claim_psm_vs_light_buffer),
        Claim(6, "For a 256*256 (pixels) image, when the resolution of the shadow map is less than 200*200, the "
                 "aliasing problems are obvious.", "§4.5",
              f"{s.psm} on {s.alias_image_size[0]}x{s.alias_image_size[1]} images, per scene and setting with map resolutions below and at/above "
              f"{ALIAS_RESOLUTION}: {ERROR} (noise-free) below {ALIAS_RESOLUTION} (median) over the error at the "
              f"smallest resolution ≥ {ALIAS_RESOLUTION}. Confirmed if the median of that ratio over the scenes is "
              f"≥ {ALIAS_FACTOR} and, where the error at twice that resolution is known, the ratio is ≥ {ALIAS_KNEE}x "
              "the fall from there to twice it (a threshold at 200, not steady convergence; median over those "
              f"scenes); refuted if the median ratio is < {ALIAS_NONE}; inconclusive otherwise (a scene whose error "
              "another failure dominates, e.g. unpaired silhouettes, does not decide alone). " + REPORT_WAY_RULE,
              claim_aliasing_below_200),
        Claim(7, "For a 500*500 resolution shadow map, if each cell has more than one element, it requires at least "
                 "10 Mbytes.", "§4.5",
              f"The claim is arithmetic ({MEMORY_RESOLUTION}² cells x 40 bytes = {MEMORY_BYTES / 1e6:g} MB at one "
              f"element each); what is measured is whether the scenes' {MEMORY_RESOLUTION}² maps meet its premise "
              "(the 'shadow map 0' stage's records per cell, mean) and what a map takes in the 40-byte layout and in "
              f"ours. Confirmed if the maps with > 1 record per cell need ≥ {MEMORY_BYTES / 1e6:g} MB "
              f"({MEMORY_BYTES:,} bytes) in the 40-byte layout (the arithmetic makes a refutation impossible once the "
              "premise holds); inconclusive if no map meets the premise.",
              claim_memory_500),
        Claim(8, "With this technique, non-polygonal objects are allowed but curved surfaces cannot be rendered. [...] "
                 "If there are no common critical points, the polygonal shadow map cannot be derived. (Figure 20)",
              "§5 / Fig. 20",
              f"{s.psm} {ERROR} on {s.curved_scene} (a curved sphere blocker) over {s.flat_scene} (a flat square of the sphere's "
              f"cross-section area), same image size and setting: confirmed if ≥ {CURVED_FACTOR}x in every setting; "
              f"refuted if < {CURVED_NONE}x in any; inconclusive otherwise. {s.box_scene} (a cube of the same "
              "cross-section) beside: whether the failure is curvature's or any outline that differs between the "
              "ends. Unmatched critical-point shares beside. " + REPORT_WAY_RULE,
              claim_curved_surfaces),
        Claim(9, "When a very long linear light source is used, the two end shadow maps may not see all the same "
                 "objects. In this case, our technique does not apply.", "§5",
              f"{s.psm} (the method's default setting) on {s.long_light_prefix}* scenes, per image size (≥ {MIN_SWEEP} lengths "
              f"from info['light_length']): {ERROR} against length. Confirmed if the rank correlation is ≥ {LONG_RANK}, "
              f"the longest light's error ≥ {LONG_FACTOR}x the shortest's and, where primitive pairing ran on the "
              f"same scenes (the control: a longer light widens every penumbra), that growth ≥ {LONG_CONTROL}x the "
              f"control's; refuted if the growth is ≤ {LONG_NONE}x; inconclusive otherwise. Unmatched shares per "
              "length beside.",
              claim_long_lights),
        Claim(10, "As the scene becomes more complicated, critical points in the two shadow maps might have different "
                  "orders. At this moment, care must be taken to properly pair the light positions found in Step 3. "
                  "[...] Figure 19(c) is a case where the order of some critical points are crossed as explained in "
                  "Figure 17.", "§4.4-4.5 / Fig. 17, 19(c)",
              f"{s.psm} (report's setting) on {s.crossed_scene}, per image size and setting: crossings must exist "
              f"(info['crossed_line_pairs'] > 0, else inconclusive); its {ERROR} over the median over "
              f"≥ {MIN_SWEEP} of {', '.join(s.comparison_scenes)} at the same setting: confirmed if ≤ {CROSSED_FACTOR}; "
              f"refuted if > {CROSSED_FAIL}; inconclusive otherwise.",
              claim_crossed_orders),
        Claim(11, "Comparing to view interpolation, this technique uses a multiple-level shadow map data structure. "
                  "This avoids the problems with holes [...] This technique solves the hole problem. An example is "
                  "shown in Figure 21.", "§5 / Fig. 21",
              f"{s.holes_scene}, per image size: the median {ERROR} of {s.psm} (report's setting) against the "
              f"{s.view_interpolation} cells with holes (sum of info['hole_texels'] > 0). Confirmed if below every one "
              "of them; refuted if at or above their median; inconclusive otherwise or when no cell has holes.",
              claim_holes),
        Claim(12, "Worst, even though a given resolution would give good results, another higher resolution may show "
                  "other artifacts.", "§5",
              f"{s.psm} resolution sweeps (≥ {MIN_SWEEP} resolutions) reaching {HIGH_RESOLUTION}: {ERROR} against "
              f"resolution. Confirmed if in some sweep a higher resolution's error exceeds the best error at lower "
              f"resolutions by > {RISE_TOLERANCE:.0%} (the rises are listed); refuted if no sweep rises and one has "
              f"≥ {MONOTONE_SWEEP} resolutions; inconclusive otherwise. " + REPORT_WAY_RULE,
              claim_higher_resolution_artifacts),
        Claim(13, "The overall improvement makes the technique achieve over 10 times faster than the linear light "
                  "buffer algorithm.", "§3.2, of Tanaka-Takahashi",
              f"{s.tanaka_takahashi} against {s.light_buffer} with sectors={s.light_buffer_sectors} on the same scene and image size: median "
              f"render-time speed-up. Confirmed if ≥ {TT_SPEEDUP * (1 - TT_SLACK):g} ({TT_SPEEDUP:g} less "
              f"{TT_SLACK:.0%} timing slack); refuted if < {TT_FAIL:g}; inconclusive otherwise; not measured without "
              f"{s.tanaka_takahashi} records.",
              claim_tanaka_takahashi),
    )


CLAIMS = claims()


def evaluate(cells: pd.DataFrame, setup: ClaimSetup = SETUP) -> list[dict]:
    """One entry per claim (see the module's docstring), measured on the
    methods and scenes ``setup`` names."""
    df = prepare(cells, setup)
    out = []
    for c in claims(setup):
        j = c.judge(df, setup)
        out.append({"id": c.id, "claim": c.claim, "source": c.source, "numbers": clean(j.numbers), "rule": c.rule,
                    "verdict": j.verdict, "why": j.why})
    return out


# --- the report's section -----------------------------------------------------------------------------------------


TEXT_ITEMS = 6  # groups shown per claim in the markdown table; claims.json has them all


def _text(value) -> str:
    """Numbers as compact markdown-cell text."""
    if isinstance(value, dict):
        head = f"*{value['group']}*: " if "group" in value else ""
        body = ", ".join(f"{k} {_text(v)}" for k, v in value.items() if k not in ("group", "because"))
        return head + body
    if isinstance(value, list):
        if all(not isinstance(v, (dict, list)) for v in value):
            return "[" + ", ".join(_text(v) for v in value) + "]"
        shown = "; ".join(_text(v) for v in value[:TEXT_ITEMS])
        return shown + (f"; ... ({len(value) - TEXT_ITEMS} more in claims.json)" if len(value) > TEXT_ITEMS else "")
    if isinstance(value, float):
        return f"{value:.3g}"
    return "n/a" if value is None else str(value)


def _cell(text: str) -> str:
    from reports.table import md_escape

    return md_escape(text)


def claims_markdown(entries: list[dict]) -> str:
    """The section "The report's claims in our numbers": one table."""
    counts = ", ".join(f"{sum(e['verdict'] == v for e in entries)} {v}" for v in VERDICTS)
    rows = ["| # | claim | numbers | rule | verdict |", "|---|---|---|---|---|"]
    for e in entries:
        rows.append("| " + " | ".join(_cell(x) for x in (
            str(e["id"]), f"\"{e['claim']}\" ({e['source']})", _text(e["numbers"]) or "none",
            e["rule"], f"**{e['verdict']}**: {e['why']}")) + " |")
    return ("## The report's claims in our numbers\n\nEach claim of the report, measured in this store and judged "
            f"by the rule beside it ({counts}); the same in [claims.json](claims.json). Errors are `{ERROR}` "
            "(noise-free); times are warm medians.\n\n" + "\n".join(rows) + "\n")
