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

A rate over a whole stage mixes the stage's fixed cost (tracing the
kernels in Python, launching them, the transfers at the boundary) with its
cost per unit of work, and at 256x256 the fixed part can be most of a
stage. ``--marginal SIZE`` renders every method again at SIZE x SIZE, right
after its render at ``--size`` (so that a change of the machine's load
weighs on both of its sizes alike; more points, so more of every render
count) and adds the table ``marginal``:
per render stage and count, the *marginal* rate ``(work at SIZE - work at
--size) / (seconds at SIZE - seconds at --size)`` (the cost of one more
unit), and the fixed seconds it leaves at ``--size`` (``seconds - work /
marginal rate``), beside the path tracer's marginal rays/s got the same
way. The builds' work follows the map resolution, not the image size, so
they are not in it.

    penumbra study rates [--scene fig18b] [--size 256] [--method exact --method path_traced:spp=64 ...]
        [--repeats 5] [--min-seconds 0.2] [--marginal 512]
"""

from __future__ import annotations

import pandas as pd

from methods.limits import image_side

from . import StudyError, StudyOutput, parse_method, scene_path, study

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
    p.add_argument("--marginal", type=image_side, default=None, metavar="SIZE",
                   help="also render at SIZE x SIZE and give each render stage's marginal rate and fixed seconds")


@study("rates", "work per second of each stage beside the path tracer's rays/s, and render times as its multiple",
       arguments=_arguments, tiny=("--scene", "fig15", "--size", "16", "--method", "point_sampling:points=4",
                                   "--method", "path_traced:spp=64", "--repeats", "2", "--min-seconds", "0.001",
                                   "--marginal", "24"))
def rates(args) -> StudyOutput:
    from methods.run import build_method, prepare, render_method
    from methods.scene_file import load_scene
    from methods.work import COUNTS

    from .. import timing as harness

    specs = [parse_method(spec) for spec in args.method or DEFAULT_METHODS]
    base = load_scene(scene_path(args.scene, "--scene"))
    if args.marginal is not None and args.marginal <= args.size:
        raise StudyError(f"--marginal {args.marginal}: must be larger than --size {args.size}")
    scene = base.with_resolution(args.size, args.size)
    prepared = prepare(scene)
    min_seconds = harness.min_sample_seconds(args.min_seconds)

    def measured(prepared, method, render_params):
        """The render's stage summaries (``bench.timing.stage_summaries``) of ``method`` on ``prepared``."""
        return harness.stage_summaries(harness.sampled(
            lambda: render_method(method, prepared, dict(render_params)), args.repeats, min_seconds))

    # the larger size's render of each method is measured right after its render at --size (not all of them a
    # minute later), so that a change of the machine's load weighs on both of a method's sizes alike
    big = prepare(base.with_resolution(args.marginal, args.marginal)) if args.marginal is not None else None
    stage_rows, renders, pt_rate, at_size, at_big = [], [], None, {}, {}
    for name, params in specs:
        setting = ",".join(f"{k}={v}" for k, v in params.items())
        with harness.jit_tracking():
            method, render_params, build_records, reason = build_method(name, prepared, params)
        if method is None:
            stage_rows.append({"method": name, "params": setting, "stage": f"not applicable: {reason}"})
            continue
        render_stages = measured(prepared, method, render_params)
        at_size[(name, setting)] = render_stages
        if big is not None:
            large, large_params, _, _ = build_method(name, big, params)
            if large is not None:
                at_big[(name, setting)] = measured(big, large, large_params)
            del large  # its maps, before the next method's
        rows = [{"name": r.name, "kind": "build", "cold": r.seconds, "cold_jit": r.jit, "warm_median": None,
                 "warm_ci": None, "rates": harness.stage_rates(r.work.as_dict(), r.seconds, None)}
                for r in build_records]
        rows += [dict(st, kind="render") for st in render_stages]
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
    tables = [("stages", pd.DataFrame(stage_rows)), ("renders", pd.DataFrame(summary))]
    if big is not None:
        marginal = _marginal_rows(specs, at_size, at_big)
        tables.append(("marginal", pd.DataFrame(marginal)))
        head.append(f"marginal rates: {args.size}x{args.size} ({prepared.gbuffer.count} points) against "
                    f"{args.marginal}x{args.marginal} ({big.gbuffer.count} points)")
    return StudyOutput(tables, head=head, foot=foot)


def _marginal_rows(specs, at_size, at_big) -> list[dict]:
    """Per render stage and count of each method measured at both sizes (``at_size``, ``at_big``: its render
    stages' summaries by (method, setting)): the marginal rate and the fixed seconds it leaves at the smaller
    size; the path tracer's marginal rays/s (its last render's) beside."""
    from methods.work import COUNTS

    rows, pt_marginal = [], None
    for name, params in specs:
        setting = ",".join(f"{k}={v}" for k, v in params.items())
        if (name, setting) not in at_size or (name, setting) not in at_big:
            continue
        large = {st["name"]: st for st in at_big[(name, setting)]}
        for st in at_size[(name, setting)]:
            other = large.get(st["name"])
            if other is None:
                continue
            for count in COUNTS:
                w1, w2 = st["work"].get(count), other["work"].get(count)
                if not (isinstance(w1, int) and isinstance(w2, int) and w2 > w1 > 0):
                    continue
                t1, t2 = st["warm_median"], other["warm_median"]
                rate = (w2 - w1) / (t2 - t1) if t2 > t1 else None
                rows.append({"method": name, "params": setting, "stage": st["name"], "count": count,
                             "work": w1, "work at marginal size": w2, "s": t1, "s at marginal size": t2,
                             "marginal (M/s)": rate / 1e6 if rate else None,
                             "fixed s": t1 - w1 / rate if rate else None})
                if name == "path_traced" and count == "rays" and rate:
                    pt_marginal = rate
    for row in rows:
        rate = row["marginal (M/s)"]
        row["marginal / path tracer's marginal rays/s"] = rate * 1e6 / pt_marginal if rate and pt_marginal else None
    return rows
