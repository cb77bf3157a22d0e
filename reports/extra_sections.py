"""Report sections that were stand-alone scripts reading a store: each
method's best setting, the polygonal shadow map's tables, Fig. 9's cores,
a cluster projection, PCF's filter size, PCSS against PCF, and FLIP's
agreement with RMSE. Each is one builder

    def builder(df: pandas.DataFrame, view: StoreView) -> Section | None

of the store's scored cells (``df``: one row per record, as
``StoreView.table()`` gives them, failed cells and cells not applicable
left out or marked by ``failure``/``reason``) and the store itself
(``view``, for its arrays and folder); it returns ``None`` where the store
holds nothing for it. ``EXTRA_SECTIONS`` lists them in the report's order.
No method is run: Fig. 9's core masks come from the scene file's camera and
triangles (primary rays intersected in numpy, no Mitsuba)."""

from __future__ import annotations

import heapq
import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np
import pandas as pd

from results.store import StoreView
from methods.work import COUNTS as WORK_COUNTS
from reports.claims.records import visibility_seconds
from reports.columns import ERROR_VIS
from reports.section import Section
from reports.table import Cell, Table


# --- shared helpers ---------------------------------------------------------------------------------------

def scored(df: pd.DataFrame) -> pd.DataFrame:
    """The cells that were scored (not failed, applicable), with ``size`` (``WxH``)."""
    d = df.copy()
    if "size" not in d:
        d["size"] = d["image_size"].map(lambda s: f"{s[0]}x{s[1]}")
    if "failure" in d:
        d = d[d["failure"].isna()]
    if "reason" in d:
        d = d[d["reason"].isna()]
    return d


def main_sizes(d: pd.DataFrame) -> dict[str, str]:
    """Per scene, the image size with the most cells (ties: the smaller)."""
    if d.empty:
        return {}
    counts = d.groupby(["scene", "size"]).agg(cells=("method", "size"), pixels=("pixels_total", "first"))
    return {scene: g.sort_values(["cells", "pixels"], ascending=[False, True]).index[0][1]
            for scene, g in counts.groupby(level=0)}


def at_main_size(d: pd.DataFrame) -> pd.DataFrame:
    sizes = main_sizes(d)
    return d[[sizes.get(sc) == sz for sc, sz in zip(d["scene"], d["size"])]]


def given(r) -> dict:
    return r["given_params"] if isinstance(r.get("given_params"), dict) else {}


def setting(params: dict, leave_out=()) -> str:
    """``k=v, ...`` of the parameters a matrix set (``defaults`` where none)."""
    items = [f"{k}={v}" for k, v in sorted(params.items()) if k not in leave_out]
    return ", ".join(items) if items else "defaults"


def defaults(d: pd.DataFrame, method: str) -> dict:
    """Each parameter's default as the store shows it: its value in a cell
    of ``method`` whose matrix did not set it."""
    out = {}
    for _, r in d[d["method"] == method].iterrows():
        for k, v in r["params"].items():
            if k not in given(r):
                out.setdefault(k, v)
    return out


def at_defaults_except(d: pd.DataFrame, method: str, free: set[str]) -> pd.Series:
    """Cells of ``method`` whose parameters outside ``free`` are each at its
    default (set in no cell, or set to the default's value)."""
    base = defaults(d, method)

    def ok(r) -> bool:
        return r["method"] == method and all(k in free or k not in base or v == base[k] for k, v in r["params"].items())

    return pd.Series([ok(r) for _, r in d.iterrows()], index=d.index, dtype=bool)


def stage(stages, name: str, field: str = "warm_median") -> float:
    for s in stages if isinstance(stages, list) else []:
        if s.get("name") == name and isinstance(s.get(field), (int, float)):
            return float(s[field])
    return math.nan


def _number(x):
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else x


# --- each method's best setting ---------------------------------------------------------------------------

