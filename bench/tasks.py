"""The units of work of a matrix run: inputs in (the scene object with its
geometry, settings, images), results out (records' fields and arrays).
They touch no file of the store, so they run the same in-process or on a
Dask worker that cannot see the client's filesystem. They are not pure:
each keeps per-process caches (the last scenes prepared, ``_PREPARED``; the
build groups in progress, ``_BUILT``; its own code hashes, ``_OWN``) and
sets ``PENUMBRA_MI_VARIANT`` in ``os.environ`` (below).

- ``truth``: one Mitsuba truth render of a (scene, size, truth settings);
- ``exact``: the exact clipping images of a scene (every error is also
  taken against them);
- ``cell``: one render setting of a method: cold and warm render timings,
  metrics against exact and truth, the arrays. The method's build is shared
  by the settings of its build group: the first ``cell`` of a group in a
  process builds it (one cold build, ``repeats`` warm ones, timed) and keeps
  it, the group's next settings in that process reuse it (``_built``).

Each sets the Mitsuba variant it is given first, so a worker pool runs what
the client asked for (e.g. ``cuda_ad_rgb`` on GPU workers).

Each carries the client's hash of the code it runs (``code``). On a Dask
worker, ``require_code`` compares it with the worker's own hash of the same
modules, taken from the worker's files by the same function, and refuses the
task (``CodeMismatch``) when they differ, or when the worker's files changed
on disk after it loaded them (it would run the code it loaded, not the
files'). In-process the client's hash is this process's own: nothing to
compare. A cell's record stores the hash of the code that ran (``ran_code``)."""

from __future__ import annotations

import os
import platform
import resource
import socket
import time

from infra.paths import REPO_ROOT

CODE_PACKAGES = ("infra", "methods", "reference", "results", "bench", "reports", "cli")  # infra.code_hash.PACKAGES


