"""results/flip.py, the numpy LDR-FLIP, against NVIDIA's own ``flip-evaluator``
package (C++ FLIP through its Python binding) as the independent oracle.

The tolerance. Both compute in float32 with the same operations in the same
order (the port follows FLIP.h step by step; the package's binary has no
fused multiply-add), so they differ only where a transcendental function
(``powf``, ``expf``) rounds its last bit differently, or where the
compiler's evaluation of an expression does: one float32 ulp, 6e-8 below 1.
One ulp can grow before it reaches the map: the feature term is
``(scaled |edge_ref - edge_test|) ** 0.5``, whose slope is unbounded near
0, and the map is ``colour ** (1 - feature)``. A last-bit change of size
``u`` in a residual ``r`` moves the feature term by ``u / (2 sqrt r)``; with
the residuals float32 filtering leaves (r >= ~1e-7 where the two images
differ) and u ~ 1e-14 at those magnitudes, that is ~1e-8, and a colour term
<= 1 passes it on at most scaled by ``|c ln c| <= 1/e``. So ``TOL = 1e-5``
(the target the port was asked for) leaves two orders of magnitude above
the worst case argued here. Measured on this machine: random 256^2 images
differ in 6 of 65,536 pixels, by 1 ulp (6.0e-8); the cases below at every
size and PPD tried, 3 of 77,000 pixels (2 random, 1 edge), by at most 1 ulp;
images rendered by the suite (exact clipping, PCF, point sampling and the
path tracer on four scenes at 256^2, 12 maps) 17 of 786,432 pixels, by at
most 3.0e-8 (mean 2.4e-13), and at 64^2 none (``test_real_images_...``
asserts 1e-6 there, not just TOL)."""

import numpy as np
import pytest

from results import flip
from results.flip import check_image, feature_filters, ldr_flip, spatial_filters
from results.image_metrics import FLIP_PPD, flip_error_map
from results.tonemap import auto_exposure, tonemap

TOL = 1e-5


def _package(reference, test, ppd=FLIP_PPD) -> np.ndarray:
    import flip_evaluator

    error, _, _ = flip_evaluator.evaluate(np.ascontiguousarray(reference, np.float32),
                                          np.ascontiguousarray(test, np.float32), "LDR", inputsRGB=True,
                                          applyMagma=False, computeMeanError=False, parameters={"ppd": ppd})
    return np.asarray(error, dtype=np.float32)[..., 0]


def _random(rng, h, w):
    return rng.random((h, w, 3)).astype(np.float32), rng.random((h, w, 3)).astype(np.float32)


def _gradients(rng, h, w):
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    ref = np.stack([x / max(w - 1, 1), y / max(h - 1, 1), 0.5 + 0 * x], axis=-1)
    test = np.stack([0.9 * x / max(w - 1, 1) + 0.05, y / max(h - 1, 1), 0.45 + 0.1 * x / max(w - 1, 1)], axis=-1)
    return ref.astype(np.float32), test.astype(np.float32)


