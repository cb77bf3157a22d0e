"""tanaka_takahashi and polygon_sampling (issue 26, item 2) against an independent reference: the
area-domain Gauss quadrature of ``tests/polygon_gauss.py`` (exact clipping of each triangle by the
integrand's half-spaces, so its error falls spectrally with the order; two orders agree to ~1e-15 of the
largest value on these configurations), and against closed forms for the kernels' pieces."""

from __future__ import annotations

import mpmath
import numpy as np
import pytest

from methods.kernels import backend, polygon_lambert, polygon_specular, upload, download
from methods.algorithms.polygon_sampling import polygon_samples, strata
from methods.polygon_light import PolygonLight
from methods.run import prepare, run_method
from methods.scene_file import scene_from_dict
from polygon_gauss import integrals
from test_polygon_light import polygon_scene_dict, star


def pentagon(z=2.0, r=1.0, phase=0.2):
    a = phase + np.arange(5) * 2 * np.pi / 5
    return np.stack([r * np.cos(a), r * np.sin(a), np.full(5, z)], axis=1)


def configurations(seed, count, spread=1.5):
    """Points below a light at z = 2 with tilted normals (up to ~60 degrees: the horizon cuts the polygon
    at many of them) and views whose mirror direction aims at a random point of the light's plane within
    1.6 of its centre (so the mirror plane cuts it too). The first point views along its normal (n = r,
    where the two clip planes coincide), the second 1e-9 off it."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-spread, spread, size=(count, 3))
    x[:, 2] = rng.uniform(0.5, 1.9, count)
    n = np.array([0.0, 0.0, 1.0]) + 0.9 * rng.normal(size=(count, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    target = np.c_[rng.uniform(-1.6, 1.6, (count, 2)), np.full(count, 2.0)]
    r = target - x
    r /= np.linalg.norm(r, axis=1, keepdims=True)
    v = 2 * np.sum(n * r, axis=1, keepdims=True) * n - r
    v = np.where((np.sum(v * n, axis=1) < 0.05)[:, None], n + 0.3 * rng.normal(size=(count, 3)), v)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v = np.where((np.sum(v * n, axis=1) < 0)[:, None], 2 * np.sum(n * v, axis=1, keepdims=True) * n - v, v)
    v[0] = n[0]
    v[1] = n[1] + 1e-9 * v[1]
    v[1] /= np.linalg.norm(v[1])
    return x, n, v


LIGHTS = {
    "star, front": PolygonLight(star()[::-1], np.ones(3), "front"),  # clockwise from +z: emits down
    "star, back": PolygonLight(star(), np.ones(3), "back"),
    "pentagon, both": PolygonLight(pentagon(), np.ones(3), "both"),
}
EXPONENTS = np.array([1.0, 3.5, 10.0, 30.0, 50.0])


@pytest.fixture(scope="module")
def reference():
    """Per light: the configurations, exponents and (D, S) by Gauss (order 24, each piece split 3 times)."""
    out = {}
    for name, light in LIGHTS.items():
        x, n, v = configurations(len(out) + 7, 24)
        e = EXPONENTS[np.arange(len(x)) % len(EXPONENTS)]
        ref = np.array([integrals(light, x[i], n[i], v[i], e[i], order=24, splits=3) for i in range(len(x))])
        out[name] = (x, n, v, e, ref)
    return out


@pytest.mark.parametrize("name", LIGHTS)
def test_tanaka_takahashi_specular_reaches_the_reference(reference, name):
    x, n, v, e, ref = reference[name]
    S, evaluations = polygon_specular.specular(LIGHTS[name], x, n, v, e, 64, "chebyshev_nodes")
    scale = ref[:, 1].max()
    assert scale > 0.01 and np.count_nonzero(ref[:, 1] > 1e-6 * scale) >= 12  # not a scene of zeros
    # Spectral convergence where no arc passes close to the mirror direction (the pole): measured <= 3e-14
    # of the largest value at 20 of 24 points. An arc passing at angle delta from the pole makes its
    # azimuth integrand change over a width ~ delta sqrt(e) (the polar limit rises to pi/2 there), which a
    # fixed degree resolves slowly: measured <= 1.2e-6 at the worst point of the three lights.
    error = np.abs(S - ref[:, 1]) / scale
    assert np.sort(error)[19] <= 1e-12 and error.max() <= 1e-5
    assert evaluations == len(x) * 2 * len(LIGHTS[name].vertices) * 65


@pytest.mark.parametrize("placement", polygon_specular.PLACEMENTS)
def test_tanaka_takahashi_error_falls_with_the_degree(reference, placement):
    errors = []
    for degree in (2, 4, 8, 16):
        worst = 0.0
        for name, (x, n, v, e, ref) in reference.items():
            S, _ = polygon_specular.specular(LIGHTS[name], x, n, v, e, degree, placement)
            worst = max(worst, np.abs(S - ref[:, 1]).max() / ref[:, 1].max())
        errors.append(worst)
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 0.05 * errors[0], errors


def test_regular_samples_diverge_at_high_degree_and_chebyshev_nodes_do_not(reference):
    """Equispaced interpolation (Newton-Cotes weights of alternating sign, growing like 2^d) amplifies
    rounding and Runge's oscillation: at degree 64 the regular fit is worse than at 16, the Chebyshev
    nodes' fit far better."""
    x, n, v, e, ref = reference["star, front"]
    err = {}
    for placement in polygon_specular.PLACEMENTS:
        for degree in (16, 64):
            S, _ = polygon_specular.specular(LIGHTS["star, front"], x, n, v, e, degree, placement)
            err[placement, degree] = np.abs(S - ref[:, 1]).max() / ref[:, 1].max()
    # measured: regular 1.8e-3 at 16, 7e-2 at 64; Chebyshev nodes 7e-5 at 16, 3e-8 at 64
    assert err["regular", 64] > 10 * err["regular", 16]
    assert err["chebyshev_nodes", 64] < 1e-3 * err["chebyshev_nodes", 16]


