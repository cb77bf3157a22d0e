"""View interpolation's quadrature against point sampling where nothing
shadows: the irradiance error (relative, summed over the pixels exact
clipping sees fully lit) and the visibility RMSE against exact clipping, for
each quadrature this checkout knows and for point sampling with as many
lights. For the "before" column of the issue-13 closing note, copy this file
into a checkout of commit f010d38 (before `quadrature` existed, one fixed
rule: equal weights on K + 2 positions that include both ends) and run it
there.

    python -m bench.benchmarks.vi_quadrature [--scenes fig15 fig21 fig18b] [--size 96] [--views 4 16]
"""

from __future__ import annotations

import argparse

import numpy as np

from methods.registry import get_method
from methods.run import prepare, run_method
from methods.scene_file import load_scene
from methods.paths import REPO_ROOT


def lit_error(img: dict, exact: dict, lit: np.ndarray) -> float:
    ref = exact["irradiance"][..., 0][lit]
    return float(np.abs(img["irradiance"][..., 0][lit] - ref).sum() / ref.sum())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", nargs="+", default=["fig15", "fig21", "fig18b"])
    ap.add_argument("--size", type=int, default=96)
    ap.add_argument("--views", type=int, nargs="+", default=[4, 16])
    args = ap.parse_args(argv)
    quad = get_method("view_interpolation").param_map().get("quadrature")
    rules = list(quad.choices) if quad else [None]  # None: this checkout has one fixed rule
    print("| scene | K | rule | lit irradiance error | visibility RMSE |\n|---|---|---|---|---|")
    for name in args.scenes:
        prepared = prepare(load_scene(REPO_ROOT / "scenes" / f"{name}.toml").with_resolution(args.size, args.size))
        exact = run_method("exact", prepared).images
        valid = exact["valid"]
        lit = valid & (exact["visibility"] >= 1.0)
        for k in args.views:
            for rule in rules:
                img = run_method("view_interpolation", prepared,
                                 {"views": k, **({"quadrature": rule} if rule else {})}).images
                vis = float(np.sqrt(np.mean((img["visibility"] - exact["visibility"])[valid] ** 2)))
                print(f"| {name} | {k} | view_interpolation {rule or 'fixed'} | {lit_error(img, exact, lit):.4%} | "
                      f"{vis:.4f} |")
            ps = run_method("point_sampling", prepared, {"points": k + 2}).images
            print(f"| {name} | {k} | point_sampling, {k + 2} lights | {lit_error(ps, exact, lit):.4%} | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
