"""The report's sections, one builder each, and their order (``SECTIONS``).

A builder takes the ``Report`` (the store's cells and what the report
derived from them) and returns a ``Section`` (``reports.section``), a list
of them, or None where the store holds nothing for it; it may write the
files its section links (a CSV, PNGs, ``claims.json``) into ``report.out``.
``index.md`` and ``index.html`` both render what the builders return, in
the order of ``SECTIONS``: a new section is one builder here and its entry
in that list."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from results.store import StoreView
from infra.atomic import write_bytes, write_json
from bench.claim_inputs import read_minimax
from reports.polygon_section import polygon_lights
from reports.claims import VERDICTS, evaluate, store_inputs
from reports.claims.markdown import numbers_text
from reports.columns import ERROR_VIS, RESOLVE_FACTOR, SPEEDUP_BASE, UNRESOLVED, noise_rmse, scene_error
from reports.extra_sections import EXTRA_SECTIONS
from reports.html import esc, images_block, verdict_badge
from reports.plots import beside, convergence_plots, error_time_plots, method_colours, summary_figure
from reports.rates import rates_table
from reports.scene_images import scene_images
from reports.section import Figure, Section, anchor
from reports.table import Cell, Table, fmt, md_escape
from reports.tables import failed_table, matching_table, resolution_table, scene_cells_table, size_tables, \
    speedup_table, table1_by_method, table1_csv


@dataclass
class Report:
    """What every builder reads: the store, its cells, and the choices the
    report made from them."""

    results: Path  # the store
    out: Path  # the report folder
    view: StoreView
    cells: pd.DataFrame  # every recorded cell, failed ones included (``failure``)
    df: pd.DataFrame  # the cells that did not fail, with their setting columns (``reports.settings``)
    err: str  # the headline error (``reports.columns.error_column``)
    quality: dict  # method -> its quality parameter (or None)
    say: Callable[[str], None]


def _csv(path: Path, rows: pd.DataFrame) -> None:
    write_bytes(path, rows.to_csv(index=False).encode())


# --- the sections, in their order -----------------------------------------------------------------------------


def failed_cells(r: Report) -> Section | None:
    failures = failed_table(r.cells)
    return Section("failed", "Failed cells (not scored)", tables=[("", failures)]) if failures else None


def claims(r: Report) -> Section:
    """The report's claims with their verdicts (``reports.claims``), also written as ``claims.json``."""
    cells, paired = store_inputs(r.results, r.df, r.view.records)  # with the hole masks and the interleaved timings
    entries = evaluate(cells, paired=paired, minimax=read_minimax(r.results))
    write_json(r.out / "claims.json", entries)
    table = Table(["#", "the report says", "verdict", "why", "rule and numbers"])
    for e in entries:
        reading = f" Read as: {e['reading']}" if e.get("reading") else ""
        detail = ((f"<p><b>Read as:</b> {esc(e['reading'])}</p>" if e.get("reading") else "")
                  + f"<p>{esc(e['rule'])}</p><pre class=\"numbers\">"
                  f"{esc(json.dumps(e['numbers'], indent=1, ensure_ascii=False))}</pre>")
        table.rows.append([
            e["id"],
            Cell(f"\"{e['claim']}\" ({e['source']}){reading}",
                 markup=f"&ldquo;{esc(e['claim'])}&rdquo; <span class=\"muted\">({esc(e['source'])})</span>"),
            Cell(f"**{e['verdict']}**", markup=verdict_badge(e["verdict"])), e["why"],
            Cell(f"{e['rule']} Numbers: {numbers_text(e['numbers']) or 'none'}",
                 markup=f"<details><summary>rule, numbers</summary>{detail}</details>")])
    counts = ", ".join(f"{sum(e['verdict'] == v for e in entries)} {v}" for v in VERDICTS)
    return Section("claims", "The report's claims in our numbers", text=(
        f"Each claim of the report, measured in this store and judged by the rule beside it ({counts}); the same "
        f"in [claims.json](claims.json). Errors are `{ERROR_VIS}` (noise-free); times are medians of calibrated "
        "samples with bootstrap 95% intervals (bench.timing); the scaling claims (1-4) are decided on the work "
        "counts, the time beside them."), tables=[("", table)])


