"""The report's tables, from a store's table of cells (``StoreView.table``
with the report's setting columns): Table 1 (stages, per method), Table 2
(rendering time against image size), what the truth resolves, speed-up
against path tracing, critical-point matching, failed cells, a scene's
cells, and the rows of the CSVs beside them. Each returns ``Table``s
(``reports.table``) and, where a CSV is written, its rows; the sections
(``reports.sections``) say what they mean."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from methods.work import COUNTS as WORK_COUNTS
from reports.claims import fallback_share, stage_named, unmatched_share
from reports.claims.records import time_interval, visibility_ci, visibility_seconds  # noqa: F401 - plots.py imports time_interval from here
from reports.columns import ERROR_VIS, FLOOR, RESOLVE_FACTOR, SPEEDUP_BASE, SPEEDUP_ERROR, UNRESOLVED, noise_rmse
from reports.settings import in_setting_order, label, label_keys, sort_value
from reports.table import Cell, Table, fmt


def _fallback_share(r) -> float | None:
    """Points a map method shaded by its fallback (out of its maps), over the shaded points."""
    info = r.get("info") if isinstance(r.get("info"), dict) else {}
    share = fallback_share(info, r.get("pixels"))
    return None if share is None or share != share else share

def _unresolved_mark(value, noise, column: str) -> str:
    """The mark on a truth-based error the truth's noise cannot resolve."""
    if not column.endswith("_truth") or noise is None or not isinstance(value, (int, float)) or value != value:
        return ""
    return f" {UNRESOLVED}" if value <= RESOLVE_FACTOR * noise else ""


def _error_cell(value, noise, column: str) -> Cell:
    if not isinstance(value, (int, float)) or value != value:
        return Cell("")
    return Cell(fmt(value) + _unresolved_mark(value, noise, column), float(value))


def timed_cell(median, ci) -> Cell | None:
    """A time with its bootstrap 95% interval (``bench.timing``) as
    "median ± half-width" (the larger side); the bare median where the
    record holds no interval (a store written before samples were kept)."""
    if median is None or not isinstance(median, (int, float)) or median != median:
        return None
    if isinstance(ci, (list, tuple)) and len(ci) == 2 and all(isinstance(v, (int, float)) for v in ci):
        half = max(float(median) - float(ci[0]), float(ci[1]) - float(median), 0.0)
        return Cell(f"{fmt(median)} ± {fmt(half, 2)}", float(median))
    return Cell(fmt(median), float(median))


def _stages_of(cells: pd.DataFrame) -> list[str]:
    """Every stage any of the cells has (scan-line PSM cells have no maps), in the order of the fullest."""
    stages = []
    for cell_stages in sorted(cells["stages"], key=len, reverse=True):
        stages += [s["name"] for s in cell_stages if s["name"] not in stages]
    return stages


def stage_table(cells: pd.DataFrame, err: str, with_scene: bool) -> tuple[Table, list[dict]]:
    """Table 1 style for scored cells of one method: only the stages it has;
    settings in numeric order. Also the rows as CSV records."""
    stages = _stages_of(cells)
    with_fallback = any(_fallback_share(r) is not None for _, r in cells.iterrows())
    counts = work_columns(cells)
    header = (["scene", "size"] if with_scene else []) + ["setting"] + [f"{s} (s)" for s in stages] + \
        ["total (s)", "bytes", err, "truth noise rmse", ERROR_VIS] + (["fallback share"] if with_fallback else []) + \
        [c.replace("_", " ") for c in counts]
    table, csv_rows = Table(header), []
    for _, r in in_setting_order(cells, ("scene", "pixels_total") if with_scene else ()).iterrows():
        times = {s["name"]: s["warm_median"] for s in r["stages"]}
        shown = {s["name"]: timed_cell(s["warm_median"], s.get("warm_ci")) for s in r["stages"]}
        noise = noise_rmse(r)
        size = Cell(r["size"], float(r["pixels_total"]))
        table.rows.append(([r["scene"], size] if with_scene else []) + [r["short"]] + [shown.get(s) for s in stages] +
                          [r["total_seconds"], int(r["bytes_total"]), _error_cell(r.get(err), noise, err), noise,
                           r.get(ERROR_VIS)] + ([_fallback_share(r)] if with_fallback else []) + work_cells(r, counts))
        csv_rows.append({"scene": r["scene"], "size": r["size"], "method": r["method"], "setting": r["short"],
                         **{f"{s} (s)": times.get(s) for s in stages},
                         **{f"{s} 95% CI (s)": _ci_text(st.get("warm_ci")) for st in r["stages"]
                            for s in [st["name"]] if s in stages},
                         "total (s)": r["total_seconds"],
                         "bytes": r["bytes_total"], err: r.get(err), ERROR_VIS: r.get(ERROR_VIS),
                         "fallback share": _fallback_share(r), **work_csv(r)})
    return table, csv_rows


