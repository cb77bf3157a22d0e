"""Reproduces the finding behind the truth's choice of sampler: with
pixel-centre lanes (``set_samples_per_wavefront``), Mitsuba's ``multijitter``
sampler gives truth that disagrees with exact clipping far beyond its own
batch variance, while ``independent`` does not.

    python -m bench.benchmarks.multijitter_bias [--size 64] [--spp 1024]

Prints, per sampler, the share of pixels (with a nonzero batch variance)
whose |t| against exact clipping exceeds 4 (about 0.1% is expected for 31
degrees of freedom), and, among penumbra pixels whose own relative standard
error is below 1e-3, the largest |relative difference| to exact clipping
(an estimator that sure of itself should be within about 0.4% there)."""

from __future__ import annotations

import argparse

import numpy as np

from methods.limits import image_side
from methods.run import prepare, run_method
from methods.scene_file import load_scene
from reference.truth import render_truth
from infra.paths import REPO_ROOT


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default=str(REPO_ROOT / "scenes" / "fig15.toml"))
    ap.add_argument("--size", type=image_side, default=64)
    ap.add_argument("--spp", type=int, default=2048, help="32 batches; multijitter needs a cube per batch (2048 = 32 x 4^3)")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene).with_resolution(args.size, args.size)
    exact = run_method("exact", prepare(scene)).images
    print("| sampler | pixels with |t| > 4 | confident penumbra pixels | their largest |rel. difference| |")
    print("|---|---|---|---|")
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
        print(f"| {sampler} | {np.mean(t > 4):.2%} | {int(sure.sum())} | {worst:.2%} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
