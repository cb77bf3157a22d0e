"""``penumbra run``: the benchmark matrix, resumable.

Per (scene, image size): the scene is prepared once, the truth taken from
the cache (or rendered), exact clipping computed once as the analytic
reference. Per (method, build parameters): one cold build and ``repeats``
warm builds; per render parameters: one cold render and ``repeats`` warm
renders of the last build. Stage times are stored cold and warm (median,
min, max). Each finished cell is one atomic record (``bench.store``); a
rerun skips the cells whose record is valid and current.

A cell's key covers the scene's content, the method, its parameters, the
truth's key and the hash of every project module that can change its
numbers (``cell_code``). A cell whose output holds a non-finite value is
recorded as failed (with the counts), never scored."""

from __future__ import annotations

import hashlib
import json
import os
import resource
import secrets
import sys
import time
from itertools import groupby
from pathlib import Path

import numpy as np

from methods.atomic import file_lock, npz_bytes, remove_stale_temps, sha256, write_bytes, write_json
from methods.code_hash import code_hash
from methods.registry import get_method
from methods.run import build_method, prepare, render_method, result_from, run_method
from methods.scene_file import load_scene

from . import metrics as metric_registry
from . import store
from .matrix import REPO, Cell, Matrix
from .progress import Progress
from .provenance import provenance

# What runs to make a cell's numbers besides the method's own module: the
# shared run path (G-buffer, shading, occluder bound), exact clipping (the
# reference every error is also taken against) and the metrics, with all they
# import; and the harness that scores and stores a cell (this module and the
# store: their own files, not their imports, or a progress-bar change would
# recompute every store).
CELL_CODE = ("methods.run", "methods.algorithms.exact", "bench.metrics")
HARNESS_CODE = ("bench.runner", "bench.store")


def cell_code(name: str) -> tuple[str, list[str]]:
    """Hash and files of every project module a cell of method ``name``
    imports, transitively (``methods.code_hash``), and of the harness."""
    return code_hash([get_method(name).__module__, *CELL_CODE], also=HARNESS_CODE)


def cell_key(scene_hash: str, cell: Cell, code: str, truth_key: str | None) -> str:
    ident = {"scene": scene_hash, "method": cell.method, "params": [list(p) for p in cell.build_params + cell.render_params],
             "code": code, "truth": truth_key, "format": store.RECORD_FORMAT}
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()[:24]


def cell_identity(cell: Cell, matrix: Matrix) -> str:
    spp = cell.spp_or(matrix.spp)
    truth = {"spp": spp, "seed": matrix.seed, "estimator": matrix.estimator} if spp else None
    return store.identity(cell.scene_path, cell.image_size, cell.method, cell.params, truth)


def _say(message: str) -> None:
    print(f"penumbra: {message}", file=sys.stderr)


def _timing(runs: list[list]) -> list[dict]:
    """Stage records of a cold run followed by warm runs -> per-stage summary."""
    cold, warm = runs[0], runs[1:]
    out = []
    for i, st in enumerate(cold):
        w = np.array([r[i].seconds for r in warm]) if warm else np.array([st.seconds])
        out.append({"name": st.name, "cold": st.seconds, "warm_median": float(np.median(w)),
                    "warm_min": float(w.min()), "warm_max": float(w.max()), "bytes": int(warm[-1][i].bytes if warm
                                                                                          else st.bytes),
                    "detail": (warm[-1][i] if warm else st).detail})
    return out


def nonfinite_counts(images: dict) -> dict[str, int]:
    """Non-finite values per output array (pixels with at least one)."""
    out = {}
    for name in ("radiance", "irradiance", "visibility"):
        if name in images:
            a = np.asarray(images[name])
            bad = ~np.isfinite(a)
            n = int((bad.any(axis=-1) if a.ndim == 3 else bad).sum())
            if n:
                out[name] = n
    return out


