"""The report's plots, from a store's table of cells: error against time
per scene (each method's points in the order of its quality parameter, the
path tracer's curve, the Pareto front, the truth's noise band), error
against each method's quality parameter, and the best error per scene and
method. Each writes PNGs into the report folder and returns their names."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from results.metrics import pareto_front
from reports.axes import legible_log_axis
from reports.columns import ERROR_VIS, FLOOR, RESOLVE_FACTOR, SPEEDUP_BASE, file_part, scene_error
from reports.settings import sort_value
from reports.tables import time_interval


def pyplot():
    """matplotlib's pyplot on the Agg back end (files only, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_tight(fig, path: Path, dpi: float) -> None:
    """``fig.savefig(path, dpi=dpi, bbox_inches="tight")``, the same pixels
    at two thirds of the work: matplotlib's "tight" lays the figure out
    three times (a draw without rendering, ``get_tightbbox``, the real
    draw); here the figure takes the saving dpi first and its tight box is
    measured once, with the padding ``savefig`` would add, then drawn into
    it; the figure keeps the saving dpi (paper store: the 182 plots
    byte-identical, drawn in one process in 45 s instead of 64 s, one run
    each; tests/test_report.py compares the two)."""
    import matplotlib

    fig.set_dpi(dpi)
    box = fig.get_tightbbox(fig.canvas.get_renderer()).padded(matplotlib.rcParams["savefig.pad_inches"])
    fig.savefig(path, dpi=dpi, bbox_inches=box)


def method_colours(methods) -> dict[str, str]:
    """One colour per method, the same in every plot of the report; the
    path tracer is black, as the curve every method must beat."""
    # matplotlib's ten, then tab20's light shades of them (the four extras here used to be C5, C8, C9 and C7
    # again, so the 11th to 14th method shared a colour with another: view interpolation with the PSM)
    palette = [f"C{i}" for i in range(10)] + ["#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5", "#c49c94",
                                               "#f7b6d2", "#dbdb8d", "#9edae5"]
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
    plt = pyplot()
    files: dict[tuple, list] = {}
    for (scene, size), g in df.groupby(["scene", "size"]):
        e = scene_error(g, err)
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
            name = f"error_vs_{'total' if xcol == 'total_seconds' else 'render'}_{file_part(scene)}_{size}.png"
            save_tight(fig, out / name, 110)
            plt.close(fig)
            files.setdefault((scene, size), []).append((what, name))
    return files


def convergence_plots(df: pd.DataFrame, err: str, out: Path, quality: dict) -> dict:
    """Per (scene, size, method): error against the quality parameter (or,
    where it does not vary, the first numeric parameter that does)."""
    plt = pyplot()
    files: dict[tuple, list] = {}
    for (scene, size, method), g in df.groupby(["scene", "size", "method"]):
        e = scene_error(df[(df["scene"] == scene) & (df["size"] == size)], err)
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
        name = f"convergence_{file_part(scene)}_{size}_{file_part(method)}.png"
        save_tight(fig, out / name, 110)
        plt.close(fig)
        files.setdefault((scene, size), []).append((method, name))
    return files


def summary_figure(df: pd.DataFrame, err: str, out: Path) -> str | None:
    plt = pyplot()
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


def beside(*calls):
    """Each ``(fn, *args)`` of ``calls`` in a forked child process of its own
    where the platform forks, else here, in turn: returns, per call, a
    function that returns its result (re-raising its error). The report's
    plots only write files and return their names, and most of their time is
    matplotlib's drawing, so they draw on other cores while the report's
    process makes the scene images (measured on the paper store: the two
    took 54% and 33% of the report's profile; the report was 215 s against
    419 s, byte-identical). The error-against-time and the convergence plots
    are two calls, so that one child does not outlast the rest (paper store,
    one process doing it all in turn: 22 s and 15 s of plots against 38 s of
    scene images, 19 s of them FLIP, and 6 s of other sections; the report
    63 s -> 48 s with the plots' other savings). The pool forks every child
    at its first submission, before its own thread starts."""
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods():
        values = [fn(*args) for fn, *args in calls]
        return [lambda v=v: v for v in values]
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=len(calls), mp_context=multiprocessing.get_context("fork"))
    futures = [pool.submit(fn, *args) for fn, *args in calls]
    pool.shutdown(wait=False)
    return [f.result for f in futures]
