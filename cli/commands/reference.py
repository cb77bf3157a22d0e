"""``penumbra reference``: a scene's Mitsuba ground truth, from the cache or
rendered (``reference.cache``)."""

from __future__ import annotations

from infra.paths import REPO_ROOT

from ..common import MAX_SEED, CliError, allow_outside_meshes, writable_folder

NAME = "reference"
MITSUBA = True  # the Mitsuba variant is checked before any work (exit 3)


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="render (or take from the cache) the Mitsuba ground truth of a scene",
                       description="Path-traced ground truth at pixel centres (Mitsuba 3, direct light, "
                                   "line emitter, Phong BSDF), with the variance of each pixel's mean, cached "
                                   "under cache/reference/ (PENUMBRA_CACHE overrides).")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--spp", type=int, default=None,
                   help="samples per pixel, a multiple of the estimator's replicates (16 stratified, 32 "
                        "independent, 32 for a polygon light; default: the paper matrix's, "
                        "bench/matrices/paper.toml)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--estimator", default=None, choices=["stratified", "independent"],
                   help="truth estimator (default: the paper matrix's; see README, Ground truth)")
    p.add_argument("--sampler", default=None, choices=["independent", "stratified"],
                   help="Mitsuba sampler of the independent estimator (default independent)")
    p.add_argument("--no-lobe-sampling", action="store_true",
                   help="stratified estimator: equiangular light sampling only (no Phong-lobe strategy); "
                        "a polygon light: area sampling only (no BSDF sampling)")
    p.add_argument("--force", action="store_true", help="re-render even when cached")
    p.add_argument("--out", help="also write DIR/result.npz (+ *_var and *_res arrays), DIR/result.json, "
                                       "DIR/radiance.png and DIR/radiance.exr (linear RGB)")
    allow_outside_meshes(p)
    p.set_defaults(func=run)


def paper_truth() -> tuple[int, str]:
    """The paper matrix's truth spp and estimator, the defaults of
    ``reference``, read by the matrix loader (so a paper.toml it refuses is
    refused here too, never replaced by a guess)."""
    from bench.matrix import load_matrix

    paper = load_matrix(REPO_ROOT / "bench" / "matrices" / "paper.toml")
    return paper.spp, paper.estimator


def run(args) -> int:
    from bench.output import write_result_files
    from infra.progress import Progress
    from methods.scene_file import load_scene
    from reference.cache import get_truth
    from reference.truth import DEFAULT_REPLICATES, POLYGON_REPLICATES

    if args.spp is None or args.estimator is None:
        spp, estimator = paper_truth()
        args.spp = spp if args.spp is None else args.spp
        args.estimator = estimator if args.estimator is None else args.estimator
    scene = load_scene(args.scene)
    polygon = scene.light_kind == "polygon"
    if polygon and args.estimator != "stratified":
        raise CliError(f"--estimator {args.estimator}: a polygon light's truth is the stratified estimator "
                       "(reference/polygon_truth.py)")
    replicates = POLYGON_REPLICATES if polygon else DEFAULT_REPLICATES[args.estimator]
    if args.spp <= 0 or args.spp % replicates:
        raise CliError(f"--spp {args.spp}: must be a positive multiple of {replicates} (the {args.estimator} "
                       f"estimator's replicates{' for a polygon light' if polygon else ''})")
    if args.sampler is not None and args.estimator != "independent":
        raise CliError(f"--sampler applies to --estimator independent only (the {args.estimator} estimator "
                       "stratifies the light itself)")
    if args.no_lobe_sampling and args.estimator != "stratified":
        raise CliError("--no-lobe-sampling applies to --estimator stratified only")
    if not 0 <= args.seed <= MAX_SEED:
        raise CliError(f"--seed {args.seed}: must be in [0, {MAX_SEED}] (Mitsuba's seed is 32-bit)")
    out = writable_folder(args.out) if args.out else None
    progress = Progress(1.0, label=f"truth {scene.name} {args.spp} spp")
    truth, key, path, cached = get_truth(scene, args.spp, args.seed, force=args.force,
                                         progress=lambda f: progress.update(f), estimator=args.estimator,
                                         sampler=args.sampler or "independent",
                                         lobe_sampling=not args.no_lobe_sampling)
    progress.close()
    origin = "cache" if cached else f"rendered in {truth.seconds:.1f} s"
    import numpy as np

    noise_rmse = float(np.sqrt(np.mean(truth.var["radiance"][truth.valid]))) if truth.valid.any() else 0.0
    print(f"{scene.name}: truth {args.spp} spp, {args.estimator}, seed {args.seed} ({origin}); noise floor "
          f"(mean relative standard error of radiance) {truth.noise_floor():.3%}, noise RMSE {noise_rmse:.3g}; "
          + (f"stored {path} (key {key})" if path.is_file()
             else f"not stored: the cache cannot be written (key {key})"))
    if out is not None:
        from methods.run import prepare

        prepared = prepare(scene)
        gb = prepared.gbuffer
        arrays = dict(truth.mean)
        arrays.update({f"{k}_var": v for k, v in truth.var.items()})
        arrays.update({f"{k}_res": v for k, v in truth.resolution.items()})
        arrays["position"] = gb.image(gb.position.astype("float32"))
        arrays["normal"] = gb.image(gb.normal.astype("float32"))
        arrays["valid"] = truth.valid
        write_result_files(out, {"method": "truth", "scene": scene.name, "scene_hash": scene.content_hash(),
                                 "key": key, "settings": truth.settings, "seconds": truth.seconds,
                                 "noise_floor": truth.noise_floor(), "cache_file": str(path)}, arrays)
        print(f"  wrote {out / 'result.npz'}, radiance.png, radiance.exr")
    return 0