def _file_state(path) -> tuple | None:
    """What tells an edit of a file cheaply: modification time (ns), size and inode."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_mtime_ns, st.st_size, st.st_ino


def _project_state() -> dict:
    return {str(f): _file_state(f) for pkg in CODE_PACKAGES for f in (REPO_ROOT / pkg).rglob("*.py")}


# the project's files as this process found them before it imported any of its code but ``infra.paths``
# (a worker imports this module first, to unpickle its first task): the code it runs is these files'
_LOADED = _project_state()

import numpy as np  # noqa: E402 (after the snapshot above)

from results import metrics as metric_registry  # noqa: E402
from . import timing as harness  # noqa: E402
from .timing import jit_tracking  # noqa: E402


def _use_variant(variant: str | None) -> None:
    if variant:
        os.environ["PENUMBRA_MI_VARIANT"] = variant


def _code_of(spec: tuple) -> tuple[str, list[str]]:
    """Hash and files of the code a task of ``spec`` runs, by the client's
    own functions: ``("cell", method)`` (``bench.runner.cell_code``, the
    exact task's too) or ``("truth",)`` (``reference.cache.source_hash``)."""
    if spec[0] == "truth":
        from reference.cache import source_hash

        return source_hash()
    from .runner import cell_code

    return cell_code(spec[1])


_OWN: dict = {}  # spec -> (hash, {file: state}): this process's hash of its own code, while its files are unchanged


def _worker_address() -> str | None:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return None  # in-process


def own_code(spec: tuple, expected: str | None = None) -> str:
    """This process's hash of the code of ``spec``, from its own files,
    computed once per process and spec; raises ``CodeMismatch`` (naming the
    client's hash ``expected``) when one of those files changed on disk after
    this process loaded its code (a ``stat`` of each file per call tells it;
    the hash itself is not redone)."""
    from .executors import CodeMismatch

    cached = _OWN.get(spec)
    if cached is not None:
        files = cached[1]
        changed = sorted(f for f, state in files.items() if _file_state(f) != state)
    else:
        digest, rel = _code_of(spec)
        files = {str(REPO_ROOT / r): _file_state(REPO_ROOT / r) for r in _project_files(rel)}
        changed = sorted(f for f, state in files.items() if _LOADED.get(f) != state)
        if not changed:
            _OWN[spec] = cached = (digest, files)
    if changed:
        now = _code_of(spec)[0]
        names = ", ".join(os.path.relpath(f, REPO_ROOT) for f in changed[:3]) + (" ..." if len(changed) > 3 else "")
        loaded = f"code {cached[0]}" if cached is not None else "its older code"
        raise CodeMismatch(f"worker {_worker_address() or os.getpid()} ({REPO_ROOT}): {names} changed on disk after "
                           f"it loaded them: it would run {loaded}, not its files' {now}"
                           + (f" (the client's code is {expected})" if expected else "")
                           + ": restart the worker; nothing of this task was recorded")
    return cached[0]


def _project_files(rel: list[str]) -> list[str]:
    """The files of ``rel`` (paths from ``code_hash``) in the project's packages: the ones this process
    snapshotted (a method a test module registers is hashed too, but not watched)."""
    return [r for r in rel if r.split("/")[0] in CODE_PACKAGES]


def require_loaded(rel: list[str]) -> None:
    """Refuses (``CodeMismatch``) when one of the files ``rel`` (a key's
    code, as ``code_hash`` lists it) changed on disk after this process
    loaded the project's code: its key would name the files' code, not the
    code this process runs (its harness at least, and in-process every
    cell's). A ``penumbra run`` hashes what it has just loaded; a long
    Python session that edits files and runs again is stopped here."""
    from .executors import CodeMismatch

    changed = [r for r in _project_files(rel) if _LOADED.get(str(REPO_ROOT / r)) != _file_state(REPO_ROOT / r)]
    if changed:
        names = ", ".join(changed[:3]) + (" ..." if len(changed) > 3 else "")
        raise CodeMismatch(f"this process (pid {os.getpid()}) loaded {names} before it changed on disk: its records "
                           "would be keyed by code it does not run: start a new process")


def require_code(spec: tuple, expected: str | None) -> str:
    """The hash of the code that runs this task: on a Dask worker its own
    (``own_code``), refused with ``CodeMismatch`` unless it is the client's
    ``expected``; in-process, ``expected`` (the client is this process)."""
    from .executors import CodeMismatch

    address = _worker_address()
    if address is None or expected is None:
        return expected
    mine = own_code(spec, expected)
    if mine != expected:
        what = f"method {spec[1]}" if spec[0] == "cell" else "the truth"
        raise CodeMismatch(f"worker {address} runs code {mine} for {what} (its checkout: {REPO_ROOT}), the client's "
                           f"code is {expected}: start the workers from the client's code (or the client from "
                           "theirs); nothing of this task was recorded")
    return mine


def worker_identity() -> dict:
    """Where a task ran: host, CPU, cores, and the Dask worker if any."""
    from .provenance import machine

    info = {"host": socket.gethostname(), "pid": os.getpid(), **{k: v for k, v in machine().items()
                                                                 if k in ("cpu", "cores", "memory_bytes")}}
    info["worker"] = _worker_address()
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


def truth(scene, settings: dict, variant: str | None = None, code: str | None = None):
    from reference.cache import render_with

    require_code(("truth",), code)
    _use_variant(variant)
    return render_with(scene, settings)


def exact(scene, variant: str | None = None, code: str | None = None) -> dict:
    """The analytic reference's images of ``scene``: exact clipping for a line light, the reference method its
    light kind names otherwise (``methods.registry.reference_method``)."""
    from methods.registry import reference_method
    from methods.run import run_method

    from results.store import StoreError

    reference = reference_method(scene.light_kind)
    require_code(("cell", reference), code)
    _use_variant(variant)
    prepared = prepared_scene(scene)
    if not prepared.gbuffer.count:
        raise StoreError(f"{scene.source}: camera: sees no surface at {scene.camera.width}x{scene.camera.height} "
                         "(every pixel misses the scene): nothing to score")
    images = run_method(reference, prepared).images
    return {k: images[k] for k in ("radiance", "visibility", "valid")}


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


_BUILT: dict = {}  # the build groups in progress in this process, oldest first: key -> (method object, timings, reason)
# A Dask worker takes the next task it holds as soon as one ends, before the scheduler has sent it the group's
# next cell (resource-restricted tasks are sent to workers eagerly), so two groups' cells alternate there: a
# few builds are kept, each until its group's last cell, so that every group is built once per worker.
_BUILT_KEEP = 3


def _built(prepared, method: str, build_params: tuple, repeats: int, group,
           min_seconds: float | None = None) -> tuple[tuple, bool]:
    """The build of ``method`` for build group ``group`` (the run's token
    for it and the scene's content hash), built here once: one cold build,
    then ``repeats`` calibrated samples of warm builds (``bench.timing.sampled``:
    each sample >= 0.2 s of runs), the last one kept; ``((method object or
    None, the samples (``bench.timing.Sampled``) or None, reason), reused)``. At most ``_BUILT_KEEP`` builds
    are kept per process (the oldest goes before a new one is made; a group
    whose build went is built again, and its record says so), and the
    group's last cell drops its own (``_drop``)."""
    from methods.run import build_method

    key = (group, method, build_params, repeats)
    if key in _BUILT:
        return _BUILT[key], True
    while len(_BUILT) >= _BUILT_KEEP:
        _BUILT.pop(next(iter(_BUILT)))
    def build():
        built, _, records, _why = build_method(method, prepared, dict(build_params))
        return built, records

    with jit_tracking():  # the cold build's compilation, per stage (methods.jit)
        method_obj, _, build_cold, reason = build_method(method, prepared, dict(build_params))
    # a build without stages (nothing to time) is not repeated
    built = harness.sampled(build, repeats, min_seconds, cold=(method_obj, build_cold)) if method_obj is not None and build_cold \
        else None
    method_obj = built.value if built is not None else method_obj
    _BUILT[key] = (method_obj, built, reason)
    return _BUILT[key], False


def _drop(method: str, build_params: tuple, repeats: int, group) -> None:
    _BUILT.pop((group, method, build_params, repeats), None)


def cell(scene, method: str, build_params: tuple, render_params: tuple, repeats: int, exact_images: dict,
         truth_render=None, variant: str | None = None, code: str | None = None, group=None, after=None,
         last: bool = True, min_seconds: float | None = None) -> dict:
    """One render setting of a build group: the group's build (``_built``:
    made by the group's first cell in this process, reused by the next),
    then ``render_params`` rendered cold and sampled warm, scored
    against ``exact_images`` and ``truth_render`` (a ``reference.truth.Truth``
    or None). ``after`` (the group's previous cell, ignored) only orders the
    group's cells, so that Dask runs them one after another where the build
    is; ``last``: the group's last cell, after which the build goes. The
    render is timed in ``repeats`` calibrated samples (``bench.timing``).
    Returns ``{"fields": ..., "arrays": ... | None}``.

    Every record of a group carries the stages of the build its render
    used, cold and warm as measured when it was built; ``build_reused`` says
    whether this cell built it (False) or found it built (True)."""
    from methods.run import render_method, result_from

    ran_code = require_code(("cell", method), code)
    _use_variant(variant)
    prepared = prepared_scene(scene)
    truth_images = None if truth_render is None else {"mean": truth_render.mean, "var": truth_render.var,
                                                       "valid": truth_render.valid}
    where = worker_identity()
    group = (group, scene.content_hash())
    min_seconds = harness.min_sample_seconds(min_seconds)  # the environment's, else the matrix's, else 0.2 s
    started = time.perf_counter()
    (method_obj, built, reason), reused = _built(prepared, method, tuple(build_params), repeats, group, min_seconds)
    built_at = time.perf_counter()
    if last:
        _drop(method, tuple(build_params), repeats, group)  # this cell holds it to the end
    if method_obj is None:
        return {"fields": {"reason": reason, "stages": [], "warnings": [], "info": {}, "work": None,
                           "ran_on": where, "ran_code": ran_code, "build_reused": reused}, "arrays": None}
    rendered = harness.sampled(lambda: render_method(method_obj, prepared, dict(render_params)), repeats, min_seconds)
    rendered_at = time.perf_counter()
    result = result_from(method, method_obj, prepared, rendered.value, (built.last if built else []) + rendered.last)
    build_t = harness.stage_summaries(built) if built is not None else []
    render_t = harness.stage_summaries(rendered)
    for st in build_t:
        st["kind"] = "build"
    for st in render_t:
        st["kind"] = "render"
    stages = build_t + render_t
    fields = {
        "reason": None, "stages": stages, "warnings": result.warnings, "info": result.info, "ran_on": where,
        "ran_code": ran_code, "build_reused": reused,
        "work": result.work.as_dict(),  # one build + one render (methods.work), the same cold or warm
        "build_seconds": sum(s["warm_median"] for s in build_t),
        "render_seconds": sum(s["warm_median"] for s in render_t),
        **harness.record_fields(build_t, render_t, min_seconds),  # the samples and their intervals (bench.timing)
        "cold_seconds": sum(s["cold"] for s in stages),
        # of which Dr.Jit's code generation and compilation (methods.jit): the cold time's part that a warm
        # process or a filled kernel cache does not pay
        "jit_seconds": sum(s["cold_jit"].get("jit_seconds", 0.0) for s in stages),
        "bytes_total": sum(s["bytes"] for s in stages),
        "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
    }
    fields["total_seconds"] = fields["build_seconds"] + fields["render_seconds"]
    bad = nonfinite_counts(result.images)
    if bad:
        fields["failure"] = "non-finite output: " + ", ".join(f"{k} in {n} pixel(s)" for k, n in bad.items())
        return {"fields": fields, "arrays": None}
    scores = metric_registry.compute(result.images, exact_images, truth_images)
    # where the cell's wall time went: its build (cold, warm-up and samples; ~0 where the group's earlier cell
    # built it), its render likewise, and its scoring (the metrics, FLIP the largest part)
    fields["phase_seconds"] = {"build": built_at - started, "render": rendered_at - built_at,
                               "score": time.perf_counter() - rendered_at}
    bad_scores = sorted(k for k, v in scores.items() if not np.isfinite(v))
    if bad_scores:
        fields["failure"] = f"non-finite metric(s): {', '.join(bad_scores[:4])}"
        return {"fields": fields, "arrays": None}
    fields.update(scores)
    fields["metric_fields"] = sorted(scores)  # what a re-score replaces (results.rescore)
    return {"fields": fields, "arrays": {k: result.images[k] for k in ("radiance", "visibility", "valid")}}
