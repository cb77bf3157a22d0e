"""View interpolation's quadrature against point sampling where nothing
shadows: the irradiance error (relative, summed over the pixels exact
clipping sees fully lit) and the visibility RMSE against exact clipping,
for each of the method's quadratures (and each way of combining the
positions' tests, ``combine``), and for point sampling with K + 2 lights;
the lit-pixel error also over the pixels the method's own maps call lit
(what is left there is quadrature, not a false shadow next to an edge),
and the radiance RMSE in the penumbra (where the combining differs).

    penumbra study vi-quadrature [--scenes fig15 fig21 fig18b] [--size 96] [--views 4 16]
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from methods.limits import image_side

from . import StudyOutput, scene_path, study


def lit_error(img: dict, exact: dict, lit: np.ndarray) -> float:
    ref = exact["irradiance"][..., 0][lit].astype(np.float64)
    return float(np.abs(img["irradiance"][..., 0][lit] - ref).sum() / ref.sum()) if lit.any() else float("nan")


def penumbra_radiance_rmse(img: dict, exact: dict, valid: np.ndarray) -> float:
    pen = valid & (exact["visibility"] > 0) & (exact["visibility"] < 1)
    diff = img["radiance"].astype(np.float64) - exact["radiance"]
    return float(np.sqrt(np.mean(diff[pen] ** 2))) if pen.any() else float("nan")


def _arguments(p):
    p.add_argument("--scenes", nargs="+", default=["fig15", "fig21", "fig18b"], help="scene names or files")
    p.add_argument("--size", type=image_side, default=96, help="square image size (default 96)")
    p.add_argument("--views", type=int, nargs="+", default=[4, 16], help="in-between views K (default 4 16)")


@study("vi-quadrature", "view interpolation's quadratures and combining against point sampling in lit pixels",
       arguments=_arguments, tiny=("--scenes", "fig15", "--size", "16", "--views", "4"))
def vi_quadrature(args) -> StudyOutput:
    from methods.registry import get_method
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene

    params = get_method("view_interpolation").param_map()
    combine = params["combine"]
    rules = [(q, None) for q in params["quadrature"].choices]
    rules += [("midpoint", c) for c in combine.choices if c != combine.default]
    paths = [scene_path(name) for name in args.scenes]
    rows = []
    for path in paths:
        prepared = prepare(load_scene(path).with_resolution(args.size, args.size))
        exact = run_method("exact", prepared).images
        valid = exact["valid"]
        lit = valid & (exact["visibility"] >= 1.0)
        name = prepared.scene.name
        for k in args.views:
            for rule, comb in rules:
                img = run_method("view_interpolation", prepared,
                                 {"views": k, "quadrature": rule, **({"combine": comb} if comb else {})}).images
                agree = lit & (img["visibility"] >= exact["visibility"])
                rows.append({"scene": name, "K": k, "rule": f"view_interpolation {rule}"
                             + (f", combine={comb}" if comb else ""),
                             "lit irradiance error (%)": 100 * lit_error(img, exact, lit),
                             "the same where its maps say lit (%)": 100 * lit_error(img, exact, agree),
                             "penumbra radiance RMSE vs exact": penumbra_radiance_rmse(img, exact, valid),
                             "visibility RMSE": float(np.sqrt(np.mean(
                                 (img["visibility"].astype(np.float64) - exact["visibility"])[valid] ** 2)))})
            ps = run_method("point_sampling", prepared, {"points": k + 2}).images
            rows.append({"scene": name, "K": k, "rule": f"point_sampling, {k + 2} lights",
                         "lit irradiance error (%)": 100 * lit_error(ps, exact, lit),
                         "the same where its maps say lit (%)": None,
                         "penumbra radiance RMSE vs exact": penumbra_radiance_rmse(ps, exact, valid),
                         "visibility RMSE": None})
    return StudyOutput([("vi_quadrature", pd.DataFrame(rows))],
                       head=[f"{args.size}x{args.size}; lit: the pixels exact clipping sees fully lit"])
