"""``penumbra run``: the benchmark matrix, resumable.

Per (scene, image size): the scene is prepared once, the truth taken from
the cache (or rendered), exact clipping computed once as the analytic
reference. Per (method, build parameters): one cold build and ``repeats``
warm builds; per render parameters: one cold render and ``repeats`` warm
renders of the last build. Stage times are stored cold and warm (median,
min, max). Each finished cell is one atomic record (``results.store``); a
rerun skips the cells whose record is valid and current.

A cell's key covers the scene's content, the method, its parameters, the
truth's key and the hash of every project module that can change its
numbers (``cell_code``). A cell whose output holds a non-finite value is
recorded as failed (with the counts), never scored."""

from __future__ import annotations

import hashlib
import json
import os
import secrets
import sys
import time
from itertools import groupby
from pathlib import Path

from infra.atomic import file_lock, npz_bytes, remove_stale_temps, sha256, write_bytes, write_json
from infra.code_hash import code_hash
from infra.paths import REPO_ROOT
from infra.progress import Progress
from methods import limits
from methods.registry import describe as method_registry, get_method, reference_method
from methods.scene_file import load_scene
from results import metrics as metric_registry
from results import store
from results.rescore import rescore

from .matrix import Cell, Matrix
from .provenance import provenance

# What runs to make a cell's images besides the method's own module: the
# shared run path (G-buffer, shading, occluder bound) and exact clipping (the
# reference every error is also taken against), with all they import; and
# the harness that scores, times and stores a cell (this module, the store,
# the tasks and the timing harness ``bench.timing``, whose calibration,
# samples and bootstrap intervals a record stores: their own files, not
# their imports, or a progress-bar change would recompute every store).
# The metrics are hashed apart (``results.metrics.metrics_code``):
# a record whose images are current but whose metric code changed is
# re-scored from its stored arrays (``results.rescore``), not re-run.
CELL_CODE = ("methods.run", "methods.algorithms.exact")
HARNESS_CODE = ("bench.runner", "results.store", "bench.tasks", "bench.timing")


def cell_code(name: str) -> tuple[str, list[str]]:
    """Hash and files of every project module a cell of method ``name``
    imports, transitively (``infra.code_hash``), and of the harness."""
    return code_hash([get_method(name).__module__, *CELL_CODE], also=HARNESS_CODE)


def cell_key(scene_hash: str, cell: Cell, code: str, truth_key: str | None) -> str:
    ident = {"scene": scene_hash, "method": cell.method, "params": [list(p) for p in cell.build_params + cell.render_params],
             "code": code, "truth": truth_key, "format": store.RECORD_FORMAT}
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()[:24]


def cell_identity(cell: Cell, matrix: Matrix) -> str:
    spp = cell.spp_or(matrix.spp)
    truth = {"spp": spp, "seed": matrix.seed, "estimator": matrix.estimator} if spp else None
    return store.identity(cell.scene_path, cell.image_size, cell.method, cell.params, truth)


def _short_label(c: Cell) -> str:
    """A cell as progress shows it: the parameters the matrix sets, not every default."""
    given = ",".join(f"{k}={v}" for k, v in sorted(dict(c.given).items()))
    return f"{Path(c.scene_path).stem}@{c.image_size or 'scene size'} {c.method}" + (f"({given})" if given else "")


def _say(message: str) -> None:
    print(f"penumbra: {message}", file=sys.stderr)


def _remove_old_formats(out: Path) -> None:
    """Records of another format cannot be trusted or migrated: they go,
    with a message, and their cells are recomputed."""
    old = []
    for p in sorted((out / "records").glob("*.json")):
        try:
            if not p.is_file() or p.stat().st_size > store.MAX_RECORD_BYTES:
                continue
            fmt = limits.loads_json(p.read_bytes(), str(p)).get("format", 1)
        except (OSError, ValueError, AttributeError):
            continue  # corrupt: named and replaced when its cell runs
        if isinstance(fmt, int) and fmt > store.RECORD_FORMAT:
            raise store.StoreError(f"{p}: written by a newer penumbra (record format {fmt}; this one writes "
                                   f"{store.RECORD_FORMAT}): use that version, or another --out")
        if fmt != store.RECORD_FORMAT:
            old.append(p)
    for p in old:
        p.unlink()
    if old:
        _say(f"{out}: removed {len(old)} record(s) of an older format (this penumbra writes format "
             f"{store.RECORD_FORMAT}); their cells are recomputed")


