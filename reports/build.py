"""``penumbra report``: tables and figures from a result store alone.

Reads ``records/`` (or ``results.csv``), ``arrays/`` and ``metrics.json`` of
a results folder; never imports or runs a method."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from bench.store import StoreError, StoreView, file_problem, read_store
from methods.atomic import write_bytes, write_json
from methods.work import COUNTS as WORK_COUNTS
from reports.claims import PSM, claims_markdown, evaluate, fallback_share, stage_named, unmatched_share

ERROR = "rmse_radiance_truth"  # the headline error; falls back to exact where there is no truth
ERROR_VIS = "rmse_visibility_exact"
FLOOR = 1e-12  # errors of exact methods against exact clipping are 0: drawn at this floor on log axes


def _file_part(name: str) -> str:
    """A scene name as part of a file name in the report folder: never a
    path (the same rule as ``methods.scene_file.safe_name``, which this
    package does not import)."""
    import re

    return re.sub(r"[^A-Za-z0-9._-]", "_", name).lstrip(".") or "scene"


def _short_labels(df: pd.DataFrame) -> pd.Series:
    """Parameters that vary within each (scene, size, method), as a label."""
    labels = pd.Series("", index=df.index, dtype=object)
    for _, g in df.groupby(["scene", "size", "method"]):
        keys = sorted({k for p in g["params"] for k in p})
        varying = [k for k in keys if len({json.dumps(p.get(k)) for p in g["params"]}) > 1]
        for i, p in g["params"].items():
            labels[i] = ", ".join(f"{k}={p.get(k)}" for k in varying) or "default"
    return labels


def _error_column(df: pd.DataFrame) -> str:
    return ERROR if ERROR in df and df[ERROR].notna().any() else "rmse_radiance_exact"


def _fmt(x, digits=3):
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return ""
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return f"{x:.{digits}g}" if abs(x) < 1e4 else f"{x:.3e}"


def _md_table(header: list[str], rows: list[list]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out) + "\n"


def stage_tables(df: pd.DataFrame, err: str) -> tuple[str, pd.DataFrame]:
    """Table 1 style, per scene and method: only the stages the method has."""
    md, csv_rows = [WORK_NOTE], []
    for (scene, size), gs in df.groupby(["scene", "size"], sort=True):
        md.append(f"\n### {scene} ({size})\n")
        for method, g in gs.groupby("method", sort=True):
            applicable = g[g["reason"].isna()] if "reason" in g else g
            if applicable.empty:
                md.append(f"\n**{method}**: not applicable: {g['reason'].iloc[0]}\n")
                continue
            stages = []  # every stage any setting has (scan-line PSM cells have no maps), in the order of the fullest
            for cell_stages in sorted(applicable["stages"], key=len, reverse=True):
                stages += [s["name"] for s in cell_stages if s["name"] not in stages]
            # Step 1's fallback share, wherever the method records its fallback points
            shares = [_fallback_share(r) for _, r in applicable.iterrows()]
            with_fallback = any(x is not None for x in shares)
            counts = work_columns(applicable)
            header = ["setting"] + [f"{s} (s)" for s in stages] + ["total (s)", "bytes", f"{err}",
                                                                     "truth noise rmse", ERROR_VIS] + \
                (["fallback share"] if with_fallback else []) + [c.replace("_", " ") for c in counts]
            rows = []
            for i, r in applicable.sort_values("label").iterrows():
                times = {s["name"]: s["warm_median"] for s in r["stages"]}
                noise = _noise_rmse(r)
                rows.append([r["short"]] + [_fmt(times.get(s)) for s in stages] +
                            [_fmt(r["total_seconds"]), _fmt(int(r["bytes_total"])),
                             _fmt(r.get(err)) + _unresolved_mark(r.get(err), noise, err),
                             _fmt(noise), _fmt(r.get(ERROR_VIS))] +
                            ([_fmt(_fallback_share(r))] if with_fallback else []) + work_cells(r, counts))
                csv_rows.append({"scene": scene, "size": size, "method": method, "setting": r["short"],
                                 **{f"{s} (s)": times.get(s) for s in stages}, "total (s)": r["total_seconds"],
                                 "bytes": r["bytes_total"], err: r.get(err), ERROR_VIS: r.get(ERROR_VIS),
                                 "fallback share": _fallback_share(r), **work_csv(r)})
            md.append(f"\n**{method}**\n\n" + _md_table(header, rows))
            warn = [w for ws in applicable["warnings"] for w in ws]
            if warn:
                md.append(f"\nwarning: {warn[0]}\n")
    return "".join(md), pd.DataFrame(csv_rows)


WORK_NOTE = ("\nBeside the times, machine-independent work counts of each cell's build + render (README, \"Work "
             "counts\"): Mitsuba rays, pair tests, critical-line crossings, texels written, shading evaluations. "
             "A count that is 0 in every setting of a method is left out of its table; *not counted* marks one "
             "the method cannot give.\n")


def work_columns(cells: pd.DataFrame) -> list[str]:
    """The work counts (``methods.work``) a method's stage table shows: each
    count some setting of it did or could not count; a count that is 0 in
    every setting (none of that work done) is left out, as a stage the
    method lacks is."""
    works = [w for w in cells.get("work", pd.Series(dtype=object)) if isinstance(w, dict)]
    return [c for c in WORK_COUNTS if any(w.get(c) != 0 for w in works)]


def work_cells(r, counts: list[str]) -> list[str]:
    """One row's work counts, exact (thousands separated); ``not counted``
    where the method could not count it."""
    work = r.get("work") if isinstance(r.get("work"), dict) else {}
    return ["not counted" if work.get(c) is None else f"{int(work[c]):,}" for c in counts]


def work_csv(r) -> dict:
    """Every work count of a row for the CSV (empty where not counted)."""
    work = r.get("work") if isinstance(r.get("work"), dict) else {}
    return {c: work.get(c) for c in WORK_COUNTS}


SPEEDUP_ERROR = "rmse_radiance_exact"  # noise-free: the path tracer's error against exact is its true error
SPEEDUP_BASE = "path_traced"
RESOLVE_FACTOR = 3.0  # an error within this factor of the truth's noise RMSE is marked: the truth cannot resolve it
UNRESOLVED = "†"


def _fallback_share(r) -> float | None:
    """Points a map method shaded by its fallback (out of its maps), over the shaded points."""
    info = r.get("info") if isinstance(r.get("info"), dict) else {}
    if isinstance(info.get("fallback_share"), (int, float)):
        return float(info["fallback_share"])
    points, pixels = info.get("fallback_points"), r.get("pixels")
    if isinstance(points, (int, float)) and isinstance(pixels, (int, float, np.integer)) and pixels > 0:
        return float(points) / float(pixels)
    return None


def _noise_rmse(r) -> float | None:
    noise = r.get("truth_noise_mse_radiance")
    return float(np.sqrt(noise)) if isinstance(noise, (int, float)) and np.isfinite(noise) and noise >= 0 else None


def _unresolved_mark(value, noise, column: str) -> str:
    """The mark on a truth-based error the truth's noise cannot resolve."""
    if not column.endswith("_truth") or noise is None or not isinstance(value, (int, float)) or value != value:
        return ""
    return f" {UNRESOLVED}" if value <= RESOLVE_FACTOR * noise else ""


