"""Kernel: Tanaka & Takahashi's Phong specular term of a polygon light
(§2.2 of the seed; ``methods.algorithms.tanaka_takahashi``), one lane a
point, float64.

For a point x (unit normal n facing the camera, mirror direction r of the
viewer, Phong exponent e) the kernel computes

    S = \\int_{P+} max(0, n.w) max(0, r.w)^e dw

over the polygon P seen from its emitting side (w the unit direction from x).

**Polar coordinates about r.** A local frame (X, Y, r) with X along the part
of n perpendicular to r, so that n = (rho, 0, n_z), n_z = n.r = n.v > 0; a
direction is w = (sin a cos phi, sin a sin phi, cos a). Both clips of the
shared model are half-spaces through x: the horizon n.w >= 0 and the
mirror hemisphere r.w >= 0 (a <= pi/2). The region R = P+ clipped by both is
a spherical polygon in the upper hemisphere whose boundary consists of great
circle arcs: the parts of P's edges inside both half-spaces, chords along
the horizon's great circle Gamma_n and chords along the equator a = pi/2.

**Great-circle pieces, rotated about z.** Joining every boundary arc to the
pole r splits R into signed spherical triangles (the pieces): an arc from
azimuth phi_0 to phi_0 + dphi (the signed azimuth it sweeps, |dphi| < pi)
contributes \\int dphi \\int_0^{alpha(phi)} f(a, phi) sin a da, with alpha(phi)
the arc's polar angle at phi; the signed sum over the oriented boundary is
the integral over R (with the pole inside R the boundary winds once about
it). For an arc on the great circle with normal m (in the local frame),
m.w = 0 gives sin alpha = |m_z| / N, cos alpha = |b| / N, b = m_x cos phi +
m_y sin phi, N = sqrt(b^2 + m_z^2) (cos alpha >= 0 on the upper hemisphere;
a circle through the pole, m_z = 0, gives alpha = 0: a piece of no area).

**The inner integral, analytic.** With f = cos^e a (n.w) and n.w = n_z cos a
+ rho cos(phi) sin a (linear in w: no clamp inside R),

    \\int_0^A cos^e a (n_z cos a + c sin a) sin a da
        = n_z (1 - cos^{e+2} A) / (e + 2) + c J(A),   c = rho cos phi,
    J(A) = \\int_0^A cos^e a sin^2 a da = B(sin^2 A; 3/2, (e+1)/2) / 2,

the incomplete beta function, by its continued fraction (Lentz's method, as
Numerical Recipes' ``betacf``) in sin^2 A below the distribution's mean and
by B(3/2, (e+1)/2) minus the complementary fraction in cos^2 A above it (so
it converges in under 30 terms for e from 0 to 1e4, to ~1e-15 relative);
``1 - cos^{e+2}`` is ``-expm1((e+2) log1p(-sin^2 A)/2)``, accurate for small A.

**The outer integral, by Chebyshev polynomials.** Per piece, the outer
integrand F(phi) (the inner integral at phi) is sampled at d + 1 points of
its azimuth range, the degree-d polynomial through them (expressed in
Chebyshev polynomials) is integrated exactly: sum_k w_k F(phi_k) with the
interpolatory weights of the placement (``rule``): ``chebyshev_nodes``, the
zeros of T_{d+1} with Fejer's first-rule weights, or ``regular``, d + 1
equispaced samples including the ends (the report's regular samples; the
closed Newton-Cotes weights, computed exactly in rationals: they alternate
in sign and grow like 2^d, so high degrees amplify rounding, as polynomial
interpolation at equispaced points does).

**Clipping without variable-length polygons per lane** (as the shared
Lambert kernel, ``polygon_lambert``): P's edges are clipped to both
half-spaces (an edge is a segment: one interval of its parameter). The
chords along one clip circle add up, whatever the pairing of exits with
entries, to sum_entries G(c) - sum_exits G(c) over the points c where P's
edges cross that clip plane, G any antiderivative along the circle, after
clamping each crossing to the half of its line inside the other half-space
(a crossing outside it moves to the corner k where the polygon's plane meets
both clip planes, direction +-Y; the test is written divided by rho, so it
stays right as n -> r, where the two clip planes coincide and the corner
splits the chord line between the two circles as the limit does).

- Equator (a = pi/2): F = n_z / (e + 2) + rho cos(phi) J(pi/2), so
  G(phi) = n_z phi / (e + 2) + rho J(pi/2) sin phi, in closed form (phi in
  [-pi/2, pi/2] on the horizon's side).
- Horizon circle Gamma_n: with phi = pi + delta (delta in [-pi/2, pi/2] on the
  mirror hemisphere's side), sin alpha = n_z / N, cos alpha = rho cos delta / N,
  N = sqrt(rho^2 cos^2 delta + n_z^2); each crossing's G(delta_i) - G(delta_0)
  is one more Chebyshev piece over [delta_0, delta_i], delta_0 the lane's
  smallest crossing angle (a common reference cancels: entries and exits are
  as many).

The pieces' sum times the orientation sign (+1 where the vertex order runs
counter-clockwise seen from x) is S; 0 off the emitting side and for a point
in the polygon's plane. Each lane evaluates its K edge pieces and K horizon
pieces at every node (branch-free; a piece of no range has weight 0): 2 K
(d + 1) inner integrals a point, the kernel's ``evaluations``.

The edge loop is unrolled in Python over the K vertices (a scene constant);
the node loop is a symbolic Dr.Jit loop over opaque nodes and weights, and
the vertices enter as opaque values, so one compiled kernel serves every
polygon with K vertices, every degree and both placements.
"""

