"""``penumbra report``: tables and figures from a result store alone.

Reads ``records/``, ``arrays/``, ``metrics.json`` and ``methods.json`` of a
results folder; never imports or runs a method. Writes ``index.html`` (the
page to open: claims, Tables 1 and 2, one section per scene with images,
crops, error maps and plots; ``reports.html``), ``index.md`` and CSVs (for
diffs and scripts), and the PNGs both link to."""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from results.metrics import pareto_front
from results.store import StoreError, StoreView, file_problem, read_store
from infra.atomic import write_bytes, write_json
from methods.limits import read_json
from methods.work import COUNTS as WORK_COUNTS
from reports import images as scene_images_lib
from reports.claims import claims_markdown, evaluate, fallback_share, stage_named, store_inputs, unmatched_share
from reports.axes import legible_log_axis
from reports.settings import in_setting_order, label, label_keys, quality_params, read_method_registry, \
    setting_columns, sort_value
from reports.rates import rates_table
from reports.table import Cell, Table, fmt, md_escape

ERROR = "rmse_radiance_truth"  # the headline error; falls back to exact where there is no truth
ERROR_VIS = "rmse_visibility_exact"
FLOOR = 1e-12  # errors of exact methods against exact clipping are 0: drawn at this floor on log axes
SPEEDUP_ERROR = "rmse_radiance_exact"  # noise-free: the path tracer's error against exact is its true error
SPEEDUP_BASE = "path_traced"  # the truth's own estimator at low spp: the curve every method must beat
RESOLVE_FACTOR = 3.0  # an error within this factor of the truth's noise RMSE is marked: the truth cannot resolve it
UNRESOLVED = "†"
CROP_FRACTION = 5  # a penumbra crop is 1/5 of the image's smaller side ...
CROP_MIN = 16  # ... and at least 16 pixels,
CROP_ZOOM_MIN = 4  # shown at least 4x,
CROP_TARGET_PX = 240  # and at least this wide on the page


def _file_part(name: str) -> str:
    """A scene name as part of a file name in the report folder: never a
    path, never too long (``infra.paths.safe_name``: a long name is
    shortened with a hash)."""
    from infra.paths import safe_name

    return safe_name(name)


def _error_column(df: pd.DataFrame) -> str:
    return ERROR if ERROR in df and df[ERROR].notna().any() else "rmse_radiance_exact"


def _scene_error(g: pd.DataFrame, err: str) -> str:
    """The error a scene's plots and images use: the headline error, or,
    for a scene run without a truth, radiance RMSE against exact clipping."""
    return err if err in g and g[err].notna().any() else "rmse_radiance_exact"


# --- tables -------------------------------------------------------------------------------------------------------


def _fallback_share(r) -> float | None:
    """Points a map method shaded by its fallback (out of its maps), over the shaded points."""
    info = r.get("info") if isinstance(r.get("info"), dict) else {}
    share = fallback_share(info, r.get("pixels"))
    return None if share is None or share != share else share


def _noise_rmse(r) -> float | None:
    noise = r.get("truth_noise_mse_radiance")
    return float(np.sqrt(noise)) if isinstance(noise, (int, float)) and np.isfinite(noise) and noise >= 0 else None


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


def time_interval(r, column: str) -> tuple[float, float] | None:
    """``(lo, hi)`` of a cell's ``render``/``build`` median from its record's
    ``*_ci``; for ``total`` their sum. None where unknown."""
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
        noise = _noise_rmse(r)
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


WORK_NOTE = ("Beside the times, machine-independent work counts of each cell's build + render (README, \"Work "
             "counts\"): Mitsuba rays, pair tests, critical-line crossings, texels written, shading evaluations. "
             "A count that is 0 in every setting of a method is left out of its table; *not counted* marks one "
             "the method cannot give.")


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


