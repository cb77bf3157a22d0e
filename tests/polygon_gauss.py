"""An independent numpy reference for the polygon-light integrals (tests only): Gauss quadrature over
the light's area, on the ear-clipping triangles clipped exactly by the integrand's half-spaces.

    D = \\int_{P+} max(0, n.w) dw,   S = \\int_{P+} max(0, n.w) max(0, r.w)^e dw

as area integrals over P with dw = |N.(q - x)| / |q - x|^3 dA. Each triangle of ``PolygonLight.
triangles`` is cut by the planes through x where the clamps switch (n.(q - x) = 0, and r.(q - x) = 0
for S): a convex triangle by half-spaces is a convex polygon, fanned into triangles on which the
integrand is smooth, each split ``splits`` times into 4 congruent ones and integrated by a collapsed
(Duffy) Gauss-Legendre product rule of ``order`` x ``order`` nodes. So the error falls spectrally
with the order, and nothing here shares code with the kernels (sphere-domain contour integrals)."""

from __future__ import annotations

import numpy as np


def _clip(poly: list, normal: np.ndarray, x: np.ndarray) -> list:
    """Sutherland-Hodgman of a convex polygon (list of 3-D points) by ``normal.(q - x) >= 0``."""
    out = []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        ha, hb = normal @ (a - x), normal @ (b - x)
        if ha >= 0:
            out.append(a)
        if (ha >= 0) != (hb >= 0):
            out.append(a + ha / (ha - hb) * (b - a))
    return out


def _split(tri: np.ndarray, times: int) -> list:
    tris = [tri]
    for _ in range(times):
        new = []
        for a, b, c in tris:
            ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
            new += [np.array(t) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))]
        tris = new
    return tris


def _triangle_rule(order: int):
    """Nodes (barycentric s, t) and weights of the collapsed Gauss-Legendre rule on the unit triangle."""
    g, w = np.polynomial.legendre.leggauss(order)
    g, w = (g + 1) / 2, w / 2
    u, v = np.meshgrid(g, g, indexing="ij")
    wu, wv = np.meshgrid(w, w, indexing="ij")
    s, t = u.ravel(), (v * (1 - u)).ravel()
    return s, t, (wu * wv * (1 - u)).ravel()


def integrals(light, x, n, view, e, order: int = 24, splits: int = 0) -> tuple[float, float]:
    """``(D, S)`` at one point ``x`` (unit normal ``n``, unit ``view``, exponent ``e``)."""
    x, n, view = (np.asarray(a, np.float64) for a in (x, n, view))
    N = light.normal
    h = N @ (x - light.vertices[0])
    lit = {"front": h > 0, "back": h < 0, "both": h != 0}[light.sides]
    if not lit:
        return 0.0, 0.0
    r = 2 * (n @ view) * n - view
    s, t, wq = _triangle_rule(order)
    out = []
    for planes, power in (((n,), 0.0), ((n, r), e)):
        total = 0.0
        for tri in light.triangles():
            poly = list(tri)
            for m in planes:
                poly = _clip(poly, m, x)
            for j in range(1, len(poly) - 1):
                fan = np.array([poly[0], poly[j], poly[j + 1]])
                if np.linalg.norm(np.cross(fan[1] - fan[0], fan[2] - fan[0])) == 0:
                    continue
                a, b, c = np.moveaxis(np.array(_split(fan, splits)), 1, 0)  # every piece of the fan at once
                area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
                d = a[:, None] + s[None, :, None] * (b - a)[:, None] + t[None, :, None] * (c - a)[:, None] - x
                dist = np.linalg.norm(d, axis=2)
                w = d / dist[..., None]
                f = np.maximum(0, w @ n) * np.maximum(0, w @ r) ** power * np.abs(d @ N) / dist ** 3
                total += float(2 * area @ (f @ wq))
        out.append(total)
    return out[0], out[1]