@pytest.mark.parametrize("degree", [2, 5, 16, 33, 64])
@pytest.mark.parametrize("placement", polygon_specular.PLACEMENTS)
def test_fit_rules_integrate_polynomials_of_their_degree_exactly(degree, placement):
    t, w = polygon_specular.rule(degree, placement)
    assert len(t) == degree + 1 and np.all(np.abs(t) <= 1)
    for j in range(degree + 1):
        exact = 2.0 / (j + 1) if j % 2 == 0 else 0.0
        # the regular weights grow like 2^d / d^2 and cancel: rounding ~ eps sum |w|
        assert abs(w @ t ** j - exact) <= 1e-14 * max(1.0, np.abs(w).sum()) * 10


def test_rule_refuses_bad_degree_and_placement():
    with pytest.raises(ValueError, match="chebyshev_degree"):
        polygon_specular.rule(1, "regular")
    with pytest.raises(ValueError, match="sample_placement"):
        polygon_specular.rule(8, "random")


@pytest.mark.parametrize("e", [0.0, 1.0, 7.5, 100.0, 1000.0, 10000.0])
def test_inner_integral_against_mpmath(e):
    """The analytic inner integral n_z (1 - cos^{e+2} A)/(e+2) + c J(A), J by the incomplete beta's
    continued fraction, against mpmath's quadrature of \\int_0^A cos^e a (n_z cos a + c sin a) sin a da."""
    mi, dr = backend()
    angles = np.array([1e-6, 1e-3, 0.05, 0.3, 0.7, 1.2, 1.5, np.pi / 2])
    nz, c = 0.6, -0.8
    out = polygon_specular.inner(mi, dr, upload(np.sin(angles)), upload(np.abs(np.cos(angles))), mi.Float64(c),
                                 mi.Float64(nz), mi.Float64(e), mi.Float64(polygon_specular.beta_full(e)))
    got = download(out)
    mpmath.mp.dps = 30
    for a, g in zip(angles, got):
        cuts = [0] + [a * k / 8 for k in range(1, 9)]
        ref = mpmath.quad(lambda t: mpmath.cos(t) ** e * (nz * mpmath.cos(t) + c * mpmath.sin(t)) * mpmath.sin(t), cuts)
        assert abs(g - float(ref)) <= 1e-13 * abs(float(ref)) + 1e-300, (a, g, float(ref))


@pytest.mark.parametrize("x, n", [([0.1, 0.2, 0.0], [0.3, -0.2, 1.0]),  # the whole star above the horizon
                                  ([0.1, 0.2, 1.5], [1.0, 0.3, 0.6])])  # the horizon cuts it
