"""Poulin & Amanatides' Chebyshev rule for the Phong lobe
(``specular="chebyshev"`` in ``methods.kernels.segment_shading``, the
methods' shared parameters ``specular`` and ``chebyshev_degree``): the
rule's weights against numpy's own Chebyshev interpolation, its exactness
for polynomials up to its degree (and not one beyond), the kernel against
numpy's interpolant of the same integrand, agreement with the series within
an interpolation-error bound on trigonometric-polynomial integrands, the
plumbing through a method, and bad parameters named."""

import math

import numpy as np
import pytest
from numpy.polynomial import chebyshev as C

from methods.interface import ParameterError
from methods.kernels import segment_shading
from methods.kernels.segment_shading import chebyshev_rule, specular_integral


@pytest.mark.parametrize("degree", [2, 3, 8, 17, 64])
def test_the_weights_integrate_numpys_chebyshev_interpolant(degree):
    # numpy's interpolate samples at the first-kind Chebyshev points too; its integral is independent of ours
    rng = np.random.default_rng(degree)
    coef = rng.normal(size=degree + 6)  # a polynomial beyond the degree: the interpolant differs from it

    def f(x):
        return C.chebval(x, coef)

    x, w = chebyshev_rule(degree)
    interp = C.Chebyshev.interpolate(f, degree)
    integral = interp.integ()(1.0) - interp.integ()(-1.0)
    assert np.sort(x) == pytest.approx(np.sort(C.chebpts1(degree + 1)), abs=1e-15)
    assert w @ f(x) == pytest.approx(integral, rel=1e-13, abs=1e-13)


@pytest.mark.parametrize("degree", [2, 5, 16, 63, 64])
def test_the_rule_is_exact_up_to_its_degree_and_not_beyond(degree):
    x, w = chebyshev_rule(degree)
    for k in range(degree + 1):  # \int_-1^1 x^k = 2/(k+1) for even k, 0 for odd k
        exact = 2.0 / (k + 1) if k % 2 == 0 else 0.0
        assert w @ x ** k == pytest.approx(exact, abs=2e-14), k
    # T_{N+1} vanishes at every node, so the rule gives 0; its integral is -2/(m^2 - 1) for even m = N + 1
    m = degree + 1 + (degree + 1) % 2  # the first even Chebyshev polynomial the rule misses
    t_m = C.Chebyshev.basis(m)
    exact = -2.0 / (m * m - 1)
    assert abs(w @ t_m(x) - exact) > 0.1 * abs(exact)
    # and on an interval: an affine map keeps the degree
    a, b = -0.3, 1.1
    p = np.polynomial.Polynomial(np.arange(1.0, degree + 2.0))
    got = 0.5 * (b - a) * (w @ p(0.5 * (a + b) + 0.5 * (b - a) * x))
    assert got == pytest.approx(p.integ()(b) - p.integ()(a), rel=1e-13)


def _rows(rng, n, count=40):
    """Segments clipped to the horizon, the lobe's peak near them (bench.studies.specular_rules' draw)."""
    from bench.studies.specular_rules import segments

    return segments(float(n), count, rng)


def _integrand(row, theta):
    h, c, b, e, f, n, _, _ = row
    lobe = np.maximum(e * np.cos(theta) + f * np.sin(theta), 0.0)
    return np.cos(theta) * np.maximum(c * np.cos(theta) + b * np.sin(theta), 0.0) * lobe ** n / h


@pytest.mark.parametrize("n, degree", [(1.0, 4), (20.0, 16), (300.0, 32), (1e4, 64)])
def test_the_kernel_integrates_numpys_interpolant_of_the_integrand(n, degree):
    rows = _rows(np.random.default_rng(int(n)), n)
    got, evaluations = specular_integral(*rows.T, specular="chebyshev", degree=degree)
    assert evaluations == (degree + 1) * len(rows)
    for row, value in zip(rows, got):
        # the same window as the kernel: cos^n = exp(-LOBE_CUT) around the peak, within the segment
        peak = math.atan2(row[4], row[3])
        window = min(math.acos(math.exp(-segment_shading.LOBE_CUT / n)), math.pi / 2)
        lo, hi = max(row[6], peak - window), min(row[7], peak + window)
        interp = C.Chebyshev.interpolate(lambda t: _integrand(row, t), degree, domain=[lo, hi])
        want = interp.integ(lbnd=lo)(hi)
        assert value == pytest.approx(want, rel=1e-11, abs=1e-14 * abs(want) + 1e-300)