def _reference_arrays(out: Path, ref_key: str, exact: dict, truth: dict | None) -> dict:
    """The truth and exact images of a scene once, for the report's image
    grids and for re-scoring its cells from the store alone; an intact file
    of the same content is kept (the bytes are deterministic, so its
    checksum is the one earlier records hold)."""
    arrays = {"exact_radiance": exact["radiance"], "exact_visibility": exact["visibility"], "valid": exact["valid"]}
    if truth is not None:
        arrays.update({"truth_radiance": truth["mean"]["radiance"], "truth_visibility": truth["mean"]["visibility"],
                       "truth_radiance_var": truth["var"]["radiance"],
                       # with these, every metric can be recomputed from the store alone (results.rescore)
                       "truth_visibility_var": truth["var"]["visibility"], "truth_valid": truth["valid"]})
    data = npz_bytes(arrays)
    digest = sha256(data)
    path = store.reference_path(out, ref_key)
    try:
        same = path.is_file() and sha256(path.read_bytes()) == digest
    except OSError:
        same = False
    if not same:
        write_bytes(path, data)
    return {"file": path.relative_to(out).as_posix(), "sha256": digest}


def run_matrix(matrix: Matrix, out: Path, force: bool = False, executor=None) -> dict:
    """Run every cell of ``matrix`` not validly recorded in ``out`` (all of
    them with ``force``) on ``executor`` (``bench.executors``; default: this
    process). Holds the store's lock throughout: a second run on the same
    store is refused (``LockedError``) instead of repeating work. Only this
    process writes the store, whatever runs the tasks."""
    from .executors import InProcess

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise store.StoreError(f"{out}: is a file, not a result folder")
    out.mkdir(parents=True, exist_ok=True)
    executor = executor or InProcess()
    with file_lock(out / ".lock", wait=False, what=f"result store {out}"):
        remove_stale_temps(out)  # the lock is ours: any temp file is a killed writer's
        _remove_old_formats(out)
        run_id = f"{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}-{secrets.token_hex(2)}"
        write_json(out / "runs" / f"run-{run_id}.json", {"matrix": matrix.name, "matrix_file": matrix.source,
                                                         "provenance": provenance(), "cells": len(matrix.cells),
                                                         "executor": executor.describe()})
        write_json(out / "metrics.json", metric_registry.registry())
        write_json(out / "methods.json", method_registry())  # the report reads methods from here, never from code
        dropped = store.plan(out, matrix.name, matrix.source, [cell_identity(c, matrix) for c in matrix.cells])
        if dropped:
            _say(f"{out}: removed {dropped} record(s) of cells matrix {matrix.name} no longer has")
        if matrix.left_out:
            kinds = sorted({kind for _, _, kind in matrix.left_out})
            _say(f"{matrix.name}: left out {len(matrix.left_out)} method-scene pair(s) whose method does not shade "
                 f"the scene's light ({', '.join(kinds)} light scenes)")
        start = time.perf_counter()
        try:
            summary = _run_cells(matrix, out, force, run_id, executor)
        except KeyboardInterrupt:  # every finished cell is recorded already; the table then says so too
            store.write_table(out)
            raise
        summary["wall_seconds"] = time.perf_counter() - start
        table = store.write_table(out)
    return {**summary, "table": str(table), "run_id": run_id}


