"""The seed's §2.2 claim, "If regular samples are taken on the curve,
Chebyshev approximation is assured to return the best (min-max) polynomial
for a given polynomial degree", tested on the integrands Tanaka-Takahashi
actually fits.

The integrands: a pentagonal light (radius 1, 1.6 above the plane, emitting
down) over a glossy plane seen from a camera at 30 degrees elevation, one
image per Phong exponent (``--exponents``, default 10 100 1000) at
``--size``; per exponent the ``--pixels`` shaded points whose specular term
S is largest (the highlight), and all of their pieces
(``methods.kernels.polygon_specular``: the K edge pieces and the horizon
pieces that sweep a non-zero azimuth range). A piece's azimuth integrand
F(phi) (the inner polar integral, by the kernel's own ``inner``) is mapped to
[-1, 1]; pieces whose F varies by less than 1e-9 of its size (a flat piece,
fitted to rounding by any degree) are left out, and so are degrees at which
some fit's error is below 1e-11 of F's size (within 1e4 of F's own rounding,
~1e-15, where a ratio would measure noise).

Per piece and degree d (``--degrees``, default 2 ... 32), the maximum error
over a grid of 4097 Chebyshev-distributed points of

- ``regular``: the degree-d interpolant at d + 1 equispaced samples, ends
  included (the report's regular samples; the method's ``regular``);
- ``chebyshev nodes``: the interpolant at the d + 1 zeros of T_{d+1} (the
  method's ``chebyshev_nodes``);
- ``regular, least squares``: the least-squares Chebyshev series of degree d
  through 8 (d + 1) equispaced samples (another reading of "a Chebyshev
  approximation from regular samples");
- ``minimax``: the best uniform approximation of degree d on the same grid, by
  the Remez exchange algorithm (``remez``: its levelled error and the grid
  maximum bracket the minimax error, de la Vallee Poussin's bound; a row
  counts where the bracket is within 1e-3, the rest are counted as ``remez
  not converged`` and left out of the ratios).

The ratio fit / minimax is >= 1 by definition; 1 means the fit is the
min-max polynomial. The rule: the claim holds for a fit where the median
ratio over the pieces is at most 1.1 at every degree (confirmed); it is
refuted where the median ratio reaches 2 at some degree; else inconclusive.
The verdict is stated for the regular samples (the claim's own) and, beside
it, for the Chebyshev nodes.

    penumbra study chebyshev-minimax [--exponents 10 100 1000] [--degrees 2 3 ... 32] [--pixels 6] [--size 48]
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from methods.limits import image_side

from . import StudyError, StudyOutput, study

GRID = 4097
FLAT = 1e-9  # a piece whose F varies by less than this times its size is flat
ROUNDING = 1e-11  # a fit error below this times F's size is within 1e4 of F's own rounding
REMEZ_TOL = 1e-6  # the Remez target: bracket within 1e-6
BRACKET = 1e-3  # a degree whose bracket stays wider than this (relative) is counted as not converged
CONFIRM, REFUTE = 1.1, 2.0


def remez(f: np.ndarray, x: np.ndarray, degree: int, iterations: int = 60):
    """The degree-``degree`` polynomial of best uniform approximation to samples ``f`` on the grid ``x``
    (sorted, in [-1, 1]) by the Remez exchange algorithm in the Chebyshev basis: ``(coefficients, max
    error, levelled error, iterations)`` of the best iterate (the smallest max error). Start: the d + 2
    Chebyshev extrema; each step solves p(x_i) + (-1)^i E = f(x_i) on the reference, then takes as the new
    reference one extremum of the error per run of constant sign (the d + 2 consecutive runs holding the
    largest error, with the largest smallest extremum), until the grid maximum and |E| agree to
    ``REMEZ_TOL``. |E| <= minimax <= max error (de la Vallee Poussin), so the two bracket the minimax."""
    m = degree + 2
    ref = np.searchsorted(x, np.cos(np.pi * np.arange(m)[::-1] / (m - 1)))
    ref = np.unique(np.clip(ref, 0, len(x) - 1))
    if len(ref) < m:
        ref = np.linspace(0, len(x) - 1, m).astype(int)
    best = (None, np.inf, 0.0, 0)
    for it in range(1, iterations + 1):
        a = np.polynomial.chebyshev.chebvander(x[ref], degree)
        system = np.c_[a, (-1.0) ** np.arange(m)]
        sol = np.linalg.solve(system, f[ref])
        coef, level = sol[:-1], abs(sol[-1])
        err = f - np.polynomial.chebyshev.chebval(x, coef)
        worst = float(np.abs(err).max())
        if worst < best[1]:
            best = (coef, worst, level, it)
        else:
            best = (best[0], best[1], max(best[2], level), it)
        if worst - level <= REMEZ_TOL * worst:
            break
        # one extremum per run of constant sign
        sign = np.sign(err)
        sign[sign == 0] = 1
        runs = np.split(np.arange(len(x)), np.flatnonzero(np.diff(sign)) + 1)
        peaks = np.array([r[np.argmax(np.abs(err[r]))] for r in runs])
        if len(peaks) < m:  # no alternation left to exchange (an error at rounding): stop
            break
        top = int(np.argmax(np.abs(err[peaks])))
        starts = range(max(0, top - m + 1), min(top, len(peaks) - m) + 1)
        first = max(starts, key=lambda s: np.abs(err[peaks[s:s + m]]).min())
        ref = peaks[first:first + m]
    return best


def _fits(f_of, degree: int, grid: np.ndarray, values: np.ndarray) -> dict:
    """Max grid errors of the three fits of ``f_of`` (a function of t in [-1, 1])."""
    cheb = np.polynomial.chebyshev
    out = {}
    t = np.linspace(-1.0, 1.0, degree + 1)
    out["regular"] = cheb.chebfit(t, f_of(t), degree)
    t = np.cos((2.0 * np.arange(degree + 1) + 1.0) * np.pi / (2.0 * degree + 2.0))
    out["chebyshev nodes"] = cheb.chebfit(t, f_of(t), degree)
    t = np.linspace(-1.0, 1.0, 8 * (degree + 1))
    out["regular, least squares"] = cheb.chebfit(t, f_of(t), degree)
    return {k: float(np.abs(values - cheb.chebval(grid, c)).max()) for k, c in out.items()}


def _scene(exponent: float, size: int):
    from methods.scene_file import scene_from_dict

    a = 0.3 + np.arange(5) * 2 * np.pi / 5
    pentagon = np.stack([np.cos(a), np.sin(a), np.full(5, 1.6)], axis=1)[::-1]  # clockwise from +z: emits down
    return scene_from_dict({
        "name": f"pentagon_n{exponent:g}",
        "camera": {"eye": [0.0, -3.6, 2.1], "target": [0.0, 0.4, 0.0], "up": [0.0, 0.0, 1.0], "fov": 50.0,
                   "resolution": [size, size]},
        "light": {"kind": "polygon", "vertices": pentagon.tolist(), "radiance": [5.0, 5.0, 5.0], "sides": "front"},
        "materials": {"glossy": {"kd": [0.2, 0.2, 0.2], "ks": [0.7, 0.7, 0.7], "n": float(exponent)}},
        "objects": [{"type": "quad", "points": [[-3, -3, 0], [3, -3, 0], [3, 4, 0], [-3, 4, 0]],
                     "material": "glossy"}],
    }, source="<chebyshev-minimax>")


def pieces(light, x, n, v, e):
    """The pieces of one point as in the kernel (numpy, its module doc): a list of ``(kind, F)`` with
    ``F(t)`` the azimuth integrand over the piece's range mapped to t in [-1, 1] (times half the range)."""
    from methods.kernels import backend, download, upload
    from methods.kernels.polygon_specular import beta_full, inner

    mi, dr = backend()
    r = 2 * (n @ v) * n - v
    r /= np.linalg.norm(r)
    nz = n @ r
    perp = n - nz * r
    perp -= (perp @ r) * r
    rho_w = np.linalg.norm(perp)
    X = perp / rho_w if rho_w > 1e-12 else np.cross(r, [1.0, 0, 0] if abs(r[0]) < 0.9 else [0, 1.0, 0])
    X /= np.linalg.norm(X)
    Y = np.cross(r, X)
    rho = n @ X
    rel = (light.vertices - x) @ np.stack([X, Y, r], axis=1)
    hn, hr = rho * rel[:, 0] + nz * rel[:, 2], rel[:, 2]
    K = len(rel)
    jfull = float(beta_full(np.array([e]))[0])
    k_y = 1.0 if (light.normal @ Y) * (light.normal @ (light.vertices[0] - x)) >= 0 else -1.0

    def F(sin_a, cos_a, c):
        return download(inner(mi, dr, upload(sin_a), upload(cos_a), upload(c), mi.Float64(nz), mi.Float64(e),
                              mi.Float64(jfull)))

    out, deltas = [], []
    for i in range(K):
        a, b = rel[i], rel[(i + 1) % K]
        lo, hi = 0.0, 1.0
        for ha, hb in ((hn[i], hn[(i + 1) % K]), (hr[i], hr[(i + 1) % K])):
            if ha < 0 and hb < 0:
                hi = lo
            elif (ha >= 0) != (hb >= 0):
                t = ha / (ha - hb)
                lo, hi = (max(lo, t), hi) if hb >= 0 else (lo, min(hi, t))
        if hi > lo:
            p0, p1 = a + lo * (b - a), a + hi * (b - a)
            dphi = np.arctan2(p0[0] * p1[1] - p0[1] * p1[0], p0[0] * p1[0] + p0[1] * p1[1])
            phi0, m = np.arctan2(p0[1], p0[0]), np.cross(a, b)
            if dphi != 0:
                def edge(t, phi0=phi0, dphi=dphi, m=m):
                    phi = phi0 + (t + 1) / 2 * dphi
                    bb = m[0] * np.cos(phi) + m[1] * np.sin(phi)
                    nn = np.hypot(bb, m[2])
                    return F(np.abs(m[2]) / nn, np.abs(bb) / nn, rho * np.cos(phi)) * dphi / 2
                out.append(("edge", edge))
        if (hn[i] >= 0) != (hn[(i + 1) % K] >= 0):
            t = hn[i] / (hn[i] - hn[(i + 1) % K])
            c = a + t * (b - a)
            keep = rho * c[2] - nz * c[0] >= 0
            deltas.append(np.arctan2(-c[1], -c[0]) if keep else np.arctan2(-k_y, -0.0))
    if deltas:
        ref = min(deltas)
        for d in deltas:
            if d != ref:
                def horizon(t, ref=ref, span=d - ref):
                    q = rho * np.abs(np.cos(ref + (t + 1) / 2 * span))
                    nn = np.hypot(q, nz)
                    return F(nz / nn, q / nn, -q) * span / 2
                out.append(("horizon", horizon))
    return out


