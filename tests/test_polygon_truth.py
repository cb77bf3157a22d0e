"""The Mitsuba truth for polygon lights (``reference.polygon_truth``), cross-validated: Mitsuba's area
emitter's side and density; the truth by per-pixel t-tests (Sidak-corrected, Mitsuba's 99.75% rule, at
most 0.1% of pixels beyond |t| = 4) against the analytic reference (``polygon_exact``, exponents 1 to
1000) and against the numpy Gauss quadrature of ``tests/polygon_gauss.py``; its strategies against each
other, its variance against the spread of seeds, its settings, cache key and command."""

import copy

import drjit as dr
import numpy as np
import pytest

from conftest import BASE_SCENE
from methods.gbuffer import compute_gbuffer
from methods.interface import ParameterError
from methods.mitsuba_backend import mitsuba
from methods.registry import reference_method
from methods.run import prepare, run_method
from methods.scene_file import scene_from_dict
from polygon_gauss import integrals
from reference.cache import get_truth
from reference.convert import polygon_light_scenes
from reference.polygon_truth import grid, lattice_step, render_polygon_truth
from reference.stats import pixel_test, welch_test
from reference.truth import render_truth
from test_polygon_light import polygon_scene_dict, star

PASS_RULE = 0.9975
BEYOND_4 = 1e-3
SPP = 1024


@pytest.fixture(autouse=True)
def _tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))


def _strips(res, exps, ks=0.4, sphere=True):
    """The base camera over a floor of one strip per Phong exponent, and a sphere (its tangent planes cut
    the light at every angle: the horizon clipping and visibility between 0 and 1)."""
    d = copy.deepcopy(BASE_SCENE)
    d["camera"]["resolution"] = [res, res]
    d["materials"] = {f"m{i}": {"kd": [0.5, 0.4, 0.3], "ks": [ks] * 3, "n": e} for i, e in enumerate(exps)}
    xs = np.linspace(-3, 3, len(exps) + 1)
    d["objects"] = [{"type": "quad", "points": [[xs[i], -3, 0], [xs[i + 1], -3, 0], [xs[i + 1], 3, 0],
                                                [xs[i], 3, 0]], "material": f"m{i}"} for i in range(len(exps))]
    if sphere:
        d["objects"].append({"type": "sphere", "center": [0.3, -0.8, 0.5], "radius": 0.5, "material": "m1",
                             "subdivisions": 3})
    return d


def _tilted(res, sides, exps=(1.0, 10.0, 50.0)):
    """A pentagon in a tilted plane through the floor's, standing in a gap of the floor (so no shading
    point touches it), part of it below every floor point's horizon; floor and spheres on both sides."""
    d = _strips(res, exps, sphere=False)
    a = np.pi / 2 + np.arange(5) * 2 * np.pi / 5
    t = np.array([0.3, 0.0, 1.0]) / np.linalg.norm([0.3, 0.0, 1.0])
    verts = np.array([0.75, 0.0, 0.5]) + 0.9 * (np.cos(a)[:, None] * [0.0, 1.0, 0.0] + np.sin(a)[:, None] * t)
    objects = []
    for i, obj in enumerate(d["objects"]):
        x = np.array(obj["points"], float)[:, 0]
        for lo, hi in ((-3.0, 0.2), (1.3, 3.0)):
            x0, x1 = max(x.min(), lo), min(x.max(), hi)
            if x1 > x0:
                objects.append({"type": "quad", "points": [[x0, -3, 0], [x1, -3, 0], [x1, 3, 0], [x0, 3, 0]],
                                "material": obj["material"], "name": f"floor{i}_{lo}"})
    objects += [{"type": "sphere", "center": c, "radius": 0.45, "material": "m2", "subdivisions": 3,
                 "name": f"ball{j}"} for j, c in enumerate(([-0.8, -1.4, 0.45], [2.3, -1.2, 0.45]))]
    d["objects"] = objects
    return scene_from_dict(polygon_scene_dict(d, verts, sides=sides))


def _star(res, sides="front", exps=(1.0, 10.0, 50.0), ks=0.4, vertices=None):
    """A star 1.5 above the strips facing down: clockwise from +z for ``front``, counter-clockwise for
    ``back`` (the same light), unless ``vertices`` are given."""
    if vertices is None:
        vertices = star(z=1.5)[::-1] if sides == "front" else star(z=1.5)
    return scene_from_dict(polygon_scene_dict(_strips(res, exps, ks), vertices, sides=sides))


