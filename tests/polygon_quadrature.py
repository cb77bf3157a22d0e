"""An independent reference for integrals over a polygon light seen from a point: 2-D quadrature
over the polygon's plane (tests only), by mpmath or by float64 numpy on the same pieces.

    \\int_{P'} f(w) dw = \\int_{P'} f(unit(p - x)) |N.(p - x)| / |p - x|^3 dA(p)

over P' = P clipped to half-spaces m.(p - x) >= 0 (the integrand's kinks, max(0, .), sit on the clip
lines, so every piece is smooth). P is ear-clipped into triangles (``methods.polygon_light``), each
triangle clipped by the half-planes (Sutherland-Hodgman, exact for a convex piece), each convex piece
fanned into triangles from ``peak`` when it holds that point (the Phong lobe's maximum: the peak
then sits at a corner, where the Duffy map below resolves it) or else from its first vertex. A
triangle (A, B, C) is the unit square under p = A + s((B - A) + t (C - B)) (Jacobian s |det|),
integrated by mpmath's tanh-sinh (``mpmath.quad``) at ``dps`` digits, the radial coordinate s split
at ``splits`` (geometric, for a sharp peak at s = 0).

``method = "float64"`` integrates the same pieces and splits by tensor Gauss-Legendre rules in numpy
(``_float64_quad``), doubling the nodes per axis from 32 until two rules agree to ``FLOAT64_RTOL`` of
the integral so far: the same digits as mpmath at 15 (``dps=15``, what the fast tests asked for),
in milliseconds instead of seconds; the slow tests keep mpmath at 20 digits and check the two agree.
"""

from __future__ import annotations

import mpmath
import numpy as np

from methods.polygon_light import ear_clip, plane_frame


def _clip(poly: list, a: float, b: float, c: float) -> list:
    """A convex 2-D polygon clipped to a s + b t + c >= 0."""
    out = []
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        hp, hq = a * p[0] + b * p[1] + c, a * q[0] + b * q[1] + c
        if hp >= 0:
            out.append(p)
        if (hp >= 0) != (hq >= 0):
            f = hp / (hp - hq)
            out.append((p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])))
    return out


def pieces(vertices, x, clip_normals, peak=None):
    """The triangles ``[(A, B, C)]`` (2-D plane coordinates) tiling P' and the frame ``(o, u, w)``."""
    o, u, w = plane_frame(vertices)
    v2 = [((p - o) @ u, (p - o) @ w) for p in np.asarray(vertices, float)]
    peak2 = None if peak is None else ((peak - o) @ u, (peak - o) @ w)
    out = []
    for tri in ear_clip(vertices):
        poly = [v2[i] for i in tri]
        for m in clip_normals:
            poly = _clip(poly, m @ u, m @ w, m @ (o - x))
            if len(poly) < 3:
                break
        if len(poly) < 3:
            continue
        fan = poly
        if peak2 is not None and len(_clip_inside(poly, peak2)) == len(poly):
            fan = [peak2] + poly + [poly[0]]
            out.extend((fan[0], fan[i], fan[i + 1]) for i in range(1, len(fan) - 1))
            continue
        out.extend((fan[0], fan[i], fan[i + 1]) for i in range(1, len(fan) - 1))
    return out, (o, u, w)


def _clip_inside(poly, q):
    """The edges of convex ``poly`` that have ``q`` on their inner side (all of them when q is inside)."""
    sign = np.sign(sum(p[0] * r[1] - r[0] * p[1] for p, r in zip(poly, poly[1:] + poly[:1])))
    return [i for i in range(len(poly))
            if sign * ((poly[(i + 1) % len(poly)][0] - poly[i][0]) * (q[1] - poly[i][1])
                       - (poly[(i + 1) % len(poly)][1] - poly[i][1]) * (q[0] - poly[i][0])) >= 0]


FLOAT64_RTOL = 1e-13  # two successive float64 rules agree to this fraction of the integral so far
FLOAT64_MAX_NODES = 1024  # per axis; a piece that needs more is an error, not a silent answer


def _float64_quad(f, o, u, w, x, A, B, C, a, b, scale):
    """The mpmath integrand ``g`` of ``solid_angle_integral`` on the triangle (A, B, C), s in [a, b], by
    n x n Gauss-Legendre nodes, n doubled from 32 until two rules agree to ``FLOAT64_RTOL x max(|I|,
    scale)``. ``f`` takes the unit direction's components as numpy arrays."""
    A, B, C = (np.asarray(q, float) for q in (A, B, C))
    e1, e2 = B - A, C - B
    det = abs(e1[0] * e2[1] - e1[1] * e2[0])
    normal = np.cross(u, w)
    previous, n = None, 32
    while True:
        nodes, weights = np.polynomial.legendre.leggauss(n)
        s = a + (b - a) * (nodes + 1.0) / 2.0
        t = (nodes + 1.0) / 2.0
        S, T = np.meshgrid(s, t, indexing="ij")
        ps = A[0] + S * (e1[0] + T * e2[0])
        pt = A[1] + S * (e1[1] + T * e2[1])
        d = o + ps[..., None] * u + pt[..., None] * w - x
        r2 = np.einsum("...k,...k->...", d, d)
        r = np.sqrt(r2)
        cos_light = np.abs(d @ normal) / r
        g = f(d[..., 0] / r, d[..., 1] / r, d[..., 2] / r) * cos_light / r2 * S * det
        value = float((b - a) / 4.0 * (weights @ g @ weights))
        if previous is not None and abs(value - previous) <= FLOAT64_RTOL * max(abs(value), scale, 1e-300):
            return value
        previous, n = value, 2 * n
        if n > FLOAT64_MAX_NODES:
            raise RuntimeError(f"float64 quadrature did not converge on a piece with {FLOAT64_MAX_NODES // 2} nodes "
                               "per axis: use mpmath")