def test_view_along_the_normal_is_continuous(x, n):
    """Views 0, 1e-13 ... 1e-3 off the normal: at 0 the horizon and the mirror plane coincide (r = n), near
    it the frame's X axis comes from a tiny n - (n.r) r. S matches the reference at every offset (it
    once lost 2e-4 at 1e-11, from a frame left non-orthogonal by rounding)."""
    light = LIGHTS["star, front"]
    eps = np.array([0.0, 1e-13, 1e-11, 1e-9, 1e-7, 1e-5, 1e-3])
    x = np.tile(x, (len(eps), 1))
    n = np.tile(np.asarray(n) / np.linalg.norm(n), (len(eps), 1))
    v = n + eps[:, None] * np.array([1.0, 0.5, 0.0])
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    S, _ = polygon_specular.specular(light, x, n, v, np.full(len(eps), 20.0), 48, "chebyshev_nodes")
    ref = np.array([integrals(light, x[i], n[i], v[i], 20.0, order=24, splits=3)[1] for i in range(len(eps))])
    assert ref.min() > 0.01
    assert np.abs(S - ref).max() <= 1e-10 * ref.max()


def test_non_emitting_side_and_plane_give_zero():
    light = LIGHTS["star, front"]  # emits toward -z
    x = np.array([[0.0, 0.0, 3.0], [0.2, 0.1, 2.0], [0.0, 0.0, 1.0]])
    n = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    S, _ = polygon_specular.specular(light, x, n, n, np.full(3, 10.0), 8, "chebyshev_nodes")
    assert S[0] == 0.0 and S[1] == 0.0 and S[2] > 0.0


def test_strata_are_equal_area_cells():
    for points in (1, 7, 64, 250):
        uv = strata(points, "uniform", 0)
        assert uv.shape == (points, 2)
        # rows of heights n_i/N: a grid of N cells of area 1/N, one point each, so the centre rule
        # integrates x and y over the square exactly
        assert uv[:, 0].mean() == pytest.approx(0.5, abs=1e-12) and uv[:, 1].mean() == pytest.approx(0.5, abs=1e-12)
        jit = strata(points, "stratified", 3)
        assert np.all((jit >= 0) & (jit <= 1))


@pytest.mark.parametrize("points, expect", [(3, [1, 1, 1]), (2, [1, 1, 0]), (13, [6, 4, 3]), (100, [50, 33, 17])])
def test_allocation_is_proportional_with_one_each(points, expect):
    from methods.algorithms.polygon_sampling import allocation

    # areas 3 : 2 : 1; one point each first (when there are enough), the rest by largest remainders
    assert allocation(np.array([3.0, 2.0, 1.0]), points).tolist() == expect


def test_polygon_samples_are_area_uniform_on_the_light():
    light = PolygonLight(star(), np.ones(3))
    q, w = polygon_samples(light, 4096)
    assert len(q) == 4096 and np.allclose(q[:, 2], 2.0) and w.sum() == pytest.approx(light.area, rel=1e-12)
    # the weighted mean is the area centroid (0 for the star) up to the midpoint rule's O(1/N)
    assert np.linalg.norm(w @ q[:, :2] / w.sum() - light.centroid[:2]) < 1e-3
    # second moment: \\int |p - c|^2 dA / A of the star, by its 10 triangles (centre, outer, inner)
    tris = light.triangles()
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    c = light.centroid
    second = sum(a * (np.sum((t - c) ** 2) + np.sum((t.sum(0) - 3 * c) ** 2)) / 12 for t, a in zip(tris, area))
    assert w @ np.sum((q - c) ** 2, axis=1) / w.sum() == pytest.approx(second / area.sum(), rel=2e-3)


def test_polygon_sampling_converges_at_its_rate(reference):
    """Centre placement on equal-area cells is a midpoint rule: the error of a smooth integrand falls like
    1/N (and the horizon's kink adds cells of O(h) error on a line: no slower). The fitted log-log slope
    of the largest error over N = 16 ... 4096 lies within 0.3 of -1."""
    from methods.kernels import polygon_points

    name = "pentagon, both"
    x, n, v, e, ref = reference[name]
    light = LIGHTS[name]
    sizes = np.array([16, 64, 256, 1024, 4096])
    errors = []
    for points in sizes:
        D, S, _ = polygon_points.shade(light, *polygon_samples(light, int(points)), x, n, v, e)
        errors.append(max(np.abs(D - ref[:, 0]).max() / ref[:, 0].max(), np.abs(S - ref[:, 1]).max() / ref[:, 1].max()))
    slope = np.polyfit(np.log(sizes), np.log(errors), 1)[0]
    assert -1.3 <= slope <= -0.7, (slope, errors)
    assert errors[-1] < 2e-3


