"""Stand-alone benchmark: per-stage work rates (rays/s, pair tests/s,
texels written and read /s, shading evaluations/s) of methods on one
scene, the path tracer's beside them, in one process, as Markdown; and
each method's render time as a multiple of ``path_traced(spp=64)``'s
(issue 22's targets: every unit rate >= 0.5x the path tracer's rays/s,
every map method's render <= 0.25x).

Each method is built once (cold: drjit traces its kernels and compiles
them, or loads them from its kernel cache, see README "Kernels"; the
compilation is reported apart, ``methods.jit``), then its render is
sampled as the benchmark matrices sample it (``bench.timing``: a warm-up
calibrates the runs per sample, ``--repeats`` samples of at least
``--min-seconds``). A stage's rate is its work count (``methods.work``)
over its warm median. The path tracer's rays/s is that of the last
``path_traced`` given (by default spp=256: its steady rate). A benchmark,
not a test: these machines are shared and noisy.

    python -m bench.benchmarks.rates [scenes/fig18b.toml] [--size 256] \\
        [--method exact --method path_traced:spp=64 ...] [--repeats 5] [--min-seconds 0.2]
"""

from __future__ import annotations

import argparse

from infra.paths import REPO_ROOT as REPO
from methods.run import build_method, prepare, render_method
from methods.scene_file import load_scene
from methods.work import COUNTS

from .. import timing as harness
from .methods_table import parse_method

DEFAULT_METHODS = ("exact", "light_buffer:sectors=36", "pcf:resolution=256", "pcss:resolution=256",
                   "point_shadow_maps:points=16,resolution=256", "view_interpolation:views=16,resolution=256",
                   "polygonal_shadow_map:resolution=300", "point_sampling:points=64", "path_traced:spp=64",
                   "path_traced:spp=256")
REFERENCE = ("path_traced", {"spp": "64"})  # the render every render time is a multiple of


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", nargs="?", default=str(REPO / "scenes" / "fig18b.toml"))
    ap.add_argument("--size", type=int, default=256, help="square image size")
    ap.add_argument("--method", action="append", help="NAME[:k=v,k=v] (default: " + ", ".join(DEFAULT_METHODS) + ")")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--min-seconds", type=float, default=None, help="shortest sample (default: bench.timing's)")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene).with_resolution(args.size, args.size)
    prepared = prepare(scene)
    min_seconds = harness.min_sample_seconds(args.min_seconds)
    print(f"{scene.name} at {args.size}x{args.size}: {prepared.gbuffer.count} shaded points; render samples: "
          f"warm median of {args.repeats}, each >= {min_seconds:g} s\n")
    print("| method | params | stage | kind | cold s | JIT s | warm s median [95% CI] | "
          + " | ".join(c.replace("_", " ") + " (M/s)" for c in COUNTS) + " |")
    print("|---|---|---|---|---:|---:|---:|" + "---:|" * len(COUNTS))
    renders, pt_rate = [], None
    for spec in args.method or DEFAULT_METHODS:
        name, params = parse_method(spec)
        with harness.jit_tracking():
            method, render_params, build_records, reason = build_method(name, prepared, params)
        if method is None:
            print(f"| {name} | {params} | not applicable: {reason} |" + " |" * (4 + len(COUNTS)))
            continue
        sampled = harness.sampled(lambda: render_method(method, prepared, dict(render_params)), args.repeats,
                                  min_seconds)
        rows = [{"name": r.name, "kind": "build", "cold": r.seconds, "cold_jit": r.jit, "warm_median": None,
                 "warm_ci": None, "rates": harness.stage_rates(r.work.as_dict(), r.seconds, None)}
                for r in build_records]
        rows += [dict(st, kind="render") for st in harness.stage_summaries(sampled)]
        render_seconds, render_rays = 0.0, 0
        for st in rows:
            ci = st.get("warm_ci")
            warm = "" if st["warm_median"] is None else f"{st['warm_median']:.4f}" + (
                f" [{ci[0]:.4f}, {ci[1]:.4f}]" if ci else "")
            rates = st.get("rates") or {}
            print(f"| {name} | {params} | {st['name']} | {st['kind']} | {st['cold']:.3f} | "
                  f"{(st.get('cold_jit') or {}).get('jit_seconds', 0.0):.3f} | {warm} | "
                  + " | ".join(f"{rates[c]['per_s'] / 1e6:.2f}" if c in rates else "" for c in COUNTS) + " |")
            if st["kind"] == "render":
                render_seconds += st["warm_median"]
                render_rays += (rates.get("rays") or {}).get("per_s", 0.0) * st["warm_median"]
        unit_rates = {c: r["per_s"] for st in rows if st["kind"] == "render" for c, r in (st.get("rates") or {}).items()}
        renders.append((name, params, render_seconds, unit_rates))
        if name == "path_traced" and render_seconds > 0:
            pt_rate = render_rays / render_seconds
    ref = next((r for r in renders if (r[0], r[1]) == REFERENCE), None)
    print(f"\n| method | params | render s (warm) | x {REFERENCE[0]}(spp={REFERENCE[1]['spp']}) "
          f"| lowest render unit rate / path tracer's rays/s ({'' if pt_rate is None else f'{pt_rate / 1e6:.2f} M/s'}) |")
    print("|---|---|---:|---:|---:|")
    for name, params, seconds, unit_rates in renders:
        times = f"{seconds / ref[2]:.3f}" if ref and ref[2] > 0 else ""
        low = min(unit_rates.items(), key=lambda kv: kv[1]) if unit_rates else None
        ratio = f"{low[1] / pt_rate:.3f} ({low[0].replace('_', ' ')})" if low and pt_rate else ""
        print(f"| {name} | {params} | {seconds:.4f} | {times} | {ratio} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
