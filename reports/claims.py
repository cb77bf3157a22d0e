"""The report's claims, each measured in the stored results and given a
verdict by a stated rule.

``evaluate(cells, setup, paired)`` takes the table ``reports.build`` reads
from a store (one row per recorded cell; ``store_inputs`` adds the hole
errors and returns the interleaved timings ``paired``) and returns one entry
per claim::

    {"id", "claim", "source", "reading", "numbers", "rule", "verdict", "why"}

``claim`` is the seed's own words, quoted; ``reading`` how they are read
(what is measured and why that is what they say); ``numbers`` what the rule
looked at; ``verdict`` one of ``VERDICTS`` and ``why`` what in the numbers
gave it. Verdicts are computed from work counts, times, bytes, errors and the
counts methods record in ``info`` and in their stages' ``detail``, never
from a method's warning text. A claim whose data the store lacks is "not
measured", and ``why`` names what is missing.

Verdicts from intervals: a time is a median of calibrated samples
(``bench.timing``) with a bootstrap 95% interval, and so are ratios and
slopes of times. Confirmed: the whole interval lies inside the claim's band;
refuted: wholly outside; inconclusive otherwise, the interval printed. A
record without samples (a store written before them) has an unknown
interval: inconclusive, never a crash. The scaling claims (1-4) are decided
on the deterministic work counts (``methods.work``; no interval needed) with
the time's interval beside as corroboration; where the two disagree, ``why``
says so and the verdict stays the work counts'. Errors are
``rmse_visibility_exact`` (against exact clipping, noise-free), FLIP against
exact for claim 6 (above FLIP's score for one just-noticeable colour
difference), the 99th percentile of the visibility error for claim 10
(which a one-pixel line at a light-parallel shadow edge does not move), the
error on the hole pixels for claim 11. Where a claim
is tested on several groups (scenes, image sizes, settings) it is confirmed
when every group confirms it and refuted when any group refutes it;
otherwise it is inconclusive. Claim 12 says only that artifacts *may*
appear, so there one rising step confirms it.

This module reads the table (and, in ``store_inputs``, the store's arrays):
no method code is imported, nothing is run."""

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
MIN_SWEEP = 3  # values of a swept quantity a fit needs
# the numbers the claims read; a table without one (e.g. no exact reference) has it as NaN
FLIP_COLUMN = "flip_radiance_exact_penumbra"  # claim 6: "obvious" is perceptual: FLIP against exact clipping
HOLE_COLUMN = "hole_rmse_visibility_exact"  # claim 11: visibility RMSE on the pixels only the hidden blocker shadows
# claim 10's error: the 99th percentile of |visibility error| against exact. The RMSE at one map resolution
# is decided by whether an image row falls in the sliver of a map row at a shadow edge parallel to the light
# (one full-width line of pixels, rows = nearest: fig19c 0.0039 at map 300, 0.0220 at 310); at 256x256 one
# image row is under 0.5% of fig19c's pixels, so the 99th percentile leaves one or two such lines out and
# keeps an error over an area (what mispaired crossings would give: wrong light positions wherever the
# lines cross).
CROSSED_COLUMN = "p99_visibility_exact"
NUMERIC_COLUMNS = ("render_seconds", "total_seconds", "pixels_total", "triangles", ERROR, FLIP_COLUMN, HOLE_COLUMN,
                   CROSSED_COLUMN)
SAMPLE_COLUMNS = ("build_samples", "render_samples")  # bench.timing's samples; [] in a store written before them

# how claims about the report's own method are decided (rules 1-4, 6, 8, 12)
REPORT_WAY_RULE = ("Decided on the cells run with the method's default setting, the report's method ("
                   + ", ".join(f"{k}={v}" for k, v in PSM_DEFAULTS.items())
                   + "); other settings are measured beside it, each with its own verdict, and do not decide.")

# --- thresholds (each rule's text below quotes them) -----------------------------------------------------------
# Scaling claims (1-4) are decided on the work counts (methods.work: deterministic), so their slopes
# are exact numbers and the tolerances below allow for the counts' own small variation (layers per cell,
# points per row), not for timing noise; the time's slope is judged by its bootstrap interval beside.
GROW_EXPONENT = 2.0  # claim 1: "proportional to their resolutions": R x R cells (Table 1's slope: 2.04)
GROW_TOL, GROW_FAIL = 0.15, 0.5  # claim 1: work slope within 2 ± 0.15 confirms; beyond 2 ± 0.5 refutes
FLAT_TOL, FLAT_FAIL = 0.05, 0.25  # claims 2, 4: |work slope| ≤ 0.05 is flat; > 0.25 is a dependence
LINEAR_TOL, LINEAR_FAIL = 0.1, 0.25  # claim 3: work slope against pixels within 1 ± 0.1; beyond 1 ± 0.25
TIME_FLAT = 0.1  # claims 2, 4: the time slope's interval inside ±0.1 agrees (wholly outside: disagrees)
TIME_LINEAR = 0.2  # claim 3: the time slope's interval inside 1 ± 0.2 agrees
COMPLEXITY_RANGE = 100.0  # claim 4: the triangle counts must span this factor
# claim 4's scene families: one surface cut ever finer (more triangles, the same silhouettes) and the same
# surface cut into separate tiles (more triangles and more silhouettes)
COMPLEXITY_FAMILIES = ("complexity", "clutter")
PSM_LB_BELOW = 1.0  # claim 5: "the rendering time is less than the light buffer algorithm": ratio < 1
PSM_LB_RATIO = 0.68  # claim 5: the seed's text ("about 68%"), printed beside, not a band
TABLE2_RATIOS = [2.6 / 3.06, 9.95 / 11.7, 22.48 / 26.4, 40.18 / 49.39, 68.45 / 77.72, 248.87 / 292.31]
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
CURVED_FACTOR, CURVED_NONE = 3.0, 1.5  # claim 8: curved error over flat error
LONG_RANK, LONG_FACTOR, LONG_NONE = 0.8, 3.0, 1.2  # claim 9
LONG_CONTROL = 1.5  # claim 9: the error's growth over that of primitive pairing on the same scenes
CROSSED_FACTOR, CROSSED_FAIL = 2.0, 3.0  # claim 10: fig19c's error over its control's (no crossings)
CROSSED_MIN_RESOLUTION = 200  # claim 10 is judged where the seed deems the maps adequate (claim 6: < 200 aliases)
HOLE_FACTOR = 2.0  # claim 11: view interpolation's hole error over point shadow maps' at its positions
HIGH_RESOLUTION, RISE_TOLERANCE, MONOTONE_SWEEP = 1000, 0.05, 5  # claim 12
TT_SPEEDUP = 10.0  # claim 13: "over 10 times faster"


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
    crossed_control: str = "fig19c_control"  # claim 10: the same blockers, no crossed critical lines
    holes_scene: str = "fig21"  # claim 11: Figure 21
    point_shadow_maps: str = "point_shadow_maps"  # claim 11: computed maps at view interpolation's positions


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
    judge: Callable[..., Judgement]
    reading: str = ""  # how the seed's words are read: what is measured and why that is what they say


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
    for column in SAMPLE_COLUMNS:
        values = df[column] if column in df else [None] * len(df)
        df[column] = [list(v) if isinstance(v, (list, tuple)) else [] for v in values]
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


