"""The Remez exchange of ``bench.studies.chebyshev_minimax`` against minimax polynomials known in closed
form, and the equioscillation that characterizes a best approximation (Chebyshev's theorem)."""

from __future__ import annotations

import numpy as np
import pytest

from bench.studies.chebyshev_minimax import remez, verdict

GRID = np.cos(np.pi * np.arange(4097)[::-1] / 4096)


def test_abs_by_a_quadratic():
    # the best quadratic to |x| on [-1, 1] is x^2 + 1/8 (error 1/8 at 0, +-1/sqrt 2, +-1)
    coef, worst, level, _ = remez(np.abs(GRID), GRID, 2)
    assert worst == pytest.approx(0.125, rel=1e-6) and level == pytest.approx(0.125, rel=1e-6)
    assert np.allclose(np.polynomial.chebyshev.cheb2poly(coef), [0.125, 0.0, 1.0], atol=1e-6)


@pytest.mark.parametrize("degree", [1, 4, 9, 20])
def test_monomial_by_one_degree_less(degree):
    # x^{d+1} - p has least maximum 2^-d (the monic Chebyshev polynomial T_{d+1} / 2^d). On the grid the
    # extrema cos(pi k / (d + 1)) fall between grid points (spacing <= pi / 4096): the grid's minimax is
    # lower by at most (d + 1)^2 (pi / 4096)^2 / 2 relative (the curvature of T at an extremum)
    _, worst, _, _ = remez(GRID ** (degree + 1), GRID, degree)
    assert 2.0 ** -degree * (1 - (degree + 1) ** 2 * (np.pi / 4096) ** 2 / 2) - 1e-15 <= worst <= 2.0 ** -degree * (1 + 1e-9)


def test_exp_by_a_line():
    # the best line a + b x to e^x: b = sinh 1 (the ends' errors equal), the interior extreme at ln b
    b = np.sinh(1.0)
    xs = np.log(b)
    a = (np.exp(-1.0) + 2 * b - b * xs) / 2
    error = np.exp(-1.0) - a + b
    coef, worst, _, _ = remez(np.exp(GRID), GRID, 1)
    assert worst == pytest.approx(error, rel=1e-6)
    assert np.allclose(coef, [a, b], rtol=1e-5)


@pytest.mark.parametrize("degree", [3, 8, 16])
def test_error_equioscillates(degree):
    """A smooth function with a sharp feature (like a piece's integrand near the pole): the returned
    polynomial's error reaches its maximum, with alternating signs, at d + 2 points."""
    f = 1.0 / (1.0 + 25.0 * (GRID - 0.3) ** 2)
    coef, worst, level, _ = remez(f, GRID, degree)
    err = f - np.polynomial.chebyshev.chebval(GRID, coef)
    near = np.abs(err) >= worst * (1 - 1e-5)
    signs = np.sign(err[near])
    changes = 1 + np.count_nonzero(np.diff(signs))
    assert changes >= degree + 2
    assert worst == pytest.approx(level, rel=1e-6)


def test_verdict_rule():
    import pandas as pd

    assert verdict(pd.Series([1.0, 1.05, 1.1])) == "confirmed"
    assert verdict(pd.Series([1.0, 2.5])) == "refuted"
    assert verdict(pd.Series([1.0, 1.5])) == "inconclusive"
