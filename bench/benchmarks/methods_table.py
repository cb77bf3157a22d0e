"""Stand-alone benchmark: time and error of methods on scenes, as Markdown.

Checks each result against exact clipping *before* timing, then reports the
median (min, max) of warm repeats per stage; the first (cold) run is kept
apart. A benchmark, not a test: these machines are shared and noisy.

    python -m bench.benchmarks.methods_table scenes/fig18a.toml \\
        --method exact --method light_buffer:sectors=36 --method point_sampling:points=16 \\
        [--resolution 256] [--repeats 5]
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from methods.limits import image_side
from methods.run import prepare, run_method
from methods.scene_file import load_scene


def parse_method(spec: str) -> tuple[str, dict]:
    name, _, rest = spec.partition(":")
    params = dict(kv.split("=", 1) for kv in rest.split(",") if kv)
    return name, params


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--method", action="append", required=True, help="NAME[:k=v,k=v]")
    ap.add_argument("--resolution", type=image_side, nargs="*", default=None, help="image sizes (square) to sweep")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    print("| scene | image | triangles | method | params | stage | cold s | warm s median (min-max) "
          "| bytes | vis MAE vs exact | vis RMSE vs exact | radiance rel. MAE vs exact |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for path in args.scenes:
        base = load_scene(path)
        for res in args.resolution or [None]:
            scene = base if res is None else base.with_resolution(res, res)
            prepared = prepare(scene)
            exact = run_method("exact", prepared).images
            valid = exact["valid"]
            for spec in args.method:
                name, params = parse_method(spec)
                t0 = time.perf_counter()
                cold = run_method(name, prepared, params)
                if cold.images is None:
                    print(f"| {scene.name} | | | {name} | {params} | not applicable: {cold.reason} |||||")
                    continue
                vis_diff = (cold.images["visibility"] - exact["visibility"])[valid]
                vis_err = float(np.abs(vis_diff).mean())
                vis_rmse = float(np.sqrt(np.mean(vis_diff.astype(np.float64) ** 2)))
                rad = exact["radiance"][valid]
                rad_err = float(np.abs(cold.images["radiance"][valid] - rad).mean() / max(rad.mean(), 1e-300))
                warm = [run_method(name, prepared, params).stages for _ in range(args.repeats)]
                for i, st in enumerate(cold.stages):
                    times = np.array([w[i].seconds for w in warm])
                    print(f"| {scene.name} | {scene.camera.width}x{scene.camera.height} | {scene.triangle_count} "
                          f"| {name} | {params or ''} | {st.name} | {st.seconds:.3f} | {np.median(times):.3f} "
                          f"({times.min():.3f}-{times.max():.3f}) | {st.bytes} | {vis_err:.2e} | {vis_rmse:.2e} | {rad_err:.2e} |")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(f"\npeak resident memory of the process: {peak / 2**20:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
