"""The exact reference for polygon lights (§2.2, unshadowed): Lambert's
contour formula for the diffuse term and Arvo's irradiance tensors (Arvo
1995, "Applications of irradiance tensors to the simulation of
non-Lambertian phenomena", SIGGRAPH 95) for the Phong term, integer
exponents. The analogue of exact clipping for line lights.

Model (README "Polygon lights"): a point x with normal n, mirror direction
r = 2 (n.v) n - v and material (kd, ks, e) under the polygon P of radiance L,
seen from its emitting side only:

    radiance   = L [ kd/pi D + ks (e + 2)/(2 pi) S ],   irradiance = L D
    D = \\int_{P+} max(0, n.w) dw,   S = \\int_{P+} max(0, n.w) max(0, r.w)^e dw

Both maxima clip: D integrates over A1 = P clipped to x's horizon, S over
A = P clipped to the horizon and to r.w >= 0 (for odd and even e alike:
max(0, r.w)^e vanishes where r.w < 0), so on A the integrand is the
polynomial (n.w)(r.w)^e. ``methods.kernels.polygon_lambert`` computes D,
``methods.kernels.polygon_phong`` S; their docs have the lane layout and the
chords along the clip planes.

Formulas (derived here from Stokes' theorem on the unit sphere; Arvo's
axial and double-axis moments, with his edge normals' sign flipped). For a
region A of the sphere bounded by great arcs a -> b, counter-clockwise seen
from outside, m = unit(a x b) an arc's plane normal (the outward conormal
is -m), and a unit axis w:

- Laplacian on the sphere of z^k, z = w.u: k(k - 1) z^{k-2} - k(k + 1) z^k.
  Integrated over A, with the boundary term \\oint grad z^k . (-m) dl =
  -k \\sum (w.m_i) E_i^{k-1}, this is Arvo's recurrence for the axial moment
  tau^k = \\int_A (w.u)^k du:

      tau^k = [ (k - 1) tau^{k-2} + \\sum_i (w.m_i) E_i^{k-1} ] / (k + 1),
      tau^0 = Omega(A),  tau^1 = 1/2 \\sum_i (w.m_i) Theta_i    (Lambert's formula for w = n)

- The divergence of z^k grad(v.u) (v a second axis) is
  k (w.v) z^{k-1} - (k + 2) z^k (v.u); integrated, the double-axis moment

      \\int_A (w.u)^k (v.u) du = [ k (w.v) tau^{k-1} + \\sum_i (v.m_i) E_i^k ] / (k + 2),

  so S (w = r, v = n, k = e) needs tau^{e-1} about r and the edge integrals
  of order e.

- An arc's integral E^k = \\int_0^Theta g(phi)^k dphi of g = w.u(phi) =
  a cos phi + b sin phi (u(phi) = cos phi a_hat + sin phi (m x a_hat)): as
  d/dphi (g^{k-1} g') = (k - 1) c^2 g^{k-2} - k g^k with
  c^2 = a^2 + b^2 = 1 - (w.m)^2 and g' = w.(m x u),

      E^k = [ (k - 1) c^2 E^{k-2} - (g_b^{k-1} g'_b - g_a^{k-1} g'_a) ] / k,
      E^0 = Theta,  E^1 = -(g'_b - g'_a).

  The antiderivative form (the same recurrence at one end) sums a chord's
  terms per crossing point (``polygon_phong``).

Checks: k = 0 of the double-axis moment is Lambert's formula; a hemisphere
(r = n) gives 2 pi/(e + 2); the recurrences are the textbook ones for
\\int cos^k.

Numerics: e/2 steps of each recurrence, run upward. Upward is the stable
direction for the dominant terms: each step multiplies the previous value
by a factor <= 1 ((k + 1)/(k + 2) c^2, k/(k + 2)), so a rounding error is
damped, not amplified, and the steps' errors add up about linearly in e (a
downward recurrence would need a starting value at order e, which no closed
form gives). Measured against mpmath at 20 digits on 8 polygons (convex and
star, clipped and not) with the lobe's peak on the light, the largest
relative error per exponent: 6.7e-16 (e = 1, 2, 5), 1.3e-15 (10), 4.7e-15
(33), 1.5e-14 (100), 5.2e-14 (333), 1.6e-13 (1000): about 3 of float64's
15.9 digits lost at e = 1000. In the lobe's tails (r far from the light, S
far below the lobe's 2 pi/(e + 2)) the error is absolute, not relative: an
edge integral whose great circle passes nearer r than the edge itself is a
subdominant solution of its recurrence, so the rounding is relative to
c^e, not to the result (measured |error| <= 1.4e-13 x 2 pi/(e + 2) on every
case, e.g. 2.8e-10 relative where S = 9.3e-10 at e = 1000): far below any
image's error, but a relative 1e-10 there would need another scheme
(Miller's downward recurrence per edge).
Cost: O(K e) per shiny point (K the polygon's vertex count).

Work count (``methods.work``): one ``shading_evaluations`` per point lit by
the polygon (its diffuse contour sum over the clipped edges) plus one per
lit point of a glossy material (its specular contour sums: all e/2
recurrence steps of a point count as one evaluation, whatever e).

Integer exponents only: a scene whose triangles carry a glossy material of
non-integer exponent is not applicable (a reason, not a crash).
"""

