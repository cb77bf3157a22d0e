"""The ``penumbra`` command line."""

from __future__ import annotations

import argparse
import json
import math
import os
import secrets
import shlex
import sys
import time
from pathlib import Path

from infra.paths import REPO_ROOT

DEFAULT_SCENES = REPO_ROOT / "scenes"


class CliError(Exception):
    pass


MAX_SEED = 2 ** 32 - 1  # Mitsuba's sampler seed is a UInt32: larger seeds would repeat smaller ones


def _probe_folder(folder: Path, option: str, shown: Path) -> None:
    """Create and remove a probe file in ``folder``: the only test of
    writability that also holds for root (who ignores mode bits but not
    read-only mounts or immutable folders)."""
    probe = folder / f".penumbra-probe-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except OSError as exc:
        where = "" if folder == shown else f" in {folder}"
        raise CliError(f"{option} {shown}: not writable ({exc.strerror or exc}{where})") from None
    os.close(fd)
    os.unlink(probe)


def _nearest_existing(path: Path) -> Path:
    existing = path
    while not (existing.exists() or existing.is_symlink()) and existing != existing.parent:
        existing = existing.parent
    return existing


def _writable_folder(path: str | Path, option: str = "--out") -> Path:
    """``path`` as an output folder, checked before any work starts: it is a
    folder we can write in, or can be created (its nearest existing ancestor
    is a writable folder). Nothing is created. Raises ``CliError``."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise CliError(f"{option} {out}: is a file, not a folder")
    _probe_folder(_existing_folder(out, option, out), option, out)
    return out


def _existing_folder(path: Path, option: str, shown: Path) -> Path:
    existing = _nearest_existing(path)
    if existing.is_symlink() and not existing.exists():
        raise CliError(f"{option} {shown}: cannot be created: {existing} is a dangling symbolic link")
    if not existing.is_dir():
        raise CliError(f"{option} {shown}: cannot be created: {existing} is a file, not a folder")
    return existing


def _writable_file(path: str | Path, option: str = "--out") -> Path:
    """``path`` as an output file (written atomically: a temporary file in its
    folder, then renamed), checked before any work. Raises ``CliError``."""
    out = Path(path)
    if out.is_dir():
        raise CliError(f"{option} {out}: is a folder, not a file")
    _probe_folder(_existing_folder(out.parent, option, out), option, out)
    return out


def _result_folder(path: str) -> Path:
    results = Path(path)
    if not results.is_dir():
        raise CliError(f"{results}: not a result folder ({'a file' if results.exists() else 'no such folder'})")
    return results


def _parse_sets(items: list[str] | None) -> dict:
    params = {}
    for item in items or []:
        if "=" not in item:
            raise CliError(f"--set expects key=value, got {item!r}")
        key, value = item.split("=", 1)
        params[key.strip()] = value  # not stripped: a number with spaces is refused, not read
    return params


def _scene_files(paths: list[str]) -> list[Path]:
    files: list[Path] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            files.extend(sorted(path.glob("*.toml")))
        elif path.is_file():
            files.append(path)
        else:
            from methods.scene_file import not_a_regular_file

            raise CliError(f"{p}: {not_a_regular_file(path) or 'no such scene file or folder'}")
    if not files:
        raise CliError(f"no scene files (*.toml) in {', '.join(paths)}")
    return files


def cmd_render(args) -> int:
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene

    from bench.output import write_result

    from methods.limits import check_render_memory
    from methods.registry import get_method

    out = _writable_folder(args.out)
    if args.exposure is not None and not (math.isfinite(args.exposure) and args.exposure > 0):
        raise CliError(f"--exposure {args.exposure}: must be a positive finite number")
    scene = load_scene(args.scene)
    params = _parse_sets(args.set)
    get_method(args.method).resolve_params(params)  # fail before any work
    check_render_memory(scene, args.method, params, args.scene)
    prepared = prepare(scene)
    result = run_method(args.method, prepared, params)
    _refuse_nonfinite(result, scene)
    record = write_result(out, result, scene, prepared.seconds, args.exposure)
    _print_result(record, out)
    return 0


class MethodFailure(Exception):
    """A method produced output that must not be stored (exit code 1)."""


def _refuse_nonfinite(result, scene) -> None:
    from bench.tasks import nonfinite_counts

    bad = nonfinite_counts(result.images or {})
    if bad:
        raise MethodFailure(f"{scene.source}: {result.method} produced non-finite values ("
                            + ", ".join(f"{k} in {n} pixel(s)" for k, n in bad.items()) + "); nothing written")


def _print_result(record: dict, out: Path) -> None:
    if record["reason"]:
        print(f"{record['scene']}: {record['method']} does not apply: {record['reason']}")
        return
    stages = ", ".join(f"{s['name']} {s['seconds']:.3f}s" for s in record["stages"])
    print(f"{record['scene']}: {record['method']} {stages} ({record['triangles']} triangles) -> {out}")
    if isinstance(record.get("work"), dict):
        from methods.work import describe

        print(f"  work: {describe(record['work'])}")
    for w in record["warnings"]:
        print(f"  warning: {w}")


def cmd_render_scenes(args) -> int:
    from methods.limits import check_render_memory
    from methods.registry import get_method
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene, safe_name

    from bench.output import render_code, write_result
    from infra.progress import Progress

    files = _scene_files(args.scenes or [str(DEFAULT_SCENES)])
    params = _parse_sets(args.set)
    build, render = get_method(args.method).resolve_params(params)  # fail before any work
    resolved = json.loads(json.dumps({**build, **render}, sort_keys=True))  # as result.json stores them
    out = _writable_folder(args.out)
    scenes = [load_scene(f) for f in files]  # every file validated up front
    for f, scene in zip(files, scenes):
        check_render_memory(scene, args.method, params, str(f))
    # a scene's name becomes one folder under --out, never a path out of it
    folders, owner = [], {}
    for f, scene in zip(files, scenes):
        folder = safe_name(scene.name, f.stem)
        other = owner.setdefault(folder.casefold(), (f, scene.name))
        if other[0] != f:
            raise CliError(f"{other[0]} (name {other[1]!r}) and {f} (name {scene.name!r}) would both write "
                           f"{out / folder}: give the scenes different names")
        folders.append(folder)
    progress = Progress(len(scenes), label=f"render {args.method}", unit="scenes")
    rows = []
    for i, (scene, folder) in enumerate(zip(scenes, folders)):
        target = out / folder
        progress.update(i, item=scene.name)
        old = _previous_result(target / "result.json")
        if old is not None and not args.force:
            if old.get("scene_hash") == scene.content_hash() and old.get("method") == args.method \
                    and old.get("code") == render_code(args.method) \
                    and old.get("params") == resolved \
                    and (old.get("reason") or (target / "radiance.exr").is_file()):  # results before EXR: redo
                rows.append((old, target))
                continue
        prepared = prepare(scene)
        result = run_method(args.method, prepared, params)
        _refuse_nonfinite(result, scene)
        rows.append((write_result(target, result, scene, prepared.seconds), target))
    progress.update(len(scenes))
    progress.close()
    for record, target in rows:
        _print_result(record, target)
    return 0


def _previous_result(path: Path) -> dict | None:
    """A finished result.json, or None (missing, unreadable, too deep or not ours: render again)."""
    from methods.limits import read_json

    try:
        old = read_json(path)
    except (OSError, ValueError):
        return None
    return old if isinstance(old, dict) else None


def _paper_truth() -> dict:
    """The paper matrix's truth settings: the defaults of ``reference``."""
    from methods.limits import loads_toml

    paper = REPO_ROOT / "bench" / "matrices" / "paper.toml"
    try:
        truth = loads_toml(paper.read_text(), str(paper)).get("truth", {})
    except (OSError, ValueError):
        truth = {}
    return {"spp": int(truth.get("spp", 2048)), "estimator": str(truth.get("estimator", "stratified"))}


