"""On-disk cache of ground-truth renders, keyed by everything that changes
them: scene hash, truth settings (spp, seed, estimator, sampler, replicates,
lobe sampling, light model),
the Mitsuba and drjit versions and variant, and the hash of every project
module the truth runs (``infra.code_hash`` of ``reference.cache``: this
package and the ``methods/`` modules it calls — scene, camera rays, ray
casting, Mitsuba conversion).

Each entry is ``<key>.npz`` plus ``<key>.json`` holding the npz's SHA-256;
both are written atomically, the JSON last. A missing, partial or corrupt
entry (checksum mismatch, unreadable file, a JSON that is not an object) is
named on stderr and re-rendered, never used.

Concurrency: a render of one key holds ``.locks/<key>.lock``, so a second process
asking for the same truth waits and then reads it instead of rendering it
again; ``manifest.json`` is rebuilt from the entries' JSON files under the
folder's lock, so parallel writers cannot drop each other's lines. A cache
folder that cannot be written keeps the rendered truth in memory only,
with a warning."""

from __future__ import annotations

import hashlib
import json
import os
import sys
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from infra.atomic import file_lock, npz_bytes, remove_stale_temps, sha256, write_bytes, write_json
from infra.code_hash import code_hash
from methods.in_plane import light_in_plane_warning
from methods.mitsuba_backend import versions
from infra.paths import DEFAULT_TRUTH_CACHE, truth_cache_dir
from methods.scene import Scene

from .truth import (DEFAULT_ESTIMATOR, DEFAULT_REPLICATES, DEFAULT_SAMPLER, OUTPUTS, POLYGON_REPLICATES, Truth,
                    light_sampling, render_truth)

DEFAULT_CACHE = DEFAULT_TRUTH_CACHE
# no write of an entry takes this long: older temp files are a killed writer's
STALE_TEMP_SECONDS = 3600.0


def cache_dir() -> Path:
    return truth_cache_dir()


def source_hash() -> tuple[str, list[str]]:
    """Hash and file list of the code the truth runs."""
    return code_hash(["reference.cache"])


def truth_settings(spp: int, seed: int, estimator: str = DEFAULT_ESTIMATOR, sampler: str = DEFAULT_SAMPLER,
                   batches: int | None = None, light_model: str = "line", tube_radius: float | None = None,
                   lobe_sampling: bool = True, light_kind: str = "line") -> dict:
    """The canonical settings of a truth render (every one is in its key).
    ``batches`` is the number of independent replicates (default per
    estimator); ``sampler`` and ``lobe_sampling`` only mean something for
    the estimator that uses them, and are fixed otherwise. ``light_kind``
    (the scene's): a polygon light's truth is ``reference.polygon_truth``'s,
    with its own description and default replicates (``POLYGON_REPLICATES``)."""
    stratified = estimator == "stratified"
    return {"spp": int(spp), "seed": int(seed), "estimator": estimator,
            "sampler": "independent" if stratified else sampler,
            "batches": int(batches if batches is not None else POLYGON_REPLICATES if light_kind == "polygon"
                           else DEFAULT_REPLICATES.get(estimator, 16)),
            "light_model": light_model, "tube_radius": tube_radius,
            "lobe_sampling": bool(lobe_sampling and stratified),
            "light_sampling": light_sampling(light_kind, light_model, lobe_sampling and stratified)}


def truth_key(scene: Scene, settings: dict) -> str:
    v = versions()
    ident = {"scene_hash": scene.content_hash(), "settings": settings, "mitsuba": v["mitsuba"],
             "drjit": v["drjit"], "variant": v["variant"], "code": source_hash()[0]}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:32]


def _warn(message: str) -> None:
    print(f"penumbra: {message}", file=sys.stderr)


def _load(npz: Path, meta_path: Path) -> Truth | None:
    if not (npz.is_file() and meta_path.is_file()):
        return None
    try:
        meta = json.loads(meta_path.read_bytes().decode("utf-8"))
        if not isinstance(meta, dict):
            raise ValueError(f"{meta_path.name} holds a JSON {type(meta).__name__}, not an object")
        data = npz.read_bytes()
        if sha256(data) != meta["sha256"]:
            _warn(f"cached truth {npz} fails its checksum; re-rendering")
            return None
        import io

        with np.load(io.BytesIO(data)) as z:
            mean = {k: z[f"mean_{k}"] for k in OUTPUTS}
            var = {k: z[f"var_{k}"] for k in OUTPUTS}
            resolution = {k: z[f"res_{k}"] for k in OUTPUTS}
            valid = z["valid"]
        return Truth(mean, var, valid, meta["settings"]["spp"], meta["seconds"], meta["settings"], resolution)
    except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError, RecursionError) as exc:  # deep JSON too
        _warn(f"cached truth {npz} is unreadable ({exc}); re-rendering")
        return None


