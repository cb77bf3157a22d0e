"""Writing one result to a folder, a method's (``render``,
``render-scenes``) or the truth's (``reference --out``), through one writer:
result.npz, result.json, radiance.png (tone-mapped) and radiance.exr
(linear RGB, float32)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from infra.atomic import write_bytes, write_json, write_npz, write_png
from results.tonemap import auto_exposure, srgb, tonemap  # noqa: F401 (the one tone map, re-exported for callers)

from .provenance import provenance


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


def write_result_files(out: Path, record: dict, images: dict | None = None, exposure: float | None = None) -> dict:
    """The one result writer, for ``render``, ``render-scenes`` and
    ``reference``: ``result.json`` (``record`` with the provenance and, with
    images, the exposure) and, when ``images`` is given, ``result.npz``
    (every array of it), ``radiance.png`` (``images["radiance"]`` tone-mapped
    at ``exposure``; default automatic over ``images["valid"]``) and
    ``radiance.exr`` (linear RGB). Returns the JSON record."""
    out = Path(out)
    record = {**record, "provenance": provenance()}
    if images is not None:
        exposure = auto_exposure(images["radiance"], images["valid"]) if exposure is None else exposure
        record["exposure"] = exposure
        write_npz(out / "result.npz", images)
        write_png(out / "radiance.png", tonemap(images["radiance"], exposure))
        write_exr(out / "radiance.exr", images["radiance"])
    write_json(out / "result.json", record)
    return record


def write_result(out: Path, result, scene, setup_seconds: dict, exposure: float | None = None) -> dict:
    """Write ``result`` (a ``MethodResult``) under ``out``; returns the JSON record."""
    record = result.summary()
    record.update({"code": render_code(result.method), "scene_source": scene.source, "triangles": scene.triangle_count,
                   "resolution": [scene.camera.width, scene.camera.height], "setup_seconds": setup_seconds})
    return write_result_files(out, record, result.images, exposure)
