"""Kernel: the Phong term of a polygon light for integer exponents by Arvo's
irradiance tensors (``methods.algorithms.polygon_exact`` derives the
formulas), one lane a shiny point, float64.

Per lane (x, unit normal n, mirror direction r, integer exponent e):

    S = \\int_{A} (n.w) (r.w)^e dw,   A = P clipped to n.w >= 0 and r.w >= 0
      = [ e (r.n) tau^{e-1} + sum_arcs (n.m_i) E_i^e ] / (e + 2)
    tau^{k+1} = [ k tau^{k-1} + sum_arcs (r.m_i) E_i^k ] / (k + 2),   tau^{-1} = 0, tau^0 = Omega(A)
    E_i^{k+2} = [ (k + 1) c_i^2 E_i^k - (g_b^{k+1} g'_b - g_a^{k+1} g'_a) ] / (k + 2)
    E_i^0 = Theta_i,  E_i^1 = -(g'_b - g'_a)

over the arcs a -> b of A's boundary (great arcs: the parts of P's edges in
both half-spaces, and chords on the two clip planes), m_i = unit(a x b),
g = r.u and g' = r.(m_i x u) at an arc's ends (u their unit directions),
c_i^2 = 1 - (r.m_i)^2. One chain of E per arc, of e's parity, runs from
k = e mod 2 up to e, and tau's chain beside it; a symbolic Dr.Jit loop runs
the e/2 steps in registers (lanes of different exponents stop apart).

The chords, as in ``polygon_lambert``, without clipping per lane: on the
horizon plane's line L1 a chord's terms are differences of antiderivatives
along its great circle (oriented by n): H^0 = the angle phi from a fixed
point of it, H^1 = -g', H^{k+2} = [(k + 1) c_L^2 H^k - g^{k+1} g'] / (k + 2),
c_L^2 = 1 - (r.n)^2, so every chord end, the point where an edge crosses
the plane, adds sigma (r.n) H^k to the tau sums and sigma H^e to S (sigma =
+1 where the edge enters the half-space, -1 where it leaves). On the
r-plane's line L2, g = 0: its chords add only to Omega and tau^1, the angle
they subtend about r. Two clip planes: a crossing on L1 outside r.w >= 0 is
moved to the end z of L1's half-line inside it (and one on L2 outside the
horizon to the end of L2's half-line): both lines end at the same point z
(where the line x + s (n x r) meets P's plane, taken as a direction: z may
lie at infinity), so the clipped chords still meet. Where n x r vanishes
(r = n: the planes coincide) the r-clip is dropped (the horizon clip alone is
the same region). Omega(A) (odd e) is the sum over the arcs of the signed
solid angles of the triangles (r, a, b) (Van Oosterom & Strackee's formula):
-r lies outside A, so the fan from r counts A once; on a line the fan's term
is again a difference (from the lane's first chord end). P's vertex order
gives A's orientation; sign(N.(p_0 - x)) makes S positive from either side,
and the emitting-side rule is ``polygon_lambert``'s.

Precision (NUMERICS.md, "Phong specular"): both recurrences run upward and
multiply the previous term by (k + 1)/(k + 2) c^2 <= 1 (tau's by k/(k + 2)),
so an error made at one step is damped, never amplified, and the rounding of
the e/2 steps adds up about linearly: 1.6e-13 relative at e = 1000 where the
lobe's peak falls on the light, an absolute error below 1.4e-13 x 2 pi/(e + 2)
in the lobe's tails (``methods.algorithms.polygon_exact`` has the numbers).
g^{k+1} underflows to 0 for g < 0.5 near e = 1000, a term then far below the
result.
"""

from __future__ import annotations

import numpy as np

from . import LANES, backend, download, opaque, upload
from .polygon_lambert import cross, dot, polygon_constants, side_of


def _norm(a):
    _, dr = backend()
    return dr.sqrt(dot(a, a))


def _fan(r, a, b):
    """The signed solid angle of the spherical triangle (r, a, b) (r unit; a, b of any length)."""
    _, dr = backend()
    la, lb = _norm(a), _norm(b)
    return 2.0 * dr.atan2(dot(r, cross(a, b)), la * lb + dot(r, a) * lb + dot(r, b) * la + dot(a, b))


