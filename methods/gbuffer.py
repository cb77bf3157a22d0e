"""Primary visibility: one ray through each pixel centre, cast with Mitsuba.
Every method and the ground truth shade exactly these points."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .raycast import RayCaster
from .scene import Scene


@dataclass(frozen=True)
class GBuffer:
    """Shading points of the valid pixels, as flat arrays of length P."""

    width: int
    height: int
    pixel: np.ndarray  # int64 [P], row-major index into H*W
    position: np.ndarray  # float64 [P, 3], on the hit triangle's plane
    normal: np.ndarray  # float64 [P, 3], geometric, facing the camera
    view: np.ndarray  # float64 [P, 3], unit vector toward the eye
    triangle: np.ndarray  # int64 [P]
    material: np.ndarray  # int32 [P]

    @property
    def count(self) -> int:
        return int(self.pixel.shape[0])

    def valid_mask(self) -> np.ndarray:
        mask = np.zeros(self.width * self.height, dtype=bool)
        mask[self.pixel] = True
        return mask.reshape(self.height, self.width)

    def image(self, values: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """Scatter per-point ``values [P, ...]`` into an ``[H, W, ...]`` image."""
        out = np.full((self.width * self.height,) + values.shape[1:], fill, dtype=values.dtype)
        out[self.pixel] = values
        return out.reshape((self.height, self.width) + values.shape[1:])

    def subset(self, index: np.ndarray) -> "GBuffer":
        return GBuffer(self.width, self.height, self.pixel[index], self.position[index], self.normal[index],
                       self.view[index], self.triangle[index], self.material[index])


def triangle_normals(triangles: np.ndarray) -> np.ndarray:
    n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def compute_gbuffer(scene: Scene, caster: RayCaster | None = None) -> GBuffer:
    caster = caster or RayCaster(scene.triangles)
    eye, directions = scene.camera.primary_rays()
    t, tri, u, v = caster.first_hit(eye, directions)
    pixel = np.nonzero(tri >= 0)[0]
    tri = tri[pixel]
    u, v = u[pixel], v[pixel]
    verts = scene.triangles[tri]
    # Rebuild the hit point in float64 from Mitsuba's barycentrics: it then
    # lies on its triangle's plane to float64 rounding, which the exact
    # clipping's self-occlusion test relies on.
    position = verts[:, 0] + u[:, None] * (verts[:, 1] - verts[:, 0]) + v[:, None] * (verts[:, 2] - verts[:, 0])
    view = eye[None, :] - position
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    normal = triangle_normals(verts)
    normal *= np.where(np.einsum("ij,ij->i", normal, view) < 0.0, -1.0, 1.0)[:, None]
    return GBuffer(scene.camera.width, scene.camera.height, pixel, position, normal, view, tri,
                   scene.material_index[tri])
