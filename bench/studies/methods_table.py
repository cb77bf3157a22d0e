"""Time and error of methods on scenes: each result checked against exact
clipping (visibility MAE and RMSE, radiance relative MAE) from its cold
run, then the median (min, max) of ``--repeats`` warm runs per stage, the
cold run's seconds apart. A benchmark, not a test: these machines are
shared and noisy.

    penumbra study methods-table [--scenes fig18a ...] --method exact \\
        --method light_buffer:sectors=36 --method point_sampling:points=16 [--resolution 128 256] [--repeats 5]
"""

from __future__ import annotations

import resource

import numpy as np
import pandas as pd

from methods.limits import image_side

from . import StudyOutput, parse_method, scene_path, study


def _arguments(p):
    p.add_argument("--scenes", nargs="+", default=["fig18a"], help="scene names in scenes/ or scene files")
    p.add_argument("--method", action="append", required=True, help="NAME[:key=value,...] (repeatable)")
    p.add_argument("--resolution", type=image_side, nargs="*", default=None,
                   help="square image sizes to sweep (default: each scene file's own)")
    p.add_argument("--repeats", type=int, default=5, help="warm runs after the cold one (default 5)")


@study("methods-table", "time per stage and error against exact clipping of given methods",
       arguments=_arguments, tiny=("--scenes", "fig15", "--method", "exact", "--method", "light_buffer",
                                   "--method", "point_sampling:points=4", "--resolution", "16", "--repeats", "1"))
def methods_table(args) -> StudyOutput:
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene

    specs = [parse_method(spec) for spec in args.method]
    rows = []
    for path in args.scenes:
        base = load_scene(scene_path(path))
        for res in args.resolution or [None]:
            scene = base if res is None else base.with_resolution(res, res)
            prepared = prepare(scene)
            exact = run_method("exact", prepared).images
            valid = exact["valid"]
            for name, params in specs:
                where = {"scene": scene.name, "image": f"{scene.camera.width}x{scene.camera.height}",
                         "triangles": scene.triangle_count, "method": name,
                         "params": ",".join(f"{k}={v}" for k, v in params.items())}
                cold = run_method(name, prepared, params)
                if cold.images is None:
                    rows.append({**where, "stage": f"not applicable: {cold.reason}"})
                    continue
                vis_diff = (cold.images["visibility"].astype(np.float64) - exact["visibility"])[valid]
                rad = exact["radiance"][valid].astype(np.float64)
                errors = {"vis MAE vs exact": float(np.abs(vis_diff).mean()),
                          "vis RMSE vs exact": float(np.sqrt(np.mean(vis_diff ** 2))),
                          "radiance rel. MAE vs exact": float(np.abs(cold.images["radiance"][valid] - rad).mean()
                                                              / max(rad.mean(), 1e-300))}
                warm = [run_method(name, prepared, params).stages for _ in range(args.repeats)]
                for i, st in enumerate(cold.stages):
                    times = np.array([w[i].seconds for w in warm]) if warm else np.array([np.nan])
                    rows.append({**where, "stage": st.name, "cold s": st.seconds,
                                 "warm s median": float(np.median(times)), "warm s min": float(times.min()),
                                 "warm s max": float(times.max()), "bytes": int(st.bytes), **errors})
    table = pd.DataFrame(rows)
    if "bytes" in table:
        table["bytes"] = table["bytes"].astype("Int64")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return StudyOutput([("methods_table", table)], foot=[f"peak resident memory of the process: {peak / 2**20:.0f} MiB"])
