"""The truth estimators side by side, against exact clipping: radiance RMSE,
the RMSE the estimator claims (sqrt of the mean variance of its pixel
means), the share of pixels beyond |t| = 4 (radiance and visibility, with
the per-pixel resolution floor where the estimator has one) and seconds.

    python -m bench.benchmarks.truth_estimators [--scenes fig15 fig18b fig19d] [--sizes 64 128] [--spp 2048]

Prints a Markdown table. An honest estimator's RMSE matches its claim and
leaves about 0.1% of pixels beyond |t| = 4."""

from __future__ import annotations

import argparse

import numpy as np

from methods.limits import image_side
from methods.run import prepare, run_method
from methods.scene_file import load_scene
from reference.stats import pixel_test
from reference.truth import render_truth
from infra.paths import REPO_ROOT


ESTIMATORS = (
    ("independent / independent sampler", {"estimator": "independent"}),
    ("independent / stratified sampler", {"estimator": "independent", "sampler": "stratified"}),
    ("stratified, no lobe", {"lobe_sampling": False}),
    ("stratified (default)", {}),
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", nargs="+", default=["fig15", "fig18b", "fig19d"])
    ap.add_argument("--sizes", nargs="+", type=image_side, default=[64, 128])
    ap.add_argument("--spp", type=int, default=2048)
    args = ap.parse_args(argv)
    print("| scene | size | estimator | RMSE | claimed | |t|>4 radiance | |t|>4 visibility | s |")
    print("|---|---|---|---|---|---|---|---|")
    for size in args.sizes:
        for name in args.scenes:
            scene = load_scene(REPO_ROOT / "scenes" / f"{name}.toml").with_resolution(size, size)
            exact = run_method("exact", prepare(scene)).images
            for label, kw in ESTIMATORS:
                truth = render_truth(scene, args.spp, 0, **kw)
                mask = truth.valid & exact["valid"]
                d = (truth.mean["radiance"][mask].astype(float) - exact["radiance"][mask]).ravel()
                claimed = float(np.sqrt(np.mean(truth.var["radiance"][mask].astype(float))))
                beyond = [pixel_test(truth.mean[q], truth.var[q], exact[q], mask, truth.dof, args.spp,
                                     resolution=truth.resolution[q])["beyond_4"] for q in ("radiance", "visibility")]
                print(f"| {name} | {size}² | {label} | {np.sqrt(np.mean(d ** 2)):.2e} | {claimed:.2e} | "
                      f"{beyond[0]:.2%} | {beyond[1]:.2%} | {truth.seconds:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
