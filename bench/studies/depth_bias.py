"""The map methods' depth bias (``methods.shadow_maps.DepthBias``, one
definition for every map method): the rule before (``bias_rule = slope``,
``bias = 1.5`` cells x the larger cell side x (1 + tan incidence), no
constant), the defaults (the per-direction rule: the depth change of the
point's tangent plane across one cell in each map axis, plus
``bias_world`` x the scene's scale), and ``self_test = id`` (with the
defaults), for pcf, pcss, point_shadow_maps, view_interpolation and the
polygonal shadow map at their defaults but the maps' resolution (or with
the parameters ``--methods NAME:key=value`` gives). With ``--cells`` /
``--world``, more per-direction settings beside them.

The error is the mean absolute visibility error over the valid pixels
against exact clipping (the noise-free reference: every difference is the
method's, so a tight tolerance can tell a change; Mitsuba truth would add
its noise and cost far more). A cell is *worse* when a setting's error
exceeds the rule before's by more than ``--tolerance`` (default 0.002).
Columns ``umbra visibility``: the method's mean visibility over the pixels
exact clipping sees fully shadowed; ``target``: the issue's two targets,
fig09's low core (the umbra pixels right of the light's centre, x > 0,
under the low blocker: its visibility should be 0; the column is the
method's mean visibility there) and fig20_box's box faces (the mean error
on the pixels of the object ``box blocker``). Builds are shared by the
settings with the same build parameters (the bias is a render parameter).

Tables: ``depth_bias`` (one row a scene, maps, method and setting),
``worst`` (per scene and maps, the worst error over the methods for each
setting), ``summary`` (per setting: cells worse and better than the rule
before by more than the tolerance, the largest increase and where).

    penumbra study depth-bias [--scenes ...] [--size 64] [--maps 100 200 300 500 1000]
                              [--methods NAME[:k=v,...] ...] [--cells 2 4] [--world 3e-3] [--tolerance 0.002]
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from methods.limits import image_side

from . import StudyError, StudyOutput, parse_method, scene_path, study

METHODS = ("pcf", "pcss", "point_shadow_maps", "view_interpolation", "polygonal_shadow_map")
# each method's map-size parameter
MAP_PARAM = {m: "resolution" for m in METHODS + ("multilayer_view_interpolation",)}
BEFORE = "slope (before)"
# the targets: (scene, label, pixel selection from exact's images and the scene)
LOW_CORE = "fig09 low core"
BOX_FACES = "fig20_box box faces"


def default_scenes() -> list[str]:
    from infra.paths import REPO_ROOT

    return [str(p) for p in sorted((REPO_ROOT / "scenes").glob("*.toml"))] + \
        [str(p) for p in sorted((REPO_ROOT / "scenes" / "stress").glob("*.toml"))]


def _arguments(p):
    p.add_argument("--scenes", nargs="+", default=None,
                   help="scene names or files (default: every scenes/*.toml and scenes/stress/*.toml)")
    p.add_argument("--size", type=image_side, default=64, help="square image size (default 64)")
    p.add_argument("--maps", type=int, nargs="+", default=[100, 200, 300, 500, 1000],
                   help="map resolutions (default 100 200 300 500 1000)")
    p.add_argument("--methods", nargs="+", default=list(METHODS),
                   help=f"map methods, NAME[:key=value,...] (default {' '.join(METHODS)})")
    p.add_argument("--cells", type=float, nargs="+", default=None,
                   help="per-direction factors in cells to measure beside the default (default: the default only)")
    p.add_argument("--world", type=float, nargs="+", default=None,
                   help="per-direction constants (fractions of the scene's scale) beside the default")
    p.add_argument("--tolerance", type=float, default=0.002,
                   help="a setting is worse than the rule before where its mean visibility error exceeds it by "
                        "more than this (default 0.002)")


def settings(cells: list[float] | None, world: list[float] | None) -> list[tuple[str, dict, dict]]:
    """(label, build params, render params) of every setting, the rule before first."""
    from methods.shadow_maps import BIAS, BIAS_RULE, BIAS_WORLD

    default = {"bias_rule": BIAS_RULE.default, "bias": BIAS.default, "bias_world": BIAS_WORLD.default}
    out = [(BEFORE, {}, {"bias_rule": "slope", "bias": 1.5, "bias_world": 0.0}),
           (f"{BIAS_RULE.default} (default)", {}, default),
           ("self_test = id", {"self_test": "id"}, default)]
    for c in cells or [BIAS.default]:
        for w in world or [BIAS_WORLD.default]:
            if (c, w) != (BIAS.default, BIAS_WORLD.default):
                out.append((f"per_direction bias={c:g} bias_world={w:g}", {},
                            {"bias_rule": "per_direction", "bias": c, "bias_world": w}))
    return out


def target_mask(scene, exact: dict) -> tuple[str, np.ndarray] | None:
    """The pixels of the issue's target on this scene, or None."""
    valid = exact["valid"]
    if scene.name == "fig09":
        centre_x = 0.5 * (scene.light.end0[0] + scene.light.end1[0])
        return LOW_CORE, valid & (exact["visibility"] <= 0.0) & (exact["position"][..., 0] > centre_x)
    if scene.name == "fig20_box":
        box = [o for o in scene.objects if o.name == "box blocker"]
        if box:
            return BOX_FACES, valid & np.isin(exact["triangle"], np.arange(box[0].first_triangle, box[0].first_triangle
                                                                           + box[0].triangle_count))
    return None