def stage_tables(df: pd.DataFrame, err: str) -> tuple[str, pd.DataFrame]:
    """Per scene and method, in Markdown; all rows as one CSV."""
    md, csv_rows = [], []
    for (scene, size), gs in sorted(df.groupby(["scene", "size"]), key=lambda kv: (kv[0][0], kv[1]["pixels_total"].iloc[0])):
        md.append(f"\n### {md_escape(scene)} ({md_escape(size)})\n")
        for method, g in gs.groupby("method", sort=True):
            applicable = _applicable(g)
            if applicable.empty:
                md.append(f"\n**{md_escape(method)}**: not applicable: {md_escape(g['reason'].iloc[0])}\n")
                continue
            table, rows = stage_table(applicable, err, with_scene=False)
            csv_rows += rows
            md.append(f"\n**{md_escape(method)}**\n\n" + table.markdown())
            warn = [w for ws in applicable["warnings"] for w in ws]
            if warn:
                md.append(f"\nwarning: {md_escape(warn[0])}\n")
    return "".join(md), pd.DataFrame(csv_rows)


def table1_by_method(df: pd.DataFrame, err: str) -> list[dict]:
    """Table 1 for the page: one sortable table per method over every scene,
    and the scenes where it did not apply, with the reason."""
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
        noise = [n for n in (_noise_rmse(r) for _, r in ok.iterrows()) if n is not None]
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


RESOLUTION_TEXT = ("Per scene, the truth's noise RMSE (radiance) against the smallest error it scores (`{err}`) "
                   "among the shadow algorithms whose results differ from exact clipping (`" + SPEEDUP_BASE +
                   "` left out: it is the truth's own estimator at fewer samples). Errors within "
                   f"{RESOLVE_FACTOR:g}x of the noise are marked {UNRESOLVED} in the tables below: there the "
                   "number is mostly the truth's noise.")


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


def _visibility_ci(stages: list):
    names = {s.get("name"): s for s in stages}
    return names["rendering"].get("warm_ci") if "shading" in names and "rendering" in names else None


def _visibility_seconds(stages: list) -> float | None:
    """The rendering stage's warm median where the method times the shared
    shading apart (a ``shading`` stage): its visibility work alone."""
    names = {s.get("name"): s for s in stages}
    return names["rendering"].get("warm_median") if "shading" in names and "rendering" in names else None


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
                v = _visibility_seconds(sel["stages"].iloc[0]) if len(sel) else None
                t_ci = sel["render_ci"].iloc[0] if len(sel) and "render_ci" in sel else None
                v_ci = _visibility_ci(sel["stages"].iloc[0]) if len(sel) else None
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


MATCHING_TEXT = ("Critical points seen in one map only (dropped: the sampling problem of §5) and points shaded by "
                 "the fallback, each as a share (fallback share over the shaded pixels where the method does not "
                 "record it); for every method that records these counts.")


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
                           int(r["bytes_total"]), _error_cell(r.get(err), _noise_rmse(r), err), r.get(ERROR_VIS),
                           r.get(f"{ERROR_VIS}_penumbra")])
    return table


# --- figures ------------------------------------------------------------------------------------------------------


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def method_colours(methods) -> dict[str, str]:
    """One colour per method, the same in every plot of the report; the
    path tracer is black, as the curve every method must beat."""
    palette = [f"C{i}" for i in range(10)] + ["#8c564b", "#bcbd22", "#17becf", "#7f7f7f"]
    others = [m for m in sorted(set(methods)) if m != SPEEDUP_BASE]
    out = {m: palette[i % len(palette)] for i, m in enumerate(others)}
    out[SPEEDUP_BASE] = "black"
    return out


def quality_series(g: pd.DataFrame, key: str | None) -> list[tuple[str, pd.DataFrame]]:
    """A method's cells as lines: one per setting of its other varying
    parameters (numeric or not: pairing, modes, ...), each ordered by the
    quality parameter ``key``, so a line joins only cells that differ in it
    (points from two matrix groups are not joined out of order)."""
    keys = sorted({k for p in g["params"] for k in p})
    others = [k for k in keys if k != key and len({json.dumps(p.get(k), sort_keys=True) for p in g["params"]}) > 1]
    names = g["params"].map(lambda p: ", ".join(f"{k}={p.get(k)}" for k in others))
    out = []
    for name, gg in g.groupby(names, sort=True):
        q = gg["params"].map(lambda p: sort_value(p.get(key)) if key else (0, 0.0, ""))
        out.append((name, gg.assign(_q=q).sort_values("_q", kind="stable").drop(columns="_q")))
    return out


