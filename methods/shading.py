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
light's line or its extension (see ``diffuse_integral``); the specular one
by Gauss-Legendre panels graded around the lobe's peak (``specular_integral``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gbuffer import GBuffer
from .kernels import point_shading
from .kernels.shadow_rays import LitMask
from .scene import Scene
from .segments import Segments
from .work import count

# Relative length below which a segment is integrated by 5-point Gauss rule
# instead of the closed form (whose differences lose ~eps/delta there).
SHORT_SEGMENT = 1e-2
# Series branch of g(psi) = psi - sin(psi) cos(psi) below this angle.
G_SERIES_BELOW = 0.05
# The Phong lobe is cut where cos^n(u) < exp(-LOBE_CUT) (about 4e-18).
LOBE_CUT = 40.0
# Panel edges around the lobe's peak, in units of sigma = 1/sqrt(n).
LOBE_PANELS = np.array([1.0, 2.0, 3.5, 5.5])
GAUSS_NODES = 16
CHUNK = 1 << 15  # segments per vectorized specular block (bounds temporaries)

_gl16_x, _gl16_w = np.polynomial.legendre.leggauss(GAUSS_NODES)
_gl5_x, _gl5_w = np.polynomial.legendre.leggauss(5)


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
class LineFrame:
    """Per-point coordinates relative to the light's line (see module doc)."""

    h: np.ndarray  # distance to the line
    v: np.ndarray  # [., 3] unit vector toward the line (zero where h == 0)
    t_foot: np.ndarray  # light parameter of the foot F
    length: float
    axis: np.ndarray


