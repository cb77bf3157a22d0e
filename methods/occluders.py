"""The scene-level bound test behind "no shadow work where nothing can
occlude": a triangle can only take light from a point if part of it lies
strictly above that point's tangent plane (the open segment from the point
to any light point above its horizon is strictly above the plane). If every
triangle lies on or below the planes of all shaded surfaces, no method has
shadow work to do."""

from __future__ import annotations

import numpy as np

from .gbuffer import GBuffer
from .scene import Scene

# Heights below this (times the scene scale) count as on the plane.
PLANE_EPS = 1e-9
CHUNK = 1 << 22


def any_possible_occluder(scene: Scene, gb: GBuffer) -> bool:
    if gb.count == 0:
        return False
    receivers, first = np.unique(gb.triangle, return_index=True)
    normals = gb.normal[first]  # one plane per receiving triangle, facing the camera
    offsets = np.einsum("ij,ij->i", normals, gb.position[first])
    eps = PLANE_EPS * max(scene.scale, 1e-300)
    verts = scene.triangles.reshape(-1, 3)
    step = max(1, CHUNK // max(1, len(receivers)))
    for lo in range(0, len(verts), step):  # stops at the first vertex above a receiver's plane
        heights = verts[lo:lo + step] @ normals.T - offsets[None, :]
        if np.any(heights > eps):
            return True
    return False
