"""The report's Fig. 9 point, from a store's fig09 cells: the mean
visibility under the cores of the two shadows (the high blocker's, whose
penumbra is 2.0 wide, and the low one's, 0.35 wide; both project from the
light's centre to the same 1.2 x 1.2 square), per method and setting,
beside exact clipping's. A method that follows the blocker's distance
reproduces exact's two numbers; PCF gives both cores one value.

    python -m bench.benchmarks.fig09_cores out/paper [--size 256x256]

No method is run: the visibility comes from the stored arrays; the pixels'
world positions from the scene's G-buffer (primary rays only).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from infra.paths import REPO_ROOT
from methods.run import prepare
from methods.scene_file import load_scene

from results.store import StoreError, read_store

CORE_HALF = 0.3  # the 0.6 x 0.6 centre of each 1.2 x 1.2 shadow
HIGH_CORE, LOW_CORE = (-1.6, 1.0), (1.6, 1.0)


def core_masks(width: int, height: int):
    prepared = prepare(load_scene(REPO_ROOT / "scenes" / "fig09.toml").with_resolution(width, height))
    gb = prepared.gbuffer
    pos = np.full((height, width, 3), np.nan)
    pos.reshape(-1, 3)[gb.pixel] = gb.position
    floor = np.abs(pos[..., 2]) < 1e-9

    def core(c):
        return floor & (np.abs(pos[..., 0] - c[0]) < CORE_HALF) & (np.abs(pos[..., 1] - c[1]) < CORE_HALF)

    return core(HIGH_CORE), core(LOW_CORE)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("store")
    ap.add_argument("--size", default="256x256")
    args = ap.parse_args(argv)
    try:
        view = read_store(args.store)
    except StoreError as exc:
        raise SystemExit(f"fig09_cores: {exc}") from None
    df = view.table()
    if df.empty:
        raise SystemExit(f"{args.store}: no valid records")
    df = df[(df["scene"] == "fig09") & df["reason"].isna()]
    df = df[[f"{s[0]}x{s[1]}" == args.size for s in df["image_size"]]]
    # a failed cell has no arrays to measure: named, left out
    failed = df["failure"].notna() if "failure" in df else df["scene"].map(lambda _: False)
    for _, r in df[failed].iterrows():
        print(f"fig09_cores: {r['label']}: failed ({r['failure']}); left out", file=sys.stderr)
    df = df[~failed]
    if df.empty:
        raise SystemExit(f"{args.store}: no fig09 cells at {args.size}" + (" that did not fail" if failed.any() else ""))
    width, height = (int(x) for x in args.size.split("x"))
    high, low = core_masks(width, height)
    ref = df["reference_arrays"].iloc[0]
    with np.load(view.out / ref["file"]) as z:
        exact = z["exact_visibility"]
    print(f"| method | setting | high core (penumbra 2.0) | low core (0.35) | difference | vis RMSE vs exact |")
    print("|---|---|---|---|---|---|")
    print(f"| exact | | {exact[high].mean():.3f} | {exact[low].mean():.3f} | "
          f"{exact[high].mean() - exact[low].mean():.3f} | 0 |")
    for _, r in df.sort_values(["method", "label"]).iterrows():
        with np.load(view.out / r["arrays"]["file"]) as z:
            v = z["visibility"]
        print(f"| {r['method']} | {json.dumps(r['given_params'], sort_keys=True)} | {v[high].mean():.3f} | "
              f"{v[low].mean():.3f} | {v[high].mean() - v[low].mean():.3f} | {r['rmse_visibility_exact']:.4f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
