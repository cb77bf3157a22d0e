"""The truth estimators side by side, against exact clipping: radiance
RMSE, the RMSE the estimator claims (the square root of the mean variance
of its pixel means), the share of pixels beyond |t| = 4 (radiance and
visibility, with the per-pixel resolution floor where the estimator has
one) and seconds. An honest estimator's RMSE matches its claim and leaves
about 0.1% of pixels beyond |t| = 4.

    penumbra study truth-estimators [--scenes fig15 fig18b fig19d] [--sizes 64 128] [--spp 2048]

``--spp`` must be 32 times a power of 4 (32, 128, 512, 2048, ...): the
independent estimator's 32 replicates, each of a square power of two of
samples for the stratified sampler (the stratified estimator's 16
replicates divide it)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from methods.limits import image_side

from . import StudyError, StudyOutput, scene_path, study

ESTIMATORS = (
    ("independent / independent sampler", {"estimator": "independent"}),
    ("independent / stratified sampler", {"estimator": "independent", "sampler": "stratified"}),
    ("stratified, no lobe", {"lobe_sampling": False}),
    ("stratified (default)", {}),
)


def _arguments(p):
    p.add_argument("--scenes", nargs="+", default=["fig15", "fig18b", "fig19d"],
                   help="scene names in scenes/ or scene files")
    p.add_argument("--sizes", nargs="+", type=image_side, default=[64, 128], help="square image sizes")
    p.add_argument("--spp", type=int, default=2048, help="samples per pixel, 32 times a power of 4: 32, 128, 512, 2048 (default), ...")


@study("truth-estimators", "the truth estimators' RMSE against exact clipping beside the RMSE they claim",
       arguments=_arguments, tiny=("--scenes", "fig15", "--sizes", "16", "--spp", "128"))
def truth_estimators(args) -> StudyOutput:
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene
    from reference.stats import pixel_test
    from reference.truth import render_truth, square_power_of_two

    if args.spp <= 0 or args.spp % 32 or not square_power_of_two(args.spp // 32):
        raise StudyError(f"--spp {args.spp}: must be 32 times a power of 4 (32, 128, 512, 2048, ...): the "
                         "independent estimator's 32 replicates, each a square power of two of stratified samples")
    paths = [scene_path(name) for name in args.scenes]
    rows = []
    for size in args.sizes:
        for path in paths:
            scene = load_scene(path).with_resolution(size, size)
            exact = run_method("exact", prepare(scene)).images
            for label, kw in ESTIMATORS:
                truth = render_truth(scene, args.spp, 0, **kw)
                mask = truth.valid & exact["valid"]
                d = (truth.mean["radiance"][mask].astype(np.float64) - exact["radiance"][mask]).ravel()
                claimed = float(np.sqrt(np.mean(truth.var["radiance"][mask].astype(np.float64))))
                beyond = [pixel_test(truth.mean[q], truth.var[q], exact[q], mask, truth.dof, args.spp,
                                     resolution=truth.resolution[q])["beyond_4"] for q in ("radiance", "visibility")]
                rows.append({"scene": scene.name, "size": f"{size}x{size}", "estimator": label,
                             "RMSE": float(np.sqrt(np.mean(d ** 2))), "claimed RMSE": claimed,
                             "|t|>4 radiance (%)": 100 * beyond[0], "|t|>4 visibility (%)": 100 * beyond[1],
                             "pixels": int(mask.sum()), "s": truth.seconds})
    return StudyOutput([("truth_estimators", pd.DataFrame(rows))],
                       head=[f"{args.spp} spp per pixel, seed 0; pixels: valid in both the truth and exact clipping"])