SCENES = {
    "front": lambda res: _star(res, "front"),
    "front, sharp": lambda res: _star(res, "front", exps=(100.0, 1000.0, 300.0)),  # the highlight on e = 1000
    "back": lambda res: _star(res, "back"),
    "both, tilted": lambda res: _tilted(res, "both"),
    "front, tilted": lambda res: _tilted(res, "front"),  # half the floor sees only its back: 0
}


def _mi():
    return mitsuba()


@pytest.mark.parametrize("sides", ["front", "back", "both"])
def test_area_emitter_emits_along_the_mesh_normal(sides):
    """Mitsuba's area emitter on ``polygon_light_scenes``' meshes: light leaves only toward the emitting
    side(s), its direction samples are uniform in area (pdf = d^2 / (A |cos|)), and a ray that meets the
    mesh from that side sees the radiance."""
    mi = _mi()
    scene = _star(8, sides, vertices=star(z=1.5)[::-1])  # normal -z (clockwise from +z)
    light = scene.light
    emitting = polygon_light_scenes(scene, np.zeros(3))
    assert [s.sign for s in emitting] == {"front": [1], "back": [-1], "both": [1, -1]}[sides]
    count = 64
    u = (np.arange(count) + 0.5) / count
    sample = mi.Point2f(mi.Float(u), mi.Float(np.roll(u, 7)))
    for z, toward in ((0.3, 1), (2.7, -1)):  # below the light (its normal -z points there) and above it
        it = dr.zeros(mi.Interaction3f, count)
        it.p = mi.Point3f(0.2, -0.1, z)
        for side in emitting:
            ds, weight = side.emitter.sample_direction(it, sample, True)
            w = np.asarray(weight)
            lit = toward == side.sign
            assert (np.all(w > 0) if lit else np.all(w == 0)), (sides, side.sign, z)
            p = np.asarray(ds.p).T
            assert np.allclose(p[:, 2], 1.5, atol=1e-6)
            if lit:
                d = p - [0.2, -0.1, z]
                dist2 = (d ** 2).sum(axis=1)
                pdf = dist2 / (light.area * np.abs(d[:, 2]) / np.sqrt(dist2))
                assert np.allclose(np.asarray(ds.pdf), pdf, rtol=1e-4)
                assert np.allclose(w, light.radiance[:, None] / pdf, rtol=1e-4)
            ray = mi.Ray3f(mi.Point3f(0.0, 0.0, z), mi.Vector3f(0.0, 0.0, 1.0 if z < 1.5 else -1.0))
            hit = side.scene.ray_intersect(ray)
            assert bool(hit.is_valid()[0])
            seen = np.asarray(side.emitter.eval(hit)).ravel()
            assert np.allclose(seen, light.radiance if lit else 0.0, rtol=1e-6)


def _exact(scene):
    """The analytic reference's images (``polygon_exact``, what the runner scores against)."""
    assert reference_method("polygon") == "polygon_exact"
    return run_method(reference_method("polygon"), prepare(scene)).images


def _gauss(scene, order=16):
    """Radiance and irradiance images from ``tests/polygon_gauss.py``'s D and S (the shared model)."""
    gb = compute_gbuffer(scene)
    kd, ks, e = scene.material_arrays()
    m = gb.material
    DS = np.array([integrals(scene.light, gb.position[i], gb.normal[i], gb.view[i], e[m[i]], order)
                   for i in range(gb.count)])
    L = scene.light.radiance[None, :]
    irradiance = L * DS[:, :1]
    radiance = kd[m] / np.pi * irradiance + ks[m] * ((e[m] + 2) / (2 * np.pi))[:, None] * DS[:, 1:] * L
    return {"radiance": gb.image(radiance), "irradiance": gb.image(irradiance), "valid": gb.valid_mask()}


def _tests(truth, ref, keys=("radiance", "irradiance", "visibility"), spp=SPP):
    assert np.array_equal(truth.valid, ref["valid"])
    return {k: pixel_test(truth.mean[k], truth.var[k], ref[k], truth.valid, truth.dof, spp,
                          resolution=truth.resolution[k]) for k in keys}


@pytest.mark.parametrize("name", list(SCENES))
def test_truth_matches_exact(name):
    """Per pixel and channel, the truth against ``polygon_exact``: Mitsuba's 99.75% rule at the Sidak
    level, and at most 0.1% beyond |t| = 4. What each scene exercises is asserted too."""
    scene = SCENES[name](24)
    truth = render_truth(scene, SPP, 0)
    ref = _exact(scene)
    assert truth.settings["batches"] == 32 and truth.settings["light_sampling"].startswith("area emitter")
    for k, r in _tests(truth, ref).items():
        assert r["pass_fraction"] >= PASS_RULE and r["beyond_4"] <= BEYOND_4, (name, k, r)
    vis = ref["visibility"][ref["valid"]]
    assert ((vis > 0.01) & (vis < 0.99)).sum() >= 10  # horizon-clipped points
    if name == "front, tilted":  # points behind the light's plane: exactly 0, as the reference
        dark = ref["valid"] & (ref["irradiance"][..., 0] == 0) & (ref["visibility"] == 0)
        assert dark.sum() > 50 and np.all(truth.mean["radiance"][dark] == 0)


