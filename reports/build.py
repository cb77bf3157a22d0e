"""``penumbra report``: tables and figures from a result store alone.

Reads ``records/``, ``arrays/``, ``metrics.json`` and ``methods.json`` of a
results folder; never imports or runs a method. Builds the report's
sections (``reports.sections.SECTIONS``: claims, Tables 1 and 2, the other
tables, one section per scene with images, crops, error maps and plots) and
renders that one list twice: ``index.html`` (the page to open,
``reports.html``) and ``index.md`` (for diffs, ``reports.markdown``), beside
the CSVs and PNGs they link."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd

from results.store import StoreError, StoreView, read_store
from infra.atomic import write_bytes
from methods.limits import read_json
from reports.columns import ERROR_VIS, error_column
from reports.html import write_page
from reports.markdown import report_markdown
from reports.section import Section
from reports.sections import SECTIONS, Report
from reports.settings import quality_params, read_method_registry, setting_columns


def build_report(results: str | Path, out: str | Path | None = None, say=None) -> Path:
    """The report of a store. Invalid records are skipped and named through
    ``say`` (stderr by default); an incomplete store says so at the top.
    Returns the path of ``index.md`` (``index.html`` lies beside it)."""
    import sys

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
    report = Report(results, out, view, all_cells, df, error_column(df), quality, say)
    sections: list[Section] = []
    for builder in SECTIONS:
        built = builder(report)
        sections += built if isinstance(built, list) else [built] if built is not None else []
    title = f"penumbra report: {', '.join(sorted(df['matrix'].unique()))}"
    intro = "\n\n".join(_store_lines(view) + [
        _lede(report, _metric_registry(results, say)),
        "Each method's quality parameter (" + ("methods.json" if methods_registry else "derived from the store")
        + "): " + ", ".join(f"{m} {q or '(none)'}" for m, q in sorted(quality.items()))
        + ". Settings are listed in its numeric order."])
    write_page(out / "index.html", title, intro, sections)
    write_bytes(out / "index.md", report_markdown(title, intro, sections).encode())
    return out / "index.md"


def _metric_registry(results: Path, say) -> dict:
    """The store's ``metrics.json`` (metric descriptions); empty, and said, where it is missing or unreadable."""
    try:
        registry = read_json(results / "metrics.json")
    except (OSError, ValueError):
        say(f"{results / 'metrics.json'}: missing or unreadable; metric descriptions left out")
        return {}
    return registry if isinstance(registry, dict) else {}


def _lede(r: Report, registry: dict) -> str:
    df, err = r.df, r.err
    noise = df["truth_noise_floor"].dropna() if "truth_noise_floor" in df else pd.Series(dtype=float)
    return (f"{len(df)} cells, {df['scene'].nunique()} scenes, {df['method'].nunique()} methods. Headline error: "
            f"`{err}` ({registry.get(err, {}).get('description', '')}); `{ERROR_VIS}` beside it. Times are warm "
            "medians of the repeats (cold runs, with drjit's compilation, are in the records). "
            + (f"Truth noise floor (mean relative standard error of radiance): "
               f"{', '.join(f'{v:.2%}' for v in sorted(noise.unique()))}." if len(noise) else "No truth."))


def _store_lines(view: StoreView) -> list[str]:
    """The store's completeness and skipped records, as sentences (a
    section's small Markdown: the renderers escape the names)."""
    # a file name as code where it is plain; any other (a backquote, a <) as text
    code = (lambda t: f"`{t}`" if re.fullmatch(r"[A-Za-z0-9._-]*", t) else t)
    lines = []
    if not view.complete:
        lines.append("**This store is incomplete**: " + "; ".join(view.completeness()) + ".")
    elif view.matrices:
        lines.append("Store complete: " + "; ".join(view.completeness()) + ".")
    if view.skipped:
        lines.append(f"**{len(view.skipped)} record(s) skipped** as not valid: " +
                     "; ".join(f"{code(Path(f).name)} ({why})" for f, why in view.skipped[:10]) +
                     (" ..." if len(view.skipped) > 10 else "") + ".")
    return lines
