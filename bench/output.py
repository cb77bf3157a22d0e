"""Writing one method result to a folder: result.npz, result.json, radiance.png."""

from __future__ import annotations

from pathlib import Path

from methods.atomic import write_json, write_npz, write_png
from .provenance import provenance
from .tonemap import auto_exposure, srgb, tonemap  # noqa: F401 (the one tone map, re-exported for callers)


def render_code(method: str) -> str:
    """Hash of the project code a ``render`` of ``method`` runs."""
    from methods.code_hash import code_hash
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
    write_json(out / "result.json", record)
    return record
