"""``penumbra run``: the benchmark matrix, resumable.

Per (scene, image size): the scene is prepared once, the truth taken from
the cache (or rendered), exact clipping computed once as the analytic
reference. Per (method, build parameters): one cold build and ``repeats``
warm builds; per render parameters: one cold render and ``repeats`` warm
renders of the last build. Stage times are stored cold and warm (median,
min, max). Each finished cell is one atomic record; a rerun skips them."""

from __future__ import annotations

import hashlib
import inspect
import json
import resource
import time
from itertools import groupby
from pathlib import Path

import numpy as np

from methods.registry import get_method
from methods.run import build_method, prepare, render_method, result_from, run_method
from methods.scene_file import load_scene

from . import metrics as metric_registry
from methods.atomic import write_json, write_npz
from .matrix import REPO, Cell, Matrix
from .progress import Progress
from .provenance import provenance
from .store import array_path, has_record, record_path, write_table

METHODS_CORE = REPO / "methods"


def method_source_hash(name: str) -> str:
    """Hash of the method's own module and of the shared core it builds on."""
    h = hashlib.sha256()
    h.update(Path(inspect.getsourcefile(get_method(name))).read_bytes())
    for f in sorted(METHODS_CORE.glob("*.py")):
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def cell_key(scene_hash: str, cell: Cell, source: str, truth_key: str | None) -> str:
    ident = {"scene": scene_hash, "method": cell.method, "params": [list(p) for p in cell.build_params + cell.render_params],
             "source": source, "truth": truth_key}
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()[:24]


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


def run_matrix(matrix: Matrix, out: Path, force: bool = False) -> dict:
    from reference.cache import get_truth

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    run_id = time.strftime("%Y%m%dT%H%M%S")
    write_json(out / f"run-{run_id}.json", {"matrix": matrix.name, "matrix_file": matrix.source,
                                            "provenance": provenance(), "cells": len(matrix.cells)})
    write_json(out / "metrics.json", metric_registry.registry())
    progress = Progress(len(matrix.cells), label=f"run {matrix.name}")
    done = skipped = 0
    by_scene = groupby(matrix.cells, key=lambda c: (c.scene_path, c.image_size, c.spp_or(matrix.spp)))
    sources = {}
    for (scene_path, size, spp), scene_cells in by_scene:
        scene_cells = list(scene_cells)
        scene = load_scene(REPO / scene_path if not Path(scene_path).is_absolute() else scene_path)
        if size:
            scene = scene.with_resolution(size, size)
        keys = {}
        truth_key = None
        if spp:
            from reference.cache import truth_key as tkey, truth_settings

            truth_key = tkey(scene, truth_settings(spp, matrix.seed))
        for c in scene_cells:
            if c.method not in sources:
                sources[c.method] = method_source_hash(c.method)
            keys[c] = cell_key(scene.content_hash(), c, sources[c.method], truth_key)
        todo = [c for c in scene_cells if force or not has_record(out, keys[c])]
        skipped += len(scene_cells) - len(todo)
        if not todo:
            done += len(scene_cells)
            progress.update(done, item=f"{scene.name} (done before)")
            continue
        progress.update(done, item=f"{scene.name}: preparing, truth {spp} spp")
        prepared = prepare(scene)
        truth = None
        noise_floor = None
        if spp:
            t, truth_key, _, _ = get_truth(scene, spp, matrix.seed)
            truth = {"mean": t.mean, "var": t.var, "valid": t.valid}
            noise_floor = t.noise_floor()
        exact = run_method("exact", prepared).images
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
                record = _base_record(run_id, matrix, c, scene, keys[c], sources[method], truth_key,
                                      spp, noise_floor)
                if method_obj is None:
                    record.update({"reason": reason, "stages": [], "warnings": [], "info": {}})
                else:
                    renders = []
                    shading = None
                    for _ in range(1 + matrix.repeats):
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
                    record.update(metric_registry.compute(result.images, exact, truth))
                    arrays = {"radiance": result.images["radiance"], "visibility": result.images["visibility"],
                              "valid": result.images["valid"]}
                    write_npz(array_path(out, keys[c]), arrays)
                    _write_reference_arrays(out, scene, exact, truth)
                write_json(record_path(out, keys[c]), record)
                done += 1
                progress.update(done, item=c.label())
        write_table(out)
    progress.close()
    table = write_table(out)
    return {"cells": len(matrix.cells), "skipped": skipped, "table": str(table), "run_id": run_id}


def _base_record(run_id, matrix, c: Cell, scene, key, source, truth_key, spp, noise_floor) -> dict:
    return {"key": key, "run_id": run_id, "matrix": matrix.name, "group": c.group, "scene": scene.name,
            "scene_path": c.scene_path, "scene_hash": scene.content_hash(),
            "image_size": [scene.camera.width, scene.camera.height], "pixels_total": scene.camera.width *
            scene.camera.height, "triangles": scene.triangle_count, "curved": scene.has_curved_surfaces,
            "method": c.method, "params": c.params, "given_params": dict(c.given), "build_params": dict(c.build_params),
            "render_params": dict(c.render_params), "label": c.label(), "method_source": source,
            "truth_key": truth_key, "truth_spp": spp, "truth_noise_floor": noise_floor,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S")}


def _write_reference_arrays(out: Path, scene, exact: dict, truth: dict | None) -> None:
    """The truth and exact images of a scene once, for the report's image grids."""
    path = Path(out) / "arrays" / f"reference-{scene.name}-{scene.camera.width}x{scene.camera.height}-" \
                                  f"{scene.content_hash()[:12]}.npz"
    if path.is_file():
        return
    arrays = {"exact_radiance": exact["radiance"], "exact_visibility": exact["visibility"], "valid": exact["valid"]}
    if truth is not None:
        arrays.update({"truth_radiance": truth["mean"]["radiance"], "truth_visibility": truth["mean"]["visibility"],
                       "truth_radiance_var": truth["var"]["radiance"]})
    write_npz(path, arrays)
