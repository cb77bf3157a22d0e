"""Writing one method result to a folder: result.npz, result.json,
radiance.png (tone-mapped) and radiance.exr (linear RGB, float32)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from infra.atomic import write_bytes, write_json, write_npz, write_png
from .provenance import provenance
from results.tonemap import auto_exposure, srgb, tonemap  # noqa: F401 (the one tone map, re-exported for callers)


def exr_bytes(rgb: np.ndarray) -> bytes:
    """An OpenEXR file of ``rgb`` ([H, W, 3], linear, stored as float32),
    written by Mitsuba's ``Bitmap`` into memory (so the file lands atomically,
    like every other file the suite writes)."""
    from methods.mitsuba_backend import mitsuba

    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[-1] != 3:
        raise ValueError(f"radiance: expected an [H, W, 3] image for radiance.exr, got shape {rgb.shape}")
    mi = mitsuba()
    stream = mi.MemoryStream()
    mi.Bitmap(np.ascontiguousarray(rgb, dtype=np.float32)).write(stream, mi.Bitmap.FileFormat.OpenEXR)
    return bytes(stream.raw_buffer())[:stream.size()]


def write_exr(path: Path, rgb: np.ndarray) -> None:
    write_bytes(path, exr_bytes(rgb))


def render_code(method: str) -> str:
    """Hash of the project code a ``render`` of ``method`` runs."""
    from infra.code_hash import code_hash
    from methods.registry import get_method

    return code_hash([get_method(method).__module__, "methods.run"])[0]


def write_result(out: Path, result, scene, setup_seconds: dict, exposure: float | None = None) -> dict:
    """Write ``result`` (a ``MethodResult``) under ``out``; returns the JSON record."""
    out = Path(out)
    record = result.summary()
    record.update({"code": render_code(result.method), "scene_source": scene.source, "triangles": scene.triangle_count,
                   "resolution": [scene.camera.width, scene.camera.height],
                   "setup_seconds": setup_seconds, "provenance": provenance()})
    if result.images is not None:
        images = result.images
        exposure = auto_exposure(images["radiance"], images["valid"]) if exposure is None else exposure
        record["exposure"] = exposure
        write_npz(out / "result.npz", images)
        write_png(out / "radiance.png", tonemap(images["radiance"], exposure))
        write_exr(out / "radiance.exr", images["radiance"])
    write_json(out / "result.json", record)
    return record