WORK_NOTE = ("Beside the times, machine-independent work counts of each cell's build + render (README, \"Work "
             "counts\"): Mitsuba rays, pair tests, critical-line crossings, texels written, shading evaluations. "
             "A count that is 0 in every setting of a method is left out of its table; *not counted* marks one "
             "the method cannot give.")


def table1(r: Report) -> Section:
    """Table 1 style, one table per method over every scene (``table1_stages.csv``: every row)."""
    _csv(r.out / "table1_stages.csv", table1_csv(r.df, r.err))
    entries = table1_by_method(r.df, r.err)
    children = []
    for entry in entries:
        lines = [f"warning: {w}" for w in entry["warnings"][:5]] + \
            [f"not applicable: {line}" for line in entry["not_applicable"]]
        children.append(Section(anchor("table1", entry["method"]), f"{entry['method']} ({entry['cells']} cell{'' if entry['cells'] == 1 else 's'})",
                                text="\n\n".join(lines), fold=len(entries) > 2,
                                tables=[("", entry["table"])] if entry["table"] is not None else []))
    return Section("table1", "Table 1: time and memory per stage", children=children, text=(
        "Per method, every scene and setting: only the stages the method has. Times are warm medians (s) with "
        "their bootstrap 95% interval; bytes are what the build keeps.\n\n" + WORK_NOTE))


def table2(r: Report) -> Section:
    """Table 2 style: rendering time against image size (``table2_sizes.csv``)."""
    tables, rows = size_tables(r.df, r.quality)
    _csv(r.out / "table2_sizes.csv", rows)
    return Section("table2", "Table 2: rendering time against image size",
                   text="" if tables else "No setting of any scene ran at more than one image size.",
                   tables=[(f"{scene}: rendering time (s, warm median; the report's measure, shading included) and "
                            "visibility time (the rendering stage alone, the shared shading timed apart) against "
                            "image size", t) for scene, t in tables])


RESOLUTION_TEXT = ("Per scene, the truth's noise RMSE (radiance) against the smallest error it scores (`{err}`) "
                   "among the shadow algorithms whose results differ from exact clipping (`" + SPEEDUP_BASE +
                   "` left out: it is the truth's own estimator at fewer samples). Errors within "
                   f"{RESOLVE_FACTOR:g}x of the noise are marked {UNRESOLVED} in the tables: there the "
                   "number is mostly the truth's noise.")


def resolution(r: Report) -> Section | None:
    table = resolution_table(r.df, r.err)
    return Section("resolution", "What the truth can resolve", text=RESOLUTION_TEXT.format(err=r.err),
                   tables=[("", table)]) if table else None


def speedup(r: Report) -> Section | None:
    """Speed-up against path tracing at equal error (``speedup_vs_path_tracing.csv``)."""
    table, rows, text = speedup_table(r.df)
    _csv(r.out / "speedup_vs_path_tracing.csv", rows)
    return Section("speedup", "Faster than path tracing at equal error?", text=text,
                   tables=[("", table)]) if table else None


def rates(r: Report) -> Section | None:
    """Work rates beside the path tracer's rays/s (``rates.csv``: every cell's)."""
    table, rows, text = rates_table(r.df)
    _csv(r.out / "rates.csv", rows)
    return Section("rates", "Throughput per unit of work, beside the path tracer", text=text,
                   tables=[("", table)]) if table else None


MATCHING_TEXT = ("Critical points seen in one map only (dropped: the sampling problem of §5) and points shaded by "
                 "the fallback, each as a share (fallback share over the shaded pixels where the method does not "
                 "record it); for every method that records these counts.")


def matching(r: Report) -> Section | None:
    table = matching_table(r.df)
    return Section("matching", "Unmatched critical points and fallback points", text=MATCHING_TEXT,
                   tables=[("", table)]) if table else None


