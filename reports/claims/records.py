"""Record accessors: what the claims and the report read from a store's
cells, one copy (``reports.build`` imports these).

The table is ``results.store``'s (one row per recorded cell); ``prepare``
makes the columns every claim reads uniform. The stage accessors read a
cell's ``stages`` list (``bench.timing.stage_summaries``), the info
accessors its ``info`` dict. ``store_inputs`` adds what the claims read
from a store beyond its table (hole errors, interleaved timings). Nothing
here runs a method."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from .setup import PSM_DEFAULTS, SETUP, ClaimSetup

RMSE_VISIBILITY_EXACT = "rmse_visibility_exact"  # the claims' error: visibility RMSE against exact clipping
# the numbers the claims read; a table without one (e.g. no exact reference) has it as NaN. A claim that
# reads another column names it in its ``@claim(columns=...)`` (``prepare`` adds those too).
NUMERIC_COLUMNS = ("render_seconds", "total_seconds", "pixels_total", "triangles", RMSE_VISIBILITY_EXACT)
SAMPLE_COLUMNS = ("build_samples", "render_samples")  # bench.timing's samples; [] in a store written before them
WORK_COUNTS = ("rays", "pair_tests", "crossings", "texels", "texel_reads", "shading_evaluations")


# --- the table ---------------------------------------------------------------------------------------------------


def prepare(cells: pd.DataFrame, s: ClaimSetup = SETUP, columns=()) -> pd.DataFrame:
    """The scored cells (no reason, no failure), with the columns every claim
    reads made uniform: ``params``/``info`` dicts, ``stages`` lists, a
    ``size`` label, the numeric ``NUMERIC_COLUMNS`` and ``columns`` (NaN
    where absent), and ``setting``: the params with the polygonal shadow
    map's defaults (``PSM_DEFAULTS``) filled in for ``s.psm``'s cells."""
    df = cells.copy()
    for column, kind in (("params", dict), ("info", dict), ("stages", list)):
        values = df[column] if column in df else pd.Series([None] * len(df), index=df.index, dtype=object)
        df[column] = [v if isinstance(v, kind) else kind() for v in values]
    for column in ("reason", "failure"):
        if column in df:
            df = df[df[column].isna()]
    for column in (*NUMERIC_COLUMNS, *columns):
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


def is_report_way(g: pd.DataFrame) -> bool:
    """Whether a group of PSM cells ran the report's method (``PSM_DEFAULTS``)."""
    return bool(len(g)) and all(g["setting"].iloc[0].get(k) == v for k, v in PSM_DEFAULTS.items())


def with_param(df: pd.DataFrame, name: str) -> pd.DataFrame:
    """``df`` with the setting's ``name`` as a column (NaN where absent)."""
    return df.assign(**{name: [s.get(name, np.nan) for s in df["setting"]]})


def setting_key(setting: dict, without=()) -> str:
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
    keyed = df.assign(_key=[setting_key(s, without) for s in df["setting"]])
    out = []
    for parts, g in keyed.groupby([*by, "_key"], sort=True):
        setting = g["setting"].iloc[0]
        label = " ".join(str(p) for p in parts[:-1])
        if vary:
            label += " (" + ", ".join(f"{k}={setting.get(k)}" for k in vary) + ")"
        out.append((label.strip(), g.drop(columns="_key")))
    return out


def per_value(g: pd.DataFrame, value: str, columns: list[str]) -> pd.DataFrame:
    """Median of ``columns`` per distinct ``value``, sorted by it."""
    return g.dropna(subset=[value]).groupby(value)[columns].median().sort_index()


def scored(df: pd.DataFrame) -> pd.DataFrame:
    """The cells with an error against exact clipping."""
    return df[df[RMSE_VISIBILITY_EXACT].notna()]


# --- stages and info ----------------------------------------------------------------------------------------------


def build_sum(stages: list, field_name: str) -> float:
    return float(sum(s.get(field_name) or 0 for s in stages if s.get("kind") == "build"))


def stage_named(stages: list, name: str) -> dict | None:
    return next((s for s in stages if s.get("name") == name), None)


def _visibility_stage(stages: list) -> dict | None:
    """The ``rendering`` stage where the shading is timed apart (a ``shading``
    stage): the visibility work alone; None otherwise."""
    if stage_named(stages, "shading") is None:
        return None
    return stage_named(stages, "rendering")


def visibility_seconds(stages: list) -> float:
    """The ``rendering`` stage's warm median where the shading is timed apart
    (a ``shading`` stage): the visibility work alone. NaN otherwise."""
    vis = _visibility_stage(stages)
    return np.nan if vis is None else float(vis.get("warm_median", np.nan))