class _ScenePlan:
    """One (scene, size, truth) group of a run: its cells' keys, the records
    kept, and the futures of its truth and exact images."""

    def __init__(self, scene, spp, settings, truth_key, ref_key, keys, kept):
        self.scene, self.spp, self.settings, self.truth_key, self.ref_key = scene, spp, settings, truth_key, ref_key
        self.keys, self.kept = keys, kept
        self.truth = self.exact = None  # futures, or values
        self.truth_value = None  # the truth itself, where the client has it (from the cache)
        self.truth_cached = False  # True: plan.truth came from the cache (no need to store it)
        self.ready = None  # (truth, noise floor, reference arrays) once collected (_scene_ready)
        self.truth_seconds = None  # the truth's render time, where this run rendered it


def _value(x, executor):
    return executor.result(x) if hasattr(x, "result") and callable(x.result) else x


def _run_cells(matrix, out, force, run_id, executor) -> dict:
    from reference.cache import cached_truth, source_hash as truth_code, truth_key as make_truth_key, truth_settings

    from . import tasks

    progress = Progress(len(matrix.cells), label=f"run {matrix.name}", unit="cells")
    done = skipped = failed = 0
    codes: dict[str, tuple[str, list[str]]] = {"exact": cell_code("exact")}
    truth_source, truth_files = truth_code()  # the truth's key holds it; a worker that renders a truth checks it
    tasks.require_loaded(codes["exact"][1] + truth_files)  # this process runs the code its keys name
    scoring = metric_registry.metrics_code()[0]
    stale_metrics = []  # kept records whose images are current but whose metrics are not: re-scored from the store
    variant = os.environ.get("PENUMBRA_MI_VARIANT") or None
    plans, jobs, groups = [], [], []
    by_scene = groupby(matrix.cells, key=lambda c: (c.scene_path, c.image_size, c.spp_or(matrix.spp)))
    for (scene_path, size, spp), scene_cells in by_scene:
        scene_cells = list(scene_cells)
        scene = load_scene(REPO_ROOT / scene_path if not Path(scene_path).is_absolute() else scene_path)
        if size:
            scene = scene.with_resolution(size, size)
        settings = truth_settings(spp, matrix.seed, estimator=matrix.estimator, light_kind=scene.light_kind) \
            if spp else None
        truth_key = make_truth_key(scene, settings) if spp else None
        # the truth and exact images of this scene, shared by its cells (for the report's image grids)
        reference = reference_method(scene.light_kind)  # the analytic reference: exact clipping for a line light
        if reference not in codes:
            codes[reference] = cell_code(reference)
            tasks.require_loaded(codes[reference][1])
        ref_key = hashlib.sha256(json.dumps([scene.content_hash(), truth_key, codes[reference][0]]).encode()) \
            .hexdigest()[:24]
        keys, todo, kept = {}, [], []
        for c in scene_cells:
            if c.method not in codes:
                codes[c.method] = cell_code(c.method)
                tasks.require_loaded(codes[c.method][1])
            keys[c] = cell_key(scene.content_hash(), c, codes[c.method][0], truth_key)
            record, why = store.valid_record(out, cell_identity(c, matrix), keys[c])
            if record is not None and not force:
                if record.get("reason") or record.get("metrics_code") == scoring:
                    kept.append(record)
                    continue
                if isinstance(record.get("arrays"), dict):
                    kept.append(record)
                    stale_metrics.append(record)
                    continue
                # failed without arrays: nothing to re-score, so the cell runs again under the new metrics
            if why and why != "stale":
                _say(f"{store.record_path(out, cell_identity(c, matrix))}: {why}; recomputing")
            todo.append(c)
        skipped += len(scene_cells) - len(todo)
        if len(scene_cells) > len(todo):
            done += len(scene_cells) - len(todo)
            progress.update(done, item=f"{scene.name}: {len(scene_cells) - len(todo)} cell(s) done before", free=True)
        plan = _ScenePlan(scene, spp, settings, truth_key, ref_key, keys, kept)
        kept_reference = next((r["reference_arrays"] for r in kept if r.get("reference_arrays")), None)
        plan.kept_reference = kept_reference
        plan.reference_problem = store.file_problem(out, kept_reference) if kept_reference else None
        if plan.reference_problem:
            _say(f"{scene.name} {scene.camera.width}x{scene.camera.height}: {plan.reference_problem}; rewriting it")
        if not todo and not plan.reference_problem:
            continue
        if not tasks.prepared_scene(scene).gbuffer.count:  # before any task: a run refuses it at once, anywhere
            raise store.StoreError(f"{scene.source}: camera: sees no surface at {scene.camera.width}x"
                                   f"{scene.camera.height} (every pixel misses the scene): nothing to score")
        if spp:
            cached, _, _ = cached_truth(scene, settings)
            plan.truth_cached = cached is not None
            plan.truth_value = cached
            plan.truth = executor.share(cached) if cached is not None else executor.submit(tasks.truth, scene, settings,
                                                                                           variant, truth_source)
        plan.exact = executor.submit(tasks.exact, scene, variant, codes[reference][0])
        plans.append(plan)
        # one task per cell; a build group's cells in a chain (each takes the previous as ``after``), so that
        # they run one after another, where the group's build is (``tasks.cell``), and each is written when done
        for (method, build_params), cells in groupby(todo, key=lambda c: (c.method, c.build_params)):
            cells, previous = list(cells), None
            group = f"{run_id}/{len(groups)}"
            groups.append(group)
            for i, c in enumerate(cells):
                previous = executor.submit(tasks.cell, scene, method, build_params, c.render_params, matrix.repeats,
                                           plan.exact, plan.truth, variant, codes[method][0], group, previous,
                                           i == len(cells) - 1, matrix.min_sample_seconds, timing=True)
                jobs.append((previous, plan, method, c))
    progress.update(done, item=f"{len(jobs)} task(s) in {len(groups)} build group(s) on {executor.name}", free=True)
    by_future = {id(f): (plan, method, c) for f, plan, method, c in jobs}
    phases: dict[str, float] = {}  # the written cells' phase_seconds, summed (tasks.cell)
    futures = [f for f, *_ in jobs]
    del jobs  # from here each future is held by by_future (until written) and by the list as_completed walks

    def started(future):  # in-process: the task now running (its scene's truth and exact images first, if due)
        plan, method, c = by_future[id(future)]
        progress.update(item=f"running {_short_label(c)}", transient=True)

    def write(future, plan, method, c) -> None:
        nonlocal done, failed
        try:
            truth, noise_floor, reference = _scene_ready(plan, out, executor)
            result = executor.result(future)
        except MemoryError:  # a failed cell, named; nothing recorded, so the next run tries it again
            _say(f"{limits.out_of_memory(_short_label(c))}: FAILED, not recorded")
            executor.release(future)
            failed += 1
            done += 1
            progress.update(done, item=_short_label(c))
            return
        record = _base_record(run_id, matrix, c, plan.scene, plan.keys[c], codes[method], plan.truth_key,
                              plan.spp, noise_floor, None if truth is None else float(truth.seconds))
        record.update(result["fields"], metrics_code=scoring)
        for phase, seconds in (record.get("phase_seconds") or {}).items():
            phases[phase] = phases.get(phase, 0.0) + seconds
        if result["arrays"] is not None:
            data = npz_bytes(result["arrays"])
            path = store.array_path(out, record["identity"])
            write_bytes(path, data)
            record["arrays"] = {"file": path.relative_to(out).as_posix(), "sha256": sha256(data)}
            record["reference_arrays"] = reference
            data = None
        result = None  # the cell's arrays: written, and not kept
        executor.release(future)
        if record.get("failure"):
            failed += 1
            _say(f"{c.label()}: FAILED: {record['failure']}")
        store.write_record(out, record)  # the cell is done: an interruption from here on keeps it
        done += 1
        progress.update(done, item=_short_label(c))

    try:
        for future in executor.as_completed(futures, started=started):
            write(future, *by_future[id(future)])
            del by_future[id(future)]  # written (an interruption inside the write leaves it to the salvage below)
    except KeyboardInterrupt:
        # cells that finished (on Dask: on a worker, their results already here) but were not written yet are
        # written before the run stops: only the cells still running are lost
        for future in futures:
            if id(future) in by_future and executor.finished(future):
                try:
                    write(future, *by_future.pop(id(future)))
                except Exception:  # noqa: BLE001 (a cell that cannot be written now is computed by the next run)
                    pass
        raise
    for plan in plans:  # groups whose cells were all kept but whose reference images must be rewritten
        _scene_ready(plan, out, executor)
    failed += _rescore(out, stale_metrics, scoring)
    progress.close()
    rendered = [p.truth_seconds for p in plans if p.truth_seconds is not None]
    phases = {"truths": len(rendered), "truth": float(sum(rendered)), **phases}
    return {"cells": len(matrix.cells), "skipped": skipped, "failed": failed, "executor": executor.name,
            "phases": phases}