def cold_start(r: Report) -> Section | None:
    """Per method, the cold run of a cell's build + render (the first in its
    process) against its warm medians, and Dr.Jit's compilation inside it:
    the records' ``cold_seconds`` and ``jit_seconds`` and their stages'
    ``cold_jit`` kernel counts (``methods.jit``). None for a store whose
    records do not hold them."""
    if "jit_seconds" not in r.df or "cold_seconds" not in r.df:
        return None
    ok = r.df[r.df["reason"].isna() & r.df["jit_seconds"].notna() & r.df["cold_seconds"].notna()]
    if ok.empty:
        return None
    table = Table(["method", "cells", "cold run (s, median)", "JIT (s, median)", "JIT (s, max)",
                   "JIT share of the cold run (median)", "kernels compiled", "kernels loaded",
                   "warm build + render (s, median)", "cold / warm (median)"])
    for method, g in ok.groupby("method", sort=True):
        cold, jit, warm = (g[c].to_numpy(float) for c in ("cold_seconds", "jit_seconds", "total_seconds"))
        kernels = {"kernels_compiled": 0, "kernels_loaded": 0}
        for _, row in g.iterrows():
            reused = bool(row.get("build_reused"))  # its build stages are its group's: counted once, there
            for st in row["stages"] if isinstance(row["stages"], list) else []:
                if reused and st.get("kind") == "build":
                    continue
                for k in kernels:
                    kernels[k] += int((st.get("cold_jit") or {}).get(k, 0))
        share = np.divide(jit, cold, out=np.full_like(jit, np.nan), where=cold > 0)
        ratio = np.divide(cold, warm, out=np.full_like(cold, np.nan), where=warm > 0)
        table.rows.append([method, len(g), float(np.median(cold)), float(np.median(jit)), float(jit.max()),
                           float(np.nanmedian(share)) if np.isfinite(share).any() else None,
                           kernels["kernels_compiled"], kernels["kernels_loaded"], float(np.median(warm)),
                           float(np.nanmedian(ratio)) if np.isfinite(ratio).any() else None])
    return Section("cold-start", "Cold start: JIT compilation", tables=[("", table)], text=(
        "Per method, over its scored cells: the cold run of a cell's build + render (the first in its process, "
        "`cold_seconds`) against its warm medians, and Dr.Jit's code generation and compilation inside the cold "
        "run (`jit_seconds`, the stages' `cold_jit`: methods/jit.py), which a warm process or a filled kernel "
        "cache does not pay. A kernel compiled once in a process is not compiled again, so most cells pay "
        "little; the max is what the first cell paid. Kernels compiled and loaded from Dr.Jit's cache on disk "
        "are summed over the cells' stages (a build shared by a group of cells counted once)."))


def summary(r: Report) -> Section | None:
    name = summary_figure(r.df, r.err, r.out)
    return Section("summary", "Best error per scene and method",
                   figures=[Figure(name, "best error per scene and method")]) if name else None


def files(r: Report) -> Section:
    return Section("files", "Files", text=(
        "- [the page: claims, tables and one section per scene with images](index.html)\n"
        "- [the same sections as Markdown](index.md)\n"
        "- [the report's claims, with verdicts (JSON)](claims.json)\n"
        "- [stage times, Table 1 style (CSV)](table1_stages.csv)\n"
        "- [rendering time against image size, Table 2 style (CSV)](table2_sizes.csv)\n"
        "- [speed-up against path tracing at equal error (CSV)](speedup_vs_path_tracing.csv)\n"
        "- [work rates per stage, every cell (CSV)](rates.csv)"))


def section_sizes(df: pd.DataFrame) -> dict[str, str]:
    """Per scene, the image size its section shows: the one with the most
    cells (other sizes are in Table 2)."""
    counts = df.groupby(["scene", "size"]).agg(cells=("method", "size"), pixels=("pixels_total", "first"))
    return {scene: g.sort_values(["cells", "pixels"], ascending=[False, True]).index[0][1]
            for scene, g in counts.groupby(level=0)}


