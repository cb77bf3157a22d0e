"""FLIP (results/image_metrics.py) as the suite uses it: LDR-FLIP of the
tone-mapped radiance, the reference's exposure for both images, 67 PPD.

The closed form: on two *uniform* images FLIP's spatial filters change
nothing (the contrast-sensitivity kernels have unit sum, with replicated
borders) and its feature detectors see nothing (the edge and point kernels
sum to zero, up to float32 rounding: see the test), so every pixel's FLIP
is its colour term alone: the HyAB distance of the two Hunt-adjusted
CIELAB colours, raised to 0.7 and mapped to [0, 1] by FLIP's
piecewise-linear redistribution (Andersson et al. 2020). ``_uniform_flip``
computes that from the paper's formulas, with the sRGB-to-XYZ matrix
derived from the sRGB primaries and D65 white, and no code of the FLIP
package."""

import numpy as np
import pytest

from results import metrics
from results.image_metrics import FLIP_PPD, flip_error_map
from results.tonemap import auto_exposure


def _srgb_to_xyz() -> np.ndarray:
    """The linear-sRGB -> XYZ matrix from the primaries' and white's chromaticities."""
    xy = np.array([[0.64, 0.33], [0.30, 0.60], [0.15, 0.06]])
    white_xy = np.array([0.3127, 0.3290])
    xyz = lambda c: np.array([c[0] / c[1], 1.0, (1 - c[0] - c[1]) / c[1]])  # noqa: E731 (Y = 1)
    primaries = np.stack([xyz(c) for c in xy], axis=1)
    scale = np.linalg.solve(primaries, xyz(white_xy))
    return primaries * scale


def _hunt_lab(rgb_linear) -> np.ndarray:
    m = _srgb_to_xyz()
    xyz = m @ np.asarray(rgb_linear, dtype=np.float64) / (m @ np.ones(3))  # relative to the white of RGB (1, 1, 1)
    d = 6 / 29
    f = np.where(xyz > d ** 3, np.cbrt(xyz), xyz / (3 * d * d) + 4 / 29)
    L, a, b = 116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])
    return np.array([L, 0.01 * L * a, 0.01 * L * b])  # Hunt: chroma scaled by lightness


def _hyab(p, q) -> float:
    return float(abs(p[0] - q[0]) + np.hypot(p[1] - q[1], p[2] - q[2]))


def _uniform_flip(test_linear, reference_linear) -> float:
    qc, pc, pt = 0.7, 0.4, 0.95
    cmax = _hyab(_hunt_lab([0, 1, 0]), _hunt_lab([0, 0, 1])) ** qc  # green vs blue: the largest colour difference
    e = _hyab(_hunt_lab(test_linear), _hunt_lab(reference_linear)) ** qc
    return pt / (pc * cmax) * e if e < pc * cmax else pt + (e - pc * cmax) / (cmax - pc * cmax) * (1 - pt)


def _uniform(rgb, size=24):
    return np.broadcast_to(np.asarray(rgb, dtype=np.float32), (size, size, 3)).copy()


def _scene_like(rng, size=48):
    """A lit floor with a soft-edged shadow and a brighter patch: edges and gradients for the filters."""
    y, x = np.mgrid[0:size, 0:size] / size
    vis = np.clip((x - 0.3) / 0.2, 0, 1) * np.clip((0.8 - y) / 0.1, 0, 1)
    rad = (0.05 + 0.25 * vis)[..., None] * np.array([1.0, 0.9, 0.8]) + 0.02 * rng.random((size, size, 3))
    return rad.astype(np.float32)


def test_the_ppd_is_flips_default_viewing_condition():
    import flip_evaluator

    assert FLIP_PPD == pytest.approx(0.7 * 3840 / 0.7 * np.pi / 180) and round(FLIP_PPD, 2) == 67.02
    a = _uniform([0.2, 0.3, 0.4], 8)
    _, _, used = flip_evaluator.evaluate(a, a, "LDR", applyMagma=False, parameters={"vc": [0.7, 3840, 0.7]})
    assert used["ppd"] == pytest.approx(FLIP_PPD, rel=1e-6)  # the package's own derivation of the same observer