# --- intervals and work counts ------------------------------------------------------------------------------------

WORK_COUNTS = ("rays", "pair_tests", "crossings", "texels", "texel_reads", "shading_evaluations")
TIME_UNKNOWN = "unknown: the records hold no timed samples (a store written before bench.timing)"


def in_band(interval, lo: float = -math.inf, hi: float = math.inf) -> str:
    """The verdict of an interval against a claim's band [lo, hi]: confirmed
    if it lies wholly inside, refuted if wholly outside, inconclusive if it
    straddles an edge or is unknown (None)."""
    if interval is None or any(v is None or not math.isfinite(v) for v in interval):
        return INCONCLUSIVE
    a, b = float(min(interval)), float(max(interval))
    if lo <= a and b <= hi:
        return CONFIRMED
    if b < lo or a > hi:
        return REFUTED
    return INCONCLUSIVE


def _iv(interval) -> str:
    return "unknown" if interval is None else f"[{_g(interval[0])}, {_g(interval[1])}]"


def samples_of(g: pd.DataFrame, column: str) -> list[float]:
    """The timed samples of ``column`` (lists in the records) of a group's
    cells, pooled; [] where the records hold none."""
    out = []
    if column not in g:
        return out
    for v in g[column]:
        if isinstance(v, (list, tuple)):
            out += [float(x) for x in v if isinstance(x, (int, float))]
    return out


def stage_samples(stages: list, name: str) -> list[float]:
    st = stage_named(stages, name) or {}
    v = st.get("samples")
    return [float(x) for x in v] if isinstance(v, list) else []


def visibility_samples(stages: list) -> list[float]:
    """The ``rendering`` stage's samples where shading is its own stage."""
    return stage_samples(stages, "rendering") if stage_named(stages, "shading") is not None else []


def stage_work(stages: list, kind: str, counts=WORK_COUNTS) -> float:
    """The work counts (``methods.work``) of a cell's ``kind`` stages
    (build / render), summed over ``counts``; NaN where a stage has no
    counts or one is not counted (null)."""
    total = 0.0
    chosen = [s for s in stages if s.get("kind") == kind]
    if not chosen:
        return np.nan
    for s in chosen:
        w = s.get("work")
        if not isinstance(w, dict):
            return np.nan
        for c in counts:
            v = w.get(c, 0)
            if v is None:
                return np.nan
            total += float(v)
    return total


def with_work(df: pd.DataFrame) -> pd.DataFrame:
    """Columns ``build_work`` and ``render_work`` (``stage_work``), and
    ``visibility_work`` (the ``rendering`` stage's counts alone)."""
    return df.assign(build_work=[stage_work(s, "build") for s in df["stages"]],
                     render_work=[stage_work(s, "render") for s in df["stages"]],
                     visibility_work=[stage_work([x for x in s if x.get("name") == "rendering"], "render")
                                      for s in df["stages"]])


def per_value_samples(g: pd.DataFrame, value: str, column: str) -> tuple[np.ndarray, list[list[float]]]:
    """Per distinct ``value`` (sorted) the pooled samples of ``column``."""
    g = g.dropna(subset=[value])
    xs = sorted(g[value].unique())
    return np.asarray(xs, float), [samples_of(g[g[value] == x], column) for x in xs]


def per_value_stage_samples(g: pd.DataFrame, value: str, pick) -> tuple[np.ndarray, list[list[float]]]:
    g = g.dropna(subset=[value])
    xs = sorted(g[value].unique())
    return np.asarray(xs, float), [[x for st in g[g[value] == v]["stages"] for x in pick(st)] for v in xs]


