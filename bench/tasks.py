"""The units of work of a matrix run, as pure functions: inputs in (the
scene object with its geometry, settings, images), results out (records'
fields and arrays). They touch no file, so they run the same in-process or
on a Dask worker that cannot see the client's filesystem.

- ``truth``: one Mitsuba truth render of a (scene, size, truth settings);
- ``exact``: the exact clipping images of a scene (every error is also
  taken against them);
- ``cells``: one build of a method and every render setting that shares
  it: cold and warm timings, metrics against exact and truth, the arrays.

Each sets the Mitsuba variant it is given first, so a worker pool runs what
the client asked for (e.g. ``cuda_ad_rgb`` on GPU workers)."""

from __future__ import annotations

import os
import platform
import resource
import socket

import numpy as np

from . import metrics as metric_registry


def _use_variant(variant: str | None) -> None:
    if variant:
        os.environ["PENUMBRA_MI_VARIANT"] = variant


def worker_identity() -> dict:
    """Where a task ran: host, CPU, cores, and the Dask worker if any."""
    from .provenance import machine

    info = {"host": socket.gethostname(), "pid": os.getpid(), **{k: v for k, v in machine().items()
                                                                 if k in ("cpu", "cores", "memory_bytes")}}
    try:
        from distributed import get_worker

        info["worker"] = get_worker().address
    except (ImportError, ValueError):
        info["worker"] = None  # in-process
    info["platform"] = platform.platform()
    return info


_PREPARED: dict = {}  # the last scenes prepared in this process (a worker serves one scene's cells in a row)
_PREPARED_KEEP = 2


def prepared_scene(scene):
    """``methods.run.prepare(scene)``, reused for the next task of the same
    scene in this process (the G-buffer and ray caster are not picklable,
    so each worker prepares its own)."""
    from methods.run import prepare

    key = scene.content_hash()
    if key not in _PREPARED:
        while len(_PREPARED) >= _PREPARED_KEEP:
            _PREPARED.pop(next(iter(_PREPARED)))
        _PREPARED[key] = prepare(scene)
    return _PREPARED[key]


def truth(scene, settings: dict, variant: str | None = None):
    from reference.cache import render_with

    _use_variant(variant)
    return render_with(scene, settings)


def exact(scene, variant: str | None = None) -> dict:
    from methods.run import run_method

    from .store import StoreError

    _use_variant(variant)
    prepared = prepared_scene(scene)
    if not prepared.gbuffer.count:
        raise StoreError(f"{scene.source}: camera: sees no surface at {scene.camera.width}x{scene.camera.height} "
                         "(every pixel misses the scene): nothing to score")
    images = run_method("exact", prepared).images
    return {k: images[k] for k in ("radiance", "visibility", "valid")}


def timing(runs: list[list]) -> list[dict]:
    """Stage records of a cold run followed by warm runs -> per-stage summary."""
    cold, warm = runs[0], runs[1:]
    out = []
    for i, st in enumerate(cold):
        w = np.array([r[i].seconds for r in warm]) if warm else np.array([st.seconds])
        out.append({"name": st.name, "cold": st.seconds, "warm_median": float(np.median(w)),
                    "warm_min": float(w.min()), "warm_max": float(w.max()),
                    "bytes": int(warm[-1][i].bytes if warm else st.bytes), "detail": (warm[-1][i] if warm else st).detail,
                    "work": (warm[-1][i] if warm else st).work.as_dict()})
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


def cells(scene, method: str, build_params: tuple, render_settings: list[tuple], repeats: int, exact_images: dict,
          truth_render=None, variant: str | None = None) -> list[dict]:
    """Build ``method`` once cold and ``repeats`` times warm, then for each
    render setting render cold and ``repeats`` times warm and score against
    ``exact_images`` and ``truth_render`` (a ``reference.truth.Truth`` or
    None). Returns, per render setting, ``{"fields": ..., "arrays": ... | None}``."""
    from methods.run import build_method, render_method, result_from

    _use_variant(variant)
    prepared = prepared_scene(scene)
    truth_images = None if truth_render is None else {"mean": truth_render.mean, "var": truth_render.var,
                                                       "valid": truth_render.valid}
    where = worker_identity()
    builds, method_obj, reason = [], None, None
    for _ in range(1 + repeats):
        method_obj, _, records, reason = build_method(method, prepared, dict(build_params))
        if method_obj is None:
            break
        builds.append(records)
    results = []
    for render_params in render_settings:
        if method_obj is None:
            results.append({"fields": {"reason": reason, "stages": [], "warnings": [], "info": {}, "work": None,
                                       "ran_on": where}, "arrays": None})
            continue
        renders = []
        shading = None
        for _ in range(1 + repeats):
            shading, records = render_method(method_obj, prepared, dict(render_params))
            renders.append(records)
        result = result_from(method, method_obj, prepared, shading, builds[-1] + renders[-1])
        build_t = timing(builds) if builds[0] else []
        render_t = timing(renders)
        for st in build_t:
            st["kind"] = "build"
        for st in render_t:
            st["kind"] = "render"
        stages = build_t + render_t
        fields = {
            "reason": None, "stages": stages, "warnings": result.warnings, "info": result.info, "ran_on": where,
            "work": result.work.as_dict(),  # one build + one render (methods.work), the same cold or warm
            "build_seconds": sum(s["warm_median"] for s in build_t),
            "render_seconds": sum(s["warm_median"] for s in render_t),
            "cold_seconds": sum(s["cold"] for s in stages),
            "bytes_total": sum(s["bytes"] for s in stages),
            "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
        }
        fields["total_seconds"] = fields["build_seconds"] + fields["render_seconds"]
        bad = nonfinite_counts(result.images)
        if bad:
            fields["failure"] = "non-finite output: " + ", ".join(f"{k} in {n} pixel(s)" for k, n in bad.items())
            results.append({"fields": fields, "arrays": None})
            continue
        scores = metric_registry.compute(result.images, exact_images, truth_images)
        bad_scores = sorted(k for k, v in scores.items() if not np.isfinite(v))
        if bad_scores:
            fields["failure"] = f"non-finite metric(s): {', '.join(bad_scores[:4])}"
            results.append({"fields": fields, "arrays": None})
            continue
        fields.update(scores)
        fields["metric_fields"] = sorted(scores)  # what a re-score replaces (bench.rescore)
        results.append({"fields": fields, "arrays": {k: result.images[k] for k in ("radiance", "visibility", "valid")}})
    return results
