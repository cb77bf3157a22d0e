"""Per-stage work rates (rays/s, pair tests/s, texels written and read /s,
shading evaluations/s) of methods on one scene, the path tracer's beside
them, in one process; and each method's render time as a multiple of
``path_traced(spp=64)``'s (issue 22's targets: every unit rate >= 0.5x the
path tracer's rays/s, every map method's render <= 0.25x).

Each method is built once (cold: drjit traces its kernels and compiles
them, or loads them from its kernel cache, see README "Kernels"; the
compilation is reported apart, ``methods.jit``), then its render is
sampled as the benchmark matrices sample it (``bench.timing``: a warm-up
calibrates the runs per sample, ``--repeats`` samples of at least
``--min-seconds``). A stage's rate is its work count (``methods.work``)
over its warm median. The path tracer's rays/s is that of the last
``path_traced`` given (by default spp=256: its steady rate). A benchmark,
not a test: these machines are shared and noisy.

    penumbra study rates [--scene fig18b] [--size 256] [--method exact --method path_traced:spp=64 ...]
        [--repeats 5] [--min-seconds 0.2]
"""

from __future__ import annotations

import pandas as pd

from methods.limits import image_side

from . import StudyOutput, parse_method, scene_path, study

DEFAULT_METHODS = ("exact", "light_buffer:sectors=36", "pcf:resolution=256", "pcss:resolution=256",
                   "point_shadow_maps:points=16,resolution=256", "view_interpolation:views=16,resolution=256",
                   "polygonal_shadow_map:resolution=300", "point_sampling:points=64", "path_traced:spp=64",
                   "path_traced:spp=256")
REFERENCE = ("path_traced", {"spp": "64"})  # the render every render time is a multiple of


def _arguments(p):
    p.add_argument("--scene", default="fig18b", help="scene name in scenes/ or a scene file (default fig18b)")
    p.add_argument("--size", type=image_side, default=256, help="square image size (default 256)")
    p.add_argument("--method", action="append", help="NAME[:key=value,...] (repeatable; default: "
                                                     + ", ".join(DEFAULT_METHODS) + ")")
    p.add_argument("--repeats", type=int, default=5, help="timed samples of each render (default 5)")
    p.add_argument("--min-seconds", type=float, default=None, help="shortest sample (default: bench.timing's)")


@study("rates", "work per second of each stage beside the path tracer's rays/s, and render times as its multiple",
       arguments=_arguments, tiny=("--scene", "fig15", "--size", "16", "--method", "point_sampling:points=4",
                                   "--method", "path_traced:spp=64", "--repeats", "2", "--min-seconds", "0.001"))
def rates(args) -> StudyOutput:
    from methods.run import build_method, prepare, render_method
    from methods.scene_file import load_scene
    from methods.work import COUNTS

    from .. import timing as harness

    specs = [parse_method(spec) for spec in args.method or DEFAULT_METHODS]
    scene = load_scene(scene_path(args.scene, "--scene")).with_resolution(args.size, args.size)
    prepared = prepare(scene)
    min_seconds = harness.min_sample_seconds(args.min_seconds)
    stage_rows, renders, pt_rate = [], [], None
    for name, params in specs:
        setting = ",".join(f"{k}={v}" for k, v in params.items())
        with harness.jit_tracking():
            method, render_params, build_records, reason = build_method(name, prepared, params)
        if method is None:
            stage_rows.append({"method": name, "params": setting, "stage": f"not applicable: {reason}"})
            continue
        sampled = harness.sampled(lambda: render_method(method, prepared, dict(render_params)), args.repeats,
                                  min_seconds)
        rows = [{"name": r.name, "kind": "build", "cold": r.seconds, "cold_jit": r.jit, "warm_median": None,
                 "warm_ci": None, "rates": harness.stage_rates(r.work.as_dict(), r.seconds, None)}
                for r in build_records]
        rows += [dict(st, kind="render") for st in harness.stage_summaries(sampled)]
        render_seconds, render_rays = 0.0, 0.0
        for st in rows:
            ci = st.get("warm_ci")
            rates_ = st.get("rates") or {}
            stage_rows.append({"method": name, "params": setting, "stage": st["name"], "kind": st["kind"],
                               "cold s": st["cold"], "JIT s": (st.get("cold_jit") or {}).get("jit_seconds", 0.0),
                               "warm s median": st["warm_median"], "warm s CI low": ci[0] if ci else None,
                               "warm s CI high": ci[1] if ci else None,
                               **{f"{c} (M/s)": rates_[c]["per_s"] / 1e6 if c in rates_ else None for c in COUNTS}})
            if st["kind"] == "render":
                render_seconds += st["warm_median"]
                render_rays += (rates_.get("rays") or {}).get("per_s", 0.0) * st["warm_median"]
        unit_rates = {c: r["per_s"] for st in rows if st["kind"] == "render"
                      for c, r in (st.get("rates") or {}).items()}
        renders.append((name, params, setting, render_seconds, unit_rates))
        if name == "path_traced" and render_seconds > 0:
            pt_rate = render_rays / render_seconds
    ref = next((r for r in renders if (r[0], r[1]) == REFERENCE), None)
    summary = []
    for name, params, setting, seconds, unit_rates in renders:
        low = min(unit_rates.items(), key=lambda kv: kv[1]) if unit_rates else None
        summary.append({"method": name, "params": setting, "render s (warm)": seconds,
                        "x path_traced(spp=64)": seconds / ref[3] if ref and ref[3] > 0 else None,
                        "lowest render unit rate / path tracer's rays/s": low[1] / pt_rate if low and pt_rate else None,
                        "(its count)": low[0] if low and pt_rate else None})
    head = [f"{scene.name} at {args.size}x{args.size}: {prepared.gbuffer.count} shaded points; render samples: "
            f"warm median of {args.repeats}, each >= {min_seconds:g} s"]
    foot = [f"path tracer's rays/s: {pt_rate / 1e6:.2f} M/s" if pt_rate else "no path_traced run: no rays/s to compare"]
    return StudyOutput([("stages", pd.DataFrame(stage_rows)), ("renders", pd.DataFrame(summary))], head=head, foot=foot)