def cmd_reference(args) -> int:
    from methods.scene_file import load_scene
    from reference.cache import get_truth

    from infra.atomic import write_json, write_npz, write_png
    from bench.output import write_exr
    from results.tonemap import auto_exposure, tonemap
    from infra.progress import Progress
    from bench.provenance import provenance

    from reference.truth import DEFAULT_REPLICATES

    replicates = DEFAULT_REPLICATES[args.estimator]
    if args.spp <= 0 or args.spp % replicates:
        raise CliError(f"--spp {args.spp}: must be a positive multiple of {replicates} (the {args.estimator} "
                       "estimator's replicates)")
    if args.sampler is not None and args.estimator != "independent":
        raise CliError(f"--sampler applies to --estimator independent only (the {args.estimator} estimator "
                       "stratifies the light itself)")
    if args.no_lobe_sampling and args.estimator != "stratified":
        raise CliError("--no-lobe-sampling applies to --estimator stratified only")
    if not 0 <= args.seed <= MAX_SEED:
        raise CliError(f"--seed {args.seed}: must be in [0, {MAX_SEED}] (Mitsuba's seed is 32-bit)")
    out = _writable_folder(args.out) if args.out else None
    scene = load_scene(args.scene)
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
        write_npz(out / "result.npz", arrays)
        exposure = auto_exposure(truth.mean["radiance"], truth.valid)
        write_png(out / "radiance.png", tonemap(truth.mean["radiance"], exposure))
        write_exr(out / "radiance.exr", truth.mean["radiance"])
        write_json(out / "result.json", {"method": "truth", "scene": scene.name, "scene_hash": scene.content_hash(),
                                         "key": key, "settings": truth.settings, "seconds": truth.seconds,
                                         "noise_floor": truth.noise_floor(), "exposure": exposure,
                                         "cache_file": str(path), "provenance": provenance()})
        print(f"  wrote {out / 'result.npz'}, radiance.png, radiance.exr")
    return 0