def resolution_table(df: pd.DataFrame, err: str) -> str:
    """Per scene: what the truth can resolve, against the errors it scores."""
    rows = []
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
        rows.append([scene, size, f"{est}, {int(spp)} spp", _fmt(noise[0]),
                     _fmt(ok["truth_noise_floor"].dropna().iloc[0]) if "truth_noise_floor" in ok else "",
                     f"{best['method']} ({best['short']}): {_fmt(best[err])}" if best is not None else "",
                     f"{ratio:.2g}" if ratio is not None else "",
                     ("yes" if ratio <= 0.1 else "no") if ratio is not None else ""])
    if not rows:
        return ""
    return ("\n## What the truth can resolve\n\nPer scene, the truth's noise RMSE (radiance) against the smallest "
            f"error it scores (`{err}`) among the shadow algorithms whose results differ from exact clipping "
            f"(`{SPEEDUP_BASE}` left out: it is the truth's own estimator at fewer samples). Errors within {RESOLVE_FACTOR:g}x of the noise are marked "
            f"{UNRESOLVED} in the tables below: there the number is mostly the truth's noise.\n\n" +
            _md_table(["scene", "size", "truth", "noise rmse", "noise floor (rel. SE)", "smallest method error",
                       "noise / error", "noise <= 1/10 of it"], rows))




