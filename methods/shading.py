"""Shading over visible light segments, shared by every method.

Model (``../shared/BRIEF.md``, "The light and shading model"): thin
Lambertian tube, intensity per unit length toward a direction at angle phi
to the axis ``I_lin sin(phi)``; normalized modified Phong
``kd/pi + ks (n+2)/(2 pi) cos^n(alpha)``; direct light only; each segment
clipped to the point's horizon before integrating.

Geometry of one point x and the light's line: F is the foot of the
perpendicular from x, h = |x - F|, v = (F - x)/h, u the light's axis, and a
light point is F + s u. With theta = atan2(s, h) the light direction is
``omega = cos(theta) v + sin(theta) u`` and

    irradiance / I_lin = (1/h) \\int cos(theta) (n . omega) dtheta
    specular   / I_lin = (1/h) \\int cos(theta) (n . omega) (r . omega)^n dtheta

(r the viewer's mirror direction). The diffuse integral is done in closed
form, written so that no difference of nearly equal terms appears near the
light's line or its extension; the specular one by Gauss-Legendre panels
graded around the lobe's peak, or (``specular_rule("chebyshev", degree)``)
by Poulin & Amanatides' Chebyshev approximation. Both run as the Dr.Jit kernel
``methods.kernels.segment_shading`` (``shade_segments``; its module doc has
the formulas and the lane layout), float64 throughout; the point-sample
shading as ``methods.kernels.point_shading``.
"""

from __future__ import annotations

import contextvars
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .gbuffer import GBuffer
from .kernels import point_shading, segment_shading
from .kernels.shadow_rays import LitMask
from .scene import Scene
from .segments import Segments
from .work import count


@dataclass
class ShadingWork:
    """What the shading actually did, for the leave-out-what-is-not-needed tests."""

    diffuse_segments: int = 0
    specular_segments: int = 0
    specular_evaluations: int = 0

    @property
    def evaluations(self) -> int:
        """The ``shading_evaluations`` work count (``methods.work``): one per
        diffuse segment (or seen point light) and one per specular
        quadrature node (or point-light lobe evaluation)."""
        return self.diffuse_segments + self.specular_evaluations

    def add(self, other: "ShadingWork") -> None:
        self.diffuse_segments += other.diffuse_segments
        self.specular_segments += other.specular_segments
        self.specular_evaluations += other.specular_evaluations


@dataclass
class Shading:
    irradiance: np.ndarray  # [P, 3], shadowed, RGB like the light's intensity
    radiance: np.ndarray  # [P, 3]
    visibility: np.ndarray  # [P], visible (and above-horizon) fraction of the light's length
    work: ShadingWork

    def scale(self, weight: np.ndarray) -> "Shading":
        """Every quantity times a per-point weight ``[P]``, in place."""
        self.irradiance *= weight[:, None]
        self.radiance *= weight[:, None]
        self.visibility = self.visibility * weight
        return self

    def add(self, other: "Shading", weight: np.ndarray | None = None) -> "Shading":
        """``self += weight * other`` per point, in place; the work adds up."""
        w = np.ones(len(self.visibility)) if weight is None else weight
        self.irradiance += other.irradiance * w[:, None]
        self.radiance += other.radiance * w[:, None]
        self.visibility = self.visibility + other.visibility * w
        self.work.add(other.work)
        return self

    def assign(self, points: np.ndarray, other: "Shading") -> "Shading":
        """Points ``points`` take ``other``'s values (``other`` shades exactly
        those points, in order), in place; the work adds up."""
        self.irradiance[points] = other.irradiance
        self.radiance[points] = other.radiance
        self.visibility[points] = other.visibility
        self.work.add(other.work)
        return self


@dataclass(frozen=True)
class SpecularRule:
    """The rule of the Phong lobe's integral in ``shade_segments``:
    ``"gauss_legendre"`` (the graded panels) or ``"chebyshev"`` (one
    Chebyshev interpolant of degree ``degree`` integrated exactly;
    ``methods.kernels.segment_shading``)."""

    specular: str = "gauss_legendre"
    degree: int = 16