def visibility_ci(stages: list):
    """The 95% interval (``warm_ci``) of ``visibility_seconds``; None where
    there is none."""
    vis = _visibility_stage(stages)
    return None if vis is None else vis.get("warm_ci")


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


def time_interval(r, column: str) -> tuple[float, float] | None:
    """``(lo, hi)`` of a cell's ``render_seconds`` (its record's
    ``render_ci``), or of its ``total_seconds`` (``build_ci`` plus
    ``render_ci``; the render's alone where the cell has no build time).
    None where unknown, and for any other column."""
    def ci(name):
        v = r.get(f"{name}_ci") if hasattr(r, "get") else None
        return v if isinstance(v, (list, tuple)) and len(v) == 2 else None
    if column == "render_seconds":
        return tuple(ci("render")) if ci("render") else None
    if column == "total_seconds":
        b, rr = ci("build"), ci("render")
        has_build = bool(r.get("build_seconds")) if hasattr(r, "get") else False
        if rr and (b or not has_build):
            return (rr[0] + (b[0] if b else 0.0), rr[1] + (b[1] if b else 0.0))
    return None


# --- samples and work counts --------------------------------------------------------------------------------------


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


# --- sweeps of the polygonal shadow map -----------------------------------------------------------------------------

MIN_SWEEP = 3  # values of a swept quantity a fit needs


def psm_sweeps(df: pd.DataFrame, value: str, by=("scene", "size"), s: ClaimSetup = SETUP) -> list[tuple[str, pd.DataFrame]]:
    """Polygonal-shadow-map groups (one ``by`` and setting) with ≥ MIN_SWEEP values of ``value``."""
    psm = with_timings(with_param(method_cells(df, s.psm), "resolution"))
    out = []
    for label, g in groups(psm, by, without=(value,) if value == "resolution" else ()):
        if g[value].dropna().nunique() >= MIN_SWEEP:
            out.append((label, g))
    return out


def most_values(df: pd.DataFrame, value: str, by=("scene", "size"), s: ClaimSetup = SETUP) -> int:
    """The most distinct values of ``value`` in one polygonal-shadow-map group: what a
    sweep too short to fit did reach."""
    psm = with_param(method_cells(df, s.psm), "resolution")
    without = (value,) if value == "resolution" else ()
    return max((int(g[value].dropna().nunique()) for _, g in groups(psm, by, without)), default=0)


# --- what the claims read from a store beyond its table -----------------------------------------------------------

HOLE_COLUMN = "hole_rmse_visibility_exact"  # claim 11: visibility RMSE on the pixels only the hidden blocker shadows


def store_inputs(results, df: pd.DataFrame, records: list[dict] | None = None) -> tuple[pd.DataFrame, list[dict]]:
    """``df`` with ``highlights`` (claims 15-16: per object of a polygon-lit
    scene, its highlight against the light's mirror image, ``reports.claims.
    highlights``; None elsewhere), ``HOLE_COLUMN`` and ``hole_pixels`` (claim 11: each
    cell's visibility RMSE against exact clipping on the store's hole mask of
    its scene, ``bench.claim_inputs``; NaN where there is none) and the
    store's current interleaved timings (claim 5; ``records``, the store's
    valid records where the caller holds them, spares their second read).
    Reads the stored arrays; runs nothing."""
    from pathlib import Path

    from bench.claim_inputs import read_highlight_geometry, read_holes, read_paired

    from .highlights import HIGHLIGHTS, highlight_stats

    results = Path(results)
    errors, counts, masks, geometries, highlights = [], [], {}, {}, []
    for _, r in df.iterrows():
        ref = (r.get("reference_arrays") or {}) if isinstance(r.get("reference_arrays"), dict) else {}
        arrays = r.get("arrays") if isinstance(r.get("arrays"), dict) else {}
        h = None
        if ref.get("file") and arrays.get("file"):
            if ref["file"] not in geometries:
                geometries[ref["file"]] = read_highlight_geometry(results, ref["file"])
            geometry = geometries[ref["file"]]
            if geometry is not None:
                try:
                    with np.load(results / arrays["file"]) as z:
                        radiance = np.asarray(z["radiance"], float)
                    if radiance.shape[:2] == geometry["object_id"].shape:
                        h = highlight_stats(radiance, geometry)
                except (OSError, ValueError, KeyError):
                    pass
        highlights.append(h)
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
    out = df.assign(**{HOLE_COLUMN: errors, "hole_pixels": counts, HIGHLIGHTS: highlights})
    try:
        paired = read_paired(results, records)
    except Exception:  # noqa: BLE001 - a store the claims cannot read pairs from has none
        paired = []
    return out, paired
