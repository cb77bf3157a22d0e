"""Scene -> Mitsuba 3 scene dict for the ground truth: the scene's float64
triangles as one mesh per material (float32, relative to the same origin
shift as ``methods.raycast``), the Phong plugin, and the light as the
``penumbra_line`` emitter or, for the independent cross-check, a native
thin ``cylinder`` with an ``area`` emitter of radiance ``I_lin / (2 r)``.

A polygon light is not in that scene (the suite's G-buffer does not see it,
and nothing shadows it): ``polygon_light_scenes`` gives it scenes of its
own, the triangulated polygon as a mesh with Mitsuba's ``area`` emitter."""

from __future__ import annotations

from dataclasses import dataclass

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
    d["sampler"] = {"type": sampler, "sample_count": int(spp)}
    if scene.light_kind == "polygon":  # the light's own scenes: polygon_light_scenes
        return mi.load_dict(d), shift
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
    d["integrator"] = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0 if light_model == "line" else 1}
    return mi.load_dict(d), shift


@dataclass(frozen=True)
class EmittingSide:
    """One emitting side of a polygon light: a Mitsuba scene holding only the
    light's mesh, that mesh's ``area`` emitter, and ``sign`` (+1: the side
    the polygon's normal points to, -1: the other)."""

    scene: object
    emitter: object
    sign: int


def polygon_light_scenes(scene: Scene, shift: np.ndarray) -> list[EmittingSide]:
    """The polygon light as Mitsuba's ``area`` emitter on its ear-clipping
    triangulation (float32, shifted like the surfaces), one scene per
    emitting side. Mitsuba's area emitter emits to the side its mesh's face
    normal points to (the right-hand normal of each face's vertex order;
    ``tests/test_polygon_truth.py`` checks it), so ``front`` keeps the
    triangulation's orientation, ``back`` reverses each face and ``both``
    has one of each. Not two meshes in one scene: they coincide, and a ray
    could report the one facing away."""
    mi = mitsuba()
    light = scene.light
    tris = (light.triangles() - shift).astype(np.float32)
    sides = {"front": (1,), "back": (-1,), "both": (1, -1)}[light.sides]
    out = []
    for sign in sides:
        faces = np.arange(tris.shape[0] * 3, dtype=np.uint32).reshape(-1, 3)
        if sign < 0:
            faces = faces[:, ::-1]
        props = mi.Properties()
        props["emitter"] = mi.load_dict({"type": "area", "radiance": {"type": "rgb",
                                                                      "value": light.radiance.tolist()}})
        name = "light_front" if sign > 0 else "light_back"
        mesh = mi.Mesh(name, vertex_count=tris.shape[0] * 3, face_count=tris.shape[0], props=props,
                       has_vertex_normals=False, has_vertex_texcoords=False)
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(tris.reshape(-1))
        params["faces"] = mi.UInt32(np.ascontiguousarray(faces).reshape(-1))
        params.update()
        mscene = mi.load_dict({"type": "scene", name: mesh})
        out.append(EmittingSide(mscene, mscene.emitters()[0], sign))
    return out