def cmd_run(args) -> int:
    from bench.matrix import load_matrix
    from bench.runner import run_matrix

    from methods.scene_file import safe_name

    from methods.limits import check_workers

    from bench.executors import make_executor
    from bench.limits import check_run

    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers {args.workers}: must be at least 1")
    check_workers(args.workers)
    matrix = load_matrix(args.matrix)
    check_run(matrix, args.workers, args.scheduler)  # memory, before any work
    out = _writable_folder(args.out or Path("out") / safe_name(matrix.name, Path(matrix.source).stem))
    start = time.perf_counter()
    executor = make_executor(args.workers, args.scheduler)
    try:
        summary = run_matrix(matrix, out, force=args.force, executor=executor)
    finally:
        executor.close()
    from bench.claim_inputs import after_run

    after_run(matrix, out, force=args.force)  # the claims' paired timings and hole masks (in this process)
    failed = f", {summary['failed']} FAILED (see the lines above and the records)" if summary["failed"] else ""
    print(f"{matrix.name}: {summary['cells']} cells ({summary['skipped']} already done{failed}) in "
          f"{time.perf_counter() - start:.1f} s on {summary['executor']} -> {summary['table']}")
    return 1 if summary["failed"] else 0


def cmd_metrics(args) -> int:
    from results.rescore import rescore_store

    results = _result_folder(args.results)
    summary = rescore_store(results)
    for problem in summary.problems:
        print(f"penumbra: {problem}", file=sys.stderr)
    failed = f" ({summary.failed} now FAILED: a non-finite metric)" if summary.failed else ""
    print(f"metrics: {summary.rescored} record(s) re-scored from their stored arrays{failed}, {summary.unchanged} "
          f"with nothing to score, {len(summary.problems)} not valid or not re-scored -> {results / 'results.csv'}")
    return 1 if summary.problems or summary.failed else 0


def cmd_report(args) -> int:
    from reports.build import build_report

    results = _result_folder(args.results)
    out = _writable_folder(args.out or results / "report")
    index = build_report(results, out)
    print(f"report: {index.parent / 'index.html'} ({index.name} and the CSVs beside it)")
    return 0


def cmd_baseline(args) -> int:
    from bench.regression import make_baseline

    if not (math.isfinite(args.rel_tol) and args.rel_tol >= 0):
        raise CliError(f"--rel-tol {args.rel_tol}: must be a finite number >= 0")
    results = _result_folder(args.results)
    out = _writable_file(args.out)
    base = make_baseline(results, out, args.rel_tol)
    print(f"baseline of {len(base['cells'])} cells -> {args.out}")
    return 0


def cmd_check(args) -> int:
    from bench.regression import check

    failures, warnings = check(Path(args.results), Path(args.baseline))
    for w in warnings:
        print(f"warning (time, not failed): {w}")
    for f in failures:
        print(f"FAIL: {f}")
    print(f"check: {len(failures)} failure(s), {len(warnings)} time warning(s)")
    return 1 if failures else 0


def cmd_stability(args) -> int:
    from bench.stability import run_stability, table_markdown

    methods = args.methods.split(",") if args.methods else None
    out = _writable_folder(args.out)
    rows = run_stability(methods, out)
    print(table_markdown(rows))
    failed = sum(r["status"] == "failed" for r in rows)
    print(f"stability: {len(rows)} results, {failed} failed, stored in {args.out}")
    return 0


def cmd_methods(args) -> int:
    from methods.registry import available

    for name, cls in available().items():
        stages = ", ".join([*cls.build_stages, *cls.render_stages])
        print(f"{name}: {cls.title} [{cls.citation}]\n  stages: {stages}\n  quality parameter: "
              f"{cls.quality_param or 'none'}")
        for p in cls.params:
            print(f"  --set {p.name}=<{p.type.__name__}> ({p.kind}, default {p.default!r}): {p.doc}")
    return 0