def error_time_plots(df: pd.DataFrame, err: str, out: Path, quality: dict, colours: dict) -> dict:
    """Per (scene, size): error against build + render and against render
    alone; each method's points joined in the order of its quality
    parameter, the path tracer's curve, the Pareto front, and the truth's
    noise as a band (below its RMSE, and up to RESOLVE_FACTOR times it,
    where errors are not resolved)."""
    plt = _plt()
    files: dict[tuple, list] = {}
    for (scene, size), g in df.groupby(["scene", "size"]):
        e = _scene_error(g, err)
        g = g[g["reason"].isna() & g[e].notna()]
        if g.empty:
            continue
        for xcol, what in (("total_seconds", "build + render (a new frame)"),
                           ("render_seconds", "render only (maps built once)")):
            fig, ax = plt.subplots(figsize=(7.4, 4.4))
            for method, gm in g.groupby("method", sort=True):
                key = quality.get(method)
                for i, (_, line) in enumerate(quality_series(gm, key)):
                    x, y = line[xcol].clip(lower=1e-5), line[e].clip(lower=FLOOR)
                    pt = method == SPEEDUP_BASE
                    name = (f"{method} (by {key})" if key else method) if i == 0 else None
                    ax.plot(x, y, "o-" if len(line) > 1 else "o", color=colours[method], ms=3.5 if not pt else 3,
                            lw=1.8 if pt else 1.0, alpha=0.9, label=name, zorder=3 if pt else 2)
                    # the time's bootstrap 95% interval (bench.timing) as a horizontal error bar, where known
                    bars = [time_interval(r, xcol) for _, r in line.iterrows()]
                    if any(b is not None for b in bars):
                        xv = x.to_numpy(float)
                        lo = [max(v - b[0], 0.0) if b else 0.0 for v, b in zip(xv, bars)]
                        hi = [max(b[1] - v, 0.0) if b else 0.0 for v, b in zip(xv, bars)]
                        ax.errorbar(xv, y.to_numpy(float), xerr=[lo, hi], fmt="none", ecolor=colours[method],
                                    elinewidth=0.8, capsize=1.5, alpha=0.8, zorder=2)
            x = g[xcol].clip(lower=1e-5).to_numpy()
            y = g[e].clip(lower=FLOOR).to_numpy()
            front = pareto_front(x, y, e)  # the registry's direction of the error
            ax.plot(x[front], y[front], "k--", lw=0.8, label="Pareto front", zorder=1)
            noise = g["truth_noise_mse_radiance"].dropna() if "truth_noise_mse_radiance" in g else []
            ax.set_xscale("log")
            ax.set_yscale("log")
            if len(noise) and e.endswith("_truth"):
                level = float(np.sqrt(noise.iloc[0]))
                bottom = min(ax.get_ylim()[0], level / 2)
                ax.axhspan(bottom, level, color="0.55", alpha=0.35, lw=0, label="truth noise RMSE", zorder=0)
                ax.axhspan(level, RESOLVE_FACTOR * level, color="0.75", alpha=0.35, lw=0,
                           label=f"within {RESOLVE_FACTOR:g}x of it (unresolved)", zorder=0)
                ax.set_ylim(bottom=bottom)
            legible_log_axis(ax.xaxis)
            legible_log_axis(ax.yaxis)
            ax.set_xlabel(f"seconds, {what}")
            ax.set_ylabel(e)
            ax.set_title(f"{scene} {size}")
            ax.grid(True, which="major", lw=0.3, alpha=0.5)
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
            name = f"error_vs_{'total' if xcol == 'total_seconds' else 'render'}_{_file_part(scene)}_{size}.png"
            fig.savefig(out / name, dpi=110, bbox_inches="tight")
            plt.close(fig)
            files.setdefault((scene, size), []).append((what, name))
    return files


