"""PCSS against PCF and exact clipping: visibility RMSE against exact
clipping (all valid pixels, and the penumbra pixels, where exact
clipping's visibility is strictly between 0 and 1) and the warm stage
times (median of ``--repeats`` runs after one cold run), for PCSS at its
defaults and PCF with 9 and 33 cells (``kernel = cells``, Reeves et al.'s)
and at its own defaults (the light kernel). With ``--png DIR`` also a
visibility strip per scene (each run; below, each minus exact).

    penumbra study pcss-against-pcf [--scenes fig15 fig19c fig21] [--size 256] [--repeats 3] [--png DIR]
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from methods.limits import image_side

from . import StudyError, StudyOutput, scene_path, study

# PCF with Reeves et al.'s cell kernel at 9 and 33 cells, and at its own default (the light kernel)
RUNS = (("exact", {}), ("pcss", {}), ("pcf", {"kernel": "cells", "filter": 9}),
        ("pcf", {"kernel": "cells", "filter": 33}), ("pcf", {}))


def timed(name: str, prepared, params: dict, repeats: int):
    """One cold run, then ``repeats`` warm ones: the result of the last and
    the median seconds per stage (and of the whole run, ``total``)."""
    from methods.run import build_method, render_method, result_from

    seconds: dict[str, list[float]] = {}
    result = None
    for k in range(repeats + 1):
        t0 = time.perf_counter()
        method, render_params, records, _ = build_method(name, prepared, params)
        shading, render_records = render_method(method, prepared, render_params)
        total = time.perf_counter() - t0
        result = result_from(name, method, prepared, shading, records + render_records)
        if k or not repeats:  # the first run is cold (JIT compilation): left out unless it is the only one
            for s in result.stages:
                seconds.setdefault(s.name, []).append(s.seconds)
            seconds.setdefault("total", []).append(total)
    return result, {k: float(np.median(v)) for k, v in seconds.items()}


def _arguments(p):
    p.add_argument("--scenes", nargs="+", default=["fig15", "fig19c", "fig21"], help="scene names or files")
    p.add_argument("--size", type=image_side, default=256, help="square image size (default 256)")
    p.add_argument("--repeats", type=int, default=3, help="warm runs after the cold one (default 3)")
    p.add_argument("--png", type=Path, metavar="DIR", help="folder for the visibility strips")


def _strip(path: Path, scene: str, images: list) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from infra.atomic import write_bytes

    fig, ax = plt.subplots(2, len(images), figsize=(4 * len(images), 8), squeeze=False)
    for i, (label, vis) in enumerate(images):
        ax[0, i].imshow(vis, vmin=0, vmax=1, cmap="gray")
        ax[0, i].set_title(f"{scene}: {label}", fontsize=9)
        ax[1, i].imshow(vis - images[0][1], vmin=-0.5, vmax=0.5, cmap="RdBu")
        ax[1, i].set_title("minus exact", fontsize=9)
        for a in ax[:, i]:
            a.set_axis_off()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=70)
    plt.close(fig)
    write_bytes(path, buf.getvalue())


@study("pcss-against-pcf", "PCSS against PCF (9 and 33 cells, and its light kernel) and exact clipping",
       arguments=_arguments, tiny=("--scenes", "fig15", "--size", "16", "--repeats", "1"))
def pcss_against_pcf(args) -> StudyOutput:
    from methods.run import prepare
    from methods.scene_file import load_scene

    if args.png is not None and args.png.exists() and not args.png.is_dir():
        raise StudyError(f"--png {args.png}: is a file, not a folder")
    paths = [scene_path(name) for name in args.scenes]
    rows, written = [], []
    for path in paths:
        prepared = prepare(load_scene(path).with_resolution(args.size, args.size))
        scene = prepared.scene.name
        images, exact = [], None
        for name, params in RUNS:
            result, seconds = timed(name, prepared, params, args.repeats)
            img = result.images
            exact = img if exact is None else exact
            valid = exact["valid"]
            penumbra = valid & (exact["visibility"] > 0) & (exact["visibility"] < 1)
            err = img["visibility"].astype(np.float64) - exact["visibility"]
            work = {k: v for k, v in result.info.items() if k.endswith("taps") or k == "blocker_points"}
            label = name + "".join(f" {k}={v}" for k, v in params.items())
            rows.append({"scene": scene, "method": label, "visibility RMSE": float(np.sqrt(np.mean(err[valid] ** 2))),
                         "penumbra RMSE": float(np.sqrt(np.mean(err[penumbra] ** 2))) if penumbra.any() else 0.0,
                         **{f"{stage} s": seconds.get(stage) for stage in ("shadow map", "rendering", "shading")},
                         "texel reads": result.work.as_dict().get("texel_reads") if result.work else None,
                         "taps": json.dumps(work) if work else None})
            images.append((label, img["visibility"]))
        if args.png is not None:
            args.png.mkdir(parents=True, exist_ok=True)
            _strip(args.png / f"pcss_{scene}_{args.size}.png", scene, images)
            written.append(str(args.png / f"pcss_{scene}_{args.size}.png"))
    table = pd.DataFrame(rows)
    table["texel reads"] = table["texel reads"].astype("Int64")
    return StudyOutput([("pcss_against_pcf", table)],
                       head=[f"{args.size}x{args.size}; times: warm medians of {args.repeats} after one cold run"],
                       foot=[f"wrote {w}" for w in written])
