"""The Phong lobe's integral over a visible segment by the suite's
Gauss-Legendre series (10 graded panels of 16 nodes) beside Poulin &
Amanatides' Chebyshev approximation (one interpolant of degree N at the
N + 1 Chebyshev nodes, integrated exactly), against an mpmath reference:
error against cost, per Phong exponent n.

The integral is the segment kernel's own (``methods.kernels.
segment_shading.specular_integral``): ``(1/h) \\int cos th (c cos th + b sin
th)_+ (e cos th + f sin th)_+^n dth`` over a segment ``[theta_a, theta_b]``
already clipped to the point's horizon (as ``shade_segments`` clips it).
Per exponent, ``--configs`` segments drawn with a fixed seed: a random
normal (``c, b``), a segment inside ``(-pi/2, pi/2)`` clipped to its
horizon, and a mirror direction whose in-plane angle (the lobe's peak) lies
within the segment or up to two lobe widths ``1/sqrt(n)`` beyond an end,
tilted out of the plane by up to one width. The reference integrates the
whole segment by mpmath (``--digits`` digits, tanh-sinh, the interval
split at the peak, at +-1, 3, 6 and 10 lobe widths from it and at the
kinks of the two clamps ``(.)_+``).

The kernel's Chebyshev rule fits the integrand over the lobe's window within
the segment (where ``cos^n`` exceeds ``exp(-40)`` of its peak, as the series
does), so its interval shrinks like ``1/sqrt(n)``; the rule
``chebyshev, whole segment`` (numpy, untimed) fits the same degree over the
whole visible segment, as a fit along the segment without that window would.

Per (n, rule): the counted evaluations a segment (``specular_evaluations``:
160 for the series, whose kernel skips the empty panels' nodes; N + 1 for
Chebyshev), the largest and the median relative error over the segments
(``|rule - reference| / reference``), and the kernel's time a segment
(``--lanes`` lanes, the fastest of ``--repeats`` calls after a warm one; a
shared machine's wall clock, not asserted anywhere).

    penumbra study specular-rules [--exponents 1 10 100 1000 10000] [--degrees 2 4 8 16 32 64]
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from . import StudyError, StudyOutput, study


def _arguments(p):
    p.add_argument("--exponents", type=float, nargs="+", default=[1, 10, 100, 1000, 10000],
                   help="Phong exponents n (default 1 10 100 1000 10000)")
    p.add_argument("--degrees", type=int, nargs="+", default=[2, 4, 8, 16, 32, 64],
                   help="Chebyshev degrees N (default 2 4 8 16 32 64)")
    p.add_argument("--configs", type=int, default=32, help="segments per exponent (default 32)")
    p.add_argument("--digits", type=int, default=30, help="mpmath digits of the reference (default 30)")
    p.add_argument("--lanes", type=int, default=1 << 14, help="lanes of the timed kernel calls (default 16384)")
    p.add_argument("--repeats", type=int, default=5, help="timed calls per rule (default 5)")
    p.add_argument("--seed", type=int, default=25, help="the segments' seed (default 25)")


def segments(n: float, count: int, rng: np.random.Generator) -> np.ndarray:
    """``[count, 8]`` rows ``(h, c, b, e, f, n, theta_a, theta_b)`` as the
    module doc draws them; every segment has a positive length."""
    rows = []
    sigma = min(1.0 / np.sqrt(n), 0.5)
    while len(rows) < count:
        normal = rng.normal(size=3)
        c, b = normal[:2] / np.linalg.norm(normal)
        phi = np.arctan2(b, c)  # c cos th + b sin th > 0 for |th - phi| < pi/2
        ta, tb = np.sort(rng.uniform(-0.5 * np.pi, 0.5 * np.pi, 2))
        ta, tb = max(ta, phi - 0.5 * np.pi), min(tb, phi + 0.5 * np.pi)
        if tb - ta < 1e-3:
            continue
        peak = rng.uniform(ta - 2.0 * sigma, tb + 2.0 * sigma)
        radius = np.cos(rng.uniform(0.0, sigma))
        h = rng.uniform(0.5, 2.0)
        rows.append((h, c, b, radius * np.cos(peak), radius * np.sin(peak), n, ta, tb))
    return np.array(rows)


def reference(row, digits: int) -> float:
    """The integral of one row by mpmath at ``digits`` digits."""
    import mpmath as mp

    h, c, b, e, f, n, ta, tb = (mp.mpf(float(x)) for x in row)
    with mp.workdps(digits):
        def integrand(t):
            nd = c * mp.cos(t) + b * mp.sin(t)
            lobe = e * mp.cos(t) + f * mp.sin(t)
            return mp.cos(t) * max(nd, 0) * max(lobe, 0) ** n if lobe > 0 and nd > 0 else mp.mpf(0)

        peak, sigma = mp.atan2(f, e), 1 / mp.sqrt(n)
        cuts = {peak + k * sigma for k in (-10, -6, -3, -1, 0, 1, 3, 6, 10)}
        cuts |= {peak - mp.pi / 2, peak + mp.pi / 2, mp.atan2(b, c) - mp.pi / 2, mp.atan2(b, c) + mp.pi / 2}
        points = [ta] + sorted(p for p in cuts if ta < p < tb) + [tb]
        return float(mp.quad(integrand, points) / h)


def _integrand(row, theta):
    h, c, b, e, f, n, _, _ = row
    lobe = np.maximum(e * np.cos(theta) + f * np.sin(theta), 0.0)
    return np.cos(theta) * np.maximum(c * np.cos(theta) + b * np.sin(theta), 0.0) * lobe ** n / h


def whole_segment(rows: np.ndarray, degree: int) -> np.ndarray:
    """The Chebyshev rule of ``degree`` over each row's whole ``[theta_a, theta_b]`` (numpy)."""
    from methods.kernels.segment_shading import chebyshev_rule

    x, w = chebyshev_rule(degree)
    half = 0.5 * (rows[:, 7] - rows[:, 6])
    theta = 0.5 * (rows[:, 6] + rows[:, 7])[:, None] + half[:, None] * x
    return half * np.array([w @ _integrand(row, th) for row, th in zip(rows, theta)])