def _arguments(p):
    p.add_argument("--exponents", type=float, nargs="+", default=[10.0, 100.0, 1000.0],
                   help="Phong exponents of the glossy plane (default 10 100 1000)")
    p.add_argument("--degrees", type=int, nargs="+", default=list(range(2, 33)),
                   help="polynomial degrees (default 2 ... 32)")
    p.add_argument("--pixels", type=int, default=6, help="points per exponent, the largest S (default 6)")
    p.add_argument("--size", type=image_side, default=48, help="square image size (default 48)")


def verdict(medians: pd.Series) -> str:
    """The module doc's rule on a fit's median ratio per degree."""
    if (medians <= CONFIRM).all():
        return "confirmed"
    if (medians >= REFUTE).any():
        return "refuted"
    return "inconclusive"


def ratio_table(exponents, degrees, pixels: int, image_size: int) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """The module doc's measurement: ``(table per degree, rows per piece and degree, pieces per exponent)``."""
    from methods.gbuffer import compute_gbuffer
    from methods.kernels.polygon_specular import specular

    grid = np.cos(np.pi * np.arange(GRID)[::-1] / (GRID - 1))
    rows, used = [], {}
    for e in exponents:
        scene = _scene(e, image_size)
        gb = compute_gbuffer(scene)
        S, _ = specular(scene.light, gb.position, gb.normal, gb.view, np.full(gb.count, e), 32, "chebyshev_nodes")
        chosen = np.argsort(-S)[: pixels]
        count = 0
        for p in chosen:
            for kind, f_of in pieces(scene.light, gb.position[p], gb.normal[p], gb.view[p], e):
                values = f_of(grid)
                size = np.abs(values).max()
                if np.ptp(values) <= FLAT * size:
                    continue
                count += 1
                for d in degrees:
                    fits = _fits(f_of, d, grid, values)
                    if min(fits.values()) <= ROUNDING * size:
                        continue
                    _, best, level, iterations = remez(values, grid, d)
                    rows.append({"exponent": e, "pixel": int(gb.pixel[p]), "piece": kind, "degree": d,
                                 "minimax error": best / size, "remez levelled error": level / size,
                                 "remez iterations": iterations, "converged": bool(best - level <= BRACKET * best),
                                 **{f"{k} / minimax": v / best for k, v in fits.items()}})
        used[e] = count
    if not rows:
        raise StudyError("no piece left to fit (every piece flat or fitted to rounding)")
    detail = pd.DataFrame(rows)
    ratio_cols = [c for c in detail.columns if c.endswith("/ minimax")]
    table = []
    for d, g_all in detail.groupby("degree"):
        g = g_all[g_all["converged"]]
        row = {"degree": d, "pieces": len(g), "remez not converged": int(len(g_all) - len(g)),
               "median minimax error (rel.)": float(g["minimax error"].median())}
        for c in ratio_cols:
            name = c.replace(" / minimax", "")
            row[f"{name}: median ratio"] = float(g[c].median())
            row[f"{name}: max ratio"] = float(g[c].max())
        table.append(row)
    table = pd.DataFrame(table)
    return table, detail, used