def best_settings(df: pd.DataFrame, view: StoreView) -> Section | None:
    d = at_main_size(scored(df))
    d = d[d[ERROR_VIS].notna()] if ERROR_VIS in d else d.iloc[0:0]
    if d.empty:
        return None
    truth = "rmse_radiance_truth" in d and d["rmse_radiance_truth"].notna().any()
    rows = []
    for (scene, method), g in d.groupby(["scene", "method"]):
        best = g.loc[g[ERROR_VIS].idxmin()]
        work = best["work"] if isinstance(best.get("work"), dict) else {}
        rows.append({"scene": scene, "size": best["size"], "method": method, "settings": len(g),
                     "best setting": setting(given(best)), "vis": float(best[ERROR_VIS]),
                     "rad": _number(best.get("rmse_radiance_truth")) if truth else None,
                     "render": float(best["render_seconds"]), "visibility": visibility_seconds(best["stages"]),
                     **{k: work.get(k) for k in WORK_COUNTS}})
    rows.sort(key=lambda r: (r["scene"], r["vis"], r["method"]))
    counts = [k for k in WORK_COUNTS if any(r[k] is not None for r in rows)]
    header = ["scene", "size", "method", "settings", "best setting", "vis RMSE vs exact"] \
        + (["radiance RMSE vs truth"] if truth else []) + ["render (s)", "visibility (s)"] \
        + [k.replace("_", " ") for k in counts]
    table = Table(header)
    for r in rows:
        table.rows.append([r["scene"], r["size"], r["method"], r["settings"], r["best setting"], r["vis"]]
                          + ([r["rad"]] if truth else []) + [r["render"], _number(r["visibility"])]
                          + [r[k] for k in counts])
    return Section("best-settings", "Each method's best setting per scene",
                   text="Per scene (at the image size with the most cells) and method: how many settings the store "
                        "holds, the one with the lowest visibility RMSE against exact clipping (the parameters "
                        "the matrix set; the others at their defaults), its render time and visibility time (the "
                        "`rendering` stage, where the shared shading is timed apart; warm medians), and its work "
                        "counts (machine-independent; empty where a method cannot count).",
                   tables=[("", table)])


# --- the polygonal shadow map's tables --------------------------------------------------------------------

PSM = "polygonal_shadow_map"
TABLE1_FREE = {"pairing", "critical_points", "resolution"}


def _build_mb(stages) -> float:
    return sum(s.get("bytes", 0) for s in stages if s.get("kind") == "build") / 1e6


def psm_tables(df: pd.DataFrame, view: StoreView) -> Section | None:
    from reports.claims import fallback_share, unmatched_share

    d = scored(df)
    psm = d[d["method"] == PSM]
    if psm.empty:
        return None
    tables = []
    base = psm[at_defaults_except(d, PSM, TABLE1_FREE).loc[psm.index]]
    base = base[base.groupby(["scene", "size"])["params"].transform(
        lambda ps: len({p.get("resolution") for p in ps})) > 1]
    if len(base):
        t1 = Table(["scene", "size", "res", "pairing", "critical points", "maps 0+1 (s)", "polygonal s.m. (s)",
                    "rendering (s)", "shading (s)", "build MB", "vis RMSE vs exact", "unmatched share"])
        key = base["params"].map(lambda p: (p.get("pairing") != "report", str(p.get("critical_points")),
                                            p.get("resolution") or 0))
        for _, r in base.assign(_k=key).sort_values(["scene", "size", "_k"]).iterrows():
            p, st = r["params"], r["stages"]
            maps = np.nansum([stage(st, "shadow map 0"), stage(st, "shadow map 1")])
            t1.rows.append([r["scene"], r["size"], p.get("resolution"), p.get("pairing"), p.get("critical_points"),
                            float(maps), _number(stage(st, "polygonal s.m.")), _number(stage(st, "rendering")),
                            _number(stage(st, "shading")), _build_mb(st), r[ERROR_VIS],
                            _number(unmatched_share(r["info"] if isinstance(r["info"], dict) else {}, st))])
        tables.append(("Table 1 of the report, by pairing and critical-point mode: every other option at its "
                       "default; scenes with more than one map resolution", t1))
    others = psm[~at_defaults_except(d, PSM, TABLE1_FREE).loc[psm.index]]
    if len(others):
        base_params = defaults(d, PSM)
        t2 = Table(["scene", "size", "options (not at their default)", "pairing", "critical points", "res",
                    "maps bytes", "vis RMSE vs exact", "unmatched share", "fallback share"])
        for _, r in others.sort_values(["scene", "size", "label"]).iterrows():
            p, st, info = r["params"], r["stages"], r["info"] if isinstance(r["info"], dict) else {}
            changed = {k: v for k, v in p.items() if k not in TABLE1_FREE and base_params.get(k, v) != v}
            t2.rows.append([r["scene"], r["size"], setting(changed), p.get("pairing"), p.get("critical_points"),
                            p.get("resolution"), int(np.nansum([stage(st, "shadow map 0", "bytes"),
                                                                stage(st, "shadow map 1", "bytes")])),
                            r[ERROR_VIS], _number(unmatched_share(info, st)), _number(fallback_share(info,
                                                                                            r.get("pixels")))])
        tables.append(("The other options (storage, columns, tolerance, rows, fallback, self-test): each cell with "
                       "an option away from its default", t2))
    self_test = self_test_table(d)
    if self_test:
        tables.append(("Self-shadow test, for every map method: pairs of cells that differ in `self_test` "
                       "alone", self_test))
    if not tables:
        return None
    return Section("psm-tables", "Polygonal shadow map: pairing, critical points and options",
                   text="The report's Table 1 for the polygonal shadow map, split by how critical points are paired "
                        "(`report`: by their 3-D points within a tolerance; `primitive`: by primitive id) and found "
                        "(`sampled` along the rows, or `scanline`), then its other options, and the self-shadow "
                        "test (`bias`, the report's, against `id`) of every map method. Times are warm medians; "
                        "build MB are the build stages' bytes.", tables=tables)


