"""Scene -> Mitsuba 3 scene dict for the ground truth: the scene's float64
triangles as one mesh per material (float32, relative to the same origin
shift as ``methods.raycast``), the Phong plugin, and the light as the
``penumbra_line`` emitter or, for the independent cross-check, a native
thin ``cylinder`` with an ``area`` emitter of radiance ``I_lin / (2 r)``."""

from __future__ import annotations

import numpy as np

from methods.mitsuba_backend import mitsuba
from methods.scene import Scene

from .plugins import register


def origin_shift(scene: Scene) -> np.ndarray:
    flat = scene.triangles.reshape(-1, 3)
    return (flat.max(axis=0) + flat.min(axis=0)) / 2.0


def mitsuba_scene(scene: Scene, spp: int, sampler: str = "independent", light_model: str = "line",
                  tube_radius: float | None = None):
    mi = mitsuba()
    register()
    shift = origin_shift(scene)
    d: dict = {"type": "scene"}
    for m_id, mat in enumerate(scene.materials):
        tris = scene.triangles[scene.material_index == m_id]
        if len(tris) == 0:
            continue
        local = (tris.reshape(-1, 3) - shift).astype(np.float32)
        mesh = mi.Mesh(f"material_{m_id}", vertex_count=len(local), face_count=len(tris),
                       has_vertex_normals=False, has_vertex_texcoords=False)
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(local.reshape(-1))
        params["faces"] = mi.UInt32(np.arange(len(local), dtype=np.uint32))
        params.update()
        mesh.set_bsdf(mi.load_dict({"type": "penumbra_phong", "kd": mat.kd.tolist(), "ks": mat.ks.tolist(),
                                    "n": float(mat.n)}))
        d[f"mesh_{m_id}"] = mesh
    e0 = scene.light.end0 - shift
    e1 = scene.light.end1 - shift
    if light_model == "line":
        d["light"] = {"type": "penumbra_line", "end0": e0.tolist(), "end1": e1.tolist(),
                      "intensity": scene.light.intensity.tolist()}
    elif light_model == "cylinder":
        if tube_radius is None or tube_radius <= 0:
            raise ValueError("the cylinder light model needs a positive tube_radius")
        d["light"] = {"type": "cylinder", "p0": e0.tolist(), "p1": e1.tolist(), "radius": float(tube_radius),
                      "emitter": {"type": "area", "radiance": {"type": "rgb",
                                  "value": (scene.light.intensity / (2 * tube_radius)).tolist()}}}
    else:
        raise ValueError(f"unknown light model {light_model!r}")
    d["sampler"] = {"type": sampler, "sample_count": int(spp)}
    d["integrator"] = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0 if light_model == "line" else 1}
    return mi.load_dict(d), shift