_SPECULAR_RULE = contextvars.ContextVar("specular_rule", default=SpecularRule())


@contextmanager
def specular_rule(specular: str = "gauss_legendre", degree: int = 16):
    """``shade_segments`` inside this block integrates the lobe by ``specular``
    (the methods' shared parameters ``specular`` and ``chebyshev_degree``,
    ``methods.interface.SHADING_PARAMS``, set it around a render). A bad
    rule or degree raises ``ValueError`` naming it, before the block runs."""
    segment_shading._check_rule(specular, degree)
    token = _SPECULAR_RULE.set(SpecularRule(specular, int(degree)))
    try:
        yield
    finally:
        _SPECULAR_RULE.reset(token)


def horizon_interval(scene: Scene, x: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[lo, hi]`` of the light parameters above the tangent plane of each point.

    The height above the plane is linear along the light; the crossing
    ``z0 / (z0 - z1)`` is only formed where the ends' heights have strictly
    opposite signs, so it never divides by zero. A light lying in the plane
    (both heights zero) gets an empty interval: its irradiance is exactly 0.
    The segment kernel's own horizon code (``methods.kernels.segment_shading``),
    one lane a point.
    """
    return segment_shading.horizon_interval(scene.light.end0, scene.light.end1, x, n)


def shade_segments(scene: Scene, gb: GBuffer, visible: Segments) -> Shading:
    """Irradiance, radiance and visibility of every G-buffer point lit by its
    visible light segments, each clipped to the point's horizon first: the
    diffuse integral in closed form for every segment left (irradiance is an
    output of its own, so ``kd = 0`` only drops it from the radiance), the
    Phong lobe by graded Gauss-Legendre panels (or the rule that
    ``specular_rule`` set) for the segments of points whose ``ks`` is not 0
    (no specular work elsewhere). Runs as the Dr.Jit kernel
    ``methods.kernels.segment_shading``."""
    kd, ks, n_exp = scene.material_arrays()
    light = scene.light
    h_floor = 1e-15 * max(light.length, scene.magnitude)
    rule = _SPECULAR_RULE.get()
    irradiance, radiance, visibility, (diffuse, shiny, evaluations) = segment_shading.shade_segments(
        gb.position, gb.normal, gb.view, gb.material, kd, ks, n_exp, light.end0, light.end1, light.intensity,
        h_floor, visible.point, visible.t0, visible.t1, rule.specular, rule.degree)
    work = ShadingWork(diffuse_segments=diffuse, specular_segments=shiny, specular_evaluations=evaluations)
    count(shading_evaluations=work.evaluations)
    return Shading(irradiance, radiance, visibility, work)


def shade_point_samples(scene: Scene, gb: GBuffer, t: np.ndarray, weight: np.ndarray,
                        lit: np.ndarray | LitMask) -> Shading:
    """Shading from point lights at parameters ``t`` (``[N]``, or ``[P, N]``
    for per-point positions) with weights ``weight [N]`` (sum 1) standing
    for the light's length, each seen or not per point (``lit [P, N]``, or
    the shadow-ray kernel's ``LitMask``): the quadrature of the same
    integrals, so that N -> inf with any convergent rule reaches
    ``shade_segments``. Light below a point's horizon adds nothing and does
    not count as visible. Runs as the Dr.Jit kernel
    ``methods.kernels.point_shading``."""
    light = scene.light
    kd_all, ks_all, n_all = scene.material_arrays()
    kd, ks, n_exp = kd_all[gb.material], ks_all[gb.material], n_all[gb.material]
    t = np.asarray(t, dtype=np.float64)
    irradiance, radiance, visibility, seen = point_shading.shade_point_samples(
        gb.position, gb.normal, gb.view, kd, ks, n_exp, light.end0, light.end1, light.intensity, t,
        np.asarray(weight, dtype=np.float64), lit)
    shiny = int(np.count_nonzero(ks.max(axis=1) > 0.0)) if gb.count else 0
    work = ShadingWork(diffuse_segments=seen, specular_evaluations=shiny * t.shape[-1])
    count(shading_evaluations=work.evaluations)
    return Shading(irradiance, radiance, visibility, work)