def time_corroboration(x, samples, band: tuple[float, float], work_verdict: str, judge=None) -> dict:
    """The time's log-log slope against ``x`` with its bootstrap interval
    (``bench.timing.slope_ci``), judged by ``judge`` (default: ``in_band`` of
    ``band``); ``time_disagrees`` where the work counts confirm and the time
    refutes or the other way round."""
    from bench.timing import slope_ci

    ci = slope_ci(x, samples) if all(samples) else None
    if ci is None:
        return {"time_slope": None, "time_slope_ci": None, "time_verdict": INCONCLUSIVE, "time_note": TIME_UNKNOWN,
                "time_disagrees": False}
    tv = judge(ci[1:]) if judge else in_band(ci[1:], *band)
    disagrees = {work_verdict, tv} == {CONFIRMED, REFUTED}
    return {"time_slope": ci[0], "time_slope_ci": [ci[1], ci[2]], "time_verdict": tv,
            "time_note": f"time slope {_g(ci[0])}, 95% interval {_iv(ci[1:])}: {tv}"
                    + (" (disagrees with the work counts)" if disagrees else ""),
            "time_disagrees": disagrees}


def note_disagreements(judged: Judgement) -> Judgement:
    """Add to ``why`` where a deciding group's time interval disagrees with
    its work counts."""
    groups_ = judged.numbers.get("groups", [])
    bad = [g for g in groups_ if g.get("time_disagrees")]
    if bad:
        judged.why += (f" The time disagrees with the work counts in {len(bad)}/{len(groups_)} group(s), e.g. "
                       f"{bad[0]['group']}: {bad[0]['time_note']}; the verdict is the work counts'.")
        judged.numbers["time_disagrees"] = True
    elif groups_ and all(g.get("time_slope_ci") is None for g in groups_):
        judged.why += " Time: " + TIME_UNKNOWN + "."
    return judged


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


def _slope_verdict(slope: float, target: float, tol: float, fail: float) -> str:
    """A deterministic (work-count) slope: confirmed within ``target ± tol``,
    refuted beyond ``target ± fail``, inconclusive between (or NaN)."""
    if not math.isfinite(slope):
        return INCONCLUSIVE
    d = abs(slope - target)
    return CONFIRMED if d <= tol else REFUTED if d > fail else INCONCLUSIVE


def _contains(value: float, lo: float, hi: float):
    """An interval judge: confirmed if the interval contains ``value``,
    refuted if it lies wholly outside [lo, hi]."""
    def judge(ci) -> str:
        if ci is None:
            return INCONCLUSIVE
        a, b = ci
        if a <= value <= b:
            return CONFIRMED
        return REFUTED if b < lo or a > hi else INCONCLUSIVE
    return judge