@pytest.mark.parametrize("n", [1.0, 2.0, 3.0])
@pytest.mark.parametrize("degree", [8, 12, 16, 24])
def test_it_agrees_with_the_series_within_the_interpolation_bound(n, degree):
    # For an integer n the integrand cos th (c cos th + b sin th)(R cos(th - peak))^n is, inside the window
    # (where both clamps are inactive: the segment is horizon-clipped, the window ends at the lobe's zero), a
    # trigonometric polynomial of frequency K = n + 2 with |coefficients| summing to at most (|c| + |b|) R^n.
    # So |f^(N+1)| <= K^(N+1) (|c| + |b|) / h, and the degree-N interpolation error on [lo, hi], L = hi - lo,
    # is at most that times 2 (L/2)^(N+1) / (2^N (N+1)!): integrated, L times it. The series (160 nodes on
    # panels) is exact to rounding on these integrands (test_segment_shading.py).
    rows = _rows(np.random.default_rng(7 + int(n)), n)
    series, _ = specular_integral(*rows.T)
    cheb, _ = specular_integral(*rows.T, specular="chebyshev", degree=degree)
    k = n + 2
    for row, s, ch in zip(rows, series, cheb):
        peak = math.atan2(row[4], row[3])
        window = min(math.acos(math.exp(-segment_shading.LOBE_CUT / n)), math.pi / 2)
        length = min(row[7], peak + window) - max(row[6], peak - window)
        scale = k ** (degree + 1) * (abs(row[1]) + abs(row[2])) / row[0]
        bound = length * scale * 2 * (length / 2) ** (degree + 1) / (2 ** degree * math.factorial(degree + 1))
        assert abs(ch - s) <= bound + 1e-13 * abs(s)
    # and the bound is not vacuous: at degree 24 it is below 1e-9 of the values here
    if degree == 24:
        assert np.abs(cheb - series).max() < 1e-9 * np.abs(series).max()


def test_a_method_takes_the_rule_and_only_the_lobe_changes():
    from bench.studies import scene_path
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene
    from methods.shading import _SPECULAR_RULE, SpecularRule

    prepared = prepare(load_scene(scene_path("fig19d")).with_resolution(24, 24))
    default = run_method("exact", prepared)
    explicit = run_method("exact", prepared, {"specular": "gauss_legendre"})
    coarse = run_method("exact", prepared, {"specular": "chebyshev", "chebyshev_degree": 2})
    fine = run_method("exact", prepared, {"specular": "chebyshev", "chebyshev_degree": 64})
    assert _SPECULAR_RULE.get() == SpecularRule()  # the rule is reset after each render
    assert "specular" not in default.params and coarse.params["chebyshev_degree"] == 2
    assert np.array_equal(explicit.images["radiance"], default.images["radiance"])
    for r in (coarse, fine):
        assert np.array_equal(r.images["irradiance"], default.images["irradiance"])
        assert np.array_equal(r.images["visibility"], default.images["visibility"])
    rad = default.images["radiance"].astype(np.float64)
    err_coarse = np.abs(coarse.images["radiance"] - rad).max()
    err_fine = np.abs(fine.images["radiance"] - rad).max()
    # fig19d's glossy floor has n = 200 (the lobe window ~0.45 rad wide): degree 2 misses the lobe, degree 64
    # matches the series to float32's rounding of the stored image (values below 1: ulp <= 6e-8)
    assert err_coarse > 1e-3 and err_fine < 1e-6
    # the counted evaluations: 160 a segment whose lobe window meets it for the series, N + 1 for Chebyshev,
    # the same segments: both differences are multiples of one positive count
    evaluations = [r.work.shading_evaluations for r in (default, coarse, fine)]
    live, rest = divmod(evaluations[0] - evaluations[1], 160 - 3)
    assert live > 0 and rest == 0 and evaluations[0] - evaluations[2] == (160 - 65) * live


@pytest.mark.parametrize("method, given, words", [
    ("exact", {"specular": "simpson"}, ["'exact'", "'specular'", "'simpson'", "gauss_legendre"]),
    ("light_buffer", {"specular": "chebyshev", "chebyshev_degree": 1}, ["'chebyshev_degree'", ">= 2"]),
    ("pcf", {"specular": "chebyshev", "chebyshev_degree": 5000}, ["'chebyshev_degree'", "<= 1024"]),
    ("exact", {"chebyshev_degree": 8}, ["'chebyshev_degree'", "only with specular = 'chebyshev'"]),
    ("point_sampling", {"specular": "chebyshev"}, ["'point_sampling'", "unknown parameter", "'specular'"]),
    ("exact", {"specular": "chebyshev", "chebyshev_degree": "eight"}, ["'chebyshev_degree'", "'eight'"]),
])
def test_bad_shading_parameters_are_named(method, given, words):
    from methods.registry import get_method

    with pytest.raises(ParameterError) as err:
        get_method(method).resolve_params(given)
    assert all(w in str(err.value) for w in words), str(err.value)


@pytest.mark.parametrize("specular, degree, words", [
    ("simpson", 16, ["specular", "'simpson'"]), ("chebyshev", 1, ["chebyshev degree", "1"]),
    ("chebyshev", 8.0, ["chebyshev degree", "8.0"]), ("chebyshev", True, ["chebyshev degree", "True"]),
])
def test_the_kernel_and_the_context_refuse_a_bad_rule(specular, degree, words):
    from methods.shading import specular_rule

    one = np.ones(1)
    with pytest.raises(ValueError) as err:
        specular_integral(one, one, 0 * one, one, 0 * one, one, -one, one, specular=specular, degree=degree)
    assert all(w in str(err.value) for w in words)
    with pytest.raises(ValueError):
        with specular_rule(specular, degree):
            pass


def test_the_methods_listing_names_the_shared_shading_parameters(capsys):
    import cli.main as cli

    assert cli.main(["methods"]) == 0
    out = capsys.readouterr().out
    shared = out[out.index("shared shading parameters"):]
    assert "--set specular=<str>" in shared and "--set chebyshev_degree=<int>" in shared
    assert "exact" in shared.splitlines()[0] and "point_sampling" not in shared.splitlines()[0]