def cmd_check_scene(args) -> int:
    from methods.in_plane import light_in_plane_warning
    from methods.scene_file import load_scene

    for f in _scene_files(args.scenes):
        s = load_scene(f)
        curved = " curved" if s.has_curved_surfaces else ""
        print(f"{f}: ok: {s.name}, {s.triangle_count} triangles{curved}, "
              f"{s.camera.width}x{s.camera.height}, hash {s.content_hash()[:12]}")
        caveat = light_in_plane_warning(s)
        if caveat:
            print(f"{f}: note: {caveat}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="penumbra",
        description="Soft shadows from linear lights: run shadow methods on scene files and compare them.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("render", help="render one scene with one method",
                       description="Render SCENE with METHOD; writes DIR/result.npz (radiance, irradiance, "
                                   "visibility, position, normal, valid), DIR/result.json (parameters, stage "
                                   "times and bytes, scene hash, versions), DIR/radiance.png (tone-mapped) "
                                   "and DIR/radiance.exr (linear RGB, float32).")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--method", required=True, help="method name (see `penumbra methods`)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="method parameter (repeatable)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--exposure", type=float, default=None, help="tone-mapping scale for radiance.png "
                                                                "(default: automatic, stored in result.json)")
    p.add_argument("--allow-outside-meshes", action="store_true",
                   help="accept mesh paths outside the scene file's folder (absolute, or out by .. or a link)")
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("render-scenes", help="render every scene of a folder with one method (the main job)",
                       description="Render each scene file with METHOD into DIR/<scene name>/. A scene whose "
                                   "result is already there (same scene hash, method and parameters) is "
                                   "skipped unless --force.")
    p.add_argument("scenes", nargs="*", help=f"scene files or folders (default: {DEFAULT_SCENES})")
    p.add_argument("--method", default="exact", help="method name (default: exact)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="method parameter (repeatable)")
    p.add_argument("--out", default="out/render", help="output folder (default: out/render)")
    p.add_argument("--force", action="store_true", help="re-render scenes that already have a result")
    p.add_argument("--allow-outside-meshes", action="store_true",
                   help="accept mesh paths outside the scene file's folder (absolute, or out by .. or a link)")
    p.set_defaults(func=cmd_render_scenes)

    p = sub.add_parser("reference", help="render (or take from the cache) the Mitsuba ground truth of a scene",
                       description="Path-traced ground truth at pixel centres (Mitsuba 3, direct light, "
                                   "line emitter, Phong BSDF), with the variance of each pixel's mean, cached "
                                   "under cache/reference/ (PENUMBRA_CACHE overrides).")
    p.add_argument("scene", help="scene file (TOML)")
    paper = _paper_truth()
    p.add_argument("--spp", type=int, default=paper["spp"],
                   help=f"samples per pixel, a multiple of the estimator's replicates (16 stratified, 32 "
                        f"independent; default {paper['spp']}, the paper matrix's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--estimator", default=paper["estimator"], choices=["stratified", "independent"],
                   help=f"truth estimator (default {paper['estimator']}; see README, Ground truth)")
    p.add_argument("--sampler", default=None, choices=["independent", "stratified"],
                   help="Mitsuba sampler of the independent estimator (default independent)")
    p.add_argument("--no-lobe-sampling", action="store_true",
                   help="stratified estimator: equiangular light sampling only (no Phong-lobe strategy)")
    p.add_argument("--force", action="store_true", help="re-render even when cached")
    p.add_argument("--out", help="also write DIR/result.npz (+ *_var and *_res arrays), DIR/result.json, "
                                       "DIR/radiance.png and DIR/radiance.exr (linear RGB)")
    p.add_argument("--allow-outside-meshes", action="store_true",
                   help="accept mesh paths outside the scene file's folder (absolute, or out by .. or a link)")
    p.set_defaults(func=cmd_reference)

    p = sub.add_parser("run", help="run a benchmark matrix (resumable) into a result store",
                       description="Run every cell of MATRIX (a file, or a name in bench/matrices/): truth from the "
                                   "cache or rendered, cold and warm timings, metrics; one record per cell under "
                                   "DIR/records/, arrays under DIR/arrays/, the table DIR/results.csv. Cells already "
                                   "recorded are skipped unless --force.")
    p.add_argument("matrix", help="matrix TOML file or name (smoke, paper)")
    p.add_argument("--out", help="result folder (default: out/<matrix name>)")
    p.add_argument("--force", action="store_true", help="redo cells that already have a record")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="run the tasks on a local Dask cluster of N worker processes (one thread each)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run the tasks on an existing Dask cluster (workers started with "
                            "`dask worker ADDRESS --nthreads 1 --resources timing=1`)")
    p.add_argument("--allow-outside-meshes", action="store_true",
                   help="accept mesh paths outside the scene file's folder (absolute, or out by .. or a link)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("metrics", help="recompute every record's metrics from the stored arrays (no method runs)",
                       description="Recompute the metrics of every record of RESULTS from its stored arrays and its "
                                   "scene's reference images, rewriting each record atomically (same key, new "
                                   "metric fields and checksum), then metrics.json and results.csv: a new metric "
                                   "needs no `run --force`. Records that are not valid are named and left for "
                                   "`run` to recompute (exit 1).")
    p.add_argument("results", help="result folder written by `penumbra run`")
    p.set_defaults(func=cmd_metrics)

    p = sub.add_parser("report", help="tables and figures from a result folder (never re-runs a method)")
    p.add_argument("results", help="result folder written by `penumbra run`")
    p.add_argument("--out", help="report folder (default: RESULTS/report)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("baseline", help="store a run's errors (not times) as an accuracy baseline")
    p.add_argument("results", help="result folder")
    p.add_argument("--out", required=True, help="baseline JSON, e.g. bench/baselines/smoke.json")
    p.add_argument("--rel-tol", type=float, default=0.05, help="allowed relative rise of each error (default 0.05)")
    p.set_defaults(func=cmd_baseline)

    p = sub.add_parser("check", help="fail when errors rose against a baseline (times only warn)")
    p.add_argument("results", help="result folder")
    p.add_argument("--baseline", required=True, help="baseline JSON")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("stability", help="run every method on the stiff and extreme cases; print and store the table",
                       description="Cases in scenes/stress/ (and transformed copies of fig15), each with its "
                                   "correct result stated. Failures are reported, not raised: the exit code is 0 "
                                   "unless the suite itself breaks.")
    p.add_argument("--methods", help="comma-separated method names (default: all)")
    p.add_argument("--out", default="out/stability", help="folder for stability.json and stability.md")
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser("methods", help="list the registered methods, their stages and parameters")
    p.set_defaults(func=cmd_methods)

    p = sub.add_parser("check-scene", help="validate scene files and print what they contain")
    p.add_argument("scenes", nargs="+", help="scene files or folders")
    p.add_argument("--allow-outside-meshes", action="store_true",
                   help="accept mesh paths outside the scene file's folder (absolute, or out by .. or a link)")
    p.set_defaults(func=cmd_check_scene)
    return parser


_MITSUBA_COMMANDS = {"render", "render-scenes", "reference", "run", "stability"}


def _shortened(text: str, most: int = 300) -> str:
    return text if len(text) <= most else text[:most - 3] + "..."


def main(argv: list[str] | None = None) -> int:
    from methods.interface import ParameterError
    from methods.limits import LimitError, out_of_memory
    from methods.mitsuba_backend import BackendError, check_variant
    from methods.scene_file import outside_meshes
    from methods.scene import SceneError

    from bench.executors import ExecutorError
    from bench.matrix import MatrixError
    from results.store import StoreError

    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2): argparse has printed it
        return exc.code if isinstance(exc.code, int) else 2
    try:
        if args.command in _MITSUBA_COMMANDS:
            check_variant()  # an unsupported PENUMBRA_MI_VARIANT is refused before any work (exit 3)
        with outside_meshes(getattr(args, "allow_outside_meshes", False)):
            return args.func(args)
    except (CliError, SceneError, ParameterError, MatrixError, StoreError, ExecutorError, LimitError) as exc:
        print(f"penumbra: error: {exc}", file=sys.stderr)
        return 2
    except MemoryError:  # the command and its settings, as typed (exit 1: the work failed, the input was valid)
        command = " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
        print(f"penumbra: error: {out_of_memory('penumbra ' + _shortened(command))}", file=sys.stderr)
        return 1
    except MethodFailure as exc:
        print(f"penumbra: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        # a folder that turned unwritable, a full disk, a file where a folder was expected, ...
        where = f"{exc.filename}" + (f" -> {exc.filename2}" if exc.filename2 else "") if exc.filename else ""
        print(f"penumbra: error: {where + ': ' if where else ''}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except json.JSONDecodeError as exc:
        print(f"penumbra: error: not valid JSON ({exc})", file=sys.stderr)
        return 2
    except UnicodeDecodeError as exc:
        print(f"penumbra: error: not valid UTF-8 ({exc})", file=sys.stderr)
        return 2
    except BackendError as exc:
        print(f"penumbra: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        kept = ("nothing written: stability stores its tables once every case has run"
                if args.func is cmd_stability else "finished results are kept")  # run: every finished cell
        print(f"penumbra: interrupted ({kept})", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