def claim_build_growth(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in _psm_sweeps(with_work(df), "resolution", s=s):
        per = per_value(g, "resolution", ["build_s", "build_bytes", "build_work"])
        res, b, w = per.index.to_numpy(float), per["build_bytes"].to_numpy(), per["build_work"].to_numpy()
        work_slope = loglog_slope(res, w)
        bytes_rise = bool(np.all(np.diff(b) > 0))
        verdict = _slope_verdict(work_slope, GROW_EXPONENT, GROW_TOL, GROW_FAIL)
        if not bytes_rise and b[-1] <= b[0]:
            verdict = REFUTED
        elif not bytes_rise and verdict == CONFIRMED:
            verdict = INCONCLUSIVE
        x, samples = per_value_samples(g, "resolution", "build_samples")
        time = time_corroboration(x, samples, (GROW_EXPONENT - GROW_FAIL, GROW_EXPONENT + GROW_FAIL), verdict,
                                  judge=_contains(GROW_EXPONENT, GROW_EXPONENT - GROW_FAIL, GROW_EXPONENT + GROW_FAIL))
        because = (f"build work log-log slope {_g(work_slope)} (R² growth: {GROW_EXPONENT:g}); bytes "
                   f"{'rise at every step' if bytes_rise else 'do not rise at every step'} "
                   f"(x{_g(b[-1] / b[0] if b[0] else np.nan)} over the sweep); {time['time_note']}")
        found.append(_group(label, verdict, because, resolutions=res, build_work=w, build_work_loglog_slope=work_slope,
                            build_bytes=b, bytes_loglog_slope=loglog_slope(res, b),
                            build_seconds_median=per["build_s"].to_numpy(), **time, report_way=is_report_way(g)))
    if not found:
        return _no_resolution_sweep(df, s)
    return note_disagreements(judge_report_way(found, "resolution sweeps"))


def claim_render_flat_in_resolution(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in _psm_sweeps(with_work(df), "resolution", s=s):
        per = per_value(g, "resolution", ["render_seconds", "render_work"])
        res, w = per.index.to_numpy(float), per["render_work"].to_numpy()
        work_slope = loglog_slope(res, w)
        verdict = _slope_verdict(work_slope, 0.0, FLAT_TOL, FLAT_FAIL)
        x, samples = per_value_samples(g, "resolution", "render_samples")
        time = time_corroboration(x, samples, (-TIME_FLAT, TIME_FLAT), verdict)
        because = f"render work log-log slope {_g(work_slope)} (max/min x{_g(np.nanmax(w) / np.nanmin(w))}); " \
                  f"{time['time_note']}"
        found.append(_group(label, verdict, because, resolutions=res, render_work=w, render_work_loglog_slope=work_slope,
                            render_seconds_median=per["render_seconds"].to_numpy(), **time,
                            report_way=is_report_way(g)))
    if not found:
        return _no_resolution_sweep(df, s)
    return note_disagreements(judge_report_way(found, "resolution sweeps"))


def claim_render_linear_in_pixels(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in _psm_sweeps(with_work(df), "pixels_total", by=("scene",), s=s):
        per = per_value(g, "pixels_total", ["render_seconds", "render_work"])
        px, w = per.index.to_numpy(float), per["render_work"].to_numpy()
        work_slope = loglog_slope(px, w)
        verdict = _slope_verdict(work_slope, 1.0, LINEAR_TOL, LINEAR_FAIL)
        x, samples = per_value_samples(g, "pixels_total", "render_samples")
        time = time_corroboration(x, samples, (1.0 - TIME_LINEAR, 1.0 + TIME_LINEAR), verdict)
        because = f"render work log-log slope {_g(work_slope)} against pixels; {time['time_note']}"
        found.append(_group(label, verdict, because, pixels=px, render_work=w, render_work_loglog_slope=work_slope,
                            render_seconds_median=per["render_seconds"].to_numpy(), **time,
                            report_way=is_report_way(g)))
    if not found:
        return not_measured(f"no {s.psm} image-size sweep with ≥ {MIN_SWEEP} sizes (one scene and setting)",
                            most_sizes_in_a_sweep=_most_values(df, "pixels_total", by=("scene",), s=s))
    return note_disagreements(judge_report_way(found, "image-size sweeps"))


def claim_render_flat_in_complexity(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = method_cells(df, s.psm)
    family = psm["scene"].map(lambda name: next((f for f in s.complexity_families if name.startswith(f + "_")), None))
    psm = with_work(with_timings(psm.assign(family=family)[family.notna()]))
    found = []
    for label, g in groups(psm, ("family", "size")):
        per = per_value(g, "triangles", ["render_seconds", "visibility_work", "render_work"])
        tri = per.index.to_numpy(float)
        if len(tri) < MIN_SWEEP or tri.max() < COMPLEXITY_RANGE * tri.min():
            continue
        vis_slope = loglog_slope(tri, per["visibility_work"].to_numpy())
        whole = loglog_slope(tri, per["render_work"].to_numpy())
        decisive, what = (vis_slope, "visibility") if math.isfinite(vis_slope) else (whole, "whole render")
        verdict = CONFIRMED if abs(decisive) <= FLAT_TOL else REFUTED if decisive > FLAT_FAIL else INCONCLUSIVE
        x, samples = per_value_stage_samples(g, "triangles", visibility_samples)
        if not all(samples):
            x, samples = per_value_samples(g, "triangles", "render_samples")
        time = time_corroboration(x, samples, (-TIME_FLAT, TIME_FLAT), verdict)
        because = f"{what} work log-log slope {_g(decisive)} over {_g(tri.min())}..{_g(tri.max())} triangles; " \
                  f"{time['time_note']}"
        found.append(_group(label, verdict, because, triangles=tri, visibility_work=per["visibility_work"].to_numpy(),
                            render_work=per["render_work"].to_numpy(), visibility_work_loglog_slope=vis_slope,
                            render_work_loglog_slope=whole, render_seconds_median=per["render_seconds"].to_numpy(),
                            **time, report_way=is_report_way(g)))
    if not found:
        return not_measured(f"no {s.psm} cells on ≥ {MIN_SWEEP} scenes of one family ({', '.join(f + '_*' for f in s.complexity_families)}) spanning "
                            f"≥ {COMPLEXITY_RANGE:g}x in triangles (one image size and setting)")
    return note_disagreements(judge_report_way(found, "complexity sweeps"))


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


def ratio_of(a_cells: pd.DataFrame, b_cells: pd.DataFrame, pair: dict | None, column: str = "render_samples") -> dict:
    """The ratio median(a) / median(b) with its 95% interval: from the
    interleaved samples of ``pair`` where there is one (per-pair ratios),
    else from the two cells' own samples (resampled apart), else the
    medians' ratio with an unknown interval."""
    from bench.timing import ratio_ci

    if pair is not None:
        key = column if column in ("render_samples", "visibility_samples") else "render_samples"
        ci = ratio_ci(pair["a"].get(key), pair["b"].get(key), paired=True)
        if ci is not None:
            return {"ratio": ci[0], "ci": [ci[1], ci[2]], "timing": "interleaved (A B A B) in one process"}
    if column == "visibility_samples":
        a = [x for st in a_cells["stages"] for x in visibility_samples(st)]
        b = [x for st in b_cells["stages"] for x in visibility_samples(st)]
        point = safe_ratio(a_cells["visibility_s"].median(), b_cells["visibility_s"].median())
    else:
        a, b = samples_of(a_cells, column), samples_of(b_cells, column)
        point = safe_ratio(a_cells["render_seconds"].median(), b_cells["render_seconds"].median())
    ci = ratio_ci(a, b)
    if ci is not None:
        return {"ratio": ci[0], "ci": [ci[1], ci[2]], "timing": "the two cells' samples, resampled apart"}
    return {"ratio": point, "ci": None, "timing": TIME_UNKNOWN}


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
        because = f"render-time ratio {_g(render['ratio'])}, 95% interval {_iv(render['ci'])} ({render['timing']})"
        found.append(_group(label, verdict, because, ratio_render=render["ratio"], ratio_render_ci=render["ci"],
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
    judged.why += (f" Measured ratio {_g(measured)} (median over {len(found)}) beside the seed's two numbers: its text "
                   f"says about {PSM_LB_RATIO:.0%}, its own Table 2 gives {min(TABLE2_RATIOS):.2f}-"
                   f"{max(TABLE2_RATIOS):.2f}: the seed disagrees with itself, so the substance (\"less than the "
                   "light buffer\") is what is tested.")
    return judged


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
                   + ", ".join(f"{int(r)}: {_g(v)}" for r, v in below.items())
                   + f" ({int(obvious.sum())}/{len(below)} ≥ {OBVIOUS_FLIP:g}, obvious)")
        if not at.empty:
            because += f"; at {int(at.index[0])}: {_g(at.iloc[0])} ({'obvious' if at.iloc[0] >= OBVIOUS_FLIP else 'not obvious'})"
        found.append(_group(label, verdict, because, resolutions_below=below.index.to_numpy(), flip_below=below.to_numpy(),
                            resolutions_at_or_above=at.index.to_numpy(), flip_at_or_above=at.to_numpy(),
                            obvious_from=OBVIOUS_FLIP, report_way=is_report_way(g)))
    if not found:
        return not_measured(f"no {s.psm} cells with {FLIP_COLUMN} on {s.alias_image_size[0]}x{s.alias_image_size[1]} "
                            f"images at map resolutions below {ALIAS_RESOLUTION} (one scene and setting)")
    return judge_report_way(found, "scenes")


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
            f"{int(r)}: {_g(per_crossed[r])} against {_g(per_control[r])}" for r in shared)
            + f"; median {_g(e)} is {_g(ratio)}x the control's {_g(c)}; crossed line pairs "
            + ", ".join(f"{_g(a)} against {_g(b)}" for a, b in zip(pairs, control_pairs)))
        counted = all(isinstance(x, (int, float)) for x in pairs + control_pairs)
        if not counted or not all(a > b for a, b in zip(pairs, control_pairs)):
            verdict = INCONCLUSIVE
            because += " (the crossed scene must have more crossed line pairs than the control at every resolution)"
        else:
            verdict = CONFIRMED if ratio <= CROSSED_FACTOR else REFUTED if ratio > CROSSED_FAIL else INCONCLUSIVE
        found.append(_group(label, verdict, because, resolutions=shared, error_crossed=per_crossed.to_numpy(),
                            error_control=per_control.to_numpy(), crossed_line_pairs=pairs,
                            control_crossed_line_pairs=control_pairs, median_crossed=e, median_control=c,
                            ratio=ratio))
    if not found:
        return not_measured(f"no {s.psm} cells (report's setting) with {CROSSED_COLUMN} on both {s.crossed_scene} and "
                            f"its control {s.crossed_control} at the same image size and a map resolution >= "
                            f"{CROSSED_MIN_RESOLUTION}")
    return judge_groups(found, "image sizes")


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
        because = (f"on the {int(n_holes) if math.isfinite(n_holes) else 'n/a'} hole pixels: {s.psm} {_g(e_psm)}, "
                   f"{s.view_interpolation} {_g(e_vi)} (best of {len(v)}), {s.point_shadow_maps} at the same "
                   f"positions {_g(e_points)}")
        if e_psm >= e_vi:
            verdict = REFUTED
        elif math.isfinite(e_points) and e_psm <= e_points and e_vi > HOLE_FACTOR * e_points:
            verdict = CONFIRMED
        elif not math.isfinite(e_points) and e_psm * HOLE_FACTOR < e_vi:
            verdict = CONFIRMED
        else:
            verdict = INCONCLUSIVE
        found.append(_group(f"{s.holes_scene} {size}", verdict, because, psm_hole_error=e_psm,
                            view_interpolation_hole_errors=v[HOLE_COLUMN].to_numpy(), view_interpolation_views=views,
                            point_shadow_maps_hole_error=e_points,
                            point_shadow_maps_points=[x.get("points") for x in same["setting"]] if len(same) else []))
    if not found:
        return not_measured(f"no {s.psm} (report's setting) and {s.view_interpolation} cells on {s.holes_scene} with "
                            f"{HOLE_COLUMN} (the store's hole mask, bench.claim_inputs) at the same image size")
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
        found.append(_group(label, verdict, f"speed-up {_g(r['ratio'])}, 95% interval {_iv(r['ci'])}",
                            speedup_render=r["ratio"], speedup_ci=r["ci"], timing=r["timing"]))
    if not found:
        return not_measured(f"no {s.light_buffer} with sectors={s.light_buffer_sectors} on a scene and size "
                            f"{s.tanaka_takahashi} ran on")
    return judge_groups(found, "(scene, size) pairs")


def claims(s: ClaimSetup = SETUP) -> tuple[Claim, ...]:
    """The 13 claims: the seed's words (``claim``, quoted), how they are
    read (``reading``) and the rule, stated for the setup's names."""
    time_note = ("The time's log-log slope and its bootstrap 95% interval (bench.timing: calibrated samples) are "
                 "given beside as corroboration, judged by the band stated; where they disagree with the work "
                 "counts, the verdict says so and stays the work counts'. ")
    return (
        Claim(1, "The computational time and required memory for constructing the shadow maps and polygonal shadow "
                 "maps are proportional to their resolutions.", "§5 / Table 1",
              f"Per {s.psm} resolution sweep (one scene, image size and setting, ≥ {MIN_SWEEP} resolutions R), "
              "decided on the build stages' work counts (methods.work: rays + texels + pair tests; deterministic): "
              f"confirmed if their log-log slope against R is within {GROW_EXPONENT:g} ± {GROW_TOL} and the build "
              f"bytes rise at every step; refuted if the slope is beyond {GROW_EXPONENT:g} ± {GROW_FAIL} or the "
              f"bytes do not grow over the sweep; inconclusive otherwise. Time beside: agrees if the build time "
              f"slope's interval contains {GROW_EXPONENT:g}, disagrees if it lies outside "
              f"{GROW_EXPONENT - GROW_FAIL:g}..{GROW_EXPONENT + GROW_FAIL:g}. " + time_note
              + "All sweeps confirm: confirmed; any refutes: refuted. " + REPORT_WAY_RULE,
              claim_build_growth,
              reading="\"Resolution\" is a map's R x R cells (\"a 500*500 resolution shadow map\", §4.5), so "
                      "proportional means growth as R² (Table 1's build times grow with slope 2.04); memory must "
                      "rise at every step."),
        Claim(2, "Table 1: the rendering time is 17.26-19.45 s at every map resolution from 100 to 500 (the report's "
                 "column of rendering times, flat while the build times grow 27-fold)", "§4.5 / Table 1",
              f"Per {s.psm} resolution sweep (≥ {MIN_SWEEP} resolutions), decided on the render stages' work counts "
              f"(every count summed: deterministic): confirmed if |log-log slope| ≤ {FLAT_TOL}; refuted if > "
              f"{FLAT_FAIL}; inconclusive otherwise. Time beside: the render time slope's interval inside "
              f"±{TIME_FLAT} agrees, wholly outside disagrees. " + time_note
              + "All sweeps confirm: confirmed; any refutes: refuted. " + REPORT_WAY_RULE,
              claim_render_flat_in_resolution,
              reading="\"after the shadow maps have been constructed, the rendering time of shadows is ...\" "
                      "(§5): Table 1's rendering column stays at 17.24-19.45 s while the maps grow from 100 to 500."),
        Claim(3, "the rendering time of shadows is linear in the resolution of the image", "§5 / Table 2",
              f"Per {s.psm} image-size sweep (one scene and setting, ≥ {MIN_SWEEP} sizes), decided on the render "
              f"work counts: confirmed if their log-log slope against pixels is within 1 ± {LINEAR_TOL}; refuted if "
              f"beyond 1 ± {LINEAR_FAIL}; inconclusive otherwise. Time beside: the render time slope's interval "
              f"inside 1 ± {TIME_LINEAR} agrees, wholly outside disagrees. " + time_note + REPORT_WAY_RULE,
              claim_render_linear_in_pixels,
              reading="\"resolution of the image\" is its pixel count (Table 2: 100*100 ... 1000*1000); linear: "
                      "the work per pixel does not change with size (log-log slope 1)."),
        Claim(4, "The obvious advantage is the rendering time is independent from the scene complexity.",
              "§4.5 / §5",
              f"{s.psm} on each scene family ({', '.join(f + '_*' for f in s.complexity_families)}: one plate cut into "
              f"ever more triangles, and into ever more separate tiles; ≥ {MIN_SWEEP} triangle counts spanning "
              f"≥ {COMPLEXITY_RANGE:g}x), per family, image size and setting, decided on the visibility stage's "
              f"work counts (the 'rendering' stage where shading is its own stage; else the whole render): "
              f"confirmed if |log-log slope against triangles| ≤ {FLAT_TOL} for every family; refuted if the slope "
              f"is > {FLAT_FAIL} for any (one family where the work grows is a counter-example); inconclusive "
              f"otherwise. Time beside: the visibility time slope's interval inside ±{TIME_FLAT} agrees. "
              + time_note + REPORT_WAY_RULE,
              claim_render_flat_in_complexity,
              reading="\"scene complexity\" is the number of triangles (with the same shadow, and with more "
                      "silhouettes); \"independent\": a flat slope."),
        Claim(5, "Moreover, the rendering time is less than the light buffer algorithm. Table 2 shows that the "
                 "rendering time with a polygonal shadow map algorithm is about 68% of the rendering time of the "
                 "light buffer algorithm. The resolution of the light buffer has 36 sections.",
              "§5 / Table 2",
              f"{s.psm} (report's setting) against {s.light_buffer} with sectors={s.light_buffer_sectors} on the "
              "same scene and image size (Table 2's scene and sizes in the claims matrix): the ratio of median "
              "render times with its bootstrap 95% interval, from the two timed interleaved in one process (A B A "
              "B ..., per-pair ratios; bench.claim_inputs) where the store has them, else from the two cells' "
              "samples resampled apart, else unknown. Per pair: confirmed if the whole interval lies below "
              f"{PSM_LB_BELOW:g}; refuted if it lies wholly above; inconclusive otherwise (an unknown interval "
              "included). All pairs confirm: confirmed; any refutes: refuted. The visibility-stage ratio (the "
              "shared shading timed apart) is given beside with its own verdict. The measured ratio is printed "
              f"beside both of the seed's numbers: its text's {PSM_LB_RATIO:.0%} and its Table 2's "
              f"{min(TABLE2_RATIOS):.2f}-{max(TABLE2_RATIOS):.2f}.",
              claim_psm_vs_light_buffer,
              reading="The seed disagrees with itself: \"about 68%\" in the text, 0.81-0.88 in its own Table 2 "
                      "(2.6/3.06 ... 248.87/292.31). Its substance, \"the rendering time is less than the light "
                      "buffer algorithm\", is tested; 68% is one implementation's constant on a 1995 machine."),
        Claim(6, "For a 256*256 (pixels) image, when the resolution of the shadow map is less than 200*200, the "
                 "aliasing problems are obvious.", "§4.5",
              f"{s.psm} on {s.alias_image_size[0]}x{s.alias_image_size[1]} images, per scene and setting with map "
              f"resolutions below {ALIAS_RESOLUTION}: {FLIP_COLUMN} (LDR-FLIP against exact clipping, the mean over "
              f"penumbra pixels; deterministic). An error is obvious where it is ≥ {OBVIOUS_FLIP:g} (FLIP's score "
              f"for one just-noticeable difference, a uniform Delta E*ab of {JND_DELTA_E:g}). Confirmed if it "
              f"is obvious at every resolution below {ALIAS_RESOLUTION}; refuted if at none; inconclusive "
              f"otherwise. The smallest resolution ≥ {ALIAS_RESOLUTION} is given beside. All scenes confirm: "
              "confirmed; any refutes: refuted. " + REPORT_WAY_RULE,
              claim_aliasing_below_200,
              reading="\"obvious\" is perceptual, so a perceptual metric (FLIP, which scores the images as a viewer "
                      "sees them) decides, on the penumbrae where aliasing shows, as its mean (the number "
                      "FLIP's authors recommend: research.nvidia.com/publication/2020-07_FLIP, \"Hindsight\"). "
                      "FLIP's paper and documentation tie no value of it to a visible or an obvious difference, "
                      f"so the threshold {OBVIOUS_FLIP:g} is FLIP's score for one just-noticeable colour "
                      f"difference, a uniform Delta E*ab = {JND_DELTA_E:g} (Sharma, Digital Color Imaging "
                      "Handbook, 2003, after Mahy et al. 1994) between grey patches at this project's viewing "
                      "condition: a penumbra below it differs on average by less than a viewer can just "
                      "notice, so not obviously (a lower bound for \"obvious\"). No knee at 200 is asked for: "
                      "the seed says only that below 200 it is obvious."),
        Claim(7, "For a 500*500 resolution shadow map, if each cell has more than one element, it requires at least "
                 "10 Mbytes.", "§4.5",
              f"The claim is arithmetic ({MEMORY_RESOLUTION}² cells x 40 bytes = {MEMORY_BYTES / 1e6:g} MB at one "
              f"element each); what is measured is whether the scenes' {MEMORY_RESOLUTION}² maps meet its premise "
              "(the 'shadow map 0' stage's records per cell, mean) and what a map takes in the 40-byte layout and in "
              f"ours. Confirmed if the maps with > 1 record per cell need ≥ {MEMORY_BYTES / 1e6:g} MB "
              f"({MEMORY_BYTES:,} bytes) in the 40-byte layout (the arithmetic makes a refutation impossible once the "
              "premise holds); inconclusive if no map meets the premise.",
              claim_memory_500,
              reading="Bytes are deterministic: no interval."),
        Claim(8, "With this technique, non-polygonal objects are allowed but curved surfaces cannot be rendered. [...] "
                 "If there are no common critical points, the polygonal shadow map cannot be derived. (Figure 20)",
              "§5 / Fig. 20",
              f"{s.psm} {ERROR} on {s.curved_scene} (a curved sphere blocker) over {s.flat_scene} (a flat square of the sphere's "
              f"cross-section area), same image size and setting: confirmed if ≥ {CURVED_FACTOR}x in every setting; "
              f"refuted if < {CURVED_NONE}x in any; inconclusive otherwise. {s.box_scene} (a cube of the same "
              "cross-section) beside: whether the failure is curvature's or any outline that differs between the "
              "ends. Unmatched critical-point shares beside. " + REPORT_WAY_RULE,
              claim_curved_surfaces,
              reading="Errors against exact clipping are deterministic: no interval."),
        Claim(9, "When a very long linear light source is used, the two end shadow maps may not see all the same "
                 "objects. In this case, our technique does not apply.", "§5",
              f"{s.psm} (the method's default setting) on {s.long_light_prefix}* scenes, per image size (≥ {MIN_SWEEP} lengths "
              f"from info['light_length']): {ERROR} against length. Confirmed if the rank correlation is ≥ {LONG_RANK}, "
              f"the longest light's error ≥ {LONG_FACTOR}x the shortest's and, where primitive pairing ran on the "
              f"same scenes (the control: a longer light widens every penumbra), that growth ≥ {LONG_CONTROL}x the "
              f"control's; refuted if the growth is ≤ {LONG_NONE}x; inconclusive otherwise. Unmatched shares per "
              "length beside.",
              claim_long_lights,
              reading="Errors against exact clipping are deterministic: no interval."),
        Claim(10, "As the scene becomes more complicated, critical points in the two shadow maps might have different "
                  "orders. At this moment, care must be taken to properly pair the light positions found in Step 3. "
                  "[...] Figure 19(c) is a case where the order of some critical points are crossed as explained in "
                  "Figure 17.", "§4.4-4.5 / Fig. 17, 19(c)",
              f"{s.psm} (report's setting) on {s.crossed_scene} against its control {s.crossed_control} (the same "
              "floor and blockers, moved apart so that no plane through the light meets both: none of their critical "
              "lines cross), per image size, over the map resolutions >= "
              f"{CROSSED_MIN_RESOLUTION} both scenes have: the crossed scene must have more crossed line pairs than "
              "the control at each (info['crossed_line_pairs']; the control keeps only the high blocker's crossings "
              "with the floor's edges, which shade no point; else inconclusive); then the median over those "
              f"resolutions of {CROSSED_COLUMN} (the 99th percentile of the visibility error against exact) on "
              f"{s.crossed_scene} over the control's median: confirmed if ≤ {CROSSED_FACTOR}; refuted if > "
              f"{CROSSED_FAIL}; inconclusive otherwise. " + REPORT_WAY_RULE,
              claim_crossed_orders,
              reading="The method handles crossed orders if the same blockers with their orders crossed cost "
                      "little more error than without: a control with the same floor and blockers, only placed "
                      "apart (scenes/fig19c_control.toml says why each choice). The 99th percentile, not the "
                      "RMSE: at one map resolution the RMSE is decided by whether an image row falls in the "
                      "sliver of a map row at a shadow edge parallel to the light (one line of pixels; fig19c "
                      "0.0039 at map 300, 0.0220 at 310), which crossings do not cause; mispaired crossings "
                      "would err over an area. Resolutions below 200 are left out: there the seed itself says "
                      "the aliasing is obvious (claim 6), and the control's low blocker loses its shadow to the "
                      "depth bias at map 100."),
        Claim(11, "Comparing to view interpolation, this technique uses a multiple-level shadow map data structure. "
                  "This avoids the problems with holes [...] This technique solves the hole problem. An example is "
                  "shown in Figure 21.", "§5 / Fig. 21",
              f"{s.holes_scene}, per image size, on the hole pixels only: exact visibility with and without the "
              "hidden blocker differs there (the mask is stored with the scene's reference, bench.claim_inputs); "
              f"{HOLE_COLUMN} of {s.psm} (report's setting), of {s.view_interpolation} (best of its cells) and of "
              f"{s.point_shadow_maps} at the same light positions (points = views + 2: computed maps, no holes). "
              f"Confirmed if the PSM's is at most the point maps' and view interpolation's is > {HOLE_FACTOR:g}x the "
              "point maps' (its error there is the hole, not its quadrature); without point maps, if the PSM's is "
              f"below 1/{HOLE_FACTOR:g} of view interpolation's; refuted if the PSM's is at or above view "
              "interpolation's; inconclusive otherwise.",
              claim_holes,
              reading="The hole problem is the shadow of an object neither end sees (§3: \"invisible from the two "
                      "end-points, but ... visible from an in-between point\"): measured on exactly the pixels that "
                      "object shadows, not on the whole image, whose error is mostly quadrature."),
        Claim(12, "Worst, even though a given resolution would give good results, another higher resolution may show "
                  "other artifacts.", "§5",
              f"{s.psm} resolution sweeps (≥ {MIN_SWEEP} resolutions): {ERROR} against resolution. Confirmed if in "
              f"some sweep a higher resolution's error exceeds the best error at lower resolutions by > "
              f"{RISE_TOLERANCE:.0%} (the rises are listed); refuted if no sweep rises and one has ≥ "
              f"{MONOTONE_SWEEP} resolutions reaching {HIGH_RESOLUTION}; inconclusive otherwise. " + REPORT_WAY_RULE,
              claim_higher_resolution_artifacts,
              reading="\"may show\": one counter-example confirms it; errors are deterministic."),
        Claim(13, "The overall improvement makes the technique achieve over 10 times faster than the linear light "
                  "buffer algorithm.", "§3.2, of Tanaka-Takahashi",
              f"{s.tanaka_takahashi} against {s.light_buffer} with sectors={s.light_buffer_sectors} on the "
              f"complexity and clutter series, same scene and image size: the render-time speed-up with its "
              f"bootstrap 95% interval; confirmed if it lies wholly ≥ {TT_SPEEDUP:g}, refuted if wholly below; "
              f"not measured without {s.tanaka_takahashi} records (the method is not implemented yet).",
              claim_tanaka_takahashi,
              reading="A speed-up that must hold as scenes grow: measured on the complexity and clutter series, "
                      "not on one 20-triangle scene."),
    )


CLAIMS = claims()


def evaluate(cells: pd.DataFrame, setup: ClaimSetup = SETUP, paired: list[dict] | None = None) -> list[dict]:
    """One entry per claim (see the module's docstring), measured on the
    methods and scenes ``setup`` names; ``paired``: the store's interleaved
    timings (``bench.claim_inputs.read_paired``), which claim 5 prefers."""
    df = prepare(cells, setup)
    out = []
    for c in claims(setup):
        j = c.judge(df, setup, paired=paired) if c.id == 5 else c.judge(df, setup)
        out.append({"id": c.id, "claim": c.claim, "source": c.source, "reading": c.reading, "numbers": clean(j.numbers),
                    "rule": c.rule, "verdict": j.verdict, "why": j.why})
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
            str(e["id"]), f"\"{e['claim']}\" ({e['source']})" + (f" Read as: {e['reading']}" if e.get("reading") else ""),
            _text(e["numbers"]) or "none", e["rule"], f"**{e['verdict']}**: {e['why']}")) + " |")
    return ("## The report's claims in our numbers\n\nEach claim of the report, measured in this store and judged "
            f"by the rule beside it ({counts}); the same in [claims.json](claims.json). Errors are `{ERROR}` "
            "(noise-free); times are medians of calibrated samples with bootstrap 95% intervals (bench.timing); "
            "the scaling claims (1-4) are decided on the work counts, the time beside them.\n\n" + "\n".join(rows) + "\n")


