"""The Mitsuba ground truth, cross-validated: the Phong plugin against
Mitsuba's chi^2 test and the formula, the truth against the closed-form
shading and exact clipping (per-pixel t-tests, Sidak-corrected, Mitsuba's
99.75% rule), against Mitsuba's native cylinder emitter, and against itself
with another seed. Fast versions run in CI; ``-m slow`` runs larger ones."""

import json

import drjit as dr
import numpy as np
import pytest

from methods.mitsuba_backend import mitsuba
from methods.run import prepare, run_method
from methods.scene_file import load_scene, scene_from_dict
from reference.cache import get_truth
from reference.plugins import register
from reference.stats import pixel_test, welch_test
from reference.truth import render_truth
from conftest import SCENES

PASS_RULE = 0.9975
BEYOND_4 = 1e-3  # at most 0.1% of pixels with |t| > 4 (about 0.12% expected for 15 dof, 0.02% for 31)


@pytest.fixture(autouse=True)
def _tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)  # mitsuba.chi2 writes chi2_data.py on failure


def _mi():
    mi = mitsuba()
    register()
    return mi


@pytest.mark.parametrize("n", [1.0, 10.0, 100.0, 1000.0])
@pytest.mark.parametrize("theta", [10.0, 45.0, 70.0])
def test_phong_passes_chi2(n, theta):
    _mi()
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    wi = [float(np.sin(np.radians(theta))), 0.0, float(np.cos(np.radians(theta)))]
    sample, pdf = BSDFAdapter("penumbra_phong", {"type": "penumbra_phong", "kd": [0.3, 0.3, 0.3],
                                                 "ks": [0.5, 0.5, 0.5], "n": n}, wi=wi)
    # sharp lobes need a finer histogram and pdf integration than the defaults
    res, ires = (101, 4) if n < 100 else (201, 8) if n < 1000 else (301, 10)
    chi2 = ChiSquareTest(SphericalDomain(), sample, pdf, sample_dim=3, res=res, ires=ires)
    assert chi2.run(0.01, 12), chi2.messages


