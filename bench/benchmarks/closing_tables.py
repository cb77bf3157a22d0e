"""The issue-14/15 closing note's tables that come from a store (no method
is run), plus one small probe that does run a method:

    python -m bench.benchmarks.closing_tables out/paper pcf-sweep     # PCF error against filter_size per scene
    python -m bench.benchmarks.closing_tables out/paper pcss-vs-pcf   # each variant's best setting per scene
    python -m bench.benchmarks.closing_tables out/paper flip-vs-rmse  # rank agreement of FLIP and RMSE per scene
    python -m bench.benchmarks.closing_tables - psm-bias-fig09        # PSM at map 100 on fig09 (128²) by bias

(``best_settings`` and ``fig09_cores`` give the other tables.)
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import pandas as pd

from results.store import StoreError, read_store

SIZE = "256x256"


def _cells(store: str) -> pd.DataFrame:
    df = read_store(store).table()
    df = df[df["reason"].isna()].copy()
    df["size"] = df["image_size"].map(lambda s: f"{s[0]}x{s[1]}")
    return df[df["size"] == SIZE]


def pcf_sweep(df: pd.DataFrame) -> None:
    """PCF's light kernel at map 256 with every other parameter at its default."""
    d = df[df["method"] == "pcf"]
    d = d[d["params"].map(lambda p: p["kernel"] == "light" and p["resolution"] == 256 and p["self_test"] == "bias"
                          and p["receiver_plane"] and p["samples"] == 0)]
    rows = {}
    for _, r in d.iterrows():
        rows.setdefault(r["scene"], {})[r["params"]["filter_size"]] = r["rmse_visibility_exact"]
    sizes = sorted({k for v in rows.values() for k in v})
    print("| scene | " + " | ".join(f"{s:g}" for s in sizes) + " |\n|---|" + "---|" * len(sizes))
    for scene in sorted(rows):
        v = rows[scene]
        best = min(v, key=v.get)
        print(f"| {scene} | " + " | ".join("–" if k not in v else (f"**{v[k]:.3f}**" if k == best else f"{v[k]:.3f}")
                                           for k in sizes) + " |")


def pcss_vs_pcf(df: pd.DataFrame) -> None:
    d = df[df["method"].isin(["pcf", "pcss"])].copy()
    d["variant"] = [("pcf (cells, own depth)" if r["params"].get("kernel") == "cells" else "pcf (light kernel)")
                    if r["method"] == "pcf" else "pcss" for _, r in d.iterrows()]
    print("| scene | variant | best setting (by vis RMSE) | vis RMSE vs exact | radiance RMSE vs truth | FLIP vs truth "
          "| render (s) | visibility (s) |\n|---|---|---|---|---|---|---|---|")
    for scene, g in d.groupby("scene"):
        for variant, gv in g.groupby("variant"):
            b = gv.loc[gv["rmse_visibility_exact"].idxmin()]
            vis = next((s["warm_median"] for s in b["stages"] if s["name"] == "rendering"), np.nan)
            given = {k: v for k, v in b["given_params"].items() if k not in ("kernel", "receiver_plane")}
            print(f"| {scene} | {variant} | {json.dumps(given)} | {b['rmse_visibility_exact']:.4f} | "
                  f"{b.get('rmse_radiance_truth', np.nan):.4f} | {b.get('flip_radiance_truth', np.nan):.4f} | "
                  f"{b['render_seconds']:.3f} | {vis:.3f} |")


def _label(r) -> str:
    given = {k: v for k, v in r["given_params"].items() if not (k == "resolution" and v == 256)}
    return r["method"] + ("(" + ",".join(f"{k}={v}" for k, v in given.items()) + ")" if given else "")


def flip_vs_rmse(df: pd.DataFrame) -> None:
    """Spearman rank correlation (ties averaged) of FLIP and RMSE against the
    truth over every scored cell of a scene, and the two largest moves."""
    d = df[df["flip_radiance_truth"].notna() & df["rmse_radiance_truth"].notna()]
    print("| scene | cells | Spearman(FLIP, RMSE) | best by RMSE | best by FLIP | largest rank moves "
          "(RMSE rank → FLIP rank) |\n|---|---|---|---|---|---|")
    for scene, g in d.groupby("scene"):
        rr = g["rmse_radiance_truth"].rank(method="average")
        fr = g["flip_radiance_truth"].rank(method="average")
        rho = float(np.corrcoef(rr, fr)[0, 1]) if len(g) > 1 else float("nan")
        moves = (fr - rr).abs().sort_values(ascending=False).index[:2]
        mv = "; ".join(f"{_label(g.loc[i])} {rr[i]:g}→{fr[i]:g}" for i in moves)
        print(f"| {scene} | {len(g)} | {rho:.3f} | {_label(g.loc[g['rmse_radiance_truth'].idxmin()])} | "
              f"{_label(g.loc[g['flip_radiance_truth'].idxmin()])} | {mv} |")


def psm_bias_fig09(_df=None) -> None:
    from infra.paths import REPO_ROOT
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene

    prepared = prepare(load_scene(REPO_ROOT / "scenes" / "fig09.toml").with_resolution(128, 128))
    exact = run_method("exact", prepared).images
    valid = exact["valid"]
    print("| bias (cells) | PSM map 100: vis RMSE vs exact |\n|---|---|")
    for bias in (1.5, 0.5, 0.2):
        v = run_method("polygonal_shadow_map", prepared, {"resolution": 100, "bias": bias}).images["visibility"]
        print(f"| {bias:g} | {np.sqrt(np.mean((v[valid] - exact['visibility'][valid]) ** 2)):.4f} |")


TABLES = {"pcf-sweep": pcf_sweep, "pcss-vs-pcf": pcss_vs_pcf, "flip-vs-rmse": flip_vs_rmse,
          "psm-bias-fig09": psm_bias_fig09}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("store", help="a paper store ('-' for psm-bias-fig09, which reads none)")
    ap.add_argument("table", choices=sorted(TABLES))
    args = ap.parse_args(argv)
    if args.table == "psm-bias-fig09":
        psm_bias_fig09()
        return 0
    try:
        df = _cells(args.store)
    except StoreError as exc:
        raise SystemExit(f"penumbra: error: {exc}") from None
    if df.empty:
        raise SystemExit(f"{args.store}: no scored cells at {SIZE}")
    TABLES[args.table](df)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