def line_frame(scene: Scene, x: np.ndarray) -> LineFrame:
    light = scene.light
    u, length = light.axis, light.length
    rel = x - light.end0
    along = rel @ u
    perp = along[:, None] * u[None, :] - rel  # F - x
    h = np.linalg.norm(perp, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(h[:, None] > 0.0, perp / h[:, None], 0.0)
    return LineFrame(h, v, along / length, length, u)


def horizon_interval(scene: Scene, x: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[lo, hi]`` of the light parameters above the tangent plane of each point.

    The height above the plane is linear along the light; the crossing
    ``z0 / (z0 - z1)`` is only formed where the ends' heights have strictly
    opposite signs, so it never divides by zero. A light lying in the plane
    (both heights zero) gets an empty interval: its irradiance is exactly 0.
    """
    z0 = np.einsum("ij,ij->i", n, scene.light.end0[None, :] - x)
    z1 = np.einsum("ij,ij->i", n, scene.light.end1[None, :] - x)
    lo = np.zeros_like(z0)
    hi = np.ones_like(z0)
    cross = (z0 > 0) != (z1 > 0)
    cross &= (z0 != 0) | (z1 != 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        t_star = np.clip(z0 / (z0 - z1), 0.0, 1.0)
    rising = cross & (z1 > z0)
    falling = cross & (z1 < z0)
    lo = np.where(rising, t_star, lo)
    hi = np.where(falling, t_star, hi)
    below = (z0 <= 0) & (z1 <= 0)
    hi = np.where(below, 0.0, hi)
    return lo, hi


def _g_over_h(h: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``g(psi) / h`` with ``psi = atan2(h, s)`` and ``g = psi - sin psi cos psi``.

    Near the line's extension (small psi) g is O(psi^3) and the direct form
    cancels; there a series is used, with ``psi / h`` taken as
    ``atan(z)/z / s`` so that h -> 0 stays finite.
    """
    psi = np.arctan2(h, s)
    out = np.empty_like(psi)
    small = psi < G_SERIES_BELOW
    if small.any():
        hs, ss, p = h[small], s[small], psi[small]
        z = hs / ss
        with np.errstate(invalid="ignore", divide="ignore"):
            atanc = np.where(z < 1e-8, 1.0 - z * z / 3.0, np.arctan(z) / z)
        p2 = p * p
        poly = 2.0 / 3.0 + p2 * (-2.0 / 15.0 + p2 * (4.0 / 315.0 + p2 * (-2.0 / 2835.0 + p2 * 2.0 / 77962.5)))
        out[small] = atanc / ss * p2 * poly
    big = ~small
    if big.any():
        hb, sb, p = h[big], s[big], psi[big]
        out[big] = (p - hb * sb / (hb * hb + sb * sb)) / hb
    return out


def _diffuse_integrand(h, c, b, s):
    """Irradiance integrand per unit length over I_lin: ``h (h c + b s) / (h^2 + s^2)^2``."""
    d2 = h * h + s * s
    return h * (h * c + b * s) / (d2 * d2)


def diffuse_integral(h, c, b, sa, sb):
    """``\\int_sa^sb h (h c + b s)/(h^2 + s^2)^2 ds`` (irradiance over I_lin) for
    segments above the horizon (``c = n.v``, ``b = n.u``).

    Closed form ``c (g(psi_a) - g(psi_b)) / (2h) + b h (sb^2 - sa^2) / (2 Da Db)``
    (``D = h^2 + s^2``), after reflecting ``s -> -s`` so that most of the
    segment has ``s >= 0``; short segments use a 5-point Gauss rule.
    """
    flip = (sa + sb) < 0.0
    a2 = np.where(flip, -sb, sa)
    b2 = np.where(flip, -sa, sb)
    bb = np.where(flip, -b, b)
    da = h * h + a2 * a2
    db = h * h + b2 * b2
    t1 = 0.5 * (_g_over_h(h, a2) - _g_over_h(h, b2))
    t2 = 0.5 * h * (b2 - a2) * (b2 + a2) / (da * db)
    closed = c * t1 + bb * t2
    nearest = np.where((a2 < 0.0) & (b2 > 0.0), 0.0, np.minimum(np.abs(a2), np.abs(b2)))
    short = (b2 - a2) < SHORT_SEGMENT * np.sqrt(h * h + nearest * nearest)
    if short.any():
        mid = 0.5 * (a2[short] + b2[short])
        half = 0.5 * (b2[short] - a2[short])
        s = mid[:, None] + half[:, None] * _gl5_x[None, :]
        f = _diffuse_integrand(h[short, None], c[short, None], bb[short, None], s)
        closed[short] = half * (f @ _gl5_w)
    return np.maximum(closed, 0.0)


def lobe_window(n: np.ndarray) -> np.ndarray:
    """Half-width U of the Phong lobe in angle: ``cos^n(U) = exp(-LOBE_CUT)``."""
    with np.errstate(divide="ignore"):
        u = np.arccos(np.exp(-LOBE_CUT / np.maximum(n, 1e-300)))
    return np.minimum(u, np.pi / 2)


def specular_integral(h, c, b, e, f, n, theta_a, theta_b):
    """``(1/h) \\int cos(th) (c cos th + b sin th)_+ (e cos th + f sin th)_+^n dth``
    over ``[theta_a, theta_b]``, with ``(e, f)`` the mirror direction's
    components along ``(v, u)``.

    The lobe ``R^n cos^n(th - th*)`` (``R = |(e, f)|``) has width
    ``1/sqrt(n)``: the interval is cut to where the lobe exceeds
    ``exp(-LOBE_CUT)`` of its peak and split at the peak and at
    ``+-{1, 2, 3.5, 5.5} / sqrt(n)``; each panel gets 16-point Gauss-Legendre.
    Returns ``(integral, evaluations)``.
    """
    m = len(h)
    out = np.zeros(m)
    if m == 0:
        return out, 0
    peak = np.arctan2(f, e)
    radius = np.hypot(e, f)
    window = lobe_window(n)
    sigma = np.minimum(1.0 / np.sqrt(np.maximum(n, 1e-300)), window)
    lo = np.maximum(theta_a, peak - window)
    hi = np.minimum(theta_b, peak + window)
    live = np.nonzero(hi > lo)[0]
    evaluations = 0
    offsets = np.concatenate([-LOBE_PANELS[::-1], [0.0], LOBE_PANELS])
    for start in range(0, len(live), CHUNK):
        idx = live[start:start + CHUNK]
        edges = peak[idx, None] + np.clip(offsets[None, :] * sigma[idx, None], -window[idx, None], window[idx, None])
        edges = np.concatenate([lo[idx, None], np.clip(edges, lo[idx, None], hi[idx, None]), hi[idx, None]], axis=1)
        a, bnd = edges[:, :-1], edges[:, 1:]
        half = 0.5 * (bnd - a)
        th = (0.5 * (a + bnd))[..., None] + half[..., None] * _gl16_x  # [k, panels, nodes]
        cos_t, sin_t = np.cos(th), np.sin(th)
        n_dot = np.maximum(c[idx, None, None] * cos_t + b[idx, None, None] * sin_t, 0.0)
        du = th - peak[idx, None, None]
        cos_du = np.cos(du)
        with np.errstate(divide="ignore", invalid="ignore"):
            log_lobe = np.log(radius[idx, None, None]) + np.log1p(-2.0 * np.sin(0.5 * du) ** 2)
            nn = n[idx, None, None]
            lobe = np.where(cos_du > 0.0, np.exp(np.where(nn > 0, nn * log_lobe, 0.0)), 0.0)
        integrand = cos_t * n_dot * lobe
        out[idx] = np.einsum("kpq,q,kp->k", integrand, _gl16_w, half) / h[idx]
        evaluations += th.size
    return out, evaluations


def shade_segments(scene: Scene, gb: GBuffer, visible: Segments) -> Shading:
    """Irradiance, radiance and visibility of every G-buffer point lit by its
    visible light segments. No specular work for points whose ``ks`` is 0,
    no diffuse work where ``kd`` is 0."""
    work = ShadingWork()
    x, nrm = gb.position, gb.normal
    lo, hi = horizon_interval(scene, x, nrm)
    seg = visible.clip(lo, hi)
    visibility = seg.visible_fraction()
    kd_all, ks_all, n_all = scene.material_arrays()
    kd, ks, n_exp = kd_all[gb.material], ks_all[gb.material], n_all[gb.material]
    frame = line_frame(scene, x)
    p = seg.point
    h = np.maximum(frame.h[p], 1e-15 * max(frame.length, scene.magnitude))
    c = np.einsum("ij,ij->i", nrm[p], frame.v[p])
    b = nrm[p] @ frame.axis
    sa = (seg.t0 - frame.t_foot[p]) * frame.length
    sb = (seg.t1 - frame.t_foot[p]) * frame.length
    spec_geo = np.zeros(gb.count)
    # Irradiance is an output of its own, so the diffuse integral runs for
    # every lit point; kd = 0 only skips multiplying it into the radiance.
    work.diffuse_segments = len(p)
    irr_geo = np.bincount(p, weights=diffuse_integral(h, c, b, sa, sb), minlength=gb.count)
    shiny = np.nonzero(ks[p].max(axis=1) > 0.0)[0]
    if shiny.size:
        ps = p[shiny]
        r = 2.0 * np.einsum("ij,ij->i", nrm[ps], gb.view[ps])[:, None] * nrm[ps] - gb.view[ps]
        e = np.einsum("ij,ij->i", r, frame.v[ps])
        f = r @ frame.axis
        hs = h[shiny]
        val, evals = specular_integral(hs, c[shiny], b[shiny], e, f, n_exp[ps],
                                       np.arctan2(sa[shiny], hs), np.arctan2(sb[shiny], hs))
        spec_geo = np.bincount(ps, weights=val, minlength=gb.count)
        work.specular_segments = int(shiny.size)
        work.specular_evaluations = int(evals)
    intensity = scene.light.intensity[None, :]
    irradiance = irr_geo[:, None] * intensity
    radiance = np.zeros_like(irradiance)
    if kd.any():
        radiance += kd / np.pi * irradiance
    if shiny.size:
        radiance += ks * ((n_exp + 2.0) / (2.0 * np.pi))[:, None] * spec_geo[:, None] * intensity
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