@study("depth-bias", "the map methods' depth bias: the slope rule before, the per-direction default and "
       "self_test = id, mean visibility error against exact clipping per scene and map resolution",
       arguments=_arguments,
       tiny=("--scenes", "fig09", "--size", "16", "--maps", "100", "--methods", "point_shadow_maps",
             "polygonal_shadow_map"))
def depth_bias(args) -> StudyOutput:
    from methods.registry import get_method
    from methods.run import build_method, prepare, render_method, result_from, run_method
    from methods.scene_file import load_scene

    methods = []
    for spec in args.methods:
        m, fixed = parse_method(spec)
        if m not in MAP_PARAM:
            raise StudyError(f"--methods {spec}: not a map method (one of {sorted(MAP_PARAM)})")
        get_method(m)
        methods.append((spec, m, fixed))
    if any(r < 4 for r in args.maps):
        raise StudyError(f"--maps {args.maps}: every resolution must be >= 4")
    if not args.tolerance >= 0.0:
        raise StudyError(f"--tolerance {args.tolerance}: must be >= 0")
    runs = settings(args.cells, args.world)
    paths = [scene_path(name) for name in (args.scenes or default_scenes())]
    rows = []
    for path in paths:
        prepared = prepare(load_scene(path).with_resolution(args.size, args.size))
        scene = prepared.scene
        exact = run_method("exact", prepared).images
        exact = {**exact, "triangle": prepared.gbuffer.image(prepared.gbuffer.triangle, fill=-1)}
        valid = exact["valid"]
        umbra = valid & (exact["visibility"] <= 0.0)
        target = target_mask(scene, exact)
        for maps in args.maps:
            for spec, m, fixed in methods:
                built = {}
                for label, build, render in runs:
                    params = {**fixed, MAP_PARAM[m]: maps, **build, **render}
                    key = tuple(sorted(build.items()))
                    if key not in built:
                        built[key] = build_method(m, prepared, params)
                    method, _, records, reason = built[key]
                    row = {"scene": scene.name, "maps": maps, "method": spec, "setting": label}
                    if method is None:
                        rows.append({**row, "reason": reason})
                        continue
                    _, render_params = get_method(m).resolve_params(params)
                    shading, render_records = render_method(method, prepared, render_params)
                    vis = result_from(m, method, prepared, shading, records + render_records).images["visibility"]
                    err = np.abs(vis.astype(np.float64) - exact["visibility"])
                    row["mean vis error"] = float(err[valid].mean()) if valid.any() else float("nan")
                    row["umbra visibility"] = float(vis[umbra].mean()) if umbra.any() else float("nan")
                    if target is not None and target[1].any():
                        row["target"] = target[0]
                        sel = target[1]
                        row["target value"] = float(vis[sel].mean() if target[0] == LOW_CORE else err[sel].mean())
                    rows.append(row)
    t = pd.DataFrame(rows)
    for column in ("reason", "target", "target value", "mean vis error", "umbra visibility"):
        if column not in t:
            t[column] = None if column in ("reason", "target") else np.nan
    before = t[t["setting"] == BEFORE].set_index(["scene", "maps", "method"])["mean vis error"]
    t["change vs before"] = [e - before.get((s, r, m), np.nan)
                             for s, r, m, e in zip(t["scene"], t["maps"], t["method"], t["mean vis error"])]
    t = t[["scene", "maps", "method", "setting", "mean vis error", "change vs before", "umbra visibility", "target",
           "target value", "reason"]]
    labels = [label for label, _, _ in runs]
    worst = (t.dropna(subset=["mean vis error"]).groupby(["scene", "maps", "setting"])["mean vis error"].max()
             .unstack("setting").reindex(columns=labels).reset_index())
    worst.columns.name = None
    summary = []
    for label in labels[1:]:
        g = t[(t["setting"] == label) & t["change vs before"].notna()]
        if not len(g):
            continue
        top = g.loc[g["change vs before"].idxmax()]
        summary.append({"setting": label, "cells": len(g),
                        f"worse by > {args.tolerance:g}": int((g["change vs before"] > args.tolerance).sum()),
                        f"better by > {args.tolerance:g}": int((g["change vs before"] < -args.tolerance).sum()),
                        "median change": float(g["change vs before"].median()),
                        "largest increase": float(top["change vs before"]),
                        "where": f"{top['scene']} maps {top['maps']} {top['method']}"})
    head = [f"{args.size}x{args.size}; mean |visibility - exact| over the valid pixels (exact clipping: the "
            f"noise-free reference); worse: > {args.tolerance:g} above the rule before "
            "(bias_rule=slope, bias=1.5, bias_world=0)"]
    return StudyOutput([("depth_bias", t), ("worst", worst), ("summary", pd.DataFrame(summary))], head=head)
