"""PCSS against PCF and exact clipping: visibility RMSE against exact
clipping (all valid pixels, and the penumbra pixels, where exact clipping's
visibility is strictly between 0 and 1) and the warm stage times (median of
``--repeats`` runs after one cold run), for PCSS at its defaults and PCF
with 9 and 33 cells (``kernel = cells``, Reeves et al.'s) and at its own
defaults (the light kernel). With ``--png`` also a visibility strip per
scene (each run; below, each minus exact).

    python -m bench.benchmarks.pcss_against_pcf [--scenes fig15 fig19c fig21] [--size 256] [--png DIR]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from methods.limits import image_side
from methods.run import build_method, prepare, render_method, result_from
from methods.scene_file import load_scene

from infra.paths import REPO_ROOT as REPO

# PCF with Reeves et al.'s cell kernel at 9 and 33 cells, and at its own default (the light kernel)
RUNS = (("exact", {}), ("pcss", {}), ("pcf", {"kernel": "cells", "filter": 9}),
        ("pcf", {"kernel": "cells", "filter": 33}), ("pcf", {}))


def timed(name: str, prepared, params: dict, repeats: int):
    """One cold run, then ``repeats`` warm ones: the result of the last and
    the median seconds per stage."""
    seconds: dict[str, list[float]] = {}
    result = None
    for k in range(repeats + 1):
        t0 = time.perf_counter()
        method, render_params, records, _ = build_method(name, prepared, params)
        shading, render_records = render_method(method, prepared, render_params)
        total = time.perf_counter() - t0
        result = result_from(name, method, prepared, shading, records + render_records)
        if k:  # the first run is cold (JIT compilation): left out
            for s in result.stages:
                seconds.setdefault(s.name, []).append(s.seconds)
            seconds.setdefault("total", []).append(total)
    return result, {k: float(np.median(v)) for k, v in seconds.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", nargs="+", default=["fig15", "fig19c", "fig21"])
    ap.add_argument("--size", type=image_side, default=256)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--png", type=Path, help="folder for the visibility strips")
    args = ap.parse_args(argv)
    print("| scene | method | visibility RMSE | penumbra RMSE | shadow map s | rendering s | shading s | "
          "work |\n|---|---|---|---|---|---|---|---|")
    for scene_name in args.scenes:
        prepared = prepare(load_scene(REPO / "scenes" / f"{scene_name}.toml").with_resolution(args.size, args.size))
        images = []
        exact = None
        for name, params in RUNS:
            result, seconds = timed(name, prepared, params, args.repeats)
            img = result.images
            exact = img if exact is None else exact
            valid = exact["valid"]
            penumbra = valid & (exact["visibility"] > 0) & (exact["visibility"] < 1)
            err = img["visibility"].astype(np.float64) - exact["visibility"]
            rmse = float(np.sqrt(np.mean(err[valid] ** 2)))
            prmse = float(np.sqrt(np.mean(err[penumbra] ** 2))) if penumbra.any() else 0.0
            work = {k: v for k, v in result.info.items() if k.endswith("taps") or k == "blocker_points"}
            work = work or ({"taps": result.stages[-2].detail["taps"]} if name == "pcf" else {})
            label = name + "".join(f" {k}={v}" for k, v in params.items())
            cell = lambda k: f"{seconds[k]:.3f}" if k in seconds else ""  # noqa: E731
            print(f"| {scene_name} | {label} | {rmse:.4f} | {prmse:.4f} | {cell('shadow map')} | "
                  f"{cell('rendering')} | {cell('shading')} | {work or ''} |")
            images.append((label, img["visibility"]))
        if args.png:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(2, len(images), figsize=(4 * len(images), 8))
            for i, (label, vis) in enumerate(images):
                ax[0, i].imshow(vis, vmin=0, vmax=1, cmap="gray")
                ax[0, i].set_title(f"{scene_name}: {label}", fontsize=9)
                ax[1, i].imshow(vis - images[0][1], vmin=-0.5, vmax=0.5, cmap="RdBu")
                ax[1, i].set_title("minus exact", fontsize=9)
                for a in ax[:, i]:
                    a.set_axis_off()
            fig.tight_layout()
            args.png.mkdir(parents=True, exist_ok=True)
            fig.savefig(args.png / f"pcss_{scene_name}_{args.size}.png", dpi=70)
            plt.close(fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