def self_test_table(d: pd.DataFrame) -> Table | None:
    cells = d[d["params"].map(lambda p: "self_test" in p)].copy()
    if cells.empty:
        return None
    cells["rest"] = cells["params"].map(lambda p: json.dumps({k: v for k, v in p.items() if k != "self_test"},
                                                             sort_keys=True))
    table = Table(["scene", "size", "method", "setting", "bias: vis RMSE", "id: vis RMSE"])
    for (scene, size, method, rest), g in cells.groupby(["scene", "size", "method", "rest"]):
        vals = {r["params"]["self_test"]: r[ERROR_VIS] for _, r in g.iterrows()}
        if {"bias", "id"} <= set(vals):
            table.rows.append([scene, size, method, setting(given(g.iloc[0]), leave_out=("self_test",)),
                               vals["bias"], vals["id"]])
    return table if table.rows else None


# --- Fig. 9's cores ---------------------------------------------------------------------------------------

FIG09 = "fig09"
CORE_HALF = 0.3  # the 0.6 x 0.6 centre of each 1.2 x 1.2 shadow (scenes/fig09.toml)
HIGH_CORE, LOW_CORE = (-1.6, 1.0), (1.6, 1.0)


def first_hits(scene) -> np.ndarray:
    """World position of each pixel centre's primary hit (NaN where none):
    the camera's rays against every triangle (Moller-Trumbore, float64)."""
    eye, d = scene.camera.primary_rays()
    best = np.full(len(d), np.inf)
    for a, b, c in scene.triangles:
        e1, e2 = b - a, c - a
        p = np.cross(d, e2)
        det = p @ e1
        ok = np.abs(det) > 1e-300
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = eye - a
        u = (p @ s) * inv
        q = np.cross(s, e1)
        v = (d @ q) * inv
        t = (q @ e2) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < best)
        best[hit] = t[hit]
    pos = eye[None, :] + np.where(np.isfinite(best), best, np.nan)[:, None] * d
    return pos.reshape(scene.camera.height, scene.camera.width, 3)


def core_masks(scene) -> tuple[np.ndarray, np.ndarray]:
    pos = first_hits(scene)
    floor = np.abs(pos[..., 2]) < 1e-9 * max(scene.scale, 1.0)

    def core(c):
        return floor & (np.abs(pos[..., 0] - c[0]) < CORE_HALF) & (np.abs(pos[..., 1] - c[1]) < CORE_HALF)

    return core(HIGH_CORE), core(LOW_CORE)


def _fig09_scene(cells: pd.DataFrame, view: StoreView):
    """The scene file the cells were run on, at their size, or a reason why not."""
    from infra.paths import REPO_ROOT
    from methods.scene_file import load_scene

    r = cells.iloc[0]
    for path in (Path(str(r.get("scene_path") or "")), REPO_ROOT / "scenes" / f"{FIG09}.toml"):
        if path.is_file():
            w, h = r["image_size"]
            scene = load_scene(path).with_resolution(int(w), int(h))
            if scene.content_hash() == r["scene_hash"]:
                return scene, None
    return None, f"no scene file with the stored cells' scene hash ({r['scene_hash'][:12]}) was found"