def work_columns(cells: pd.DataFrame) -> list[str]:
    """The work counts (``methods.work``) a method's stage table shows: each
    count some setting of it did or could not count; a count that is 0 in
    every setting (none of that work done) is left out, as a stage the
    method lacks is."""
    works = [w for w in cells.get("work", pd.Series(dtype=object)) if isinstance(w, dict)]
    return [c for c in WORK_COUNTS if any(w.get(c) != 0 for w in works)]


def work_cells(r, counts: list[str]) -> list:
    """One row's work counts (exact integers, sorted as numbers); ``not
    counted`` where the method could not count it."""
    work = r.get("work") if isinstance(r.get("work"), dict) else {}
    return [Cell("not counted") if work.get(c) is None else Cell(f"{int(work[c]):,}", float(work[c]))
            for c in counts]


def work_csv(r) -> dict:
    """Every work count of a row for the CSV (empty where not counted)."""
    work = r.get("work") if isinstance(r.get("work"), dict) else {}
    return {c: work.get(c) for c in WORK_COUNTS}


def _applicable(g: pd.DataFrame) -> pd.DataFrame:
    return g[g["reason"].isna()] if "reason" in g else g


def table1_csv(df: pd.DataFrame, err: str) -> pd.DataFrame:
    """Table 1's rows as one CSV (``table1_stages.csv``): per scene and
    size (in pixel order), per method, its scored cells in setting order."""
    rows = []
    for _, gs in sorted(df.groupby(["scene", "size"]), key=lambda kv: (kv[0][0], kv[1]["pixels_total"].iloc[0])):
        for _, g in gs.groupby("method", sort=True):
            applicable = _applicable(g)
            if not applicable.empty:
                rows += stage_table(applicable, err, with_scene=False)[1]
    return pd.DataFrame(rows)


def table1_by_method(df: pd.DataFrame, err: str) -> list[dict]:
    """Table 1 (``reports.sections.table1``): one table per method over
    every scene, its warnings, and the scenes where it did not apply, with
    the reason."""
    out = []
    for method, g in df.groupby("method", sort=True):
        applicable = _applicable(g)
        skipped = sorted({f"{r['scene']} ({r['size']}): {r['reason']}" for _, r in g.iterrows()
                          if isinstance(r.get("reason"), str)})
        table = stage_table(applicable, err, with_scene=True)[0] if not applicable.empty else None
        warnings = sorted({w for ws in applicable["warnings"] for w in ws}) if "warnings" in applicable else []
        out.append({"method": method, "table": table, "not_applicable": skipped, "warnings": warnings,
                    "cells": len(applicable)})
    return out


def resolution_table(df: pd.DataFrame, err: str) -> Table | None:
    """Per scene: what the truth can resolve, against the errors it scores."""
    table = Table(["scene", "size", "truth", "noise rmse", "noise floor (rel. SE)", "smallest method error",
                   "noise / error", "noise <= 1/10 of it"])
    for (scene, size), g in df.groupby(["scene", "size"], sort=True):
        ok = g[g["reason"].isna()]
        noise = [n for n in (noise_rmse(r) for _, r in ok.iterrows()) if n is not None]
        if not noise:
            continue
        # the rivals: shadow algorithms whose results differ from exact clipping (analytic methods
        # reproduce it to rounding); not the truth's own estimator at low spp (SPEEDUP_BASE), which
        # no truth of the same kind can resolve at comparable spp
        approx = ok["rmse_visibility_exact"] > 1e-9 if "rmse_visibility_exact" in ok else ok["method"] != "exact"
        rivals = ok[approx & ok[err].notna() & (ok["method"] != SPEEDUP_BASE)] if err in ok else ok.iloc[0:0]
        best = rivals.loc[rivals[err].idxmin()] if not rivals.empty else None
        est = ok["truth_estimator"].dropna().iloc[0] if "truth_estimator" in ok and ok["truth_estimator"].notna().any() \
            else "independent"
        spp = ok["truth_spp"].dropna().iloc[0] if "truth_spp" in ok else ""
        ratio = noise[0] / best[err] if best is not None else None
        table.rows.append([scene, Cell(size, float(ok["pixels_total"].iloc[0])), f"{est}, {int(spp)} spp", noise[0],
                           ok["truth_noise_floor"].dropna().iloc[0] if "truth_noise_floor" in ok else None,
                           Cell(f"{best['method']} ({best['short']}): {fmt(best[err])}", float(best[err]))
                           if best is not None else "", ratio,
                           ("yes" if ratio <= 0.1 else "no") if ratio is not None else ""])
    return table if table.rows else None