@pytest.mark.parametrize("reference, test", [
    ([0.5, 0.5, 0.5], [0.25, 0.25, 0.25]),  # grey: the lightness term alone
    ([0.5, 0.5, 0.5], [0.49, 0.49, 0.49]),  # a small difference: the linear branch below pc * cmax
    ([0.4, 0.2, 0.1], [0.1, 0.3, 0.4]),  # colour: chroma terms too
    ([0.3, 0.3, 0.3], [3.0, 3.0, 3.0]),  # far too bright: clipped at white by the reference's exposure
])
def test_uniform_images_match_the_closed_form(reference, test):
    ref, tst = _uniform(reference), _uniform(test)
    exposure = 0.9 / max(reference)  # auto_exposure: the 99th percentile of the brightest channel at 0.9
    assert auto_exposure(ref, np.ones(ref.shape[:2], bool)) == pytest.approx(exposure)
    want = _uniform_flip(np.clip(np.array(test) * exposure, 0, 1), np.clip(np.array(reference) * exposure, 0, 1))
    got = flip_error_map(tst, ref, np.ones(ref.shape[:2], bool))
    assert got.dtype == np.float32 and got.shape == ref.shape[:2]
    # FLIP's feature kernels sum to zero only to float32 rounding (~1e-7 of the signal), and FLIP raises
    # that residual to qf = 0.5: the colour term's exponent is 1 - delta with delta ~ 1e-4 (measured
    # 1e-4 ... 2.4e-4 here), not 1, so the score is want ** (1 - delta), a hair above want. Bound delta by
    # 1e-3 and allow 1e-6 for float32 colour transforms.
    assert np.all(got >= want - 1e-6) and np.all(got <= want ** (1 - 1e-3) + 1e-6), (got.min(), got.max(), want)


def test_flip_evaluator_scores_an_image_against_itself_zero_at_every_pixel(rng):
    # flip_error_map skips the evaluation where test and reference agree on the valid pixels and returns
    # zeros: that is what the evaluator itself gives, here checked on the tone-mapped images it would see
    import flip_evaluator

    from results.tonemap import auto_exposure, tonemap

    scene = _scene_like(rng)
    valid = np.ones(scene.shape[:2], bool)
    for image in (tonemap(scene, auto_exposure(scene, valid)).astype(np.float32),
                  rng.random((40, 56, 3)).astype(np.float32), np.zeros((8, 8, 3), np.float32)):
        error, _, _ = flip_evaluator.evaluate(image, image.copy(), "LDR", inputsRGB=True, applyMagma=False,
                                              computeMeanError=False, parameters={"ppd": FLIP_PPD})
        assert np.all(np.asarray(error) == 0)
    # and where they differ only outside valid, the map is the same as for identical images: zero
    partly = valid.copy()
    partly[:, :5] = False
    other = scene.copy()
    other[:, :5] *= 3.0
    assert np.all(flip_error_map(other, scene, partly) == 0)
    other[10, 10] *= 1.5  # one valid pixel differs: evaluated, and the difference shows
    assert flip_error_map(other, scene, partly)[10, 10] > 0


def test_identical_images_score_zero_and_every_score_is_in_the_unit_interval(rng):
    ref = _scene_like(rng)
    valid = np.ones(ref.shape[:2], bool)
    assert np.all(flip_error_map(ref, ref, valid) == 0)
    for test in (ref * 0, ref * 50, rng.random(ref.shape).astype(np.float32), np.roll(ref, 7, axis=1)):
        e = flip_error_map(test, ref, valid)
        assert e.min() >= 0 and e.max() <= 1 and e.mean() > 0