def fig09_cores(df: pd.DataFrame, view: StoreView) -> Section | None:
    d = scored(df[df["scene"] == FIG09])
    if d.empty:
        return None
    d = at_main_size(d)
    title = "Fig. 9: one penumbra for two blockers"
    # failed cells from the store itself (the report may pass its scored cells only)
    failed = [f"{_label(r)}: {r['failure']}" for r in view.records
              if r.get("scene") == FIG09 and isinstance(r.get("failure"), str)
              and f"{r['image_size'][0]}x{r['image_size'][1]}" == d["size"].iloc[0]]
    scene, why = _fig09_scene(d, view)
    if scene is None:
        return Section("fig09-cores", title, text=f"Not measured: {why}.")
    high, low = core_masks(scene)
    with np.load(view.out / d["reference_arrays"].iloc[0]["file"]) as z:
        exact = z["exact_visibility"]
    table = Table(["method", "setting", "high core (penumbra 2.0)", "low core (0.35)", "difference",
                   "vis RMSE vs exact"])
    table.rows.append(["exact", "(the reference arrays)", float(exact[high].mean()), float(exact[low].mean()),
                       float(exact[high].mean() - exact[low].mean()), 0.0])
    for _, r in d[d["method"] != "exact"].sort_values(["method", "label"]).iterrows():  # exact: the first row
        with np.load(view.out / r["arrays"]["file"]) as z:
            v = z["visibility"]
        table.rows.append([r["method"], setting(given(r)), float(v[high].mean()), float(v[low].mean()),
                           float(v[high].mean() - v[low].mean()), r[ERROR_VIS]])
    text = ("The report's Fig. 9 point, from the stored visibility of the fig09 cells at "
            f"{d['size'].iloc[0]}: the mean visibility under the cores of the two shadows (the high blocker's, "
            "whose penumbra is 2.0 wide, and the low one's, 0.35 wide; both project from the light's centre to "
            f"the same 1.2 x 1.2 square; a core is its 0.6 x 0.6 centre on the floor, {int(high.sum())} and "
            f"{int(low.sum())} pixels here), beside exact clipping's. A method that follows the blocker's "
            "distance reproduces exact's two numbers; PCF gives both cores one value.")
    if failed:
        text += " Left out, failed: " + "; ".join(failed) + "."
    return Section("fig09-cores", title, text=text, tables=[("", table)])


# --- cluster projection -----------------------------------------------------------------------------------

WORKERS = (1, 2, 8, 64)
SCALE = 10


def task_durations(records: list[dict], default_repeats: int = 3) -> dict:
    """Seconds of each build group's task, listed per truth key: its build
    stages once (one cold run and ``repeats`` warm ones) plus each of its
    cells' render stages (likewise)."""
    groups: dict = defaultdict(float)
    owner, built = {}, set()
    for r in records:
        g = (r["scene_hash"], tuple(r["image_size"]), r["method"], json.dumps(r["build_params"], sort_keys=True))
        repeats = int(r.get("timing_repeats") or default_repeats)
        for s in r["stages"]:
            if s.get("kind") == "build" and g in built:
                continue
            groups[g] += float(s.get("cold") or 0.0) + repeats * float(s.get("warm_median") or 0.0)
        if any(s.get("kind") == "build" for s in r["stages"]):
            built.add(g)
        owner[g] = r.get("truth_key")
    per_truth: dict = defaultdict(list)
    for g, seconds in groups.items():
        per_truth[owner[g]].append(seconds)
    return dict(per_truth)


def truth_seconds(records) -> dict:
    """Render seconds of the records' truths, by truth key, as the records store them
    (``truth_render_seconds``; a store written before they did has none)."""
    out = {}
    for r in records:
        key, seconds = r.get("truth_key"), r.get("truth_render_seconds")
        if key and key not in out and isinstance(seconds, (int, float)) and not isinstance(seconds, bool) \
                and math.isfinite(seconds) and seconds >= 0:
            out[key] = float(seconds)
    return out


