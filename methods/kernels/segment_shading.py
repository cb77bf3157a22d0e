"""Kernel: the shared shading over visible light segments
(``methods.shading.shade_segments``), float64 throughout.

Geometry (``methods.shading``'s module doc): F is the foot of the
perpendicular from the point x to the light's line, ``h = |x - F|``,
``v = (F - x) / h``, ``u`` the light's axis, a light point ``F + s u``;
``c = n.v``, ``b = n.u``, and for the Phong lobe ``(e, f)`` the viewer's
mirror direction's components along ``(v, u)``.

Per lane (one visible segment ``[t0, t1]`` of point p), in one kernel:

- the horizon clip (``_horizon``): the heights ``z0, z1`` of the light's
  ends above the tangent plane, the crossing ``z0 / (z0 - z1)`` used only
  where the heights have strictly opposite signs; a light in the plane
  gives an empty interval;
- the diffuse integral ``\\int_sa^sb h (h c + b s) / (h^2 + s^2)^2 ds`` in
  closed form (``_diffuse``): reflected so that most of the segment has
  ``s >= 0``, ``g(psi) / h`` with ``g = psi - sin psi cos psi`` by a series
  below ``psi = G_SERIES_BELOW`` (no cancellation near the line's
  extension), a 5-point Gauss rule on segments shorter than
  ``SHORT_SEGMENT`` of their distance;
- the per-point sums (irradiance, visible length) by ``dr.scatter_reduce``
  (add) into arrays of P rounded up to a power of two
  (``kernels.reduction_size``: one kernel for every P); the lanes of points with ``ks > 0`` are
  compressed (``dr.compress``) into the lane list of the second kernel.

The Phong lobe is a second kernel whose lanes are those segments alone
(``_specular``; no specular work where ``ks = 0``): the window where the
lobe exceeds ``exp(-LOBE_CUT)`` of its peak, split at the peak and at
``+-LOBE_PANELS / sqrt(n)``, 10 panels of 16-point Gauss-Legendre. One
symbolic loop (``dr.while_loop``) runs over the nodes of the panels that
can have a positive width (``_Lobe.panel_range``: the edges are clipped to
the window and the segment, so most panels are empty, and an empty panel
adds exactly 0), the sum in a register. Per node: one ``sincos`` of half the
angle from the peak gives ``cos(th)`` and ``sin(th)`` by the
angle-addition formulas, ``cos^n`` is ``exp(n log1p(-2 sin^2(du/2)))``
(NUMERICS.md: the power in float64, the log without the cancellation of
``1 - cos``). A third kernel assembles the outputs, one lane an RGB entry.

Work counts are those the numpy code had: ``specular_evaluations`` counts
``PANELS x GAUSS_NODES`` = 160 nodes for every segment whose lobe window
meets it, empty panels included, although the kernel evaluates only the
nodes of the non-empty ones (16% of them on fig18b at 256^2: README
"Kernels").

``specular="chebyshev"`` replaces the panels by Poulin & Amanatides'
approximation (seed §2.1): the integrand over the lobe's window within the
segment is interpolated by the Chebyshev polynomial of degree N
(``degree``) at the N + 1 Chebyshev nodes (the zeros of ``T_{N+1}``) and
that polynomial is integrated exactly. That is a quadrature with the nodes'
weights of Fejer's first rule (``chebyshev_rule``; exact for polynomials of
degree <= N), so the kernel is the same symbolic loop, one node a step, and
``specular_evaluations`` counts ``N + 1`` per segment whose window meets it.
One global polynomial over the window, not panels graded at the peak: the
degree it needs grows like ``sqrt(n)`` (NUMERICS.md), the study
``specular-rules`` measures how.

Lanes come in blocks of at most ``LANES`` segments (memory). Every
scene-dependent number enters as an opaque value, so each kernel compiles
once. Measured layouts: README "Kernels".
"""

from __future__ import annotations