def _edges(rng, h, w):
    ref = np.full((h, w, 3), 0.1, np.float32)
    ref[:, w // 2:] = 0.8  # a vertical step
    ref[h // 3:h // 3 + 2] = [0.9, 0.2, 0.1]  # a red bar across it
    test = np.roll(ref, 2, axis=1)  # the step moved by two pixels
    test[h // 2:, :] = np.roll(ref[h // 2:], 1, axis=0)
    return ref, test


def _points(rng, h, w):
    ref = np.zeros((h, w, 3), np.float32)
    test = np.zeros((h, w, 3), np.float32)
    ref[h // 2, w // 2] = 1.0  # one bright pixel in each, in different places and colours
    test[h // 2, w // 2 + 3] = [1.0, 0.8, 0.2]
    test[h // 4, w // 4] = 0.5
    return ref, test


CASES = {"random": _random, "gradients": _gradients, "edges": _edges, "points": _points}


@pytest.mark.parametrize("ppd", [20.0, FLIP_PPD, 140.0])
@pytest.mark.parametrize("case", CASES)
def test_matches_the_package_pixel_by_pixel(rng, case, ppd):
    ref, test = CASES[case](rng, 48, 48)
    want = _package(ref, test, ppd)
    got = ldr_flip(ref, test, ppd)
    assert got.dtype == np.float32 and got.shape == ref.shape[:2]
    assert want.max() > 0.1  # a case that scores something: the comparison is not of two zero maps
    assert np.abs(got - want).max() <= TOL, (case, ppd, np.abs(got - want).max())


@pytest.mark.parametrize("shape", [(1, 1), (2, 3), (3, 2), (1, 40), (40, 1), (7, 7), (9, 30), (37, 61), (64, 23)])
@pytest.mark.parametrize("case", ["random", "edges"])
def test_tiny_and_non_square_images_match_the_package(rng, shape, case):
    # images narrower than the filters (21 taps for colour and 19 for features at 67 PPD): only FLIP's
    # border rule (the edge pixel replicated) gives the package's values there
    ref, test = CASES[case](rng, *shape)
    want = _package(ref, test)
    got = ldr_flip(ref, test, FLIP_PPD)
    assert got.shape == shape
    assert np.abs(got - want).max() <= TOL, (shape, np.abs(got - want).max())
    if case == "random":
        assert want.max() > 0.1


def test_border_rule_is_replication_not_zero_padding(rng):
    # the same check without the package: a 1-pixel image is a uniform image seen through replicated
    # borders, so its FLIP is that of a large uniform pair, at every pixel of it
    a, b = np.float32([[[0.2, 0.5, 0.7]]]), np.float32([[[0.6, 0.4, 0.1]]])
    one = ldr_flip(a, b, FLIP_PPD)[0, 0]
    big = ldr_flip(np.broadcast_to(a, (30, 30, 3)), np.broadcast_to(b, (30, 30, 3)), FLIP_PPD)
    np.testing.assert_allclose(big, one, rtol=0, atol=1e-4)  # the feature kernels' float32 residual only
    assert one > 0.3


def test_an_image_against_itself_scores_exactly_zero(rng):
    scene = np.clip(np.mgrid[0:40, 0:56][1][..., None] / 55 * np.float32([1.0, 0.8, 0.6]), 0, 1)
    for image in (rng.random((40, 56, 3)).astype(np.float32), scene, np.zeros((8, 8, 3), np.float32),
                  np.ones((1, 1, 3), np.float32)):
        assert np.all(ldr_flip(image, image.copy(), FLIP_PPD) == 0)


def test_the_filters_at_67_ppd():
    """The filter sizes and normalisations of FLIP.h, from the closed forms: spatial radius
    ceil(3 sqrt(0.04 / (2 pi^2)) ppd), feature radius ceil(3 * 0.5 * 0.082 * ppd); unit sums."""
    s = spatial_filters(np.float32(FLIP_PPD))
    assert s.shape == (4, 2 * int(np.ceil(3 * np.sqrt(0.04 / (2 * np.pi ** 2)) * FLIP_PPD)) + 1) == (4, 21)
    np.testing.assert_allclose(s[:2].sum(axis=1, dtype=np.float64), 1.0, atol=1e-6)  # Y and Cx: unit sum
    # Cz: the two separable Gaussians' 2-D sums add to 1
    assert float(s[2].sum(dtype=np.float64) ** 2 + s[3].sum(dtype=np.float64) ** 2) == pytest.approx(1, abs=1e-6)
    np.testing.assert_array_equal(s, s[:, ::-1])  # sampled at +-k / ppd: the same weights both sides
    f = feature_filters(np.float32(FLIP_PPD))
    assert f.shape == (3, 2 * int(np.ceil(3 * 0.5 * 0.082 * FLIP_PPD)) + 1) == (3, 19)
    assert f[0].sum(dtype=np.float64) == pytest.approx(1, abs=1e-6)
    for row in f[1:]:
        assert row[row > 0].sum(dtype=np.float64) == pytest.approx(1, abs=1e-6)
        assert row[row < 0].sum(dtype=np.float64) == pytest.approx(-1, abs=1e-6)
    np.testing.assert_allclose(f[1], -f[1][::-1], atol=1e-7)  # the derivative is odd, the 2nd even
    np.testing.assert_allclose(f[2], f[2][::-1], atol=1e-7)


@pytest.fixture(scope="module")
def rendered():
    """fig18b and fig19c at 64^2: exact clipping, PCF and point sampling, as the suite renders them."""
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene

    out = {}
    for name in ("fig18b", "fig19c"):
        prepared = prepare(load_scene(f"scenes/{name}.toml").with_resolution(64, 64))
        out[name] = {m: run_method(m, prepared, p).images for m, p in
                     (("exact", {}), ("pcf", {}), ("point_sampling", {"points": 8}))}
    return out


@pytest.mark.parametrize("scene", ["fig18b", "fig19c"])
def test_real_images_from_the_suite_match_the_package(rendered, scene):
    images = rendered[scene]
    ref, valid = images["exact"]["radiance"], images["exact"]["valid"]
    exposure = auto_exposure(ref, valid)
    ref_ldr = tonemap(ref, exposure).astype(np.float32)
    for method in ("pcf", "point_sampling"):
        test_ldr = tonemap(images[method]["radiance"], exposure).astype(np.float32)
        want = _package(ref_ldr, test_ldr)
        got = ldr_flip(ref_ldr, test_ldr, FLIP_PPD)
        assert want.mean() > 0.01, method
        # measured: bit-identical on these 64^2 images (2026-12-17); TOL is the contract, this the observation
        assert np.abs(got - want).max() <= 1e-6, (method, np.abs(got - want).max())


def test_flip_error_map_is_the_packages_map_through_the_tone_map(rendered):
    # flip_error_map's whole path (tone map, valid mask) against the same path through the package
    images = rendered["fig18b"]
    ref, valid = images["exact"]["radiance"], images["exact"]["valid"].copy()
    valid[:, :6] = False
    test = images["point_sampling"]["radiance"]
    exposure = auto_exposure(ref, valid)
    ref_ldr = tonemap(ref, exposure).astype(np.float32)
    test_ldr = np.where(valid[..., None], tonemap(test, exposure), ref_ldr).astype(np.float32)
    want = np.where(valid, _package(ref_ldr, test_ldr), 0)
    got = flip_error_map(test, ref, valid)
    assert got.dtype == np.float32 and np.all(got[~valid] == 0) and got.max() > 0.05
    assert np.abs(got - want).max() <= TOL


@pytest.mark.parametrize("bad, name, message", [
    (lambda r, t: (r[..., 0], t), "reference", r"\[H, W, 3\]"),
    (lambda r, t: (r, np.concatenate([t, t[..., :1]], axis=-1)), "test", r"\[H, W, 3\]"),
    (lambda r, t: (r, t[:5]), "test", "differs from reference's"),
    (lambda r, t: (r[:0], t[:0]), "reference", "empty"),
    (lambda r, t: (np.where(r > 0.9, np.nan, r), t), "reference", "non-finite"),
    (lambda r, t: (r, np.where(t > 0.9, np.inf, t)), "test", "non-finite"),
    (lambda r, t: (r - 0.2, t), "reference", r"in \[0, 1\]"),
    (lambda r, t: (r, t * 1.5), "test", r"in \[0, 1\]"),
])
def test_bad_input_names_the_argument(rng, bad, name, message):
    ref, test = _random(rng, 16, 16)
    with pytest.raises(ValueError, match=f"^{name}: .*{message}"):
        ldr_flip(*bad(ref, test), FLIP_PPD)


@pytest.mark.parametrize("ppd", [0.0, -3.0, float("nan"), float("inf")])
def test_bad_ppd_is_an_error(rng, ppd):
    with pytest.raises(ValueError, match="ppd"):
        ldr_flip(*_random(rng, 8, 8), ppd)


def test_the_check_is_shared_with_flip_error_map(rng):
    # flip_error_map's own errors come from the same check, naming its parameters
    with pytest.raises(ValueError, match="^test_radiance: shape .* differs from reference_radiance's"):
        flip_error_map(np.zeros((4, 5, 3)), np.zeros((4, 4, 3)), np.ones((4, 4), bool))
    one_nan = np.zeros((3, 3, 3))
    one_nan[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="^x: holds 1 non-finite"):
        check_image("x", one_nan)


def test_the_metric_code_hash_covers_the_port():
    # a change to the FLIP code re-scores stored records (results.metrics.metrics_code)
    from results.metrics import metrics_code

    assert "results/flip.py" in metrics_code()[1]
    assert flip.__file__.endswith("results/flip.py")


def test_the_reference_cache_changes_no_bit(rng):
    # the reference's half is kept by content: a second call with the same reference (a copy) returns what a
    # fresh computation does, bit for bit; another reference of the same shape is not mistaken for it
    ref, test = _random(rng, 24, 24)
    other = np.clip(ref[::-1] * 0.5, 0, 1)
    flip._REFERENCES.clear()
    first = ldr_flip(ref, test, FLIP_PPD)
    assert len(flip._REFERENCES) == 1
    again = ldr_flip(ref.copy(), test, FLIP_PPD)  # a hit
    assert len(flip._REFERENCES) == 1
    np.testing.assert_array_equal(again, first)
    against_other = ldr_flip(other, test, FLIP_PPD)
    assert len(flip._REFERENCES) == 2 and np.abs(against_other - first).max() > 0.1
    assert np.abs(against_other - _package(other, test)).max() <= TOL
    # a hit is also what the package gives, and the kept arrays cannot be changed by a caller
    assert np.abs(ldr_flip(ref, test, FLIP_PPD) - _package(ref, test)).max() <= TOL
    kept = next(iter(flip._REFERENCES.values()))
    with pytest.raises(ValueError):
        kept.edge[0, 0] = 1.0
    # another ppd is another entry; the oldest go first beyond REFERENCE_CACHE_SIZE
    for k in range(flip.REFERENCE_CACHE_SIZE + 2):
        ldr_flip(ref, test, 30.0 + k)
    assert len(flip._REFERENCES) == flip.REFERENCE_CACHE_SIZE
    assert all(key[1] != np.float32(FLIP_PPD) for key in flip._REFERENCES)