def test_phong_eval_matches_formula(rng):
    mi = _mi()
    kd, ks, n = np.array([0.2, 0.3, 0.4]), np.array([0.5, 0.4, 0.3]), 37.0
    bsdf = mi.load_dict({"type": "penumbra_phong", "kd": kd.tolist(), "ks": ks.tolist(), "n": n})
    count = 2000
    wi = rng.normal(size=(count, 3))
    wo = rng.normal(size=(count, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    si = dr.zeros(mi.SurfaceInteraction3f, count)
    si.wi = mi.Vector3f(wi.T.astype(np.float32))
    got = np.asarray(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(wo.T.astype(np.float32)))).T
    # two-sided: flip both to the side wi comes from
    s = np.where(wi[:, 2] < 0, -1.0, 1.0)
    wi_z, wo_z = wi[:, 2] * s, wo[:, 2] * s
    mirror = np.stack([-wi[:, 0], -wi[:, 1], wi_z], 1)
    cos_a = np.maximum((mirror * np.stack([wo[:, 0], wo[:, 1], wo_z], 1)).sum(1), 0)
    f = kd[None] / np.pi + ks[None] * (n + 2) / (2 * np.pi) * cos_a[:, None] ** n
    want = np.where((wo_z > 0)[:, None], f * wo_z[:, None], 0.0)
    assert np.allclose(got, want, rtol=2e-5, atol=1e-6)


def test_line_emitter_sample_is_delta_with_equiangular_weight():
    mi = _mi()
    em = mi.load_dict({"type": "penumbra_line", "end0": [-1, 0, 2], "end1": [1, 0, 2], "intensity": [2, 2, 2]})
    assert em.flags() & int(mi.EmitterFlags.DeltaPosition)
    it = dr.zeros(mi.Interaction3f, 5)
    it.p = mi.Point3f(0.0, 0.0, 0.0)
    u = np.linspace(0.05, 0.95, 5)
    ds, w = em.sample_direction(it, mi.Point2f(mi.Float(u), mi.Float(0.5)))
    assert np.all(np.asarray(ds.delta))
    p = np.asarray(ds.p).T
    theta = np.arctan2(p[:, 0], 2.0)  # equiangular: theta uniform in [-atan(1/2), atan(1/2)]
    span = 2 * np.arctan(0.5)
    assert np.allclose(theta, -np.arctan(0.5) + u * span, atol=1e-6)
    assert np.allclose(np.asarray(w)[0], 2 * span / np.linalg.norm(p, axis=1), rtol=1e-5)


def _truth_vs(prepared, ref, spp, seed=0, keys=("radiance", "irradiance", "visibility"), **kw):
    truth = render_truth(prepared.scene, spp, seed, **kw)
    mask = truth.valid & ref["valid"]
    results = {k: pixel_test(truth.mean[k], truth.var[k], ref[k], mask, truth.dof, spp,
                             resolution=truth.resolution[k]) for k in keys}
    return truth, results


def _passes(results, where):
    for k, r in results.items():
        assert r["pass_fraction"] >= PASS_RULE and r["beyond_4"] <= BEYOND_4, (where, k, r)


def test_unoccluded_truth_matches_closed_form(base_scene_dict):
    d = base_scene_dict
    d["camera"]["resolution"] = [40, 40]
    d["materials"]["floor"] = {"kd": [0.5, 0.5, 0.5], "ks": [0.3, 0.3, 0.3], "n": 8.0}
    prepared = prepare(scene_from_dict(d))
    exact = run_method("exact", prepared).images  # no blocker: the closed-form shading alone
    for estimator in ("stratified", "independent"):
        _, results = _truth_vs(prepared, exact, 1024, estimator=estimator)
        _passes(results, estimator)


@pytest.mark.parametrize("name", ["fig15", "fig18b", "fig21", "fig19d"])
def test_occluded_scenes_match_exact_clipping(name):
    """fig19d: a glossy floor (n = 200) with a shadow edge across its
    highlight, where the lobe strategy and its MIS weights do the work."""
    prepared = prepare(load_scene(SCENES / f"{name}.toml").with_resolution(40, 40))
    exact = run_method("exact", prepared).images
    truth, results = _truth_vs(prepared, exact, 2048)
    _passes(results, name)
    if name == "fig19d":
        assert truth.settings["lobe_sampling"]


@pytest.mark.parametrize("scale", [1e-4, 1e3])
def test_scaled_scenes_match_exact_clipping(scale):
    """The shadow-ray offset is relative to the scene's extent: a tiny and a
    huge copy of fig15 agree with exact clipping as the original does (with
    an offset fixed in world units the 1e-4 copy came out 0.3% too bright)."""
    scene = load_scene(SCENES / "fig15.toml").with_resolution(32, 32).transformed(scale=scale)
    prepared = prepare(scene)
    exact = run_method("exact", prepared).images
    _, results = _truth_vs(prepared, exact, 1024)
    _passes(results, scale)


def test_a_zero_standard_error_does_not_pass_a_wrong_value():
    """An all-black truth (mean, variance and resolution all 0) against a lit
    reference must fail, not pass for want of a standard error."""
    ref = np.full((4, 4), 0.5)
    zero = np.zeros((4, 4))
    r = pixel_test(zero, zero, ref, np.ones((4, 4), bool), 15, 256, resolution=zero)
    assert r["pass_fraction"] == 0.0 and r["beyond_4"] == 1.0
    assert pixel_test(ref, zero, ref, np.ones((4, 4), bool), 15, 256, resolution=zero)["pass_fraction"] == 1.0


def test_the_variance_is_honest_across_seeds():
    """The spread of 8 independent renders' means against the variance each
    claims, averaged over the penumbra pixels (where the integrand jumps).
    Per pixel the 8-seed variance has a relative sd of sqrt(2/7) = 0.53 and
    the claimed one sqrt(2/15) = 0.37; over ~300 pixels the ratio of their
    means has an sd near 0.04, so [0.75, 1.33] is a 6-sigma band."""
    scene = load_scene(SCENES / "fig18b.toml").with_resolution(32, 32)
    exact = run_method("exact", prepare(scene)).images
    renders = [render_truth(scene, 512, seed) for seed in range(8)]
    means = np.array([r.mean["visibility"] for r in renders], dtype=np.float64)
    claimed = np.array([r.var["visibility"] for r in renders], dtype=np.float64).mean(axis=0)
    vis = exact["visibility"]
    pen = renders[0].valid & (vis > 1e-6) & (vis < 1 - 1e-6)
    assert pen.sum() > 200
    ratio = means.var(axis=0, ddof=1)[pen].mean() / claimed[pen].mean()
    assert 0.75 <= ratio <= 1.33, ratio


def test_estimators_and_lobe_sampling_agree():
    """The stratified estimator with and without the lobe strategy, and the
    independent one, estimate the same thing (Welch, per pixel)."""
    scene = load_scene(SCENES / "fig19d.toml").with_resolution(32, 32)
    a = render_truth(scene, 1024, 1)
    b = render_truth(scene, 1024, 2, lobe_sampling=False)
    c = render_truth(scene, 1024, 3, estimator="independent")
    assert a.settings["lobe_sampling"] and not b.settings["lobe_sampling"]
    for other in (b, c):
        for k in ("radiance", "irradiance", "visibility"):
            r = welch_test(a.mean[k], a.var[k] + a.resolution[k] ** 2, other.mean[k],
                           other.var[k] + other.resolution[k] ** 2, a.valid & other.valid, min(a.dof, other.dof))
            assert r["pass_fraction"] >= PASS_RULE, (other.settings["estimator"], k, r)


def test_stratified_truth_is_far_less_noisy_at_equal_spp():
    """The reason for the estimator: on fig15 its noise RMSE at equal spp is
    an order of magnitude below the independent estimator's (measured 13x
    at 64x64, 2048 spp); asserted with margin at a small size."""
    scene = load_scene(SCENES / "fig15.toml").with_resolution(32, 32)
    s = render_truth(scene, 1024, 0)
    i = render_truth(scene, 1024, 0, estimator="independent")
    noise = lambda t: np.sqrt(np.mean(t.var["radiance"][t.valid]))  # noqa: E731
    assert noise(s) * 5 < noise(i), (noise(s), noise(i))


def test_native_cylinder_agrees_within_tube_bias(base_scene_dict):
    """Mitsuba's own primitives: a cylinder of radius r = 1e-3 h with an area
    emitter of radiance I / (2 r). Thin-tube bias is first order in r/h
    (NUMERICS.md: within about -0.3 r/h .. +1.7 r/h), so per pixel
    |cylinder - line| <= 2 r/h * line + 4.5 standard errors."""
    d = base_scene_dict
    d["camera"]["resolution"] = [24, 24]
    scene = scene_from_dict(d)
    h = 2.0
    r = 1e-3 * h
    spp = 2048
    line = render_truth(scene, spp, 1)
    tube = render_truth(scene, spp, 2, light_model="cylinder", tube_radius=r, estimator="independent")
    mask = line.valid & tube.valid
    for k in ("irradiance", "radiance"):
        a, b = line.mean[k][mask][:, 0], tube.mean[k][mask][:, 0]
        se = np.sqrt(line.var[k][mask][:, 0] + tube.var[k][mask][:, 0])
        assert np.mean(np.abs(a - b) <= 2 * r / h * a + 4.5 * se) >= PASS_RULE, k
        # and on the whole image, where the noise averages out
        assert abs(b.mean() - a.mean()) <= 2 * r / h * a.mean() + 4 * np.sqrt(np.sum(se ** 2)) / a.size, k


def test_two_seeds_agree():
    scene = load_scene(SCENES / "fig15.toml").with_resolution(32, 32)
    a = render_truth(scene, 512, 1)
    b = render_truth(scene, 512, 2)
    assert not np.array_equal(a.mean["radiance"], b.mean["radiance"])
    for k in ("radiance", "irradiance", "visibility"):
        r = welch_test(a.mean[k], a.var[k] + a.resolution[k] ** 2, b.mean[k], b.var[k] + b.resolution[k] ** 2,
                       a.valid & b.valid, a.dof)
        assert r["pass_fraction"] >= PASS_RULE, (k, r)


def test_cache_reuses_and_detects_corruption(tmp_path, capsys):
    scene = load_scene(SCENES / "fig15.toml").with_resolution(16, 16)
    t1, key, path, cached = get_truth(scene, 64)
    assert not cached and path.is_file()
    t2, key2, _, cached = get_truth(scene, 64)
    assert cached and key2 == key and np.array_equal(t1.mean["radiance"], t2.mean["radiance"])
    assert get_truth(scene, 64, seed=1)[1] != key and get_truth(scene, 128)[1] != key
    manifest = json.loads((path.parent / "manifest.json").read_text())
    assert key in manifest and manifest[key]["settings"]["spp"] == 64
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))
    _, _, _, cached = get_truth(scene, 64)
    assert not cached and "fails its checksum" in capsys.readouterr().err
    path.write_bytes(b"")  # a partial write
    _, _, _, cached = get_truth(scene, 64)
    assert not cached


@pytest.mark.slow
@pytest.mark.parametrize("name", ["fig15", "fig18a", "fig18b", "fig19d", "fig21"])
def test_slow_report_scenes_match_exact(name):
    prepared = prepare(load_scene(SCENES / f"{name}.toml").with_resolution(128, 128))
    exact = run_method("exact", prepared).images
    _, results = _truth_vs(prepared, exact, 4096)
    _passes(results, name)