import numpy as np

from . import LANES, backend, download, opaque, opaque3, reduction_size, upload

# Relative length below which a segment is integrated by 5-point Gauss rule
# instead of the closed form (whose differences lose ~eps/delta there).
SHORT_SEGMENT = 1e-2
# Series branch of g(psi) = psi - sin(psi) cos(psi) below this angle.
G_SERIES_BELOW = 0.05
# The Phong lobe is cut where cos^n(u) < exp(-LOBE_CUT) (about 4e-18).
LOBE_CUT = 40.0
# Panel edges around the lobe's peak, in units of sigma = 1/sqrt(n).
LOBE_PANELS = (1.0, 2.0, 3.5, 5.5)
OFFSETS = tuple(-x for x in reversed(LOBE_PANELS)) + (0.0,) + LOBE_PANELS
PANELS = len(OFFSETS) + 1  # the window's ends and the 9 edges between
GAUSS_NODES = 16
EVALUATIONS_PER_SEGMENT = PANELS * GAUSS_NODES  # the specular_evaluations of one segment with a lobe

_gl16_x, _gl16_w = (tuple(float(a) for a in arr) for arr in np.polynomial.legendre.leggauss(GAUSS_NODES))
_gl5_x, _gl5_w = (tuple(float(a) for a in arr) for arr in np.polynomial.legendre.leggauss(5))

SPECULAR_RULES = ("gauss_legendre", "chebyshev")
CHEBYSHEV_DEGREES = (2, 1024)  # the degrees the Chebyshev rule accepts, inclusive