@study("chebyshev-minimax", "§2.2's claim that a Chebyshev fit from regular samples is the min-max polynomial: "
       "fit / Remez minimax error ratio per degree on Tanaka-Takahashi's own integrands",
       arguments=_arguments, tiny=("--exponents", "100", "--degrees", "2", "6", "--pixels", "2", "--size", "12"))
def chebyshev_minimax(args) -> StudyOutput:
    if any(not (e >= 1.0 and np.isfinite(e)) for e in args.exponents):
        raise StudyError(f"--exponents {args.exponents}: every exponent must be a finite number >= 1")
    if any(not 1 <= d <= 64 for d in args.degrees):
        raise StudyError(f"--degrees {args.degrees}: every degree must lie in [1, 64]")
    if args.pixels < 1:
        raise StudyError(f"--pixels {args.pixels}: must be >= 1")
    table, detail, used = ratio_table(args.exponents, args.degrees, args.pixels, args.size)
    verdicts = {name: verdict(table[f"{name}: median ratio"]) for name in ("regular", "chebyshev nodes",
                                                                          "regular, least squares")}
    return StudyOutput(
        [("chebyshev_minimax", table), ("chebyshev_minimax_pieces", detail)],
        head=[f"pentagon over a glossy plane at {args.size}x{args.size}, exponents {args.exponents}: the "
              f"{args.pixels} points of largest S each; pieces fitted: "
              + ", ".join(f"{used[e]} (n = {e:g})" for e in args.exponents)
              + f"; errors on a {GRID}-point Chebyshev grid, relative to the piece's largest |F|"],
        foot=[f"the claim (regular samples give the min-max polynomial; rule: median ratio <= {CONFIRM} at every "
              f"degree confirms, >= {REFUTE} at some degree refutes): {verdicts['regular']}",
              f"beside it, the Chebyshev nodes' interpolant: {verdicts['chebyshev nodes']}; the least-squares fit "
              f"to regular samples: {verdicts['regular, least squares']}"])