def _writable(directory: Path) -> str | None:
    """None when entries can be written to ``directory``, else why not."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = directory / f".probe-{os.getpid()}.tmp"
        probe.write_bytes(b"")
        probe.unlink()
        return None
    except OSError as exc:
        return exc.strerror or str(exc)


def render_with(scene: Scene, settings: dict, progress=None, prebuilt=None) -> Truth:
    """Render the truth of ``settings`` (``truth_settings``): what a cache
    miss runs, here or on a worker of a distributed run. Warns (stderr)
    where the light lies in a surface's plane: float32 shadow rays are
    unreliable there (``methods.in_plane.light_in_plane_warning``; a polygon
    light casts no shadow rays)."""
    caveat = light_in_plane_warning(scene) if scene.light_kind == "line" else None
    if caveat:
        _warn(f"warning: truth of {scene.name}: {caveat}")
    return render_truth(scene, settings["spp"], settings["seed"], sampler=settings["sampler"],
                        light_model=settings["light_model"], tube_radius=settings["tube_radius"],
                        batches=settings["batches"], progress=progress, estimator=settings["estimator"],
                        lobe_sampling=settings["lobe_sampling"], prebuilt=prebuilt)


def cached_truth(scene: Scene, settings: dict, directory: Path | None = None) -> tuple[Truth | None, str, Path]:
    """The cached truth of ``settings`` if a valid entry exists (no render)."""
    directory = Path(directory) if directory else cache_dir()
    key = truth_key(scene, settings)
    npz = directory / f"{key}.npz"
    return _load(npz, directory / f"{key}.json"), key, npz


def store_truth(scene: Scene, settings: dict, truth: Truth, directory: Path | None = None) -> bool:
    """Write a truth rendered elsewhere (a worker) into the cache; False,
    with a warning, where the cache cannot be written."""
    directory = Path(directory) if directory else cache_dir()
    why_not = _writable(directory)
    if why_not:
        _warn(f"truth cache {directory} cannot be written ({why_not}): the truth is kept in memory only")
        return False
    key = truth_key(scene, settings)
    with file_lock(directory / ".locks" / f"{key}.lock", wait=True, what=f"truth {key}"):
        stored = _store(directory, key, scene, settings, truth)
    if stored:
        _write_manifest(directory)
    return stored


def _store(directory: Path, key: str, scene: Scene, settings: dict, truth: Truth) -> bool:
    arrays = {f"mean_{k}": v for k, v in truth.mean.items()}
    arrays.update({f"var_{k}": v for k, v in truth.var.items()})
    arrays.update({f"res_{k}": v for k, v in truth.resolution.items()})
    arrays["valid"] = truth.valid
    data = npz_bytes(arrays)
    code, files = source_hash()
    meta = {"key": key, "scene": scene.name, "scene_hash": scene.content_hash(), "settings": settings,
            "seconds": truth.seconds, "noise_floor": truth.noise_floor(), "sha256": sha256(data),
            "versions": versions(), "code": code, "code_files": files}
    try:
        write_bytes(directory / f"{key}.npz", data)
        write_json(directory / f"{key}.json", meta)
    except OSError as exc:
        _warn(f"truth cache {directory}: cannot store {key} ({exc.strerror or exc}); kept in memory only")
        return False
    return True


def get_truth(scene: Scene, spp: int, seed: int = 0, force: bool = False, progress=None,
              directory: Path | None = None, **settings_kw) -> tuple[Truth, str, Path, bool]:
    """The truth for ``scene``: from the cache when a valid entry exists,
    else rendered and stored. Returns ``(truth, key, npz path, from_cache)``."""
    directory = Path(directory) if directory else cache_dir()
    settings = truth_settings(spp, seed, light_kind=scene.light_kind, **settings_kw)
    key = truth_key(scene, settings)
    npz, meta_path = directory / f"{key}.npz", directory / f"{key}.json"
    why_not = _writable(directory)
    if why_not:
        _warn(f"truth cache {directory} cannot be written ({why_not}): the truth is kept in memory only")
    else:
        remove_stale_temps(directory, STALE_TEMP_SECONDS)
    lock = nullcontext() if why_not else file_lock(directory / ".locks" / f"{key}.lock", wait=True, what=f"truth {key}")
    with lock:
        if not force:
            cached = _load(npz, meta_path)
            if cached is not None:
                return cached, key, npz, True
        truth = render_with(scene, settings, progress)
        if why_not or not _store(directory, key, scene, settings, truth):
            return truth, key, npz, False
    _write_manifest(directory)
    return truth, key, npz, False


MANIFEST_FIELDS = ("scene", "scene_hash", "settings", "seconds", "noise_floor", "sha256")


def _write_manifest(directory: Path) -> None:
    """``manifest.json``: every entry whose JSON reads, rebuilt from those
    files under the folder lock (never a read-modify-write of itself)."""
    with file_lock(directory / ".lock", wait=True, what=f"truth cache {directory}"):
        manifest = {}
        for p in sorted(directory.glob("*.json")):
            if p.name == "manifest.json":
                continue
            try:
                meta = json.loads(p.read_bytes().decode("utf-8"))
                entry = {k: meta[k] for k in MANIFEST_FIELDS}
            except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError, RecursionError):
                continue  # a corrupt entry is not listed; the next get_truth of it re-renders
            entry["file"] = f"{p.stem}.npz"
            manifest[p.stem] = entry
        write_json(directory / "manifest.json", manifest)