def chebyshev_rule(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """``(nodes, weights)`` on ``[-1, 1]``: integrating the degree-``degree``
    Chebyshev interpolant at the ``degree + 1`` zeros ``x_k = cos(theta_k)``,
    ``theta_k = (2k + 1) pi / (2 m)`` of ``T_m``, ``m = degree + 1``, is the
    sum ``w_k f(x_k)`` with Fejer's first-rule weights ``w_k = (2/m) (1 - 2
    sum_{j=1}^{m//2} cos(2 j theta_k) / (4 j^2 - 1))`` (the integrals
    ``\\int T_{2j} = -2 / (4 j^2 - 1)`` of the interpolant's coefficients)."""
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) \
            or not CHEBYSHEV_DEGREES[0] <= degree <= CHEBYSHEV_DEGREES[1]:
        raise ValueError(f"chebyshev degree: expected an integer in [{CHEBYSHEV_DEGREES[0]}, "
                         f"{CHEBYSHEV_DEGREES[1]}], got {degree!r}")
    m = int(degree) + 1
    theta = (2.0 * np.arange(m) + 1.0) * np.pi / (2.0 * m)
    j = np.arange(1, m // 2 + 1)
    weights = 2.0 / m * (1.0 - 2.0 * (np.cos(2.0 * np.outer(theta, j)) / (4.0 * j * j - 1.0)).sum(axis=1))
    return np.cos(theta), weights


def _check_rule(specular: str, degree: int) -> None:
    if specular not in SPECULAR_RULES:
        raise ValueError(f"specular: {specular!r} is not one of {list(SPECULAR_RULES)}")
    if specular == "chebyshev":
        chebyshev_rule(degree)


def _dot(a, b):
    return a.x * b.x + a.y * b.y + a.z * b.z


def _horizon(dr, z0, z1):
    """``[lo, hi]`` of the light parameters above the tangent plane, from the
    heights of the ends ``z0``, ``z1`` (``methods.shading.horizon_interval``)."""
    cross = ((z0 > 0.0) != (z1 > 0.0)) & ((z0 != 0.0) | (z1 != 0.0))
    t_star = dr.clip(z0 / (z0 - z1), 0.0, 1.0)  # used only where cross: z0 != z1 there
    lo = dr.select(cross & (z1 > z0), t_star, 0.0)
    hi = dr.select(cross & (z1 < z0), t_star, 1.0)
    hi = dr.select((z0 <= 0.0) & (z1 <= 0.0), 0.0, hi)
    return lo, hi


def _g_over_h(dr, h, s):
    """``g(psi) / h``, ``psi = atan2(h, s)``, ``g = psi - sin psi cos psi``;
    below ``G_SERIES_BELOW`` a series, with ``psi / h = atan(z)/z / s``."""
    psi = dr.atan2(h, s)
    z = h / s
    atanc = dr.select(z < 1e-8, 1.0 - z * z / 3.0, dr.atan(z) / z)
    p2 = psi * psi
    poly = 2.0 / 3.0 + p2 * (-2.0 / 15.0 + p2 * (4.0 / 315.0 + p2 * (-2.0 / 2835.0 + p2 * 2.0 / 77962.5)))
    series = atanc / s * p2 * poly
    direct = (psi - h * s / (h * h + s * s)) / h
    return dr.select(psi < G_SERIES_BELOW, series, direct)


def _diffuse(dr, h, c, b, sa, sb):
    """``\\int_sa^sb h (h c + b s)/(h^2 + s^2)^2 ds`` (irradiance over I_lin)."""
    flip = (sa + sb) < 0.0
    a2 = dr.select(flip, -sb, sa)
    b2 = dr.select(flip, -sa, sb)
    bb = dr.select(flip, -b, b)
    da = h * h + a2 * a2
    db = h * h + b2 * b2
    t1 = 0.5 * (_g_over_h(dr, h, a2) - _g_over_h(dr, h, b2))
    t2 = 0.5 * h * (b2 - a2) * (b2 + a2) / (da * db)
    closed = c * t1 + bb * t2
    nearest = dr.select((a2 < 0.0) & (b2 > 0.0), 0.0, dr.minimum(dr.abs(a2), dr.abs(b2)))
    short = (b2 - a2) < SHORT_SEGMENT * dr.sqrt(h * h + nearest * nearest)
    mid, half = 0.5 * (a2 + b2), 0.5 * (b2 - a2)
    gauss = 0.0
    for xq, wq in zip(_gl5_x, _gl5_w):
        s = mid + half * xq
        d2 = h * h + s * s
        gauss = gauss + wq * (h * (h * c + bb * s) / (d2 * d2))
    return dr.maximum(dr.select(short, half * gauss, closed), 0.0)


def _lobe_window(dr, n):
    """Half-width of the Phong lobe in angle: ``cos^n(U) = exp(-LOBE_CUT)``."""
    return dr.minimum(dr.acos(dr.exp(-LOBE_CUT / dr.maximum(n, 1e-300))), np.pi / 2)


def _log1p(dr, x):
    """``log(1 + x)`` to a few ulp for small ``x`` (Dr.Jit has no log1p):
    ``log(u) x / (u - 1)`` with ``u = 1 + x`` rounded (Goldberg's trick)."""
    u = 1.0 + x
    return dr.select(u == 1.0, x, dr.log(u) * (x / (u - 1.0)))


class _Lobe:
    """The specular integrand's per-lane constants and the window."""

    def __init__(self, dr, h, c, b, e, f, n, theta_a, theta_b):
        self.c, self.b, self.n = c, b, n
        self.peak = dr.atan2(f, e)
        radius = dr.sqrt(e * e + f * f)
        self.cos_peak = dr.select(radius > 0.0, e / radius, 1.0)  # cos, sin of atan2(f, e), atan2(0, 0) = 0
        self.sin_peak = dr.select(radius > 0.0, f / radius, 0.0)
        self.log_radius = dr.log(radius)
        self.window = _lobe_window(dr, n)
        self.sigma = dr.minimum(1.0 / dr.sqrt(dr.maximum(n, 1e-300)), self.window)
        self.lo = dr.maximum(theta_a, self.peak - self.window)
        self.hi = dr.minimum(theta_b, self.peak + self.window)

    def panel_range(self, dr, mi):
        """``(first, last)``: the panels that can be non-empty. The edges
        ``lo <= edge(OFFSETS[k]) <= hi`` do not decrease, so the panels of
        positive width lie between the inner edges equal to ``lo`` and those
        equal to ``hi``; the others (84% of them on fig18b) add exactly 0."""
        first, last = mi.UInt32(0), mi.UInt32(len(OFFSETS))
        for offset in OFFSETS:
            e = self.edge(dr, offset)
            first = first + dr.select(e <= self.lo, 1, 0)
            last = last - dr.select(e >= self.hi, 1, 0)
        return first, last

    def edge(self, dr, offset):
        """A panel edge ``peak + offset sigma`` kept inside the window and ``[lo, hi]``."""
        inner = dr.clip(offset * self.sigma, -self.window, self.window)
        return dr.clip(self.peak + inner, self.lo, self.hi)

    def integrand(self, dr, du):
        """``cos th (c cos th + b sin th)_+ (R cos du)_+^n`` at ``th = peak + du``."""
        sh, ch = dr.sincos(0.5 * du)
        cos_du = (ch - sh) * (ch + sh)
        sin_du = 2.0 * sh * ch
        cos_t = self.cos_peak * cos_du - self.sin_peak * sin_du
        sin_t = self.sin_peak * cos_du + self.cos_peak * sin_du
        n_dot = dr.maximum(self.c * cos_t + self.b * sin_t, 0.0)
        log_lobe = self.log_radius + _log1p(dr, -2.0 * sh * sh)
        up = cos_du > 0.0
        power = dr.select(self.n > 0.0, self.n * dr.select(up, log_lobe, 0.0), 0.0)
        lobe = dr.select(up, dr.exp(power), 0.0)
        return cos_t * n_dot * lobe


def _specular_chebyshev(mi, dr, lobe: _Lobe, h, live, degree: int):
    """The same integral as ``_specular`` by one Chebyshev interpolant of
    degree ``degree`` over the window within the segment, integrated exactly
    (``chebyshev_rule``): one symbolic loop over its ``degree + 1`` nodes,
    gathered; the node count is an opaque value (one kernel for every degree)."""
    x, w = chebyshev_rule(degree)
    nodes, weights = mi.Float64(x), mi.Float64(w)
    count = opaque(len(x), "u32")
    half = 0.5 * (lobe.hi - lobe.lo)
    mid = 0.5 * (lobe.lo + lobe.hi) - lobe.peak

    def body(k, acc):
        du = mid + half * dr.gather(mi.Float64, nodes, k)
        return k + 1, acc + (dr.gather(mi.Float64, weights, k) * half) * lobe.integrand(dr, du)

    first = dr.select(live, mi.UInt32(0), count)
    _, acc = dr.while_loop((first, dr.zeros(mi.Float64, dr.width(h))), lambda k, acc: k < count, body)
    return acc / h


def _lobe_integral(mi, dr, lobe: _Lobe, h, live, specular: str, degree: int):
    """The lobe's integral by the chosen rule and the evaluations it counts per live segment."""
    if specular == "chebyshev":
        return _specular_chebyshev(mi, dr, lobe, h, live, degree), degree + 1
    return _specular(mi, dr, lobe, h, live), EVALUATIONS_PER_SEGMENT


def _specular(mi, dr, lobe: _Lobe, h, live):
    """``(1/h) \\int cos th (c cos th + b sin th)_+ (e cos th + f sin th)_+^n dth``
    over the lobe's window within ``[theta_a, theta_b]``: ``PANELS`` panels
    of ``GAUSS_NODES``-point Gauss-Legendre. One symbolic loop runs over the
    nodes of the panels that can be non-empty (``k = GAUSS_NODES * panel +
    node``), the sum in a register; the nodes and weights are gathered, not
    unrolled (unrolled, LLVM took 5 s to compile the kernel)."""
    offsets, nodes, weights = mi.Float64(OFFSETS), mi.Float64(_gl16_x), mi.Float64(_gl16_w)
    last_inner = len(OFFSETS) - 1

    def body(k, acc):
        j = k // GAUSS_NODES
        q = k - j * GAUSS_NODES
        a = dr.select(j == 0, lobe.lo, lobe.edge(dr, dr.gather(mi.Float64, offsets, dr.minimum(j - 1, last_inner))))
        b = dr.select(j == len(OFFSETS), lobe.hi, lobe.edge(dr, dr.gather(mi.Float64, offsets, dr.minimum(j, last_inner))))
        half = 0.5 * (b - a)
        du = (0.5 * (a + b) - lobe.peak) + half * dr.gather(mi.Float64, nodes, q)
        return k + 1, acc + (dr.gather(mi.Float64, weights, q) * half) * lobe.integrand(dr, du)

    first, last = lobe.panel_range(dr, mi)
    first = dr.select(live, first, PANELS)  # no panel where the window misses the segment
    end = (last + 1) * GAUSS_NODES
    _, acc = dr.while_loop((first * GAUSS_NODES, dr.zeros(mi.Float64, dr.width(h))), lambda k, acc: k < end, body)
    return acc / h


class _Inputs:
    """The uploaded arrays and opaque constants one call's kernels share."""

    def __init__(self, mi, dr, position, normal, view, material, kd, ks, n_exp, end0, end1, h_floor):
        end0 = np.asarray(end0, np.float64)
        span = np.asarray(end1, np.float64) - end0
        length = float(np.linalg.norm(span))
        self.e0, self.e1 = opaque3(end0), opaque3(np.asarray(end1, np.float64))
        self.axis, self.length = opaque3(span / length), opaque(length)
        self.h_floor = opaque(h_floor)
        # [P, 3] arrays flat in C order (no transpose at the boundary): a
        # Vector3d gather reads one point's three entries
        self.x, self.n, self.view = upload(position), upload(normal), upload(view)
        self.material = upload(material, "u32")
        self.shiny_table = upload(np.asarray(ks).max(axis=1) > 0.0, "bool") if len(ks) else None
        self.n_table = upload(n_exp)
        dr.eval(self.x, self.n, self.view, self.material)

    def geometry(self, mi, dr, p, t0, t1):
        """Per lane (segment of point p): the clipped ``[t0, t1]``, ``h, c, b,
        sa, sb``, the frame's ``v`` and the normal."""
        x, nrm = dr.gather(mi.Vector3d, self.x, p), dr.gather(mi.Vector3d, self.n, p)
        lo, hi = _horizon(dr, _dot(nrm, self.e0 - x), _dot(nrm, self.e1 - x))
        t0, t1 = dr.maximum(t0, lo), dr.minimum(t1, hi)
        rel = x - self.e0
        along = _dot(rel, self.axis)
        perp = along * self.axis - rel  # F - x
        h_true = dr.sqrt(_dot(perp, perp))
        v = dr.select(h_true > 0.0, perp / h_true, 0.0)
        t_foot = along / self.length
        h = dr.maximum(h_true, self.h_floor)
        sa, sb = (t0 - t_foot) * self.length, (t1 - t_foot) * self.length
        return t0, t1, h, _dot(nrm, v), _dot(nrm, self.axis), sa, sb, v, nrm

    def lobe(self, mi, dr, p, h, c, b, sa, sb, v, nrm):
        vw = dr.gather(mi.Vector3d, self.view, p)
        r = 2.0 * _dot(nrm, vw) * nrm - vw
        n = dr.gather(mi.Float64, self.n_table, dr.gather(mi.UInt32, self.material, p))
        return _Lobe(dr, h, c, b, _dot(r, v), _dot(r, self.axis), n, dr.atan2(sa, h), dr.atan2(sb, h))


def shade_segments(position: np.ndarray, normal: np.ndarray, view: np.ndarray, material: np.ndarray,
                   kd: np.ndarray, ks: np.ndarray, n_exp: np.ndarray, end0: np.ndarray, end1: np.ndarray,
                   intensity: np.ndarray, h_floor: float, point: np.ndarray, t0: np.ndarray, t1: np.ndarray,
                   specular: str = "gauss_legendre", degree: int = 16):
    """``(irradiance [P, 3], radiance [P, 3], visibility [P], work)`` of P
    points (``position``, ``normal``, ``view`` ``[P, 3]``, ``material [P]``
    indexing the tables ``kd``, ``ks`` ``[M, 3]`` and ``n_exp [M]``) lit by
    the segments ``[t0, t1]`` of points ``point`` (``[S]``), each clipped to
    its point's horizon here. ``work`` is ``(diffuse_segments,
    specular_segments, specular_evaluations)``: the segments left after the
    clip, those of them with ``ks > 0``, and ``EVALUATIONS_PER_SEGMENT`` for
    each of those whose lobe window meets the segment (``degree + 1`` with
    ``specular="chebyshev"``). ``h_floor`` keeps the distance to the line
    positive for a point on it. ``specular`` picks the lobe's rule (one of
    ``SPECULAR_RULES``), ``degree`` the Chebyshev rule's degree."""
    _check_rule(specular, degree)
    mi, dr = backend()
    points, segments = len(position), len(point)
    if points == 0 or segments == 0:
        return np.zeros((points, 3)), np.zeros((points, 3)), np.zeros(points), (0, 0, 0)
    if segments >= 1 << 32:
        raise ValueError(f"{segments} segments exceed Dr.Jit's 32-bit lane index")
    inp = _Inputs(mi, dr, position, normal, view, material, kd, ks, n_exp, end0, end1, h_floor)
    point_dr, t0_dr, t1_dr = upload(point, "u32"), upload(t0), upload(t1)
    sums = reduction_size(points)  # one kernel for every point count (its docstring)
    irr, spec = dr.zeros(mi.Float64, sums), dr.zeros(mi.Float64, sums)
    vis = dr.zeros(mi.Float64, sums)
    dr.eval(point_dr, t0_dr, t1_dr, irr, spec, vis)
    diffuse_count = shiny_count = lobe_count = 0
    per_segment = EVALUATIONS_PER_SEGMENT if specular == "gauss_legendre" else degree + 1
    for s0 in range(0, segments, LANES):
        lanes = min(LANES, segments - s0)
        i = dr.arange(mi.UInt32, lanes) + opaque(s0, "u32")
        p = dr.gather(mi.UInt32, point_dr, i)
        a, b_, h, c, b, sa, sb, v, nrm = inp.geometry(mi, dr, p, dr.gather(mi.Float64, t0_dr, i),
                                                     dr.gather(mi.Float64, t1_dr, i))
        valid = b_ > a
        dr.scatter_reduce(dr.ReduceOp.Add, irr, _diffuse(dr, h, c, b, sa, sb), p, valid)
        dr.scatter_reduce(dr.ReduceOp.Add, vis, b_ - a, p, valid)
        shiny = valid & dr.gather(mi.Bool, inp.shiny_table, dr.gather(mi.UInt32, inp.material, p))
        dr.eval(irr, vis, valid, shiny)
        diffuse_count += int(dr.count(valid)[0])
        idx = dr.compress(shiny)
        if dr.width(idx) == 0:
            continue
        idx = idx + opaque(s0, "u32")
        shiny_count += dr.width(idx)
        # the lobe: its own lanes, the segments of shiny points
        p = dr.gather(mi.UInt32, point_dr, idx)
        _, _, h, c, b, sa, sb, v, nrm = inp.geometry(mi, dr, p, dr.gather(mi.Float64, t0_dr, idx),
                                                     dr.gather(mi.Float64, t1_dr, idx))
        lobe = inp.lobe(mi, dr, p, h, c, b, sa, sb, v, nrm)
        live = lobe.hi > lobe.lo  # the lobe's window meets the segment
        dr.scatter_reduce(dr.ReduceOp.Add, spec, _lobe_integral(mi, dr, lobe, h, live, specular, degree)[0], p,
                          live)
        dr.eval(spec, live)
        lobe_count += int(dr.count(live)[0])
    # the outputs' assembly, one lane an RGB entry of a point (lane = 3 p + channel):
    # the sums times the materials and the light's RGB, flat [P, 3] in C order
    lane = dr.arange(mi.UInt32, 3 * points)
    p = lane // 3
    channel = lane - 3 * p
    entry = 3 * dr.gather(mi.UInt32, inp.material, p) + channel
    irradiance = dr.gather(mi.Float64, irr, p) * dr.gather(mi.Float64, upload(intensity), channel)
    phong = (dr.gather(mi.Float64, inp.n_table, entry // 3) + 2.0) / (2.0 * np.pi)
    radiance = (dr.gather(mi.Float64, upload(kd), entry) / np.pi * irradiance
                + dr.gather(mi.Float64, upload(ks), entry) * (phong * dr.gather(mi.Float64, spec, p))
                * dr.gather(mi.Float64, upload(intensity), channel))
    vis = dr.gather(mi.Float64, vis, dr.arange(mi.UInt32, points))
    dr.eval(irradiance, radiance, vis)
    return (download(irradiance).reshape(points, 3), download(radiance).reshape(points, 3), download(vis),
            (diffuse_count, shiny_count, per_segment * lobe_count))


def horizon_interval(end0: np.ndarray, end1: np.ndarray, position: np.ndarray, normal: np.ndarray):
    """``(lo [P], hi [P])``: the light parameters above each point's tangent
    plane, by the segment kernel's own horizon code, one lane a point."""
    mi, dr = backend()
    if len(position) == 0:
        return np.zeros(0), np.ones(0)
    p = dr.arange(mi.UInt32, len(position))
    x, nrm = dr.gather(mi.Vector3d, upload(position), p), dr.gather(mi.Vector3d, upload(normal), p)
    lo, hi = _horizon(dr, _dot(nrm, opaque3(end0) - x), _dot(nrm, opaque3(end1) - x))
    dr.eval(lo, hi)
    return download(lo), download(hi)


def diffuse_integral(h, c, b, sa, sb) -> np.ndarray:
    """The diffuse kernel's integral on arrays (for tests): ``\\int_sa^sb
    h (h c + b s)/(h^2 + s^2)^2 ds``, one lane an entry."""
    mi, dr = backend()
    out = _diffuse(dr, *(upload(np.asarray(a, np.float64)) for a in (h, c, b, sa, sb)))
    dr.eval(out)
    return download(out)


def specular_integral(h, c, b, e, f, n, theta_a, theta_b, specular: str = "gauss_legendre",
                      degree: int = 16) -> tuple[np.ndarray, int]:
    """The lobe kernel's integral on arrays (for tests and the study
    ``specular-rules``): ``(1/h) \\int cos th (c cos th + b sin th)_+ (e cos th
    + f sin th)_+^n dth`` over ``[theta_a, theta_b]`` by the rule
    ``specular`` (``degree`` for the Chebyshev one), and the evaluations it
    counts."""
    _check_rule(specular, degree)
    mi, dr = backend()
    args = [upload(np.asarray(a, np.float64)) for a in (h, c, b, e, f, n, theta_a, theta_b)]
    lobe = _Lobe(dr, *args)
    live = lobe.hi > lobe.lo
    value, per_segment = _lobe_integral(mi, dr, lobe, args[0], live, specular, degree)
    out = dr.select(live, value, 0.0)
    dr.eval(out, live)
    return download(out), per_segment * int(dr.count(live)[0])