def schedule(per_truth: dict, truths: dict, scale: int, workers: int) -> float:
    """List scheduling (ready first, longest first) of the task set repeated
    ``scale`` times on ``workers`` equal workers; a truth's cells wait for it."""
    tasks = []
    for _ in range(scale):
        for key, cells in per_truth.items():
            t = truths.get(key, 0.0)
            if t:
                tasks.append((0.0, t))
            tasks.extend((t, c) for c in cells)
    tasks.sort(key=lambda x: (x[0], -x[1]))
    free = [0.0] * workers
    heapq.heapify(free)
    end = 0.0
    for ready, duration in tasks:
        start = max(heapq.heappop(free), ready)
        heapq.heappush(free, start + duration)
        end = max(end, start + duration)
    return end


def cluster_projection(df: pd.DataFrame, view: StoreView) -> Section | None:
    ids = set(df["key"]) if "key" in df else None
    records = [r for r in view.records if ids is None or r.get("key") in ids]
    records = [r for r in records if isinstance(r.get("stages"), list) and not r.get("failure")]
    if not records:
        return None
    per_truth = task_durations(records)
    truths = {k: v for k, v in truth_seconds(records).items() if k in per_truth}
    cells = [c for cs in per_truth.values() for c in cs]
    work = sum(cells) + sum(truths.values())
    table = Table(["workers", "this matrix (s)", f"{SCALE}x matrix (s)", f"{SCALE}x work / workers (s)"])
    for w in WORKERS:
        table.rows.append([w, schedule(per_truth, truths, 1, w), schedule(per_truth, truths, SCALE, w),
                           SCALE * work / w])
    keys = {k for k in per_truth if k}
    text = (f"Projected wall time of this matrix, and of one {SCALE} times larger (the same mix of tasks repeated: "
            "more scenes, not longer tasks), on equal idle Dask workers, from the task durations the records "
            f"store: {len(cells)} build-group tasks ({sum(cells):.0f} s; a group's build stages once plus its "
            f"cells' renders, each one cold run and its warm repeats), longest {max(cells):.1f} s; "
            + (f"{len(truths)} of {len(keys)} truth renders ({sum(truths.values()):.0f} s, longest "
               f"{max(truths.values()):.1f} s, as the records store them)" if truths else
               f"truth renders not counted (no record holds the render time of any of the {len(keys)}: a store "
               "written before the records kept it)")
            + ". List scheduling, ready tasks first and the longest first; a scene's cells wait for its truth; no "
              "transfer or scheduling cost (Dask's is about a millisecond a task). The time cannot fall below "
              "work / workers, nor below the longest chain (a truth and its longest task).")
    return Section("cluster-projection", "Projected time on a cluster", text=text, tables=[("", table)])


# --- PCF's filter size ------------------------------------------------------------------------------------

def pcf_filter_sizes(df: pd.DataFrame, view: StoreView) -> Section | None:
    d = at_main_size(scored(df))
    pcf = d[d["method"] == "pcf"]
    if pcf.empty:
        return None
    pcf = pcf[at_defaults_except(d, "pcf", {"filter_size"}).loc[pcf.index]]
    base = defaults(d, "pcf")
    values: dict = defaultdict(dict)
    for _, r in pcf.iterrows():
        if "filter_size" in r["params"]:
            # a parameter every cell sets (no default in the store) is held fixed along a row
            fixed = setting({k: v for k, v in r["params"].items() if k not in base and k != "filter_size"})
            values[(r["scene"], r["size"], fixed)][float(r["params"]["filter_size"])] = float(r[ERROR_VIS])
    values = {k: v for k, v in values.items() if len(v) > 1}
    if not values:
        return None
    sizes = sorted({f for v in values.values() for f in v})
    table = Table(["scene", "size", "setting", *[f"{f:g}" for f in sizes]])
    for (scene, size, fixed), v in sorted(values.items()):
        best = min(v, key=v.get)
        table.rows.append([scene, size, fixed, *[None if f not in v else
                                          Cell(f"**{v[f]:.3g}**", v[f], f"<strong>{v[f]:.3g}</strong>")
                                          if f == best else v[f] for f in sizes]])
    return Section("pcf-filter-size", "PCF: error against filter size",
                   text="Visibility RMSE against exact clipping of PCF's light kernel by `filter_size` (in units of "
                        "the penumbra of a blocker halfway down), every other parameter at its default; the best "
                        "per scene in bold. No one size fits every scene: the penumbra a filter must match follows "
                        "the blocker's distance.", tables=[("", table)])