def solid_angle_integral(vertices, x, f, clip_normals=(), peak=None, dps=20, splits=(), method="tanh-sinh",
                         bound=None):
    """\\int_{P'} f(w) dw by mpmath, ``f`` taking the unit direction ``w`` as three mpf and returning an
    mpf; P' is P clipped to the half-spaces ``m.(p - x) >= 0`` for ``m`` in ``clip_normals``.
    ``bound(directions [M, 3]) -> float``, when given, bounds |f| on a triangle from unit directions
    along its edges: triangles are then taken largest bound first and one whose bound times its solid
    angle is below 1e-17 of the sum so far is left out (the Phong lobe's far pieces at e = 1000).
    ``method = "float64"``: numpy instead of mpmath (``_float64_quad``; ``f`` then takes and returns
    numpy arrays, ``dps`` is not used), a float."""
    tris, (o, u, w) = pieces(np.asarray(vertices, float), np.asarray(x, float),
                             [np.asarray(m, float) for m in clip_normals], peak)
    x = np.asarray(x, float)
    budget = [np.inf] * len(tris)
    if bound is not None:
        budget = []
        for tri in tris:
            p3 = np.array([o + a * u + b * w for a, b in tri])
            s = np.linspace(0, 1, 401)[:, None]
            edge = np.concatenate([p3[i] + s * (p3[(i + 1) % 3] - p3[i]) for i in range(3)]) - x
            budget.append(bound(edge / np.linalg.norm(edge, axis=1, keepdims=True)) * _solid_angle(p3 - x))
        order = np.argsort(budget)[::-1]
        tris, budget = [tris[i] for i in order], [budget[i] for i in order]
    if method == "float64":
        total = 0.0
        for (A, B, C), most in zip(tris, budget):
            if most < 1e-17 * abs(total):
                continue
            for a, b in zip((0.0, *splits), (*splits, 1.0)):
                total += _float64_quad(f, o, u, w, x, A, B, C, a, b, abs(total))
        return total
    with mpmath.workdps(dps):
        mp = mpmath.mpf
        O, U, W, X = ([mp(float(c)) for c in vec] for vec in (o, u, w, x))
        N = [U[1] * W[2] - U[2] * W[1], U[2] * W[0] - U[0] * W[2], U[0] * W[1] - U[1] * W[0]]
        total = mp(0)
        for (A, B, C), most in zip(tris, budget):
            if most < 1e-17 * abs(total):
                continue
            A, B, C = [mp(float(c)) for c in A], [mp(float(c)) for c in B], [mp(float(c)) for c in C]
            e1 = (B[0] - A[0], B[1] - A[1])
            e2 = (C[0] - B[0], C[1] - B[1])
            det = abs(e1[0] * e2[1] - e1[1] * e2[0])

            def g(s, t):
                ps = A[0] + s * (e1[0] + t * e2[0])
                pt = A[1] + s * (e1[1] + t * e2[1])
                d = [O[k] + ps * U[k] + pt * W[k] - X[k] for k in range(3)]
                r2 = d[0] ** 2 + d[1] ** 2 + d[2] ** 2
                r = mpmath.sqrt(r2)
                cosl = abs(N[0] * d[0] + N[1] * d[1] + N[2] * d[2]) / r
                return f(d[0] / r, d[1] / r, d[2] / r) * cosl / r2 * s * det

            total += mpmath.quad(g, [0, *splits, 1], [0, 1], method=method)
        return total


def _solid_angle(t):
    """The solid angle of the triangle with corners ``t [3, 3]`` seen from the origin (Van Oosterom & Strackee)."""
    a, b, c = t
    la, lb, lc = (np.linalg.norm(q) for q in t)
    den = la * lb * lc + (a @ b) * lc + (a @ c) * lb + (b @ c) * la
    return abs(2 * np.arctan2(a @ np.cross(b, c), den))


def phong_integral(vertices, x, n, r, e, dps=20, method="gauss-legendre"):
    """S = \\int_P max(0, n.w) max(0, r.w)^e dw by ``solid_angle_integral``: the polygon clipped to both
    half-spaces (the kinks), fanned from the lobe's peak (where x + t r meets the plane, t > 0), the
    radial coordinate split geometrically for a sharp lobe, far pieces left out by their bound."""
    n, r, x, v = (np.asarray(q, float) for q in (n, r, x, vertices))
    o, u, w = plane_frame(v)
    normal = np.cross(u, w)
    t = (normal @ (o - x)) / (normal @ r) if normal @ r != 0 else -1.0
    peak = x + t * r if t > 0 else None
    splits = tuple(10.0 ** -np.arange(1, 1 + int(np.log10(max(e, 1))) + 1)[::-1] * 3) if e >= 30 else ()
    if method == "float64":  # the pieces are clipped to both half-spaces: max(0, .) only drops rounding below 0
        def f(a, b, c):
            return np.maximum(n[0] * a + n[1] * b + n[2] * c, 0.0) * np.maximum(r[0] * a + r[1] * b + r[2] * c, 0.0) ** e
    else:
        def f(a, b, c):
            return (n[0] * a + n[1] * b + n[2] * c) * (r[0] * a + r[1] * b + r[2] * c) ** e
    return solid_angle_integral(
        v, x, f, [n, r], peak=peak, dps=dps, splits=splits, method=method,
        bound=lambda d: float(np.max(np.clip(d @ r, 0, 1)) ** e) if e > 0 else 1.0)
