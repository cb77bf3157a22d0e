"""The finding behind the truth's choice of sampler: with pixel-centre
lanes (``set_samples_per_wavefront``), Mitsuba's ``multijitter`` sampler
gives truth that disagrees with exact clipping far beyond its own batch
variance, while ``independent`` does not. Per sampler: the share of pixels
(with a nonzero batch variance) whose |t| against exact clipping exceeds 4
(about 0.1% is expected for 31 degrees of freedom), and, among penumbra
pixels whose own relative standard error is below 1e-3, the largest
relative difference to exact clipping (an estimator that sure of itself
should be within about 0.4% there).

    penumbra study multijitter-bias [--scene fig15] [--size 64] [--spp 2048]

``--spp``: 32 batches, and multijitter needs a cube per batch (2048 = 32 x 4^3;
256 = 32 x 2^3)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from methods.limits import image_side

from . import StudyError, StudyOutput, scene_path, study


def _arguments(p):
    p.add_argument("--scene", default="fig15", help="scene name in scenes/ or a scene file (default fig15)")
    p.add_argument("--size", type=image_side, default=64, help="square image size (default 64)")
    p.add_argument("--spp", type=int, default=2048, help="32 x a cube: 256, 864, 2048, ... (default 2048)")


def _cube_batches(spp: int) -> bool:
    if spp <= 0 or spp % 32:
        return False
    k = round((spp // 32) ** (1 / 3))
    return any((k + d) ** 3 == spp // 32 for d in (-1, 0, 1))


@study("multijitter-bias", "why multijitter is refused as truth: its |t| against exact clipping beside independent's",
       arguments=_arguments, tiny=("--size", "16", "--spp", "256"))
def multijitter_bias(args) -> StudyOutput:
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene
    from reference.truth import render_truth

    if not _cube_batches(args.spp):
        raise StudyError(f"--spp {args.spp}: must be 32 batches of a cube each (256, 864, 2048, ...)")
    scene = load_scene(scene_path(args.scene, "--scene")).with_resolution(args.size, args.size)
    exact = run_method("exact", prepare(scene)).images
    rows = []
    for sampler in ("independent", "multijitter"):
        truth = render_truth(scene, args.spp, sampler=sampler, estimator="independent", unvalidated_sampler=True)
        valid = truth.valid & exact["valid"]
        m = truth.mean["radiance"][..., 0][valid].astype(np.float64)
        e = exact["radiance"][..., 0][valid].astype(np.float64)
        v = truth.var["radiance"][..., 0][valid].astype(np.float64)
        noisy = v > 0
        t = np.abs(m - e)[noisy] / np.sqrt(v[noisy])
        pen = (exact["visibility"][valid] > 0.05) & (exact["visibility"][valid] < 0.95)
        sure = pen & (np.sqrt(v) < 1e-3 * np.abs(e))
        worst = float(np.max(np.abs(m[sure] - e[sure]) / e[sure])) if sure.any() else float("nan")
        rows.append({"sampler": sampler, "pixels": int(noisy.sum()), "|t|>4 (%)": 100 * float(np.mean(t > 4)),
                     "confident penumbra pixels": int(sure.sum()), "their largest |rel. difference| (%)": 100 * worst})
    return StudyOutput([("multijitter_bias", pd.DataFrame(rows))],
                       head=[f"{scene.name} at {args.size}x{args.size}, {args.spp} spp in 32 batches, red channel"])
