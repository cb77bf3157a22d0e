"""The polygon-light model's outputs from its two integrals (README, "The
model": polygon lights), one place for every polygon-light method:

    irradiance = L D,   radiance = L [kd/pi D + ks (e+2)/(2 pi) S]

with D and S (and the visible area fraction) computed by the method, and
its work (``ShadingWork``, which each method's docstring defines) counted
here as ``shading_evaluations``."""

from __future__ import annotations

import numpy as np

from .gbuffer import GBuffer
from .scene import Scene
from .shading import Shading, ShadingWork
from .work import count


def material_terms(scene: Scene, gb: GBuffer) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``kd[P,3], ks[P,3], e[P]`` of every G-buffer point."""
    kd, ks, e = scene.material_arrays()
    return kd[gb.material], ks[gb.material], e[gb.material]


def shiny_points(scene: Scene, gb: GBuffer) -> np.ndarray:
    """The points with a specular term (ks > 0 in some channel): the only ones whose S is computed."""
    _, ks, _ = scene.material_arrays()
    return np.nonzero((ks.max(axis=1) > 0.0)[gb.material])[0] if gb.count else np.zeros(0, dtype=np.int64)


def polygon_outputs(scene: Scene, gb: GBuffer, D: np.ndarray, S: np.ndarray, visibility: np.ndarray,
                    work: ShadingWork) -> Shading:
    kd, ks, e = material_terms(scene, gb)
    L = np.asarray(scene.light.radiance, np.float64)[None, :]
    irradiance = D[:, None] * L
    radiance = kd / np.pi * irradiance + ks * ((e + 2.0) / (2.0 * np.pi) * S)[:, None] * L
    count(shading_evaluations=work.evaluations)
    return Shading(irradiance, radiance, visibility, work)