# --- PCSS against PCF -------------------------------------------------------------------------------------

def _variant(r) -> str:
    if r["method"] == "pcss":
        return "pcss"
    return "pcf (cells, own depth)" if r["params"].get("kernel") == "cells" else "pcf (light kernel)"


def pcss_against_pcf(df: pd.DataFrame, view: StoreView) -> Section | None:
    d = at_main_size(scored(df))
    d = d[d["method"].isin(["pcf", "pcss"])]
    if d.empty or "pcss" not in set(d["method"]) or "pcf" not in set(d["method"]):
        return None
    d = d.assign(variant=[_variant(r) for _, r in d.iterrows()])
    flip = "flip_radiance_truth" in d and d["flip_radiance_truth"].notna().any()
    rad = "rmse_radiance_truth" in d and d["rmse_radiance_truth"].notna().any()
    table = Table(["scene", "size", "variant", "settings", "best setting (by vis RMSE)", "vis RMSE vs exact"]
                  + (["radiance RMSE vs truth"] if rad else []) + (["FLIP vs truth"] if flip else [])
                  + ["render (s)", "visibility (s)"])
    for (scene, size, variant), g in d.groupby(["scene", "size", "variant"]):
        b = g.loc[g[ERROR_VIS].idxmin()]
        table.rows.append([scene, size, variant, len(g), setting(given(b), leave_out=("kernel", "receiver_plane")),
                           b[ERROR_VIS]] + ([_number(b["rmse_radiance_truth"])] if rad else [])
                          + ([_number(b["flip_radiance_truth"])] if flip else [])
                          + [b["render_seconds"], _number(visibility_seconds(b["stages"]))])
    return Section("pcss-against-pcf", "PCSS against PCF",
                   text="Per scene, each variant's best setting by visibility RMSE against exact clipping: PCSS, "
                        "PCF with Reeves et al.'s cell kernel on its own depth, and PCF's light kernel; with the "
                        "radiance error and FLIP against the truth where the store has them.",
                   tables=[("", table)])


# --- FLIP against RMSE ------------------------------------------------------------------------------------

def _label(r) -> str:
    return r["method"] + (f"({setting(given(r))})" if given(r) else "")


def flip_against_rmse(df: pd.DataFrame, view: StoreView) -> Section | None:
    d = scored(df)
    against = next((a for a in ("truth", "exact") if f"flip_radiance_{a}" in d and f"rmse_radiance_{a}" in d
                    and (d[f"flip_radiance_{a}"].notna() & d[f"rmse_radiance_{a}"].notna()).any()), None)
    if against is None:
        return None
    flip, rmse = f"flip_radiance_{against}", f"rmse_radiance_{against}"
    d = at_main_size(d[d[flip].notna() & d[rmse].notna()])
    table = Table(["scene", "size", "cells", "Spearman(FLIP, RMSE)", "best by RMSE", "best by FLIP",
                   "largest rank moves (RMSE rank → FLIP rank)"])
    for (scene, size), g in d.groupby(["scene", "size"]):
        rr = g[rmse].rank(method="average")
        fr = g[flip].rank(method="average")
        rho = float(np.corrcoef(rr, fr)[0, 1]) if len(g) > 1 and rr.nunique() > 1 and fr.nunique() > 1 else None
        moves = (fr - rr).abs().sort_values(ascending=False, kind="stable").index[:2]
        table.rows.append([scene, size, len(g), rho, _label(g.loc[g[rmse].idxmin()]), _label(g.loc[g[flip].idxmin()]),
                           "; ".join(f"{_label(g.loc[i])} {rr[i]:g}→{fr[i]:g}" for i in moves)])
    return Section("flip-against-rmse", "Does FLIP rank the cells as RMSE does?",
                   text=f"Per scene, the Spearman rank correlation (ties averaged) of FLIP and RMSE of the radiance "
                        f"against the {against} over every scored cell, the best cell by each, and the two cells "
                        "whose rank moves most between them. A low correlation says the perceptual metric and "
                        "the pixel error disagree on which method is better there.", tables=[("", table)])


EXTRA_SECTIONS = [best_settings, pcss_against_pcf, pcf_filter_sizes, fig09_cores, psm_tables, flip_against_rmse,
                  cluster_projection]