def _rescore(out: Path, records: list[dict], scoring: str) -> int:
    """Re-score kept records from their stored arrays (after any reference
    file was rewritten above), through the one re-score loop
    (``results.rescore.rescore``); returns how many came out failed or
    could not be re-scored."""
    if records:
        _say(f"{out}: re-scoring {len(records)} record(s) from their stored arrays (the metric code changed)")
    summary = rescore(out, records, scoring)
    for problem in summary.problems:
        _say(f"{problem}; it keeps its old metrics (rerun with --force to recompute it)")
    for failure in summary.failures:
        _say(failure)
    return summary.failed + len(summary.problems)


def _scene_ready(plan: _ScenePlan, out: Path, executor):
    """The scene's truth (stored in the cache if it was rendered here or on
    a worker), noise floor and reference images, once per plan."""
    from reference.cache import store_truth

    if plan.ready is None:
        truth = (plan.truth_value or _value(plan.truth, executor)) if plan.spp else None
        if truth is not None and not plan.truth_cached:
            store_truth(plan.scene, plan.settings, truth)
            plan.truth_cached = True
            plan.truth_seconds = float(truth.seconds)
        exact = _value(plan.exact, executor)
        truth_images = None if truth is None else {"mean": truth.mean, "var": truth.var, "valid": truth.valid}
        if plan.kept_reference and not plan.reference_problem:
            reference = plan.kept_reference  # intact: the kept records' checksum of it stays right
        else:
            reference = _reference_arrays(out, plan.ref_key, exact, truth_images)
            for r in plan.kept:  # their numbers stand; only the shared image file was rewritten
                if r.get("reference_arrays") and r["reference_arrays"] != reference:
                    r["reference_arrays"] = reference
                    store.write_record(out, r)
        plan.ready = (truth, truth.noise_floor() if truth is not None else None, reference)
    return plan.ready


