"""Stand-alone benchmark: per-stage work rates (rays/s, shading
evaluations/s, ...) of methods on one scene, the path tracer's beside them,
in one process, as Markdown.

Each method runs once cold (the first run in this process: drjit traces its
kernels and compiles them, or loads them from its kernel cache, see README
"Kernels") and ``--repeats`` times warm; a stage's rate is its work count
(``methods.work``) over its warm median time. A benchmark, not a test: these
machines are shared and noisy.

    python -m bench.benchmarks.rates [scenes/fig18b.toml] [--size 256] \\
        [--method point_sampling:points=64 --method path_traced:spp=64 ...] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from methods.run import prepare, run_method
from methods.scene_file import load_scene

from methods.paths import REPO_ROOT as REPO
from .methods_table import parse_method

DEFAULT_METHODS = ("point_sampling:points=64", "path_traced:spp=64", "path_traced:spp=256")


def _rate(count: int | None, seconds: float) -> str:
    if not count or seconds <= 0:
        return ""
    return f"{count / seconds / 1e6:.2f} M/s"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", nargs="?", default=str(REPO / "scenes" / "fig18b.toml"))
    ap.add_argument("--size", type=int, default=256, help="square image size")
    ap.add_argument("--method", action="append", help="NAME[:k=v,k=v] (default: " + ", ".join(DEFAULT_METHODS) + ")")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    scene = load_scene(args.scene).with_resolution(args.size, args.size)
    prepared = prepare(scene)
    print(f"{scene.name} at {args.size}x{args.size}: {prepared.gbuffer.count} shaded points; "
          f"warm median of {args.repeats}\n")
    print("| method | params | stage | cold s | warm s median (min-max) | rays | rays/s "
          "| shading evaluations | shading evaluations/s |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for spec in args.method or DEFAULT_METHODS:
        name, params = parse_method(spec)
        t0 = time.perf_counter()
        cold = run_method(name, prepared, params)
        cold_total = time.perf_counter() - t0
        if cold.images is None:
            print(f"| {name} | {params} | not applicable: {cold.reason} |||||||")
            continue
        warm = [run_method(name, prepared, params).stages for _ in range(args.repeats)]
        for i, st in enumerate(cold.stages):
            times = np.array([w[i].seconds for w in warm])
            med = float(np.median(times))
            work = st.work.as_dict()
            rays, evals = work["rays"], work["shading_evaluations"]
            print(f"| {name} | {params} | {st.name} | {st.seconds:.3f} | {med:.3f} ({times.min():.3f}-{times.max():.3f}) "
                  f"| {'' if rays is None else f'{rays:,}'} | {_rate(rays, med)} "
                  f"| {'' if evals is None else f'{evals:,}'} | {_rate(evals, med)} |")
        print(f"| {name} | {params} | (whole cold run, build included) | {cold_total:.3f} | | | | | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