def test_a_larger_perturbation_scores_higher(rng):
    ref = _scene_like(rng)
    valid = np.ones(ref.shape[:2], bool)
    noise = rng.standard_normal(ref.shape).astype(np.float32)
    means = [flip_error_map(np.clip(ref + s * noise, 0, None), ref, valid).mean() for s in (0.005, 0.02, 0.08)]
    assert means[0] < means[1] < means[2]
    # a shadow edge moved by 1 pixel against one moved by 4
    shifted = [flip_error_map(np.roll(ref, k, axis=1), ref, valid).mean() for k in (1, 4)]
    assert shifted[0] < shifted[1]


def test_the_score_is_the_same_at_any_radiance_scale(rng):
    # both images take the reference's exposure, so the light's intensity does not change the score
    ref = _scene_like(rng)
    test = np.clip(ref + 0.02 * rng.standard_normal(ref.shape), 0, None).astype(np.float32)
    valid = np.ones(ref.shape[:2], bool)
    np.testing.assert_allclose(flip_error_map(test * 7.5, ref * 7.5, valid), flip_error_map(test, ref, valid),
                               atol=1e-5)
    # and a test image uniformly too dark is scored for it (no exposure of its own)
    assert flip_error_map(0.5 * ref, ref, valid).mean() > 0.1


def test_pixels_outside_valid_neither_count_nor_leak(rng):
    ref = _scene_like(rng)
    test = np.clip(ref + 0.03 * rng.standard_normal(ref.shape), 0, None).astype(np.float32)
    valid = np.ones(ref.shape[:2], bool)
    valid[:, :10] = False
    e = flip_error_map(test, ref, valid)
    assert np.all(e[~valid] == 0)
    wild = test.copy()
    wild[~valid] = 100.0  # whatever a method wrote where there is no surface
    np.testing.assert_array_equal(flip_error_map(wild, ref, valid), e)
    assert np.all(flip_error_map(test, ref, np.zeros_like(valid)) == 0)


@pytest.mark.parametrize("bad, name", [
    (lambda t, r, v: (t[..., :2], r, v), "test_radiance"),
    (lambda t, r, v: (t, r[:5], v), "reference_radiance"),
    (lambda t, r, v: (np.where(t > 0.1, np.nan, t), r, v), "test_radiance"),
    (lambda t, r, v: (t, r, v[:3]), "valid"),
    (lambda t, r, v: (t, r, v.astype(float)), "valid"),
])
def test_bad_input_names_the_parameter(rng, bad, name):
    ref = _scene_like(rng, 16)
    with pytest.raises(ValueError, match=name):
        flip_error_map(*bad(ref.copy(), ref.copy(), np.ones((16, 16), bool)))


def test_the_registry_scores_flip_over_its_masks(rng):
    ref = _scene_like(rng)
    vis = np.clip(ref[..., 0] / ref[..., 0].max(), 0, 1)
    vis[vis > 0.9] = 1.0
    valid = np.ones(vis.shape, bool)
    valid[:3] = False
    test = np.clip(ref + 0.02 * rng.standard_normal(ref.shape), 0, None).astype(np.float32)
    out = metrics.compute({"radiance": test, "visibility": vis, "valid": valid},
                          {"radiance": ref, "visibility": vis, "valid": np.ones_like(valid)}, None)
    e = flip_error_map(test, ref, valid)
    penumbra = valid & (vis > metrics.PENUMBRA_EPS) & (vis < 1 - metrics.PENUMBRA_EPS)
    assert out["flip_radiance_exact"] == pytest.approx(float(e[valid].mean(dtype=np.float64)), rel=1e-12)
    assert out["flip_radiance_exact_penumbra"] == pytest.approx(float(e[penumbra].mean(dtype=np.float64)), rel=1e-12)
    assert "flip_visibility_exact" not in out  # FLIP declares radiance only
    info = metrics.registry()["flip_radiance_exact"]
    assert info["whole_image"] and info["gated"] and info["worse"] == "higher"
    assert not metrics.registry()["rmse_radiance_exact"]["whole_image"]