def _remove_old_formats(out: Path) -> None:
    """Records of another format cannot be trusted or migrated: they go,
    with a message, and their cells are recomputed."""
    old = []
    for p in sorted((out / "records").glob("*.json")):
        try:
            if not p.is_file() or p.stat().st_size > store.MAX_RECORD_BYTES:
                continue
            fmt = json.loads(p.read_bytes().decode("utf-8")).get("format", 1)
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
    grids; an intact file of the same content is kept (the bytes are
    deterministic, so its checksum is the one earlier records hold)."""
    arrays = {"exact_radiance": exact["radiance"], "exact_visibility": exact["visibility"], "valid": exact["valid"]}
    if truth is not None:
        arrays.update({"truth_radiance": truth["mean"]["radiance"], "truth_visibility": truth["mean"]["visibility"],
                       "truth_radiance_var": truth["var"]["radiance"]})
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


def run_matrix(matrix: Matrix, out: Path, force: bool = False) -> dict:
    """Run every cell of ``matrix`` not validly recorded in ``out`` (all of
    them with ``force``). Holds the store's lock throughout: a second run on
    the same store is refused (``LockedError``) instead of repeating work."""
    from reference.cache import get_truth, truth_key as make_truth_key, truth_settings

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise store.StoreError(f"{out}: is a file, not a result folder")
    out.mkdir(parents=True, exist_ok=True)
    with file_lock(out / ".lock", wait=False, what=f"result store {out}"):
        remove_stale_temps(out)  # the lock is ours: any temp file is a killed writer's
        _remove_old_formats(out)
        run_id = f"{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}-{secrets.token_hex(2)}"
        write_json(out / "runs" / f"run-{run_id}.json", {"matrix": matrix.name, "matrix_file": matrix.source,
                                                         "provenance": provenance(), "cells": len(matrix.cells)})
        write_json(out / "metrics.json", metric_registry.registry())
        dropped = store.plan(out, matrix.name, matrix.source, [cell_identity(c, matrix) for c in matrix.cells])
        if dropped:
            _say(f"{out}: removed {dropped} record(s) of cells matrix {matrix.name} no longer has")
        summary = _run_cells(matrix, out, force, run_id, get_truth, make_truth_key, truth_settings)
        table = store.write_table(out)
    return {**summary, "table": str(table), "run_id": run_id}


def _run_cells(matrix, out, force, run_id, get_truth, make_truth_key, truth_settings) -> dict:
    progress = Progress(len(matrix.cells), label=f"run {matrix.name}")
    done = skipped = failed = 0
    codes: dict[str, tuple[str, list[str]]] = {}
    by_scene = groupby(matrix.cells, key=lambda c: (c.scene_path, c.image_size, c.spp_or(matrix.spp)))
    for (scene_path, size, spp), scene_cells in by_scene:
        scene_cells = list(scene_cells)
        scene = load_scene(REPO / scene_path if not Path(scene_path).is_absolute() else scene_path)
        if size:
            scene = scene.with_resolution(size, size)
        settings = truth_settings(spp, matrix.seed, estimator=matrix.estimator) if spp else None
        truth_key = make_truth_key(scene, settings) if spp else None
        if "exact" not in codes:
            codes["exact"] = cell_code("exact")
        # the truth and exact images of this scene, shared by its cells (for the report's image grids)
        ref_key = hashlib.sha256(json.dumps([scene.content_hash(), truth_key, codes["exact"][0]]).encode()) \
            .hexdigest()[:24]
        keys, todo, kept = {}, [], []
        for c in scene_cells:
            if c.method not in codes:
                codes[c.method] = cell_code(c.method)
            keys[c] = cell_key(scene.content_hash(), c, codes[c.method][0], truth_key)
            record, why = store.valid_record(out, cell_identity(c, matrix), keys[c])
            if record is not None and not force:
                kept.append(record)
                continue
            if why and why != "stale":
                _say(f"{store.record_path(out, cell_identity(c, matrix))}: {why}; recomputing")
            todo.append(c)
        skipped += len(scene_cells) - len(todo)
        kept_reference = next((r["reference_arrays"] for r in kept if r.get("reference_arrays")), None)
        reference_problem = store.file_problem(out, kept_reference) if kept_reference else None
        if reference_problem:
            _say(f"{scene.name} {scene.camera.width}x{scene.camera.height}: {reference_problem}; rewriting it")
        if not todo and not reference_problem:
            done += len(scene_cells)
            progress.update(done, item=f"{scene.name} (done before)")
            continue
        progress.update(done, item=f"{scene.name}: preparing, truth {spp} spp")
        prepared = prepare(scene)
        if not prepared.gbuffer.count:
            raise store.StoreError(f"{scene.source}: camera: sees no surface at {scene.camera.width}x"
                                   f"{scene.camera.height} (every pixel misses the scene): nothing to score")
        truth = noise_floor = None
        if spp:
            t, truth_key, _, _ = get_truth(scene, spp, matrix.seed, estimator=matrix.estimator)
            truth = {"mean": t.mean, "var": t.var, "valid": t.valid}
            noise_floor = t.noise_floor()
        exact = run_method("exact", prepared).images
        if kept_reference and not reference_problem:
            reference = kept_reference  # intact: the kept records' checksum of it stays right
        else:
            reference = _reference_arrays(out, ref_key, exact, truth)
            for r in kept:  # their numbers stand; only the shared image file was rewritten
                if r.get("reference_arrays") and r["reference_arrays"] != reference:
                    r["reference_arrays"] = reference
                    store.write_record(out, r)
        for (method, build_params), cells in groupby(todo, key=lambda c: (c.method, c.build_params)):
            cells = list(cells)
            progress.update(done, item=cells[0].label())
            builds = []
            method_obj, reason = None, None
            for _ in range(1 + matrix.repeats):
                method_obj, render_defaults, records, reason = build_method(method, prepared, dict(build_params))
                if method_obj is None:
                    break
                builds.append(records)
            for c in cells:
                progress.update(done, item=c.label())
                record = _base_record(run_id, matrix, c, scene, keys[c], codes[method], truth_key, spp, noise_floor)
                if method_obj is None:
                    record.update({"reason": reason, "stages": [], "warnings": [], "info": {}})
                else:
                    failure = _run_cell(record, method, method_obj, prepared, builds, c, matrix.repeats, exact,
                                        truth, out, reference)
                    failed += failure is not None
                    if failure:
                        _say(f"{c.label()}: FAILED: {failure}")
                store.write_record(out, record)
                done += 1
                progress.update(done, item=c.label())
    progress.close()
    return {"cells": len(matrix.cells), "skipped": skipped, "failed": failed}


def _run_cell(record, method, method_obj, prepared, builds, c, repeats, exact, truth, out, reference) -> str | None:
    """Render, time and score one cell into ``record``; returns the failure
    (non-finite output or metric) or None."""
    renders = []
    shading = None
    for _ in range(1 + repeats):
        shading, records = render_method(method_obj, prepared, dict(c.render_params))
        renders.append(records)
    result = result_from(method, method_obj, prepared, shading, builds[-1] + renders[-1])
    build_t = _timing(builds) if builds[0] else []
    render_t = _timing(renders)
    for st in build_t:
        st["kind"] = "build"
    for st in render_t:
        st["kind"] = "render"
    stages = build_t + render_t
    record.update({
        "reason": None, "stages": stages, "warnings": result.warnings, "info": result.info,
        "build_seconds": sum(s["warm_median"] for s in build_t),
        "render_seconds": sum(s["warm_median"] for s in render_t),
        "cold_seconds": sum(s["cold"] for s in stages),
        "bytes_total": sum(s["bytes"] for s in stages),
        "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
    })
    record["total_seconds"] = record["build_seconds"] + record["render_seconds"]
    bad = nonfinite_counts(result.images)
    if bad:
        record["failure"] = "non-finite output: " + ", ".join(f"{k} in {n} pixel(s)" for k, n in bad.items())
        return record["failure"]
    scores = metric_registry.compute(result.images, exact, truth)
    bad_scores = sorted(k for k, v in scores.items() if not np.isfinite(v))
    if bad_scores:
        record["failure"] = f"non-finite metric(s): {', '.join(bad_scores[:4])}"
        return record["failure"]
    record.update(scores)
    arrays = {"radiance": result.images["radiance"], "visibility": result.images["visibility"],
              "valid": result.images["valid"]}
    data = npz_bytes(arrays)
    path = store.array_path(out, record["identity"])
    write_bytes(path, data)
    record["arrays"] = {"file": path.relative_to(out).as_posix(), "sha256": sha256(data)}
    record["reference_arrays"] = reference
    return None


def _base_record(run_id, matrix, c: Cell, scene, key, code, truth_key, spp, noise_floor) -> dict:
    return {"identity": cell_identity(c, matrix), "key": key, "run_id": run_id, "matrix": matrix.name, "group": c.group,
            "scene": scene.name, "scene_path": c.scene_path, "scene_hash": scene.content_hash(),
            "image_size": [scene.camera.width, scene.camera.height], "pixels_total": scene.camera.width *
            scene.camera.height, "triangles": scene.triangle_count, "curved": scene.has_curved_surfaces,
            "method": c.method, "params": c.params, "given_params": dict(c.given), "build_params": dict(c.build_params),
            "render_params": dict(c.render_params), "label": c.label(), "method_source": code[0],
            "code_files": code[1], "truth_key": truth_key, "truth_spp": spp, "truth_noise_floor": noise_floor,
            "truth_estimator": matrix.estimator if spp else None,
            "failure": None, "created": time.strftime("%Y-%m-%dT%H:%M:%S")}
