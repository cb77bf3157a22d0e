"""View interpolation's quadrature against point sampling where nothing
shadows: the irradiance error (relative, summed over the pixels exact
clipping sees fully lit) and the visibility RMSE against exact clipping, for
each quadrature this checkout knows (and each way of combining the
positions' tests, ``combine``), and for point sampling with as many
lights; the lit-pixel error also over the pixels the method's own maps call
lit (what is left there is quadrature, not a false shadow next to an edge),
and the radiance RMSE in the penumbra (where the combining differs). For the "before" column of the issue-13 closing note, copy this file
into a checkout of commit f010d38 (before `quadrature` existed, one fixed
rule: equal weights on K + 2 positions that include both ends) and run it
there.

    python -m bench.benchmarks.vi_quadrature [--scenes fig15 fig21 fig18b] [--size 96] [--views 4 16]
"""

from __future__ import annotations

import argparse

import numpy as np

from methods.registry import get_method
from methods.limits import image_side
from methods.run import prepare, run_method
from methods.scene_file import load_scene
from infra.paths import REPO_ROOT


def lit_error(img: dict, exact: dict, lit: np.ndarray) -> float:
    ref = exact["irradiance"][..., 0][lit]
    return float(np.abs(img["irradiance"][..., 0][lit] - ref).sum() / ref.sum())


def penumbra_radiance_rmse(img: dict, exact: dict, valid: np.ndarray) -> float:
    pen = valid & (exact["visibility"] > 0) & (exact["visibility"] < 1)
    return float(np.sqrt(np.mean((img["radiance"] - exact["radiance"])[pen] ** 2))) if pen.any() else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", nargs="+", default=["fig15", "fig21", "fig18b"])
    ap.add_argument("--size", type=image_side, default=96)
    ap.add_argument("--views", type=int, nargs="+", default=[4, 16])
    args = ap.parse_args(argv)
    params = get_method("view_interpolation").param_map()
    quad, comb = params.get("quadrature"), params.get("combine")
    rules = [(q, None) for q in quad.choices] if quad else [(None, None)]  # None: one fixed rule
    if comb:
        rules += [("midpoint", c) for c in comb.choices if c != comb.default]
    print("| scene | K | rule | lit irradiance error | the same where its maps say lit | penumbra radiance RMSE "
          "vs exact | visibility RMSE |\n|---|---|---|---|---|---|---|")
    for name in args.scenes:
        prepared = prepare(load_scene(REPO_ROOT / "scenes" / f"{name}.toml").with_resolution(args.size, args.size))
        exact = run_method("exact", prepared).images
        valid = exact["valid"]
        lit = valid & (exact["visibility"] >= 1.0)
        for k in args.views:
            for rule, combine in rules:
                img = run_method("view_interpolation", prepared,
                                 {"views": k, **({"quadrature": rule} if rule else {}),
                                  **({"combine": combine} if combine else {})}).images
                vis = float(np.sqrt(np.mean((img["visibility"] - exact["visibility"])[valid] ** 2)))
                agree = lit & (img["visibility"] >= exact["visibility"])
                label = f"view_interpolation {rule or 'fixed'}" + (f", combine={combine}" if combine else "")
                print(f"| {name} | {k} | {label} | {lit_error(img, exact, lit):.4%} | "
                      f"{lit_error(img, exact, agree):.4%} | {penumbra_radiance_rmse(img, exact, valid):.5f} | "
                      f"{vis:.4f} |")
            ps = run_method("point_sampling", prepared, {"points": k + 2}).images
            print(f"| {name} | {k} | point_sampling, {k + 2} lights | {lit_error(ps, exact, lit):.4%} | "
                  f"{lit_error(ps, exact, lit):.4%} | {penumbra_radiance_rmse(ps, exact, valid):.5f} | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