def _scene(base, light_vertices, sides="front", materials=None):
    d = polygon_scene_dict(base, light_vertices, sides=sides)
    d["materials"] = materials or {"floor": {"kd": [0.3, 0.3, 0.3], "ks": [0.5, 0.5, 0.5], "n": 20.0}}
    d["camera"]["resolution"] = [24, 24]
    return scene_from_dict(d)


def test_methods_agree_and_follow_the_model(base_scene_dict):
    """On a glossy floor under a star: tanaka_takahashi's irradiance and visibility are the Lambert
    kernel's, its radiance matches the Gauss reference at a few pixels and polygon_sampling's at many
    points within its O(1/N) error; the radiance is the model's kd/pi D + ks (e+2)/(2 pi) S."""
    scene = _scene(base_scene_dict, star()[::-1])
    prepared = prepare(scene)
    gb = prepared.gbuffer
    tt = run_method("tanaka_takahashi", prepared, {"chebyshev_degree": 48}).images
    ps = run_method("polygon_sampling", prepared, {"points": 4096}).images
    D, vis = polygon_lambert.lambert(scene.light, gb.position, gb.normal)
    assert np.allclose(tt["irradiance"][gb.valid_mask()][:, 0], D[np.argsort(gb.pixel)] * 1.0, rtol=1e-6)
    rad_tt, rad_ps = tt["radiance"][gb.valid_mask()], ps["radiance"][gb.valid_mask()]
    assert np.abs(rad_ps - rad_tt).max() < 0.01 * rad_tt.max()
    order = np.argsort(gb.pixel)
    for i in np.linspace(0, gb.count - 1, 6).astype(int):
        p = order[i]
        Dr, Sr = integrals(scene.light, gb.position[p], gb.normal[p], gb.view[p], 20.0, order=20, splits=2)
        expect = 0.3 / np.pi * Dr + 0.5 * 22 / (2 * np.pi) * Sr
        assert rad_tt[i] == pytest.approx(expect * scene.light.radiance, rel=1e-5, abs=1e-7)


def test_diffuse_only_scene_does_no_specular_work(base_scene_dict):
    scene = _scene(base_scene_dict, star()[::-1], materials={"floor": {"kd": [0.6, 0.6, 0.6]}})
    result = run_method("tanaka_takahashi", prepare(scene), {"chebyshev_degree": 8})
    assert result.shading_work.specular_evaluations == 0
    assert result.work.shading_evaluations == result.shading_work.diffuse_segments > 0


def test_floor_behind_the_light_is_dark(base_scene_dict):
    scene = _scene(base_scene_dict, star())  # counter-clockwise from +z: emits up, away from the floor
    prepared = prepare(scene)
    for name in ("tanaka_takahashi", "polygon_sampling"):
        images = run_method(name, prepared).images
        assert not images["radiance"].any() and not images["visibility"].any()


def test_polygon_methods_refuse_line_scenes(base_scene_dict):
    from methods.interface import ParameterError

    prepared = prepare(scene_from_dict(base_scene_dict))
    for name in ("tanaka_takahashi", "polygon_sampling"):
        with pytest.raises(ParameterError, match="shades polygon lights"):
            run_method(name, prepared)


def test_second_polygon_scene_compiles_no_new_kernel(base_scene_dict):
    """One compiled kernel per polygon vertex count: another 10-gon (other vertices, sides, materials,
    image size) at another degree and placement, or another number of light points, launches no kernel
    the first run had not launched (Dr.Jit's kernel history; the module docs' claim)."""
    from test_kernel_reuse import _launched

    first = prepare(_scene(base_scene_dict, star()[::-1]))
    d = polygon_scene_dict(base_scene_dict, star(5, 0.8, 0.3, 1.7, 1.0) + [0.3, 0.2, 0.0], sides="both")
    d["materials"] = {"floor": {"kd": [0.2, 0.5, 0.5], "ks": [0.1, 0.4, 0.2], "n": 7.5}}
    d["camera"]["resolution"] = [28, 20]
    second = prepare(scene_from_dict(d))
    assert first.gbuffer.count != second.gbuffer.count
    seen = _launched("tanaka_takahashi", first, {"chebyshev_degree": 8})
    again = _launched("tanaka_takahashi", second, {"chebyshev_degree": 21, "sample_placement": "regular"})
    assert seen and again <= seen
    seen = _launched("polygon_sampling", first, {"points": 64})
    again = _launched("polygon_sampling", second, {"points": 250, "placement": "stratified"})
    assert seen and again <= seen