from __future__ import annotations

import numpy as np

from ..interface import Context, Method
from ..kernels.polygon_lambert import lambert
from ..kernels.polygon_phong import phong
from ..polygon_shading import polygon_outputs, shiny_points
from ..registry import register
from ..shading import Shading, ShadingWork


def non_integer_exponents(scene) -> list[str]:
    """The glossy materials (ks > 0) on ``scene``'s triangles whose Phong exponent is not an integer >= 0."""
    used = set(np.unique(scene.material_index).tolist())
    return [m.name for i, m in enumerate(scene.materials) if i in used
            and np.max(m.ks) > 0 and not (float(m.n) >= 0 and float(m.n) == round(float(m.n)))]


def shade_polygon_exact(scene, gb) -> Shading:
    """The exact shading of every G-buffer point under ``scene``'s polygon light."""
    light = scene.light
    e = scene.material_arrays()[2][gb.material]
    D, visibility = lambert(light, gb.position, gb.normal)
    lit = D > 0.0
    S = np.zeros(gb.count)
    shiny = shiny_points(scene, gb)
    shiny = shiny[lit[shiny]]
    if shiny.size:
        n, v = gb.normal[shiny], gb.view[shiny]
        r = 2.0 * (n * v).sum(axis=1, keepdims=True) * n - v
        r /= np.linalg.norm(r, axis=1, keepdims=True)
        S[shiny] = phong(light, gb.position[shiny], n, r, e[shiny])
    work = ShadingWork(diffuse_segments=int(np.count_nonzero(lit)), specular_segments=int(shiny.size),
                       specular_evaluations=int(shiny.size))
    return polygon_outputs(scene, gb, D, S, visibility, work)


@register
class PolygonExact(Method):
    name = "polygon_exact"
    title = "exact polygon light (Lambert + Arvo's irradiance tensors)"
    citation = "Lambert 1760; Nishita & Nakamae 1985; Arvo 1995 (SIGGRAPH 95); report §2.2"
    analytic = True
    light_kinds = ("polygon",)
    reference_for = ("polygon",)
    segment_shading = False  # its own closed forms, no segment shading (no specular rule)

    @classmethod
    def not_applicable(cls, scene, params: dict) -> str | None:
        bad = non_integer_exponents(scene)
        if bad:
            return (f"Arvo's recurrences need integer Phong exponents; material(s) {bad} have "
                    f"{[float(m.n) for m in scene.materials if m.name in bad]}")
        return None

    def render(self, ctx: Context) -> Shading:
        with ctx.stage(self.render_stage):
            return shade_polygon_exact(ctx.scene, ctx.gbuffer)
