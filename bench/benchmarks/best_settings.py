"""Each method's best setting per scene, from one or two stores alone (no
method is run): the setting with the lowest error, its error, its render
time, its visibility time (the ``rendering`` stage where the shared shading
is timed apart) and its work counts where the records carry them. With
``--before`` a second store's best beside each row (the issue-14 closing
note's before/after table).

    python -m bench.benchmarks.best_settings out/paper [--before OLD_STORE | --before-csv OLD.csv]
        [--metric rmse_visibility_exact] [--size 256x256] [--scenes fig15 fig18b ...] [--csv OUT.csv]

A store of an older record format cannot be read by newer code: run this
script from a checkout of the older commit with ``--csv``, then pass that
file as ``--before-csv``.
"""

from __future__ import annotations

import argparse
import json
import math

import pandas as pd

from results.store import StoreError, read_store

WORK_COUNTS = ("rays", "pair_tests", "crossings", "texels", "texel_reads", "shading_evaluations")


def _stage(stages: list, name: str) -> float:
    return next((float(s.get("warm_median", math.nan)) for s in stages if s.get("name") == name), math.nan)


def _visibility_seconds(stages: list) -> float:
    names = {s.get("name") for s in stages}
    return _stage(stages, "rendering") if "shading" in names else math.nan


def best_table(store: str, metric: str, size: str | None) -> pd.DataFrame:
    """Raises ``SystemExit`` with the reason when ``store`` is no store or
    has no scored cell of ``metric`` at ``size``."""
    try:
        df = read_store(store).table()
    except StoreError as exc:
        raise SystemExit(f"best_settings: {exc}") from None
    if df.empty:
        raise SystemExit(f"best_settings: {store}: no valid records")
    df = df[df["reason"].isna()].copy() if "reason" in df else df.copy()
    df["size"] = df["image_size"].map(lambda s: f"{s[0]}x{s[1]}")
    if size:
        df = df[df["size"] == size]
    df = df[df[metric].notna()] if metric in df else df.iloc[0:0]
    rows = []
    for (scene, method), g in df.groupby(["scene", "method"]):
        best = g.loc[g[metric].idxmin()]
        work = best.get("work") if isinstance(best.get("work"), dict) else {}
        rows.append({"scene": scene, "method": method, "settings": len(g),
                     "best": json.dumps(best.get("given_params") or {}, sort_keys=True), metric: float(best[metric]),
                     "render_s": float(best["render_seconds"]),
                     "visibility_s": _visibility_seconds(best["stages"]),
                     **{k: work.get(k) for k in WORK_COUNTS}})
    if not rows:
        sizes = ", ".join(sorted(set(read_store(store).table()["image_size"].map(lambda s: f"{s[0]}x{s[1]}"))))
        raise SystemExit(f"best_settings: {store}: no scored cells with metric {metric!r}"
                         + (f" at size {size}" if size else "") + f" (the store's sizes: {sizes})")
    table = pd.DataFrame(rows)
    for k in WORK_COUNTS:  # integers, null where not counted: a None among them must not make them floats
        if k in table:
            table[k] = table[k].astype("Int64")
    return table


def _fmt(x) -> str:
    if x is None or x is pd.NA or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("store")
    ap.add_argument("--before", help="an older store: its best setting per (scene, method) beside")
    ap.add_argument("--before-csv", help="the same from a CSV this script wrote (--csv) for an older store")
    ap.add_argument("--csv", help="also write the table (this store's rows only) as CSV")
    ap.add_argument("--metric", default="rmse_visibility_exact")
    ap.add_argument("--size", default="256x256")
    ap.add_argument("--scenes", nargs="*")
    args = ap.parse_args(argv)
    after = best_table(args.store, args.metric, args.size)
    if args.scenes:
        after = after[after["scene"].isin(args.scenes)]
    cols = ["scene", "method", "settings", "best", args.metric, "render_s", "visibility_s", *WORK_COUNTS]
    if args.csv:
        after.to_csv(args.csv, index=False)
    if args.before or args.before_csv:
        before = best_table(args.before, args.metric, args.size) if args.before else pd.read_csv(args.before_csv)
        before = before[["scene", "method", "best", args.metric, "render_s"]].rename(
            columns={"best": "before: best", args.metric: f"before: {args.metric}", "render_s": "before: render_s"})
        after = after.merge(before, on=["scene", "method"], how="left")
        cols += ["before: best", f"before: {args.metric}", "before: render_s"]
    present = [c for c in cols if c in after and (c not in WORK_COUNTS or after[c].notna().any())]
    print("| " + " | ".join(present) + " |")
    print("|" + "---|" * len(present))
    for _, r in after.sort_values(["scene", args.metric]).iterrows():
        print("| " + " | ".join(_fmt(r[c]) for c in present) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