def _angle(axis, ref, c):
    """The signed angle from ``ref`` to ``c`` about ``axis`` (both perpendicular to it)."""
    _, dr = backend()
    return dr.atan2(dot(axis, cross(ref, c)), dot(ref, c))


def _unit(a):
    _, dr = backend()
    length = _norm(a)
    return a / dr.select(length > 0.0, length, 1.0)


def phong_lanes(const, x, n, r, e):
    """``S`` for the lanes' points: ``x``, unit ``n`` and ``r`` (``Vector3d``), ``e`` (``Float64``,
    integer-valued, >= 0)."""
    mi, dr = backend()
    k_count = len(const["vertices"])
    rel = [p - x for p in const["vertices"]]
    lit, s = side_of(const, rel)
    N = const["normal"]
    m = cross(n, r)
    merged = dot(m, m) < 1e-30  # r = n: one clip plane
    nm = dot(N, m)
    d = dot(N, rel[0])
    z = m * dr.select((d >= 0.0) == (nm >= 0.0), 1.0, -1.0)  # the lines' common end, as a direction
    h1 = [dot(n, p) for p in rel]
    h2 = [dr.select(merged, 1.0, dot(r, p)) for p in rel]
    one, zero = mi.Float64(1.0), mi.Float64(0.0)

    arcs, ends1, ends2 = [], [], []  # (a', b'); (sigma, point) on L1; on L2
    for i in range(k_count):
        j = (i + 1) % k_count
        a, b = rel[i], rel[j]
        lo, hi = zero, one
        for h, ends, other in ((h1, ends1, h2), (h2, ends2, h1)):
            ha, hb = h[i], h[j]
            ina, inb = ha >= 0.0, hb >= 0.0
            crosses = ina != inb
            t = dr.select(crosses, ha / dr.select(crosses, ha - hb, 1.0), 0.0)
            lo = dr.select(~ina & inb, dr.maximum(lo, t), lo)
            hi = dr.select(ina & ~inb, dr.minimum(hi, t), hi)
            empty = ~ina & ~inb
            lo, hi = dr.select(empty, one, lo), dr.select(empty, zero, hi)
            sigma = dr.select(~ina & inb, 1.0, dr.select(ina & ~inb, -1.0, 0.0))
            c = a + t * (b - a)
            inside_other = (other[i] + t * (other[j] - other[i])) >= 0.0
            ends.append((sigma, dr.select(inside_other, c, z)))
        empty = lo >= hi
        a2 = dr.select(empty, a, dr.select(lo > 0.0, a + lo * (b - a), a))
        b2 = dr.select(empty, a, dr.select(hi < 1.0, a + hi * (b - a), b))
        arcs.append((a2, b2))

    # each line's reference point: its first chord end (any point of the line's half circle would do)
    refs = []
    for ends in (ends1, ends2):
        ref, found = ends[0][1], mi.Bool(False)
        for sigma, c in ends:
            ref = dr.select((sigma != 0.0) & ~found, c, ref)
            found = found | (sigma != 0.0)
        refs.append(ref)
    ref1, ref2 = refs

    rn = dot(r, n)
    cl2 = dr.maximum(0.0, 1.0 - rn * rn)
    odd = (e - 2.0 * dr.floor(0.5 * e)) > 0.5
    # per arc: multipliers, the E chain's start and the power factors
    omega = mi.Float64(0.0)
    tracks = []  # (mu_r, mu_n, c2, E, Pa, ga2, gpa, Pb, gb2, gpb) per edge arc
    for a2, b2 in arcs:
        w = cross(a2, b2)
        length = _norm(w)
        mhat = w / dr.select(length > 0.0, length, 1.0)
        theta = dr.atan2(length, dot(a2, b2))
        ua, ub = _unit(a2), _unit(b2)
        ga, gb = dot(r, ua), dot(r, ub)
        gpa, gpb = dot(r, cross(mhat, ua)), dot(r, cross(mhat, ub))
        mu_r = dot(r, mhat)
        omega += dr.select(length > 0.0, _fan(r, a2, b2), 0.0)
        e0 = dr.select(odd, -(gpb - gpa), theta)
        tracks.append((mu_r, dot(n, mhat), dr.maximum(0.0, 1.0 - mu_r * mu_r), e0,
                       dr.select(odd, ga * ga, ga), ga * ga, gpa, dr.select(odd, gb * gb, gb), gb * gb, gpb))
    chords = []  # (sigma, H, P, g2, gp) per L1 chord end
    x2 = mi.Float64(0.0)  # the L2 chords' angle about r (their only terms)
    for sigma, c in ends1:
        u = _unit(c)
        g, gp = dot(r, u), dot(r, cross(n, u))
        omega += sigma * _fan(r, ref1, c)
        h0 = dr.select(odd, -gp, _angle(n, ref1, c))
        chords.append((sigma, h0, dr.select(odd, g * g, g), g * g, gp))
    for sigma, c in ends2:
        x2 += sigma * _angle(r, ref2, c)
    omega += x2

    k0 = dr.select(odd, one, zero)
    tau0 = dr.select(odd, omega, zero)
    state = [k0, tau0]
    for t in tracks:
        state += [t[3], t[4], t[7]]
    for c in chords:
        state += [c[1], c[2]]

    def step(k, tau, *rest):
        rest = list(rest)
        total = dr.select(k == 0.0, x2, 0.0)
        out = []
        for i, t in enumerate(tracks):
            E, Pa, Pb = rest[3 * i:3 * i + 3]
            total += t[0] * E
            out += [((k + 1.0) * t[2] * E - (Pb * t[9] - Pa * t[6])) / (k + 2.0), Pa * t[5], Pb * t[8]]
        base = 3 * len(tracks)
        for i, c in enumerate(chords):
            H, P = rest[base + 2 * i:base + 2 * i + 2]
            total += rn * c[0] * H
            out += [((k + 1.0) * cl2 * H - P * c[4]) / (k + 2.0), P * c[3]]
        return (k + 2.0, (k * tau + total) / (k + 2.0), *out)

    final = dr.while_loop(tuple(state), lambda k, *_: k < e, step)
    tau, rest = final[1], final[2:]
    total = dr.select(e == 0.0, rn * x2, 0.0)
    for i, t in enumerate(tracks):
        total += t[1] * rest[3 * i]
    base = 3 * len(tracks)
    for i, c in enumerate(chords):
        total += c[0] * rest[base + 2 * i]
    S = s * (e * rn * tau + total) / (e + 2.0)
    return dr.select(lit, S, 0.0)