def test_figure_scenes_match_exact():
    """The six polygon-light figures (``scenes/polygon``) at 32^2 and 1024 spp, their pixels pooled (about
    3300; one image of ~550 would make a single pixel 0.18%): the same rule. The hard case is a lobe of
    exponent 1000 whose tail meets the light's edge, which 1024 samples can all miss: over four seeds of
    fig03 and fig04 one pixel of fig04 reached |t| = 5.3, none at 4096 spp; at 64^2 all six pass alone."""
    from conftest import SCENES as SCENE_DIR
    from methods.scene_file import load_scene

    pooled = {k: ([], [], [], []) for k in ("radiance", "irradiance", "visibility")}
    for name in ("fig02a", "fig02b", "fig03", "fig04", "fig05a", "fig05b"):
        scene = load_scene(SCENE_DIR / "polygon" / f"{name}.toml").with_resolution(32, 32)
        truth, ref = render_truth(scene, SPP, 0), _exact(scene)
        assert np.array_equal(truth.valid, ref["valid"]) and truth.dof == 31
        for k, arrays in pooled.items():
            for into, a in zip(arrays, (truth.mean[k], truth.var[k], ref[k], truth.resolution[k])):
                into.append(a[truth.valid])
    for k, arrays in pooled.items():
        mean, var, ref, res = (np.concatenate(a) for a in arrays)
        r = pixel_test(mean, var, ref, np.ones(len(mean), bool), 31, SPP, resolution=res)
        assert len(mean) > 3000 and r["pass_fraction"] >= PASS_RULE and r["beyond_4"] <= BEYOND_4, (k, r)


def test_a_wrong_reference_fails():
    """The tests can fail: the same truth against the reference 5% too bright, or with the Phong exponent
    one too high (S of exponent e + 1), is rejected."""
    scene = SCENES["front"](24)
    truth = render_truth(scene, SPP, 0)
    ref = _exact(scene)
    brighter = pixel_test(truth.mean["radiance"], truth.var["radiance"], 1.05 * ref["radiance"], truth.valid,
                          truth.dof, SPP, resolution=truth.resolution["radiance"])
    assert brighter["pass_fraction"] < 0.9 and brighter["beyond_4"] > 0.05, brighter
    ref_e1 = _exact(_star(24, exps=(2.0, 11.0, 51.0)))  # same diffuse part, specular at e + 1
    r = pixel_test(truth.mean["radiance"], truth.var["radiance"], ref_e1["radiance"], truth.valid, truth.dof, SPP,
                   resolution=truth.resolution["radiance"])
    assert r["pass_fraction"] < PASS_RULE or r["beyond_4"] > BEYOND_4, r


def test_truth_matches_gauss_quadrature():
    """The same tests against a reference that shares nothing with ``polygon_exact``: the numpy Gauss
    quadrature over the clipped light (``tests/polygon_gauss.py``), on the tilted two-sided light."""
    scene = SCENES["both, tilted"](24)
    truth = render_truth(scene, SPP, 1)
    for k, r in _tests(truth, _gauss(scene), ("radiance", "irradiance")).items():
        assert r["pass_fraction"] >= PASS_RULE and r["beyond_4"] <= BEYOND_4, (k, r)


def test_strategies_agree_and_mis_pays_on_sharp_lobes():
    """Emitter sampling alone, BSDF sampling alone and their MIS estimate the same radiance (Welch, per
    pixel): the MIS weights sum to one. BSDF sampling alone is compared where its replicates disagree (a
    far pixel, where the light is a speck in its cosine lobe, can miss it with all 1024 samples: zero with
    zero spread). On an exponent-1000 floor the MIS estimate is far less noisy than emitter sampling alone
    (measured 5.7x in RMS standard error at 256 spp, 64^2)."""
    d = _strips(24, (1.0, 1000.0, 50.0), ks=0.5, sphere=False)  # the middle strip holds the highlight
    scene = scene_from_dict(polygon_scene_dict(d, star(z=1.5, r_out=1.2)[::-1], sides="front"))
    renders = {s: render_polygon_truth(scene, SPP, seed, strategies=s)
               for seed, s in enumerate(("mis", "emitter", "bsdf"))}
    mis = renders["mis"]
    for s in ("emitter", "bsdf"):
        other = renders[s]
        mask = mis.valid & (other.var["radiance"][..., 0] > 0 if s == "bsdf" else True)
        assert mask.sum() >= 0.98 * mis.valid.sum()
        r = welch_test(mis.mean["radiance"], mis.var["radiance"] + mis.resolution["radiance"] ** 2,
                       other.mean["radiance"], other.var["radiance"] + other.resolution["radiance"] ** 2,
                       mask, mis.dof)
        assert r["pass_fraction"] >= PASS_RULE, (s, r)
        assert other.settings["strategies"] == s
    gb = compute_gbuffer(scene)
    sharp = gb.image(gb.material, -1) == 1
    noise = {s: np.sqrt(t.var["radiance"][sharp].mean()) for s, t in renders.items()}
    assert 3 * noise["mis"] < noise["emitter"], noise