def _base_record(run_id, matrix, c: Cell, scene, key, code, truth_key, spp, noise_floor,
                 truth_seconds: float | None = None) -> dict:
    # truth_render_seconds: what the truth cost to render, here or by the run that cached it (the report's
    # cluster projection reads it from the records, not from the cache)
    return {"identity": cell_identity(c, matrix), "key": key, "run_id": run_id, "matrix": matrix.name, "group": c.group,
            "scene": scene.name, "scene_path": c.scene_path, "scene_hash": scene.content_hash(),
            "image_size": [scene.camera.width, scene.camera.height], "pixels_total": scene.camera.width *
            scene.camera.height, "triangles": scene.triangle_count, "curved": scene.has_curved_surfaces,
            "light_kind": scene.light_kind,
            "method": c.method, "params": c.params, "given_params": dict(c.given), "build_params": dict(c.build_params),
            "render_params": dict(c.render_params), "label": c.label(), "method_source": code[0],
            "code_files": code[1], "truth_key": truth_key, "truth_spp": spp, "truth_noise_floor": noise_floor,
            "truth_render_seconds": truth_seconds,
            "truth_estimator": matrix.estimator if spp else None, "timing_repeats": matrix.repeats,
            "failure": None, "created": time.strftime("%Y-%m-%dT%H:%M:%S")}
