"""On-disk cache of ground-truth renders, keyed by everything that changes
them: scene hash, truth settings (spp, seed, sampler, batches, light model),
the Mitsuba and drjit versions, and a hash of this package's source.

Each entry is ``<key>.npz`` plus ``<key>.json`` holding the npz's SHA-256;
both are written atomically, the JSON last. A missing, partial or corrupt
entry (checksum mismatch, unreadable file) is re-rendered, never used.
``manifest.json`` lists what is cached."""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

from methods.atomic import write_bytes, write_json
from methods.mitsuba_backend import versions
from methods.scene import Scene

from .truth import DEFAULT_BATCHES, DEFAULT_SAMPLER, OUTPUTS, Truth, render_truth

REPO = Path(__file__).resolve().parent.parent
DEFAULT_CACHE = REPO / "cache" / "reference"


def cache_dir() -> Path:
    return Path(os.environ.get("PENUMBRA_CACHE", DEFAULT_CACHE))


def source_hash() -> str:
    h = hashlib.sha256()
    for f in sorted(Path(__file__).parent.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def truth_settings(spp: int, seed: int, sampler: str = DEFAULT_SAMPLER, batches: int = DEFAULT_BATCHES,
                   light_model: str = "line", tube_radius: float | None = None) -> dict:
    return {"spp": int(spp), "seed": int(seed), "sampler": sampler, "batches": int(batches),
            "light_model": light_model, "tube_radius": tube_radius,
            "light_sampling": "equiangular" if light_model == "line" else "mitsuba area emitter"}


def truth_key(scene: Scene, settings: dict) -> str:
    v = versions()
    ident = {"scene_hash": scene.content_hash(), "settings": settings, "mitsuba": v["mitsuba"],
             "drjit": v["drjit"], "variant": v["variant"], "reference_source": source_hash()}
    return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:32]


def _load(npz: Path, meta_path: Path) -> Truth | None:
    if not (npz.is_file() and meta_path.is_file()):
        return None
    try:
        meta = json.loads(meta_path.read_text())
        data = npz.read_bytes()
        if hashlib.sha256(data).hexdigest() != meta["sha256"]:
            print(f"penumbra: cached truth {npz} fails its checksum; re-rendering", file=sys.stderr)
            return None
        with np.load(npz) as z:
            mean = {k: z[f"mean_{k}"] for k in OUTPUTS}
            var = {k: z[f"var_{k}"] for k in OUTPUTS}
            valid = z["valid"]
        return Truth(mean, var, valid, meta["settings"]["spp"], meta["seconds"], meta["settings"])
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
        print(f"penumbra: cached truth {npz} is unreadable ({exc}); re-rendering", file=sys.stderr)
        return None


def get_truth(scene: Scene, spp: int, seed: int = 0, force: bool = False, progress=None,
              directory: Path | None = None, **settings_kw) -> tuple[Truth, str, Path, bool]:
    """The truth for ``scene``: from the cache when a valid entry exists,
    else rendered and stored. Returns ``(truth, key, npz path, from_cache)``."""
    directory = Path(directory) if directory else cache_dir()
    settings = truth_settings(spp, seed, **settings_kw)
    key = truth_key(scene, settings)
    npz, meta_path = directory / f"{key}.npz", directory / f"{key}.json"
    if not force:
        cached = _load(npz, meta_path)
        if cached is not None:
            return cached, key, npz, True
    truth = render_truth(scene, spp, seed, sampler=settings["sampler"], light_model=settings["light_model"],
                         tube_radius=settings["tube_radius"], batches=settings["batches"], progress=progress)
    arrays = {f"mean_{k}": v for k, v in truth.mean.items()}
    arrays.update({f"var_{k}": v for k, v in truth.var.items()})
    arrays["valid"] = truth.valid
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    data = buf.getvalue()
    write_bytes(npz, data)
    meta = {"key": key, "scene": scene.name, "scene_hash": scene.content_hash(), "settings": settings,
            "seconds": truth.seconds, "noise_floor": truth.noise_floor(), "sha256": hashlib.sha256(data).hexdigest(),
            "versions": versions(), "reference_source": source_hash()}
    write_json(meta_path, meta)
    _update_manifest(directory, key, meta)
    return truth, key, npz, False


def _update_manifest(directory: Path, key: str, meta: dict) -> None:
    path = directory / "manifest.json"
    try:
        manifest = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, json.JSONDecodeError):
        manifest = {}
    manifest[key] = {k: meta[k] for k in ("scene", "scene_hash", "settings", "seconds", "noise_floor", "sha256")}
    manifest[key]["file"] = f"{key}.npz"
    write_json(path, manifest)