# --- what the claims read from a store beyond its table -----------------------------------------------------------


def store_inputs(results, df: pd.DataFrame) -> tuple[pd.DataFrame, list[dict]]:
    """``df`` with ``HOLE_COLUMN`` and ``hole_pixels`` (claim 11: each
    cell's visibility RMSE against exact clipping on the store's hole mask of
    its scene, ``bench.claim_inputs``; NaN where there is none) and the
    store's current interleaved timings (claim 5). Reads the stored arrays;
    runs nothing."""
    from pathlib import Path

    from bench.claim_inputs import read_holes, read_paired

    results = Path(results)
    errors, counts, masks = [], [], {}
    for _, r in df.iterrows():
        ref = (r.get("reference_arrays") or {}) if isinstance(r.get("reference_arrays"), dict) else {}
        arrays = r.get("arrays") if isinstance(r.get("arrays"), dict) else {}
        e = n = np.nan
        if ref.get("file") and arrays.get("file"):
            if ref["file"] not in masks:
                masks[ref["file"]] = read_holes(results, ref["file"])
            mask = masks[ref["file"]]
            if mask is not None and mask.any():
                try:
                    with np.load(results / arrays["file"]) as z, np.load(results / ref["file"]) as ex:
                        vis, exact = np.asarray(z["visibility"], float), np.asarray(ex["exact_visibility"], float)
                    if vis.shape == mask.shape == exact.shape:
                        e, n = float(np.sqrt(np.mean((vis[mask] - exact[mask]) ** 2))), int(mask.sum())
                except (OSError, ValueError, KeyError):
                    pass
        errors.append(e)
        counts.append(n)
    out = df.assign(**{HOLE_COLUMN: errors, "hole_pixels": counts})
    try:
        paired = read_paired(results)
    except Exception:  # noqa: BLE001 - a store the claims cannot read pairs from has none
        paired = []
    return out, paired
