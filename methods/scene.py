"""The common scene: camera, light (a segment or a polygon), materials and triangles.

Every method and the ground truth see the same float64 triangles; curved
objects are tessellated once when the scene file is read.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import ClassVar, Union

import numpy as np

from .polygon_light import PolygonLight


class SceneError(ValueError):
    """Bad scene input; the message names the file and the field."""

    def __init__(self, source: str, field_name: str, message: str):
        self.source = source
        self.field = field_name
        super().__init__(f"{source}: {field_name}: {message}")


@dataclass(frozen=True)
class Camera:
    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov: float  # vertical, degrees
    width: int
    height: int

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Forward, right and image-up unit vectors."""
        forward = self.target - self.eye
        forward = forward / np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right = right / np.linalg.norm(right)
        image_up = np.cross(right, forward)
        return forward, right, image_up

    def primary_rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit directions through every pixel centre, row 0 at the top.

        Returns ``(origin[3], directions[H*W, 3])`` in float64, row-major.
        """
        forward, right, image_up = self.basis()
        half_h = np.tan(np.radians(self.fov) / 2.0)
        half_w = half_h * self.width / self.height
        x = ((np.arange(self.width) + 0.5) / self.width * 2.0 - 1.0) * half_w
        y = (1.0 - (np.arange(self.height) + 0.5) / self.height * 2.0) * half_h
        xx, yy = np.meshgrid(x, y)
        d = forward[None, :] + xx.reshape(-1, 1) * right[None, :] + yy.reshape(-1, 1) * image_up[None, :]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return self.eye.copy(), d


@dataclass(frozen=True)
class Light:
    """A segment light ``end0 -> end1``: a thin Lambertian tube whose
    intensity per unit length toward a direction at angle phi to its axis
    is ``intensity * sin(phi)`` (RGB)."""

    end0: np.ndarray
    end1: np.ndarray
    intensity: np.ndarray
    kind: ClassVar[str] = "line"

    @property
    def points(self) -> np.ndarray:
        """The points that bound the light (for scene extents)."""
        return np.stack([self.end0, self.end1])

    def meta(self) -> list:
        """What changes an image, for the scene's content hash (the form hashes had before polygon lights)."""
        return [self.end0.tolist(), self.end1.tolist(), self.intensity.tolist()]

    def mapped(self, f) -> "Light":
        """The light under a point map ``f``."""
        return Light(f(self.end0), f(self.end1), self.intensity.copy())

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.end1 - self.end0))

    @property
    def axis(self) -> np.ndarray:
        return (self.end1 - self.end0) / self.length

    def point(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        return self.end0 + t[..., None] * (self.end1 - self.end0)


# The light kinds a scene may have (``Method.light_kinds`` names these).
LIGHT_KINDS = ("line", "polygon")
AnyLight = Union[Light, PolygonLight]


@dataclass(frozen=True)
class Material:
    """Normalized modified Phong: ``kd/pi + ks (n+2)/(2 pi) cos^n(alpha)``."""

    name: str
    kd: np.ndarray
    ks: np.ndarray
    n: float


@dataclass(frozen=True)
class SceneObject:
    name: str
    type: str
    curved: bool
    first_triangle: int
    triangle_count: int
    tessellation: str = ""  # how a curved object was cut into triangles


@dataclass(frozen=True)
class Scene:
    name: str
    source: str
    camera: Camera
    light: AnyLight
    materials: tuple[Material, ...]
    triangles: np.ndarray  # float64 [T, 3, 3]
    material_index: np.ndarray  # int32 [T]
    objects: tuple[SceneObject, ...]
    description: str = ""
    _hash: list = field(default_factory=list, repr=False, compare=False)

    @property
    def triangle_count(self) -> int:
        return int(self.triangles.shape[0])

    @property
    def light_kind(self) -> str:
        return self.light.kind

    @property
    def has_curved_surfaces(self) -> bool:
        return any(o.curved for o in self.objects)

    @property
    def scale(self) -> float:
        """A length for relative tolerances: the bounding-box diagonal of
        the triangles and the light."""
        pts = np.concatenate([self.triangles.reshape(-1, 3), self.light.points])
        return float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))

    @property
    def magnitude(self) -> float:
        """Largest absolute coordinate, for float32 ray-offset estimates."""
        pts = np.concatenate([self.triangles.reshape(-1, 3), self.light.points])
        return float(np.abs(pts).max())

    def content_hash(self) -> str:
        """SHA-256 over everything that changes an image: resolved geometry
        (mesh files included), materials, light and camera. The file name
        and description do not count."""
        if not self._hash:
            h = hashlib.sha256()
            cam = self.camera
            meta = {
                "camera": [cam.eye.tolist(), cam.target.tolist(), cam.up.tolist(), cam.fov, cam.width, cam.height],
                "light": self.light.meta(),
                "materials": [[m.kd.tolist(), m.ks.tolist(), m.n] for m in self.materials],
            }
            h.update(json.dumps(meta, sort_keys=True).encode())
            h.update(np.ascontiguousarray(self.triangles, dtype="<f8").tobytes())
            h.update(np.ascontiguousarray(self.material_index, dtype="<i4").tobytes())
            self._hash.append(h.hexdigest())
        return self._hash[0]

    def material_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``kd[M,3], ks[M,3], n[M]`` for indexing by material id."""
        kd = np.array([m.kd for m in self.materials], dtype=np.float64).reshape(-1, 3)
        ks = np.array([m.ks for m in self.materials], dtype=np.float64).reshape(-1, 3)
        n = np.array([m.n for m in self.materials], dtype=np.float64)
        return kd, ks, n

    def with_resolution(self, width: int, height: int) -> "Scene":
        cam = self.camera
        camera = Camera(cam.eye, cam.target, cam.up, cam.fov, width, height)
        return Scene(self.name, self.source, camera, self.light, self.materials, self.triangles,
                     self.material_index, self.objects, self.description)

    def with_light(self, light: AnyLight) -> "Scene":
        return Scene(self.name, self.source, self.camera, light, self.materials, self.triangles,
                     self.material_index, self.objects, self.description)

    def transformed(self, scale: float = 1.0, translate=(0.0, 0.0, 0.0)) -> "Scene":
        """The same scene under ``x -> scale * x + translate`` (camera too)."""
        t = np.asarray(translate, dtype=np.float64)

        def f(p):
            return p * scale + t

        cam = self.camera
        camera = Camera(f(cam.eye), f(cam.target), cam.up.copy(), cam.fov, cam.width, cam.height)
        light = self.light.mapped(f)
        return Scene(self.name, self.source, camera, light, self.materials, f(self.triangles),
                     self.material_index.copy(), self.objects, self.description)