def convergence_plots(df: pd.DataFrame, err: str, out: Path, quality: dict) -> dict:
    """Per (scene, size, method): error against the quality parameter (or,
    where it does not vary, the first numeric parameter that does)."""
    plt = _plt()
    files: dict[tuple, list] = {}
    for (scene, size, method), g in df.groupby(["scene", "size", "method"]):
        e = _scene_error(df[(df["scene"] == scene) & (df["size"] == size)], err)
        g = g[g["reason"].isna()]
        vary = [k for k in sorted({k for p in g["params"] for k in p})
                if len({json.dumps(p.get(k)) for p in g["params"]}) > 1
                and all(isinstance(p.get(k), (int, float)) and not isinstance(p.get(k), bool) for p in g["params"])]
        if not vary:
            continue
        key = quality.get(method) if quality.get(method) in vary else vary[0]
        series = [(name, line.assign(q=line["params"].map(lambda p: p[key])))
                  for name, line in quality_series(g, key)]
        series = [(name, line) for name, line in series if line["q"].nunique() > 1]  # a line needs a sweep
        if not series:
            continue
        fig, ax = plt.subplots(figsize=(5, 3.6))
        twin = ERROR_VIS in g and len(series) <= 3  # the visibility error beside, while it stays readable
        for name, line in series:
            ax.plot(line["q"], line[e].clip(lower=FLOOR), "o-", label=name or e, ms=4)
            if twin:
                ax.plot(line["q"], line[ERROR_VIS].clip(lower=FLOOR), "s:", ms=3, label=f"{ERROR_VIS} {name}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        legible_log_axis(ax.xaxis)
        legible_log_axis(ax.yaxis)
        ax.set_xlabel(key)
        ax.set_ylabel(e)
        ax.set_title(f"{scene} {size}: {method}")
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        name = f"convergence_{_file_part(scene)}_{size}_{_file_part(method)}.png"
        fig.savefig(out / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        files.setdefault((scene, size), []).append((method, name))
    return files


@dataclass
class SceneImages:
    """What a scene's section shows, as files under the report folder."""

    scene: str
    size: str
    width: int
    height: int
    tiles: list[dict] = field(default_factory=list)  # {"key", "title", "label", "error", "image", "error_map"}
    truth: str | None = None  # the truth's image, which every tile can flip to
    against: str = "truth"
    scale: scene_images_lib.ErrorScale | None = None
    colour_bar: str | None = None
    windows: list[dict] = field(default_factory=list)
    zoom: int = CROP_ZOOM_MIN
    grid: str | None = None  # the Markdown's image grid
    # FLIP error maps (issue 15, item 3), one per tile, {"key", "image", "mean"}: left empty here; the owner
    # wires results.image_metrics.flip_error_map(test_radiance, reference_radiance, valid) into
    # _flip_maps below at merge, and the page shows them in the scene's section where it marks "FLIP".
    flip: list[dict] = field(default_factory=list)


def _flip_maps(images: SceneImages, radiance: dict[str, np.ndarray], reference: np.ndarray, valid: np.ndarray,
               out: Path) -> list[dict]:
    """FLIP maps (``results.image_metrics.flip_error_map``: LDR-FLIP of the
    tone-mapped images at the reference's exposure) of each tile against the
    reference (the truth, else exact), drawn on FLIP's 0..1 scale; computed
    from the stored arrays, as the error maps are."""
    from results.image_metrics import flip_error_map

    folder = Path(images.tiles[0]["image"]).parent.as_posix() if images.tiles else None
    maps = []
    for t in images.tiles:
        key = t["key"]
        if key == images.against or key not in radiance or folder is None:
            continue
        flip = flip_error_map(radiance[key], reference, valid)
        name = f"{folder}/flip_{key}.png"
        scene_images_lib.write_image(out / name, scene_images_lib.flip_rgb(flip, valid))
        maps.append({"key": t["title"], "label": t["label"], "image": name,
                     "mean": float(flip[valid].mean()) if valid.any() else None})
    return maps


def crop_geometry(width: int, height: int) -> tuple[int, int]:
    """(window size in pixels, zoom) of a scene's penumbra crops."""
    size = max(CROP_MIN, min(width, height) // CROP_FRACTION)
    return size, max(CROP_ZOOM_MIN, math.ceil(CROP_TARGET_PX / size))


def scene_images(df: pd.DataFrame, results: Path, err: str, out: Path, sizes: dict, say=print) -> dict:
    """Per scene at its section's size: truth, exact and each method at its
    most accurate setting as full-resolution PNGs, their error maps on one
    log scale, the penumbra windows, and the Markdown's image grid."""
    plt = _plt()
    found: dict[str, SceneImages] = {}
    for (scene, size), g in df.groupby(["scene", "size"]):
        if sizes.get(scene) != size:
            continue
        e = _scene_error(g, err)
        g = g[g["reason"].isna() & g[e].notna()]
        refs = [r for r in g["reference_arrays"] if isinstance(r, dict)] if "reference_arrays" in g else []
        if g.empty or not refs:
            continue
        problem = file_problem(results, refs[0])
        if problem:
            say(f"{scene} {size}: image grid left out: {problem}")
            continue
        with np.load(results / refs[0]["file"]) as z:
            arrays = {k: z[k] for k in z.files}
        valid = arrays["valid"]
        against = "truth" if "truth_radiance" in arrays else "exact"
        reference = arrays[f"{against}_radiance"]
        height, width = valid.shape
        folder = f"img/{_file_part(scene)}_{size}"
        (out / folder).mkdir(parents=True, exist_ok=True)
        images = SceneImages(scene, size, width, height, against=against)
        radiance = {"exact": arrays["exact_radiance"]}
        if against == "truth":
            radiance["truth"] = reference
        titles = {"truth": ("truth", "Mitsuba path-traced truth"), "exact": ("exact", "exact light clipping "
                                                                              "(the noise-free reference)")}
        best = g.loc[g.groupby("method")[e].idxmin()]
        same_as_exact = []
        for _, r in best.sort_values("method").iterrows():
            problem = file_problem(results, r["arrays"]) if isinstance(r.get("arrays"), dict) else "no arrays"
            if problem:
                say(f"{scene} {size}: {r['method']} left out of the images: {problem}")
                continue
            with np.load(results / r["arrays"]["file"]) as z:
                img = z["radiance"].copy()
            if np.array_equal(img, arrays["exact_radiance"]):
                same_as_exact.append(f"{r['method']} ({r['short']})")  # shown once, as exact
                continue
            key = f"m_{_file_part(r['method'])}"
            radiance[key] = img
            titles[key] = (r["method"], r["short"], r[e], _noise_rmse(r))
        if same_as_exact:
            titles["exact"] = ("exact", titles["exact"][1] + "; bit-identical: " + ", ".join(same_as_exact))
        shown = scene_images_lib.display_images(radiance, valid, reference)
        errors = {k: scene_images_lib.absolute_error(v, reference) for k, v in radiance.items() if k != against}
        noise_variance = arrays["truth_radiance_var"].mean(axis=-1) if "truth_radiance_var" in arrays else None
        images.scale = scene_images_lib.error_scale(list(errors.values()), valid, noise_variance, against)
        for key in [k for k in ("truth", "exact") if k in shown] + [k for k in shown if k.startswith("m_")]:
            scene_images_lib.write_image(out / folder / f"{key}.png", shown[key])
            tile = {"key": key, "image": f"{folder}/{key}.png", "title": titles[key][0], "label": titles[key][1],
                    "error": titles[key][2] if len(titles[key]) > 2 else None,
                    "noise": titles[key][3] if len(titles[key]) > 3 else None, "error_map": None}
            if key in errors:
                scene_images_lib.write_image(out / folder / f"error_{key}.png",
                                             scene_images_lib.error_rgb(errors[key], valid, images.scale))
                tile["error_map"] = f"{folder}/error_{key}.png"
            images.tiles.append(tile)
        images.truth = f"{folder}/{against}.png"
        images.colour_bar = f"{folder}/error_scale.png"
        scene_images_lib.write_colour_bar(out / images.colour_bar, images.scale)
        window, images.zoom = crop_geometry(width, height)
        images.windows = scene_images_lib.crop_windows(arrays["exact_visibility"], valid,
                                                       {k: e for k, e in errors.items() if k != "exact"}, window)
        images.flip = _flip_maps(images, radiance, reference, valid, out)
        images.grid = _image_grid(plt, images, shown, errors, valid, out)
        found[scene] = images
    return found


def _image_grid(plt, images: SceneImages, shown: dict, errors: dict, valid: np.ndarray, out: Path) -> str:
    """One PNG of the scene's images over their error maps, for ``index.md``."""
    n = len(images.tiles)
    fig, axes = plt.subplots(2, n, figsize=(2.2 * n, 4.8), squeeze=False)
    for j, tile in enumerate(images.tiles):
        axes[0, j].imshow(shown[tile["key"]], interpolation="nearest")
        axes[0, j].set_title(f"{tile['title']}\n{tile['label']}", fontsize=6)
        if tile["key"] in errors:
            axes[1, j].imshow(scene_images_lib.error_rgb(errors[tile["key"]], valid, images.scale),
                              interpolation="nearest")
            axes[1, j].set_title(f"|error| vs {images.against}" + (f", rmse {tile['error']:.2g}"
                                                                    if tile["error"] is not None else ""), fontsize=6)
        else:
            axes[1, j].axis("off")
    for a in axes.ravel():
        a.set_xticks([])
        a.set_yticks([])
    from matplotlib.colors import LogNorm
    import matplotlib

    mappable = matplotlib.cm.ScalarMappable(norm=LogNorm(images.scale.low, images.scale.high),
                                            cmap=scene_images_lib.ERROR_CMAP)
    fig.colorbar(mappable, ax=axes[1, :].tolist(), shrink=0.7, label="|error| (log)")
    name = f"images_{_file_part(images.scene)}_{images.size}.png"
    fig.savefig(out / name, dpi=100)
    plt.close(fig)
    return name


def summary_figure(df: pd.DataFrame, err: str, out: Path) -> str | None:
    plt = _plt()
    g = df[df["reason"].isna() & df[err].notna()]
    if g.empty:
        return None
    best = g.groupby(["scene", "method"])[err].min().unstack().clip(lower=FLOOR)
    fig, ax = plt.subplots(figsize=(max(5, 0.9 * len(best.index) + 2), 4))
    best.plot.bar(ax=ax, logy=True, width=0.8)
    ax.set_ylabel(f"best {err} over each method's sweep")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "summary.png", dpi=110)
    plt.close(fig)
    return "summary.png"


# --- the report ---------------------------------------------------------------------------------------------------


def section_sizes(df: pd.DataFrame) -> dict[str, str]:
    """Per scene, the image size its section shows: the one with the most
    cells (other sizes are in Table 2)."""
    counts = df.groupby(["scene", "size"]).agg(cells=("method", "size"), pixels=("pixels_total", "first"))
    return {scene: g.sort_values(["cells", "pixels"], ascending=[False, True]).index[0][1]
            for scene, g in counts.groupby(level=0)}


def build_report(results: str | Path, out: str | Path | None = None, say=None) -> Path:
    """The report of a store. Invalid records are skipped and named through
    ``say`` (stderr by default); an incomplete store says so at the top.
    Returns the path of ``index.md`` (``index.html`` lies beside it)."""
    import sys

    from reports.html import write_page

    say = say or (lambda m: print(f"penumbra: {m}", file=sys.stderr))
    results = Path(results)
    view = read_store(results)
    for problem in view.problems():
        say(problem)
    if not view.records:
        raise StoreError(f"{results}: no valid records to report" +
                         (f" ({len(view.skipped)} skipped)" if view.skipped else ""))
    for line in view.completeness():
        if not view.complete:
            say(line)
    out = Path(out) if out else results / "report"
    out.mkdir(parents=True, exist_ok=True)
    all_cells = view.table()
    all_cells["size"] = all_cells["image_size"].map(lambda s: f"{s[0]}x{s[1]}")
    if "failure" not in all_cells:
        all_cells["failure"] = None
    failures = failed_table(all_cells)
    df = all_cells[all_cells["failure"].isna()].copy()
    if df.empty:
        raise StoreError(f"{results}: every recorded cell failed; nothing to tabulate")
    df["params_json"] = df["params"].map(lambda p: json.dumps(p, sort_keys=True))
    if "reason" not in df:
        df["reason"] = None
    df["reason"] = df["reason"].where(df["reason"].notna(), None)
    if "warnings" not in df:
        df["warnings"] = [[] for _ in range(len(df))]
    df["warnings"] = [w if isinstance(w, list) else [] for w in df["warnings"]]
    methods_registry = read_method_registry(results, say)
    quality = quality_params(df, methods_registry)
    df = setting_columns(df, quality)
    err = _error_column(df)
    t1_md, t1 = stage_tables(df, err)
    t2, t2_csv = size_tables(df, quality)
    speed, speeds, speed_text = speedup_table(df)
    rates, rate_rows, rates_text = rates_table(df)
    resolve = resolution_table(df, err)
    matching = matching_table(df)
    claim_cells, paired = store_inputs(results, df)  # with the hole masks and the interleaved timings
    claim_entries = evaluate(claim_cells, paired=paired)
    write_json(out / "claims.json", claim_entries)
    write_bytes(out / "speedup_vs_path_tracing.csv", speeds.to_csv(index=False).encode())
    write_bytes(out / "table1_stages.csv", t1.to_csv(index=False).encode())
    write_bytes(out / "rates.csv", rate_rows.to_csv(index=False).encode())
    write_bytes(out / "table2_sizes.csv", t2_csv.to_csv(index=False).encode())
    colours = method_colours(df["method"])
    plots = error_time_plots(df, err, out, quality, colours)
    conv = convergence_plots(df, err, out, quality)
    sizes = section_sizes(df)
    images = scene_images(df, results, err, out, sizes, say)
    summary = summary_figure(df, err, out)
    registry = {}
    try:
        registry = read_json(results / "metrics.json")
    except (OSError, ValueError):
        say(f"{results / 'metrics.json'}: missing or unreadable; metric descriptions left out")
    if not isinstance(registry, dict):
        registry = {}
    noise = df["truth_noise_floor"].dropna() if "truth_noise_floor" in df else pd.Series(dtype=float)
    matrices = ", ".join(sorted(df["matrix"].unique()))
    lede = (f"{len(df)} cells, {df['scene'].nunique()} scenes, {df['method'].nunique()} methods. Headline error: "
            f"`{err}` ({registry.get(err, {}).get('description', '')}); `{ERROR_VIS}` beside it. Times are warm "
            "medians of the repeats (cold runs, with drjit's compilation, are in the records). "
            + (f"Truth noise floor (mean relative standard error of radiance): "
               f"{', '.join(f'{v:.2%}' for v in sorted(noise.unique()))}." if len(noise) else "No truth."))
    md = [f"# penumbra report: {md_escape(matrices)}\n", _store_state(view), f"\n{md_escape(lede)}\n",
          ("\n## Failed cells (not scored)\n\n" + failures.markdown()) if failures else "",
          ("\n## What the truth can resolve\n\n" + RESOLUTION_TEXT.format(err=err) + "\n\n" + resolve.markdown())
          if resolve else "",
          "\n", claims_markdown(claim_entries),
          (f"\n## Faster than path tracing at equal error?\n\n{md_escape(speed_text)}\n\n" + speed.markdown())
          if speed else "",
          (f"\n## Throughput per unit of work, beside the path tracer\n\n{md_escape(rates_text)}\n\n"
           + rates.markdown()) if rates else "",
          ("\n## Unmatched critical points and fallback points\n\n" + MATCHING_TEXT + "\n\n" + matching.markdown())
          if matching else "",
          "\n## Tables\n\n- [the page: claims, tables and one section per scene with images](index.html)\n"
          "- [the report's claims, with verdicts (JSON)](claims.json)\n"
          "- [stage times, Table 1 style (CSV)](table1_stages.csv)\n"
          "- [rendering time against image size, Table 2 style (CSV)](table2_sizes.csv)\n"
          "- [speed-up against path tracing at equal error (CSV)](speedup_vs_path_tracing.csv)\n"
          "- [work rates per stage, every cell (CSV)](rates.csv)\n",
          "".join(f"\n### {md_escape(scene)}: rendering and visibility time (s, warm median) against image size\n\n"
                  + t.markdown() for scene, t in t2),
          "\n" + WORK_NOTE + "\n", t1_md,
          "\n## Figures\n\n" + "".join(f"- [{f}]({f})\n" for fs in plots.values() for _, f in fs)
          + "".join(f"- [{f}]({f})\n" for fs in conv.values() for _, f in fs)
          + "".join(f"- [{i.grid}]({i.grid})\n" for i in images.values() if i.grid)
          + (f"- [{summary}]({summary})\n" if summary else "")]
    write_bytes(out / "index.md", "".join(md).encode())
    sections = []
    def truthless(scene: str) -> bool:
        g = df[df["scene"] == scene]
        return not ("truth_spp" in g and (g["truth_spp"].fillna(0) > 0).any())

    # scenes scored against the truth first (the report's), then those against exact clipping only (the series)
    for scene in sorted(sizes, key=lambda sc: (truthless(sc), sc)):
        size = sizes[scene]
        g = df[(df["scene"] == scene) & (df["size"] == size)]
        e = _scene_error(g, err)
        scored = g[g["reason"].isna() & g[e].notna()]
        sections.append({"scene": scene, "size": size, "other_sizes": sorted(
            set(df[df["scene"] == scene]["size"]) - {size}), "images": images.get(scene),
            "plots": plots.get((scene, size), []), "convergence": conv.get((scene, size), []),
            "cells": scene_cells_table(scored, e) if len(scored) else None,
            "not_applicable": sorted({f"{r['method']}: {r['reason']}" for _, r in g.iterrows()
                                      if isinstance(r.get("reason"), str)}),
            "truth": _truth_text(g)})
    write_page(out / "index.html", title=f"penumbra report: {matrices}", store_state=_store_lines(view), lede=lede,
               claims=claim_entries, failures=failures, resolve=resolve, resolve_text=RESOLUTION_TEXT.format(err=err),
               table1=table1_by_method(df, err), table2=t2, speed=speed, speed_text=speed_text, matching=matching,
               matching_text=MATCHING_TEXT, sections=sections, summary=summary, quality=quality,
               quality_source="methods.json" if methods_registry else "derived from the store",
               rates=rates, rates_text=rates_text)
    return out / "index.md"


def _truth_text(g: pd.DataFrame) -> str:
    ok = g[g["reason"].isna()]
    noise = [n for n in (_noise_rmse(r) for _, r in ok.iterrows()) if n is not None]
    if not noise or "truth_spp" not in ok or not ok["truth_spp"].notna().any():
        return "No Mitsuba truth: errors are against exact clipping."
    est = ok["truth_estimator"].dropna().iloc[0] if "truth_estimator" in ok and ok["truth_estimator"].notna().any() \
        else "independent"
    return (f"Truth: Mitsuba, {est} estimator, {int(ok['truth_spp'].dropna().iloc[0])} spp; its noise RMSE "
            f"(radiance) {fmt(noise[0])}.")


def _store_lines(view: StoreView, markdown: bool = False) -> list[str]:
    """The store's completeness and skipped records, as sentences (with
    Markdown emphasis for ``index.md``)."""
    esc = md_escape if markdown else (lambda t: t)
    bold = (lambda t: f"**{esc(t)}**") if markdown else esc
    # a file name as code where it is plain; any other (a backquote, a <) as escaped text
    code = (lambda t: f"`{t}`" if re.fullmatch(r"[A-Za-z0-9._-]*", t) else esc(t)) if markdown else esc
    lines = []
    if not view.complete:
        lines.append(bold("This store is incomplete") + ": " + esc("; ".join(view.completeness())) + ".")
    elif view.matrices:
        lines.append("Store complete: " + esc("; ".join(view.completeness())) + ".")
    if view.skipped:
        lines.append(bold(f"{len(view.skipped)} record(s) skipped") + " as not valid: " +
                     "; ".join(f"{code(Path(f).name)} ({esc(why)})" for f, why in view.skipped[:10]) +
                     (" ..." if len(view.skipped) > 10 else "") + ".")
    return lines


def _store_state(view: StoreView) -> str:
    lines = _store_lines(view, markdown=True)
    return ("\n" + "\n\n".join(lines) + "\n") if lines else ""