from __future__ import annotations

from fractions import Fraction
from functools import lru_cache

import numpy as np

from . import LANES, backend, download, opaque, upload
from .polygon_lambert import cross, dot, polygon_constants, side_of
from .segment_shading import chebyshev_rule

PLACEMENTS = ("regular", "chebyshev_nodes")
DEGREES = (2, 64)  # the Chebyshev degrees the method accepts, inclusive
CF_TERMS = 200  # the continued fraction's cap (it converges in < 30 terms for e <= 1e4)
CF_EPS = 1e-16


def regular_rule(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """``(nodes, weights)`` on ``[-1, 1]``: the degree-``degree`` interpolant at
    ``degree + 1`` equispaced points (ends included) integrated exactly, i.e. the
    closed Newton-Cotes rule. The weights in exact rationals: with s = 0 ... m
    the nodes' index, w_k = (2/m) \\int_0^m prod_{j != k} (s - j) ds /
    ((-1)^{m-k} k! (m-k)!), the polynomial prod_{j != k} (s - j) by synthetic
    division of prod_j (s - j) (integer coefficients) by (s - k)."""
    nodes, weights = _regular_rule(int(degree))
    return np.array(nodes), np.array(weights)


@lru_cache(maxsize=None)
def _regular_rule(m: int) -> tuple[tuple, tuple]:
    from math import factorial

    full = [1]  # prod_{j=0}^{m} (s - j), coefficients ascending
    for j in range(m + 1):
        full = [(-j * full[0])] + [full[i - 1] - j * full[i] for i in range(1, len(full))] + [full[-1]]
    weights = []
    for k in range(m + 1):
        # full / (s - k): descending synthetic division (the remainder is 0)
        quotient, carry = [0] * (m + 1), 0
        for i in range(m + 1, 0, -1):
            carry = full[i] + carry * k
            quotient[i - 1] = carry
        integral = sum(Fraction(c * m ** (i + 1), i + 1) for i, c in enumerate(quotient))
        weights.append(Fraction(2, m) * integral / ((-1) ** (m - k) * factorial(k) * factorial(m - k)))
    return tuple(2 * k / m - 1 for k in range(m + 1)), tuple(float(w) for w in weights)


def rule(degree: int, placement: str) -> tuple[np.ndarray, np.ndarray]:
    """The fit's nodes and weights on ``[-1, 1]`` for ``placement`` (``PLACEMENTS``)."""
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) \
            or not DEGREES[0] <= degree <= DEGREES[1]:
        raise ValueError(f"chebyshev_degree: expected an integer in [{DEGREES[0]}, {DEGREES[1]}], got {degree!r}")
    if placement == "regular":
        return regular_rule(int(degree))
    if placement == "chebyshev_nodes":
        return chebyshev_rule(int(degree))
    raise ValueError(f"sample_placement: {placement!r} is not one of {list(PLACEMENTS)}")


