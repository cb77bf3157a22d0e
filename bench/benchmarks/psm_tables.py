"""The polygonal shadow map's tables of the issue-13 closing note, from a
paper store alone (no method is run): Table 1 by pairing and critical-point
mode on fig18a/b, the unmatched and fallback shares per scene, the options
(storage, columns, tolerance, self-test) at map 300, the fallback scene, and
bias against id for every map method.

    python -m bench.benchmarks.psm_tables out/paper
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from results.store import read_store


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("store", help="a store written by `penumbra run paper`")
    args = ap.parse_args(argv)
    view = read_store(args.store)

    df = view.table()
    df["size"] = df["image_size"].map(lambda s: f"{s[0]}x{s[1]}")
    psm = df[(df.method == "polygonal_shadow_map") & df["reason"].isna()].copy()
    for k in ("pairing", "critical_points", "resolution", "storage", "columns", "tolerance", "fallback", "rows", "self_test"):
        psm[k] = psm["params"].map(lambda p: p.get(k))
    def st(stages, name, field="warm_median"):
        for s in stages:
            if s["name"] == name: return s[field]
        return np.nan
    psm["maps_s"] = psm["stages"].map(lambda s: (st(s, "shadow map 0") if not np.isnan(st(s, "shadow map 0")) else 0) + (st(s, "shadow map 1") if not np.isnan(st(s, "shadow map 1")) else 0))
    psm["psm_s"] = psm["stages"].map(lambda s: st(s, "polygonal s.m."))
    psm["vis_s"] = psm["stages"].map(lambda s: st(s, "rendering"))
    psm["shade_s"] = psm["stages"].map(lambda s: st(s, "shading"))
    psm["build_bytes"] = psm["stages"].map(lambda s: sum(x["bytes"] for x in s if x["kind"] == "build"))
    psm["unm"] = psm["info"].map(lambda i: i.get("unmatched_share"))
    psm["fb"] = psm["info"].map(lambda i: i.get("fallback_share"))
    base = psm[(psm.storage == "records") & (psm["columns"] == "continuous") & (psm.tolerance == 2.0) & (psm["rows"] == "nearest") & (psm.fallback == "rays") & (psm.self_test == "bias") & psm.scene.isin(["fig18a", "fig18b"]) & (psm["size"] == "256x256")]
    print("## Table 1\n")
    print("| scene | res | pairing | critical points | maps 0+1 (s) | polygonal s.m. (s) | rendering (s) | shading (s) | build MB | vis RMSE vs exact | unmatched |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for _, r in base.sort_values(["scene", "pairing", "critical_points", "resolution"], ascending=[True, False, True, True]).iterrows():
        print(f"| {r.scene} | {r.resolution} | {r.pairing} | {r.critical_points} | {r.maps_s:.3f} | {r.psm_s:.4f} | {r.vis_s:.3f} | {r.shade_s:.3f} | {r.build_bytes/1e6:.2f} | {r.rmse_visibility_exact:.4f} | {r.unm:.3f} |")
    print("\n## Unmatched and fallback shares (default setting, map 300 unless the scene's group differs)\n")
    d = psm[(psm.pairing == "report") & (psm.critical_points == "sampled") & (psm.storage == "records") & (psm["columns"] == "continuous") & (psm.tolerance == 2.0) & (psm["rows"] == "nearest") & (psm.fallback == "rays") & (psm.self_test == "bias")]
    d = d[d.resolution == 300]
    print("| scene | size | unmatched share | fallback share | vis RMSE (report) | vis RMSE (primitive, same setting) |")
    print("|---|---|---|---|---|---|")
    prim = psm[(psm.pairing == "primitive") & (psm.critical_points == "sampled") & (psm.resolution == 300)]
    for _, r in d.sort_values(["scene", "size"]).drop_duplicates(["scene", "size"]).iterrows():
        p = prim[(prim.scene == r.scene) & (prim["size"] == r["size"])]
        pe = f"{p.rmse_visibility_exact.iloc[0]:.4f}" if len(p) else "-"
        print(f"| {r.scene} | {r['size']} | {r.unm:.3f} | {r.fb:.3f} | {r.rmse_visibility_exact:.4f} | {pe} |")
    print("\n## Options at 300 on fig18a/b\n")
    o = psm[psm.scene.isin(["fig18a", "fig18b"]) & (psm.resolution == 300) & (psm["size"] == "256x256") & (psm.pairing == "report") & (psm.critical_points == "sampled")]
    print("| scene | storage | columns | tolerance | self_test | maps bytes | vis RMSE | unmatched |")
    print("|---|---|---|---|---|---|---|---|")
    for _, r in o.sort_values(["scene", "storage", "columns", "tolerance", "self_test"]).iterrows():
        mb = st(r.stages, "shadow map 0", "bytes") + st(r.stages, "shadow map 1", "bytes")
        print(f"| {r.scene} | {r.storage} | {r['columns']} | {r.tolerance} | {r.self_test} | {mb/1e6:.2f} MB | {r.rmse_visibility_exact:.4f} | {r.unm:.3f} |")
    f = psm[psm.scene == "far_floor"]
    print("\n## far_floor fallback\n")
    for _, r in f.iterrows():
        print(f"| {r.fallback} | {r['rows']} | fb {r.fb:.3f} | vis RMSE {r.rmse_visibility_exact:.4f} | rad RMSE {r.rmse_radiance_exact:.3g} | vis max {r.max_visibility_exact:.3f} |")
    print("\n## self test (all map methods)\n")
    m = df[df.scene.isin(["fig18a", "fig18b", "fig20"]) & (df["size"] == "256x256") & df.method.isin(["pcf", "point_shadow_maps", "view_interpolation", "polygonal_shadow_map"])].copy()
    m["self_test"] = m["params"].map(lambda p: p.get("self_test"))
    # pairs of cells that differ in the self-test alone (a cell two groups list is stored once)
    m["rest"] = m["params"].map(lambda p: json.dumps({k: v for k, v in p.items() if k != "self_test"}, sort_keys=True))
    print("| scene | method | setting | bias | id |\n|---|---|---|---|---|")
    for (sc, me, rest), g in m.groupby(["scene", "method", "rest"]):
        vals = {r.self_test: r.rmse_visibility_exact for _, r in g.iterrows()}
        if {"bias", "id"} <= set(vals):
            print(f"| {sc} | {me} | {rest} | {vals['bias']:.4f} | {vals['id']:.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