def speedup_table(df: pd.DataFrame) -> tuple[Table | None, pd.DataFrame, str]:
    """How much faster each method reaches its own error than path tracing
    does: the path tracer's time at that error, interpolated log-log on its
    (total time, error) curve, over the method's total time. Beyond the
    curve's ends the last segment's slope is extended (marked ~)."""
    table, csv_rows = Table(["scene", "size", "method", "setting", SPEEDUP_ERROR, "method (s)", "path tracing (s)",
                             "speed-up"]), []
    for (scene, size), g in df.groupby(["scene", "size"], sort=True):
        ok = g[g["reason"].isna() & g[SPEEDUP_ERROR].notna()] if SPEEDUP_ERROR in g else g.iloc[0:0]
        base = ok[ok["method"] == SPEEDUP_BASE].sort_values("total_seconds")
        if len(base) < 2:
            continue
        lt, le = np.log(base["total_seconds"].to_numpy(float)), np.log(base[SPEEDUP_ERROR].clip(lower=FLOOR)
                                                                        .to_numpy(float))
        order = np.argsort(-le)  # error falls as time grows: interpolate time as a function of error
        le, lt = le[order], lt[order]
        for method, gm in ok[ok["method"] != SPEEDUP_BASE].groupby("method", sort=True):
            r = gm.loc[gm[SPEEDUP_ERROR].idxmin()]
            e = float(r[SPEEDUP_ERROR])
            if e <= FLOOR:
                table.rows.append([scene, size, method, r["short"], e, r["total_seconds"],
                                   "exact: no path-tracing time reaches 0", ""])
                continue
            x = np.log(e)
            inside = le.min() <= x <= le.max()
            if inside:
                t_pt = float(np.exp(np.interp(-x, -le, lt)))
            else:
                i0, i1 = (0, 1) if x > le.max() else (len(le) - 2, len(le) - 1)
                slope = (lt[i1] - lt[i0]) / (le[i1] - le[i0]) if le[i1] != le[i0] else 0.0
                t_pt = float(np.exp(lt[i1] + slope * (x - le[i1])))
            speed = t_pt / max(float(r["total_seconds"]), 1e-9)
            table.rows.append([scene, size, method, r["short"], e, r["total_seconds"], t_pt,
                               Cell(("" if inside else "~") + f"{speed:.3g}x", speed)])
            csv_rows.append({"scene": scene, "size": size, "method": method, "setting": r["short"],
                             SPEEDUP_ERROR: e, "method seconds": r["total_seconds"], "path tracing seconds": t_pt,
                             "speed-up": speed, "extrapolated": not inside})
    speeds = pd.DataFrame(csv_rows)
    if not table.rows:
        return None, speeds, ""
    medians = "; ".join(f"{m} {v:.3g}x" for m, v in speeds.groupby("method")["speed-up"].median().items()) \
        if not speeds.empty else ""
    text = (f"Each method at its most accurate setting (`{SPEEDUP_ERROR}`, noise-free), against `{SPEEDUP_BASE}`'s "
            "error-against-time curve (total seconds, log-log interpolation; ~ marks an extrapolation beyond the "
            f"curve). Median speed-up over scenes: {medians}.")
    return table, speeds, text


def _ci_text(ci) -> str | None:
    return f"{ci[0]:.6g}..{ci[1]:.6g}" if isinstance(ci, (list, tuple)) and len(ci) == 2 else None