def beta_full(e: np.ndarray) -> np.ndarray:
    """``B(3/2, (e+1)/2) / 2 = J(pi/2)`` per exponent (numpy, ``math.lgamma``)."""
    from math import lgamma

    e = np.asarray(e, dtype=np.float64)
    b = (e + 1.0) / 2.0
    return 0.5 * np.exp(np.vectorize(lambda x: lgamma(1.5) + lgamma(x) - lgamma(x + 1.5))(b))


def _log1p(dr, u):
    w = 1.0 + u
    return dr.select(w == 1.0, u, dr.log(w) * u / dr.select(w == 1.0, 1.0, w - 1.0))


def _expm1(dr, y):
    u = dr.exp(y)
    um1 = u - 1.0
    return dr.select(u == 1.0, y, dr.select(um1 == -1.0, -1.0, um1 * y / dr.select(u == 1.0, 1.0, dr.log(u))))


def _pow(dr, c, p):
    """``c^p`` for ``c >= 0`` (0 at c = 0)."""
    return dr.select(c > 0.0, dr.exp(p * dr.log(dr.select(c > 0.0, c, 1.0))), 0.0)


def _betacf(mi, dr, a, b, x):
    """Numerical Recipes' ``betacf``: the continued fraction of the incomplete beta
    function, Lentz's method, per lane until the last factor is within ``CF_EPS`` of 1."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0

    def guard(v):
        return dr.select(dr.abs(v) < tiny, tiny, v)

    d = 1.0 / guard(1.0 - qab * x / qap)
    state = (mi.UInt32(1), mi.Float64(1.0), d, d, mi.Bool(False))

    def body(m, c, d, h, done):
        mf = mi.Float64(m)
        m2 = 2.0 * mf
        aa = mf * (b - mf) * x / ((qam + m2) * (a + m2))
        d = 1.0 / guard(1.0 + aa * d)
        c = guard(1.0 + aa / c)
        h = h * d * c
        aa = -(a + mf) * (qab + mf) * x / ((a + m2) * (qap + m2))
        d = 1.0 / guard(1.0 + aa * d)
        c = guard(1.0 + aa / c)
        step = d * c
        return m + 1, c, d, h * step, dr.abs(step - 1.0) < CF_EPS

    _, _, _, h, _ = dr.while_loop(state, lambda m, c, d, h, done: (m < CF_TERMS) & ~done, body)
    return h


def inner(mi, dr, sin_a, cos_a, c, nz, e, jfull):
    """The inner integral ``n_z (1 - cos^{e+2} A)/(e+2) + c J(A)`` from ``sin A``, ``cos A`` (>= 0)."""
    x = sin_a * sin_a
    b = 0.5 * (e + 1.0)
    low = x < 2.5 / (b + 3.5)  # below the mean of Beta(3/2, b): the fraction in x converges fast
    h = _betacf(mi, dr, dr.select(low, 1.5, b), dr.select(low, b, 1.5), dr.select(low, x, cos_a * cos_a))
    part = sin_a * x * _pow(dr, cos_a, e + 1.0) * h / dr.select(low, 1.5, b)
    j = dr.select(low, 0.5 * part, jfull - 0.5 * part)
    z = -_expm1(dr, (e + 2.0) * 0.5 * _log1p(dr, -x)) / (e + 2.0)
    return nz * z + c * j


def specular_lanes(const, x, n, v, e, jfull, nodes, weights, count):
    """``S`` for the lanes' points (Dr.Jit values): ``x``, ``n``, ``v`` Vector3d, ``e`` and
    ``jfull`` Float64; ``nodes``, ``weights`` the rule on [0, 1] (u_k, w_k / 2) as Float64
    arrays of ``count`` (opaque UInt32) entries."""
    mi, dr = backend()
    rel_w = [p - x for p in const["vertices"]]
    lit, s = side_of(const, rel_w)
    nv = dot(n, v)
    r = 2.0 * nv * n - v
    r = r / dr.sqrt(dot(r, r))
    nz = dot(n, r)
    perp = n - nz * r
    # once more against r: where n is near r, perp is tiny and the rounding of n.r (~1e-16) would leave
    # it a component along r as large as itself (the frame would not be orthonormal)
    perp = perp - dot(perp, r) * r
    rho_w = dr.sqrt(dot(perp, perp))
    # a fixed perpendicular of r where n is (nearly) r (Duff et al.'s branchless basis)
    sign = dr.select(r.z >= 0.0, 1.0, -1.0)
    a0 = -1.0 / (sign + r.z)
    b0 = r.x * r.y * a0
    t0 = mi.Vector3d(1.0 + sign * r.x * r.x * a0, sign * b0, -sign * r.x)
    use = rho_w > 1e-12
    X = dr.select(use, perp / dr.select(use, rho_w, 1.0), t0)
    Y = cross(r, X)
    rho = dot(n, X)
    rel = [mi.Vector3d(dot(p, X), dot(p, Y), dot(p, r)) for p in rel_w]
    hn = [rho * p.x + nz * p.z for p in rel]
    hr = [p.z for p in rel]
    # the corner k = +-Y where the polygon's plane meets both clip planes (on its side of x)
    N = const["normal"]
    k_y = dr.select(dot(N, Y) * dot(N, rel_w[0]) >= 0.0, 1.0, -1.0)
    K = len(rel)

    edges, horizon, equator = [], [], mi.Float64(0.0)
    for i in range(K):
        a, bq = rel[i], rel[(i + 1) % K]
        # the edge clipped to both half-spaces: one parameter interval [lo, hi]
        lo, hi = mi.Float64(0.0), mi.Float64(1.0)
        for ha, hb in ((hn[i], hn[(i + 1) % K]), (hr[i], hr[(i + 1) % K])):
            ina, inb = ha >= 0.0, hb >= 0.0
            crosses = ina != inb
            t = dr.select(crosses, ha / dr.select(crosses, ha - hb, 1.0), 0.0)
            lo = dr.select(crosses & inb, dr.maximum(lo, t), lo)
            hi = dr.select(crosses & ina, dr.minimum(hi, t), hi)
            hi = dr.select(~ina & ~inb, lo, hi)
        ok = hi > lo
        p0, p1 = a + lo * (bq - a), a + hi * (bq - a)
        dphi = dr.atan2(p0.x * p1.y - p0.y * p1.x, p0.x * p1.x + p0.y * p1.y)
        phi0 = dr.atan2(p0.y, p0.x)
        m = cross(a, bq)
        edges.append((phi0, dr.select(ok, dphi, 0.0), m))
        # crossings of the horizon plane: a horizon chord's end, clamped to the mirror hemisphere's side
        ina, inb = hn[i] >= 0.0, hn[(i + 1) % K] >= 0.0
        crosses = ina != inb
        t = dr.select(crosses, hn[i] / dr.select(crosses, hn[i] - hn[(i + 1) % K], 1.0), 0.0)
        c = a + t * (bq - a)
        keep = rho * c.z - nz * c.x >= 0.0  # r.(c - x) >= 0, divided by rho
        cx, cy = dr.select(keep, c.x, 0.0), dr.select(keep, c.y, k_y)
        sigma = dr.select(crosses, dr.select(inb, 1.0, -1.0), 0.0)
        horizon.append((sigma, dr.atan2(-cy, -cx)))
        # crossings of the mirror plane: an equator chord's end, clamped to the horizon's side; closed form
        ina, inb = hr[i] >= 0.0, hr[(i + 1) % K] >= 0.0
        crosses = ina != inb
        t = dr.select(crosses, hr[i] / dr.select(crosses, hr[i] - hr[(i + 1) % K], 1.0), 0.0)
        c = a + t * (bq - a)
        keep = c.x >= 0.0  # n.(c - x) >= 0, divided by rho
        delta = dr.atan2(dr.select(keep, c.y, k_y), dr.select(keep, c.x, 0.0))
        sigma = dr.select(crosses, dr.select(inb, 1.0, -1.0), 0.0)
        equator += sigma * (nz * delta / (e + 2.0) + rho * jfull * dr.sin(delta))
    # the horizon pieces' common reference: the smallest crossing angle
    ref = mi.Float64(4.0)
    for sigma, delta in horizon:
        ref = dr.select(sigma != 0.0, dr.minimum(ref, delta), ref)
    ref = dr.select(ref > 3.0, 0.0, ref)  # no crossing: any finite reference (every span is 0)
    horizon = [(sigma, ref, dr.select(sigma != 0.0, delta - ref, 0.0)) for sigma, delta in horizon]

    def body(k, total):
        u = dr.gather(mi.Float64, nodes, k)
        w = dr.gather(mi.Float64, weights, k)
        acc = mi.Float64(0.0)
        for phi0, dphi, m in edges:
            sp, cp = dr.sincos(phi0 + u * dphi)
            bb = m.x * cp + m.y * sp
            nn = dr.sqrt(bb * bb + m.z * m.z)
            pos = nn > 0.0
            inv = 1.0 / dr.select(pos, nn, 1.0)
            sin_a = dr.select(pos, dr.abs(m.z) * inv, 0.0)
            cos_a = dr.select(pos, dr.abs(bb) * inv, 1.0)
            acc += dphi * inner(mi, dr, sin_a, cos_a, rho * cp, nz, e, jfull)
        for sigma, ref_, span in horizon:
            cd = dr.cos(ref_ + u * span)
            q = rho * dr.abs(cd)  # cos delta >= 0 on [-pi/2, pi/2]; abs only against rounding
            nn = dr.sqrt(q * q + nz * nz)
            pos = nn > 0.0
            inv = 1.0 / dr.select(pos, nn, 1.0)
            acc += sigma * span * inner(mi, dr, dr.select(pos, nz * inv, 0.0), dr.select(pos, q * inv, 1.0),
                                        -q, nz, e, jfull)
        return k + 1, total + w * acc

    _, total = dr.while_loop((mi.UInt32(0), mi.Float64(0.0)), lambda k, t: k < count, body)
    return dr.select(lit, s * (total + equator), 0.0)


def specular(light, position: np.ndarray, normal: np.ndarray, view: np.ndarray, n_exp: np.ndarray,
             degree: int, placement: str) -> tuple[np.ndarray, int]:
    """``(S [P], evaluations)``: the Phong lobe integral S of the polygon light ``light``
    (``methods.polygon_light.PolygonLight``) at points ``position [P, 3]`` (unit ``normal``
    facing the camera, unit ``view`` toward the eye, Phong exponents ``n_exp [P]``), by
    Tanaka & Takahashi's pieces and a degree-``degree`` Chebyshev fit with ``placement``;
    ``evaluations`` = the inner integrals evaluated (2 K (degree + 1) a point)."""
    mi, dr = backend()
    t, w = rule(degree, placement)
    points = len(position)
    out = np.zeros(points)
    if points == 0:
        return out, 0
    const = polygon_constants(light)
    nodes, weights = upload(0.5 * (t + 1.0)), upload(0.5 * w)
    n_exp = np.asarray(n_exp, np.float64)
    x_all, n_all, v_all = upload(position, "v3"), upload(normal, "v3"), upload(view, "v3")
    e_all, j_all = upload(n_exp), upload(beta_full(n_exp))
    dr.eval(x_all, n_all, v_all, e_all, j_all, nodes, weights)
    count = opaque(len(t), "u32")
    for p0 in range(0, points, LANES):
        lanes = min(LANES, points - p0)
        p = dr.arange(mi.UInt32, lanes) + opaque(p0, "u32")
        s = specular_lanes(const, dr.gather(mi.Vector3d, x_all, p), dr.gather(mi.Vector3d, n_all, p),
                           dr.gather(mi.Vector3d, v_all, p), dr.gather(mi.Float64, e_all, p),
                           dr.gather(mi.Float64, j_all, p), nodes, weights, count)
        dr.eval(s)
        out[p0:p0 + lanes] = download(s)
    return out, points * 2 * len(light.vertices) * len(t)