def test_the_variance_is_honest_across_seeds():
    """The spread of 8 seeds' means against the variance each claims, averaged over the lit pixels: per
    pixel the 8-seed variance has a relative sd of sqrt(2/7) = 0.53 and the claimed one sqrt(2/31) = 0.25;
    over the ~200 pixels the ratio of their means has an sd below 0.05 (neighbouring pixels correlate
    little), so [0.75, 1.33] is a wide band that a variance off by a third leaves."""
    scene = SCENES["both, tilted"](16)
    renders = [render_truth(scene, 256, seed) for seed in range(8)]
    for k in ("radiance", "irradiance"):
        means = np.array([r.mean[k][..., 0] for r in renders], dtype=np.float64)
        claimed = np.array([r.var[k][..., 0] for r in renders], dtype=np.float64).mean(axis=0)
        lit = renders[0].valid & (means.mean(axis=0) > 1e-3 * means.max())
        assert lit.sum() > 100
        ratio = means.var(axis=0, ddof=1)[lit].mean() / claimed[lit].mean()
        assert 0.75 <= ratio <= 1.33, (k, ratio)


def test_strata_layout():
    """The strata grid tiles the square (rows x cols = M, rows <= cols), and the lobe choice's lattice
    step is a unit mod M (a permutation of the strata) near M times 0.618."""
    for m in (1, 2, 3, 8, 12, 32, 128, 256):
        rows, cols = grid(m)
        assert rows * cols == m and rows <= cols
        a = lattice_step(m)
        assert sorted((a * k) % m for k in range(m)) == list(range(m))
        assert m <= 2 or abs(a - 0.618 * m) <= 2
    assert grid(32) == (4, 8) and lattice_step(8) == 5


def test_settings_cache_key_and_refusals():
    """Through ``get_truth`` (what the runner calls): the polygon's settings and replicates, a key that
    changes with the polygon, a cache hit that returns the same arrays; line-light settings refused."""
    scene = SCENES["front"](8)
    t1, key, path, cached = get_truth(scene, 64)
    assert not cached and t1.settings["batches"] == 32 and "Phong lobe" in t1.settings["light_sampling"]
    t2, key2, _, cached = get_truth(scene, 64)
    assert cached and key2 == key and np.array_equal(t1.mean["radiance"], t2.mean["radiance"])
    moved = scene.light.vertices.copy()
    moved[0, :2] *= 1.01  # in the light's plane
    assert get_truth(_star(8, vertices=moved), 64)[1] != key
    for kw, words in (({"estimator": "independent"}, "polygon"), ({"light_model": "cylinder"}, "line light"),
                      ({"tube_radius": 0.1}, "line light"), ({"batches": 3}, "multiple")):
        with pytest.raises(ParameterError, match=words):
            render_truth(scene, 64, **kw)
    with pytest.raises(ParameterError, match="strategies"):
        render_polygon_truth(scene, 64, strategies="light")


def test_reference_command_renders_a_polygon_truth(tmp_path, monkeypatch, capsys):
    """``penumbra reference`` on a polygon scene: spp a multiple of the 32 replicates, the stratified
    estimator only (exit 2 otherwise, naming the option), then a rendered truth."""
    from cli.main import main
    from test_polygon_light import _toml

    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "poly.toml"
    path.write_text(_toml(polygon_scene_dict(_strips(8, (1.0, 10.0, 50.0)), star(z=1.5)[::-1], sides="front")))
    assert main(["reference", str(path), "--spp", "48"]) == 2
    assert "--spp 48: must be a positive multiple of 32" in capsys.readouterr().err
    assert main(["reference", str(path), "--spp", "64", "--estimator", "independent"]) == 2
    assert "--estimator independent" in capsys.readouterr().err
    assert main(["reference", str(path), "--spp", "64"]) == 0
    assert "rendered in" in capsys.readouterr().out