def size_tables(df: pd.DataFrame, quality: dict) -> tuple[list[tuple[str, Table]], pd.DataFrame]:
    """Table 2 style: rendering time against image size, per scene and
    setting that was run at several sizes; each column labelled with its
    method and parameters."""
    out, rows_csv = [], []
    for scene, g in df.groupby("scene"):
        g = g[g["reason"].isna()]
        swept = g.groupby(["method", "params_json"])["size"].nunique()
        swept = swept[swept > 1]
        if swept.empty:
            continue
        columns = []
        for method in sorted({m for m, _ in swept.index}):
            params = [json.loads(p) for m, p in swept.index if m == method]
            keys = label_keys(params, quality.get(method))
            for p in sorted(params, key=lambda p: tuple(sort_value(p.get(k)) for k in keys)):
                columns.append((method, json.dumps(p, sort_keys=True), f"{method} ({label(p, keys)})"))
        # per setting two columns: the whole render (the report's measure, shading included) and the
        # visibility work alone (the rendering stage, where the shared shading is timed apart)
        table = Table(["image"] + [h for c in columns for h in (f"{c[2]} render", f"{c[2]} visibility")])
        for px in sorted(g["pixels_total"].unique()):
            size = g[g["pixels_total"] == px]["size"].iloc[0]
            row = [Cell(size, float(px))]
            for m, p, name in columns:
                sel = g[(g["method"] == m) & (g["params_json"] == p) & (g["pixels_total"] == px)]
                t = sel["render_seconds"].iloc[0] if len(sel) else None
                v = visibility_seconds(sel["stages"].iloc[0]) if len(sel) else None
                t_ci = sel["render_ci"].iloc[0] if len(sel) and "render_ci" in sel else None
                v_ci = visibility_ci(sel["stages"].iloc[0]) if len(sel) else None
                row += [timed_cell(t, t_ci), timed_cell(v, v_ci)]
                rows_csv.append({"scene": scene, "size": size, "method": m, "setting": name, "params": p,
                                 "render (s)": t, "render 95% CI (s)": _ci_text(t_ci),
                                 "visibility (s)": v, "visibility 95% CI (s)": _ci_text(v_ci)})
            table.rows.append(row)
        out.append((scene, table))
    return out, pd.DataFrame(rows_csv)


MATCHING_INFO = ("unmatched_critical_points", "fallback_points", "crossed_line_pairs")


def matching_table(df: pd.DataFrame) -> Table | None:
    """Per cell of any method that records critical-point pairing or
    fallback counts in its ``info`` (the polygonal shadow map does): the
    share of critical points without a partner in the other map, and of
    points shaded by the fallback (Step 1's points outside a map)."""
    def has_counts(r) -> bool:
        info = r["info"] if isinstance(r["info"], dict) else {}
        detail = (stage_named(r["stages"] if isinstance(r["stages"], list) else [], "polygonal s.m.") or {}) \
            .get("detail") or {}
        return any(k in info or k in detail for k in MATCHING_INFO)

    ok = df[df["reason"].isna()]
    cells = ok[[has_counts(r) for _, r in ok.iterrows()]] if len(ok) else ok
    table = Table(["scene", "size", "method", "setting", "unmatched critical points", "critical points",
                   "unmatched share", "fallback points", "fallback share", "crossed line pairs"])
    for _, r in in_setting_order(cells, ("scene", "pixels_total", "method")).iterrows():
        info = r["info"] if isinstance(r["info"], dict) else {}
        stages = r["stages"] if isinstance(r["stages"], list) else []
        detail = (stage_named(stages, "polygonal s.m.") or {}).get("detail") or {}
        table.rows.append([r["scene"], r["size"], r["method"], r["short"],
                           info.get("unmatched_critical_points", detail.get("unmatched_critical_points")),
                           info.get("critical_points_total", detail.get("critical_points")),
                           unmatched_share(info, stages), info.get("fallback_points"),
                           fallback_share(info, r.get("pixels")), info.get("crossed_line_pairs")])
    return table if table.rows else None


def failed_table(df: pd.DataFrame) -> Table | None:
    if "failure" not in df or not df["failure"].notna().any():
        return None
    return Table(["scene", "size", "method", "cell", "failure"],
                 [[r["scene"], r["size"], r["method"], r["label"], r["failure"]]
                  for _, r in df[df["failure"].notna()].sort_values("label").iterrows()])


def scene_cells_table(g: pd.DataFrame, err: str) -> Table:
    """Every scored cell of one scene and size, for its section."""
    table = Table(["method", "setting", "build (s)", "render (s)", "total (s)", "bytes", err, ERROR_VIS,
                   f"{ERROR_VIS}_penumbra"])
    for _, r in in_setting_order(g, ("method",)).iterrows():
        build = sum(s.get("warm_median") or 0 for s in r["stages"] if s.get("kind") == "build")
        table.rows.append([r["method"], r["short"], build, r["render_seconds"], r["total_seconds"],
                           int(r["bytes_total"]), _error_cell(r.get(err), noise_rmse(r), err), r.get(ERROR_VIS),
                           r.get(f"{ERROR_VIS}_penumbra")])
    return table