def truth_text(g: pd.DataFrame) -> str:
    """What a scene's errors are against: the truth (estimator, spp, noise RMSE), or exact clipping."""
    ok = g[g["reason"].isna()]
    noise = [n for n in (noise_rmse(r) for _, r in ok.iterrows()) if n is not None]
    if not noise or "truth_spp" not in ok or not ok["truth_spp"].notna().any():
        return "No Mitsuba truth: errors are against exact clipping."
    est = ok["truth_estimator"].dropna().iloc[0] if "truth_estimator" in ok and ok["truth_estimator"].notna().any() \
        else "independent"
    return (f"Truth: Mitsuba, {est} estimator, {int(ok['truth_spp'].dropna().iloc[0])} spp; its noise RMSE "
            f"(radiance) {fmt(noise[0])}.")


def scenes(r: Report) -> list[Section]:
    """One section per scene at its size (``section_sizes``): the scenes
    scored against the truth first (the report's), then those against
    exact clipping only (the series); each with its images, plots and cells."""
    df = r.df
    # the two kinds of plot draw in two children while this process makes the scene images (reports.plots.beside)
    timing, converging = beside((error_time_plots, df, r.err, r.out, r.quality, method_colours(df["method"])),
                                (convergence_plots, df, r.err, r.out, r.quality))
    sizes = section_sizes(df)
    images = scene_images(df, r.results, r.err, r.out, sizes, r.say)  # while the plots draw
    plots, conv = timing(), converging()

    def truthless(scene: str) -> bool:
        g = df[df["scene"] == scene]
        return not ("truth_spp" in g and (g["truth_spp"].fillna(0) > 0).any())

    out, ids = [], set()
    for scene in sorted(sizes, key=lambda sc: (truthless(sc), sc)):
        size = sizes[scene]
        g = df[(df["scene"] == scene) & (df["size"] == size)]
        e = scene_error(g, r.err)
        scored = g[g["reason"].isna() & g[e].notna()]
        others = sorted(set(df[df["scene"] == scene]["size"]) - {size})
        lines = [truth_text(g) + (f" Also run at {', '.join(others)}: see Table 2." if others else "")]
        lines += sorted({f"not applicable: {row['method']}: {row['reason']}" for _, row in g.iterrows()
                         if isinstance(row.get("reason"), str)})
        img = images.get(scene)
        if img is None:
            lines.append("No stored reference images for this scene: images left out.")
        sid = anchor("scene", scene)
        while sid in ids:  # two names that meet in one anchor stay apart
            sid += "_"
        ids.add(sid)
        children = []
        if plots.get((scene, size)):
            children.append(Section(f"{sid}-plots", "Error against time", figures=[
                Figure(f, f"{scene}: error against {what}") for what, f in plots[(scene, size)]]))
        if conv.get((scene, size)):
            children.append(Section(f"{sid}-convergence", "Convergence plots (error against each method's quality "
                                    "parameter)", fold=True, figures=[
                                        Figure(f, f"{scene}: convergence of {m}") for m, f in conv[(scene, size)]]))
        if len(scored):
            children.append(Section(f"{sid}-cells", "Cells", tables=[("", scene_cells_table(scored, e))]))
        out.append(Section(sid, f"{scene} ({size})", text="\n\n".join(lines), children=children,
                           html=images_block(img) if img is not None else "",
                           markdown=f"![{md_escape(scene)} ({size}): images over their error maps]({img.grid})"
                           if img is not None and img.grid else ""))
    return out


def _store_section(builder):
    """One of ``reports.extra_sections``' builders, which read the scored
    cells and the store, as a builder of this list."""
    def build(r: Report):
        return builder(r.df, r.view)
    build.__name__ = builder.__name__
    return build


SECTIONS: list[Callable[[Report], Section | list[Section] | None]] = [
    failed_cells, claims, table1, table2, resolution, speedup, rates, matching, cold_start, summary,
    *(_store_section(b) for b in EXTRA_SECTIONS), _store_section(polygon_lights), files, scenes]