def phong(light, position: np.ndarray, normal: np.ndarray, mirror: np.ndarray, exponent: np.ndarray) -> np.ndarray:
    """``S [P]``: \\int_{P+} max(0, n.w) max(0, r.w)^e dw of the polygon light ``light`` at points
    ``position [P, 3]`` with unit normals ``normal``, unit mirror directions ``mirror`` ``[P, 3]`` and
    integer exponents ``exponent [P]`` (>= 0)."""
    mi, dr = backend()
    points = len(position)
    out = np.zeros(points)
    if points == 0:
        return out
    e_np = np.asarray(exponent, np.float64)
    if np.any(e_np < 0) or np.any(e_np != np.round(e_np)):
        raise ValueError("polygon_phong: exponents must be integers >= 0")
    const = polygon_constants(light)
    x_all, n_all, r_all, e_all = upload(position, "v3"), upload(normal, "v3"), upload(mirror, "v3"), upload(e_np)
    dr.eval(x_all, n_all, r_all, e_all)
    for p0 in range(0, points, LANES):
        lanes = min(LANES, points - p0)
        p = dr.arange(mi.UInt32, lanes) + opaque(p0, "u32")
        S = phong_lanes(const, dr.gather(mi.Vector3d, x_all, p), dr.gather(mi.Vector3d, n_all, p),
                        dr.gather(mi.Vector3d, r_all, p), dr.gather(mi.Float64, e_all, p))
        dr.eval(S)
        out[p0:p0 + lanes] = download(S)
    return out