def speedup_table(df: pd.DataFrame) -> tuple[str, pd.DataFrame]:
    """How much faster each method reaches its own error than path tracing
    does: the path tracer's time at that error, interpolated log-log on its
    (total time, error) curve, over the method's total time. Beyond the
    curve's ends the last segment's slope is extended (marked ~)."""
    md_rows, csv_rows = [], []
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
                md_rows.append([scene, size, method, r["short"], _fmt(e), _fmt(r["total_seconds"]),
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
            md_rows.append([scene, size, method, r["short"], _fmt(e), _fmt(r["total_seconds"]), _fmt(t_pt),
                            ("" if inside else "~") + f"{speed:.3g}x"])
            csv_rows.append({"scene": scene, "size": size, "method": method, "setting": r["short"],
                             SPEEDUP_ERROR: e, "method seconds": r["total_seconds"], "path tracing seconds": t_pt,
                             "speed-up": speed, "extrapolated": not inside})
    if not md_rows:
        return "", pd.DataFrame(csv_rows)
    speeds = pd.DataFrame(csv_rows)
    medians = "; ".join(f"{m} {v:.3g}x" for m, v in speeds.groupby("method")["speed-up"].median().items()) \
        if not speeds.empty else ""
    return ("\n## Faster than path tracing at equal error?\n\nEach method at its most accurate setting "
            f"(`{SPEEDUP_ERROR}`, noise-free), against `{SPEEDUP_BASE}`'s error-against-time curve (total "
            "seconds, log-log interpolation; ~ marks an extrapolation beyond the curve). Median speed-up over "
            f"scenes: {medians}.\n\n" +
            _md_table(["scene", "size", "method", "setting", SPEEDUP_ERROR, "method (s)", "path tracing (s)",
                       "speed-up"], md_rows)), speeds


def size_table(df: pd.DataFrame) -> tuple[str, pd.DataFrame]:
    """Table 2 style: rendering time against image size, per scene and setting
    that was run at several sizes."""
    md, rows_csv = [], []
    for scene, g in df.groupby("scene"):
        swept = g.groupby(["method", "params_json"])["size"].nunique()
        swept = swept[swept > 1]
        if swept.empty:
            continue
        cols = [f"{m} ({_short_params(p)})" for m, p in swept.index]
        sizes = sorted(g["pixels_total"].unique())
        rows = []
        for px in sizes:
            row = [g[g["pixels_total"] == px]["size"].iloc[0]]
            for (m, p) in swept.index:
                sel = g[(g["method"] == m) & (g["params_json"] == p) & (g["pixels_total"] == px)]
                t = sel["render_seconds"].iloc[0] if len(sel) else None
                row.append(_fmt(t))
                rows_csv.append({"scene": scene, "size": row[0], "method": m, "params": p, "render (s)": t})
            rows.append(row)
        md.append(f"\n### {scene}: rendering time (s, warm median) against image size\n\n" +
                  _md_table(["image"] + cols, rows))
    return "".join(md), pd.DataFrame(rows_csv)


def _short_params(p: str) -> str:
    d = json.loads(p)
    keep = {k: v for k, v in d.items() if k in ("resolution", "sectors", "points", "views", "filter")}
    return ", ".join(f"{k}={v}" for k, v in keep.items())


def pareto(times: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """Indices of the points no other point beats in both time and error."""
    order = np.lexsort((errors, times))
    best = np.inf
    front = []
    for i in order:
        if errors[i] < best:
            front.append(i)
            best = errors[i]
    return np.array(front, dtype=int)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def error_time_plots(df: pd.DataFrame, err: str, out: Path) -> list[str]:
    plt = _plt()
    files = []
    for (scene, size), g in df.groupby(["scene", "size"]):
        g = g[g["reason"].isna() & g[err].notna()]
        if g.empty:
            continue
        for xcol, what in (("total_seconds", "build + render (a new frame)"), ("render_seconds",
                                                                                "render only (maps built once)")):
            fig, ax = plt.subplots(figsize=(6.4, 4.2))
            for method, gm in g.groupby("method"):
                gm = gm.sort_values(xcol)
                ax.plot(gm[xcol].clip(lower=1e-5), gm[err].clip(lower=FLOOR), "o-", label=method, ms=4)
            x = g[xcol].clip(lower=1e-5).to_numpy()
            y = g[err].clip(lower=FLOOR).to_numpy()
            front = pareto(x, y)
            ax.plot(x[front], y[front], "k--", lw=1, label="Pareto front")
            noise = g["truth_noise_mse_radiance"].dropna() if "truth_noise_mse_radiance" in g else []
            if len(noise):
                ax.axhline(np.sqrt(noise.iloc[0]), color="grey", lw=0.8, ls=":", label="truth noise")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(f"seconds, {what}")
            ax.set_ylabel(err)
            ax.set_title(f"{scene} {size}")
            ax.legend(fontsize=7)
            fig.tight_layout()
            name = f"error_vs_{'total' if xcol == 'total_seconds' else 'render'}_{_file_part(scene)}_{size}.png"
            fig.savefig(out / name, dpi=110)
            plt.close(fig)
            files.append(name)
    return files


QUALITY = {"polygonal_shadow_map": "resolution", "light_buffer": "sectors", "point_sampling": "points",
           "point_shadow_maps": "points", "pcf": "filter", "view_interpolation": "views"}


def convergence_plots(df: pd.DataFrame, err: str, out: Path) -> list[str]:
    plt = _plt()
    files = []
    for (scene, size, method), g in df.groupby(["scene", "size", "method"]):
        g = g[g["reason"].isna()]
        vary = [k for k in sorted({k for p in g["params"] for k in p})
                if len({json.dumps(p.get(k)) for p in g["params"]}) > 1
                and all(isinstance(p.get(k), (int, float)) for p in g["params"])]
        if not vary:
            continue
        key = QUALITY.get(method) if QUALITY.get(method) in vary else vary[0]
        fig, ax = plt.subplots(figsize=(5, 3.6))
        # one line per setting of every other parameter that varies, numeric or not (pairing, mode, ...):
        # a line joins only cells that differ in the swept one
        others = [k for k in sorted({k for p in g["params"] for k in p})
                  if k != key and len({json.dumps(p.get(k)) for p in g["params"]}) > 1]
        series = [(label, gg.assign(q=gg["params"].map(lambda p: p[key])).sort_values("q"))
                  for label, gg in g.groupby(g["params"].map(
                      lambda p: ", ".join(f"{k}={p.get(k)}" for k in others)))]
        series = [(label, gg) for label, gg in series if gg["q"].nunique() > 1]  # a line needs a sweep
        if not series:
            plt.close(fig)
            continue
        twin = ERROR_VIS in g and len(series) <= 3  # the visibility error beside, while it stays readable
        for label, gg in series:
            ax.plot(gg["q"], gg[err].clip(lower=FLOOR), "o-", label=label or err, ms=4)
            if twin:
                ax.plot(gg["q"], gg[ERROR_VIS].clip(lower=FLOOR), "s:", ms=3, label=f"{ERROR_VIS} {label}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(key)
        ax.set_ylabel(err)
        ax.set_title(f"{scene} {size}: {method}")
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        fig.tight_layout()
        name = f"convergence_{_file_part(scene)}_{size}_{method}.png"
        fig.savefig(out / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        files.append(name)
    return files


def image_grids(df: pd.DataFrame, results: Path, err: str, out: Path, say=print) -> list[str]:
    """Truth, each method at its most accurate setting, and error maps."""
    plt = _plt()
    files = []
    for (scene, size), g in df.groupby(["scene", "size"]):
        g = g[g["reason"].isna() & g[err].notna()]
        refs = [r for r in g["reference_arrays"] if isinstance(r, dict)] if "reference_arrays" in g else []
        if g.empty or not refs:
            continue
        problem = file_problem(results, refs[0])
        if problem:
            say(f"{scene} {size}: image grid left out: {problem}")
            continue
        with np.load(results / refs[0]["file"]) as z:
            ref = z["truth_radiance"] if "truth_radiance" in z else z["exact_radiance"]
            valid = z["valid"]
        best = g.loc[g.groupby("method")[err].idxmin()]
        scale = 0.9 / max(float(np.percentile(ref[valid].max(axis=-1), 99)), 1e-12)
        n = len(best) + 1
        fig, axes = plt.subplots(2, n, figsize=(2.2 * n, 4.6))
        axes = np.atleast_2d(axes)
        axes[0, 0].imshow(np.clip(ref * scale, 0, 1) ** (1 / 2.2))
        axes[0, 0].set_title("truth", fontsize=8)
        axes[1, 0].axis("off")
        err_max = 0.0
        images = []
        for _, r in best.iterrows():
            with np.load(results / r["arrays"]["file"]) as z:
                images.append((r, z["radiance"].copy()))
                err_max = max(err_max, float(np.percentile(np.abs(z["radiance"] - ref).mean(-1)[valid], 99.5)))
        for j, (r, img) in enumerate(images, 1):
            axes[0, j].imshow(np.clip(img * scale, 0, 1) ** (1 / 2.2))
            axes[0, j].set_title(f"{r['method']}\n{r['short']}", fontsize=7)
            im = axes[1, j].imshow(np.abs(img - ref).mean(-1), cmap="magma", vmin=0, vmax=err_max or 1)
            axes[1, j].set_title(f"|error|, rmse {r[err]:.2g}", fontsize=7)
        for a in axes.ravel():
            a.set_xticks([])
            a.set_yticks([])
        fig.colorbar(im, ax=axes[1, :].tolist(), shrink=0.7)
        name = f"images_{_file_part(scene)}_{size}.png"
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        files.append(name)
    return files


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


def psm_matching_table(df: pd.DataFrame) -> str:
    """Per scene and polygonal-shadow-map setting: the share of critical
    points without a partner in the other map, and of points shaded by the
    fallback (Step 1's points outside a map); unmatched points are dropped, not shaded by a fallback."""
    psm = df[(df["method"] == PSM) & df["reason"].isna()]
    rows = []
    psm = psm.assign(_res=psm["params"].map(lambda p: p.get("resolution", 0)))
    for _, r in psm.sort_values(["scene", "size", "_res", "label"]).iterrows():
        info = r["info"] if isinstance(r["info"], dict) else {}
        stages = r["stages"] if isinstance(r["stages"], list) else []
        detail = (stage_named(stages, "polygonal s.m.") or {}).get("detail") or {}
        setting = r["short"] if r["short"] != "default" else _short_params(r["params_json"])
        rows.append([r["scene"], r["size"], setting,
                     _fmt(info.get("unmatched_critical_points", detail.get("unmatched_critical_points"))),
                     _fmt(info.get("critical_points_total", detail.get("critical_points"))),
                     _fmt(unmatched_share(info, stages)), _fmt(info.get("fallback_points")),
                     _fmt(fallback_share(info, r.get("pixels"))), _fmt(info.get("crossed_line_pairs"))])
    if not rows:
        return ""
    return ("\n## Polygonal shadow map: unmatched critical points and fallback points\n\nCritical points seen in one "
            "map only (dropped: the sampling problem of §5) and points shaded by the fallback, each as a share "
            "(fallback share over the shaded pixels where the method does not record it).\n\n" +
            _md_table(["scene", "size", "setting", "unmatched critical points", "critical points",
                       "unmatched share", "fallback points", "fallback share", "crossed line pairs"], rows))


def failed_cells(df: pd.DataFrame) -> str:
    if "failure" not in df or not df["failure"].notna().any():
        return ""
    rows = [[r["scene"], r["size"], r["method"], r["label"], r["failure"]]
            for _, r in df[df["failure"].notna()].sort_values("label").iterrows()]
    return ("\n## Failed cells (not scored)\n\n" + _md_table(["scene", "size", "method", "cell", "failure"], rows))


def build_report(results: str | Path, out: str | Path | None = None, say=None) -> Path:
    """The report of a store. Invalid records are skipped and named through
    ``say`` (stderr by default); an incomplete store says so at the top."""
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
    failures_md = failed_cells(all_cells)
    df = all_cells[all_cells["failure"].isna()].copy()
    if df.empty:
        raise StoreError(f"{results}: every recorded cell failed; nothing to tabulate")
    df["params_json"] = df["params"].map(lambda p: json.dumps(p, sort_keys=True))
    if "reason" not in df:
        df["reason"] = None
    df["reason"] = df["reason"].where(df["reason"].notna(), None)
    df["short"] = _short_labels(df)
    err = _error_column(df)
    t1_md, t1 = stage_tables(df, err)
    t2_md, t2 = size_table(df)
    speed_md, speeds = speedup_table(df)
    resolve_md = resolution_table(df, err)
    claim_entries = evaluate(df)
    write_json(out / "claims.json", claim_entries)
    write_bytes(out / "speedup_vs_path_tracing.csv", speeds.to_csv(index=False).encode())
    write_bytes(out / "table1_stages.csv", t1.to_csv(index=False).encode())
    write_bytes(out / "table2_sizes.csv", t2.to_csv(index=False).encode())
    plots = error_time_plots(df, err, out)
    conv = convergence_plots(df, err, out)
    grids = image_grids(df, results, err, out, say)
    summary = summary_figure(df, err, out)
    registry = {}
    try:
        registry = json.loads((results / "metrics.json").read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        say(f"{results / 'metrics.json'}: missing or unreadable; metric descriptions left out")
    if not isinstance(registry, dict):
        registry = {}
    noise = df["truth_noise_floor"].dropna() if "truth_noise_floor" in df else pd.Series(dtype=float)
    store_md = _store_state(view)
    md = [f"# penumbra report: {', '.join(sorted(df['matrix'].unique()))}\n",
          store_md,
          f"\n{len(df)} cells, {df['scene'].nunique()} scenes, {df['method'].nunique()} methods. Headline error: "
          f"`{err}` ({registry.get(err, {}).get('description', '')}); `{ERROR_VIS}` beside it. Times are warm "
          "medians of the repeats (cold runs, with drjit's compilation, are in the records). "
          + (f"Truth noise floor (mean relative standard error of radiance): "
             f"{', '.join(f'{v:.2%}' for v in sorted(noise.unique()))}.\n" if len(noise) else "No truth.\n"),
          failures_md, resolve_md,
          "\n", claims_markdown(claim_entries), speed_md, psm_matching_table(df),
          "\n## Tables\n\n- [the report's claims, with verdicts (JSON)](claims.json)\n"
          "- [stage times, Table 1 style (CSV)](table1_stages.csv)\n"
          "- [rendering time against image size, Table 2 style (CSV)](table2_sizes.csv)\n"
          "- [speed-up against path tracing at equal error (CSV)](speedup_vs_path_tracing.csv)\n",
          t2_md, t1_md,
          "\n## Figures\n\n" + "".join(f"- [{f}]({f})\n" for f in plots + conv + grids + ([summary] if summary else []))]
    write_bytes(out / "index.md", "".join(md).encode())
    return out / "index.md"


def _store_state(view: StoreView) -> str:
    lines = []
    if not view.complete:
        lines.append("**This store is incomplete**: " + "; ".join(view.completeness()) + ".")
    elif view.matrices:
        lines.append("Store complete: " + "; ".join(view.completeness()) + ".")
    if view.skipped:
        lines.append(f"**{len(view.skipped)} record(s) skipped** as not valid: " +
                     "; ".join(f"`{Path(f).name}` ({why})" for f, why in view.skipped[:10]) +
                     (" ..." if len(view.skipped) > 10 else "") + ".")
    return ("\n" + "\n\n".join(lines) + "\n") if lines else ""