def _timed(rows: np.ndarray, lanes: int, repeats: int, rule: str, degree: int) -> float:
    from methods.kernels.segment_shading import specular_integral

    tiled = np.resize(rows, (lanes, rows.shape[1])).T
    specular_integral(*tiled, specular=rule, degree=degree)  # compiled (once for every degree) and warm
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        specular_integral(*tiled, specular=rule, degree=degree)
        seconds.append(time.perf_counter() - start)
    return float(np.min(seconds)) / lanes  # the fastest: the least disturbed by a shared machine's load


@study("specular-rules", "the Phong lobe's integral: Gauss-Legendre series against Poulin & Amanatides' "
       "Chebyshev approximation, error against cost per exponent",
       arguments=_arguments,
       tiny=("--exponents", "1", "1000", "--degrees", "2", "8", "--configs", "4", "--lanes", "64", "--repeats", "1"))
def specular_rules(args) -> StudyOutput:
    from methods.kernels.segment_shading import CHEBYSHEV_DEGREES, specular_integral

    if any(not (n >= 1.0 and np.isfinite(n)) for n in args.exponents):
        raise StudyError(f"--exponents {args.exponents}: every exponent must be a finite number >= 1")
    if any(not CHEBYSHEV_DEGREES[0] <= d <= CHEBYSHEV_DEGREES[1] for d in args.degrees):
        raise StudyError(f"--degrees {args.degrees}: every degree must lie in {list(CHEBYSHEV_DEGREES)}")
    for option in ("configs", "digits", "lanes", "repeats"):
        if getattr(args, option) < 1:
            raise StudyError(f"--{option} {getattr(args, option)}: must be >= 1")
    rng = np.random.default_rng(args.seed)
    rules = [("gauss_legendre", 16)] + [("chebyshev", d) for d in args.degrees]
    rows = []
    for n in args.exponents:
        segs = segments(float(n), args.configs, rng)
        ref = np.array([reference(r, args.digits) for r in segs])
        for rule, degree in rules:
            got, evaluations = specular_integral(*segs.T, specular=rule, degree=degree)
            rel = np.abs(got - ref) / ref
            rows.append({"n": n, "rule": rule, "degree": degree if rule == "chebyshev" else None,
                         "evaluations a segment": evaluations // len(segs),
                         "max relative error": float(rel.max()), "median relative error": float(np.median(rel)),
                         "us a segment": 1e6 * _timed(segs, args.lanes, args.repeats, rule, degree)})
        for degree in args.degrees:
            rel = np.abs(whole_segment(segs, degree) - ref) / ref
            rows.append({"n": n, "rule": "chebyshev, whole segment", "degree": degree,
                         "evaluations a segment": degree + 1, "max relative error": float(rel.max()),
                         "median relative error": float(np.median(rel)), "us a segment": None})
    return StudyOutput([("specular_rules", pd.DataFrame(rows))],
                       head=[f"{args.configs} segments per exponent (seed {args.seed}); reference: mpmath at "
                             f"{args.digits} digits; time: {args.lanes} lanes, the fastest of {args.repeats} calls"])
