"""The Tanaka-Takahashi cylindrical buffer only prunes work: it equals exact
clipping, at every sector and band count, and none of its five
bounding-volume tests ever rejects a triangle that occludes."""

from types import SimpleNamespace

import numpy as np
import pytest

from methods.algorithms.tanaka_takahashi_buffer import TanakaTakahashiBuffer, build_buffer
from methods.clipping import _own, occluded_intervals
from methods.in_plane import light_line_in_plane
from methods.interface import ParameterError
from methods.kernels import download, upload
from methods.kernels import tanaka_takahashi as kernel
from methods.registry import get_method
from methods.run import prepare, run_method
from methods.scene import Light
from methods.scene_file import load_scene, scene_from_dict
from conftest import SCENES, add_decoy

# The same pair test on the same parent triangles: the buffer can change a result only by dropping an
# occluding pair, and the union of a point's intervals is exact (every end is one of its inputs, in any
# order). So 1e-9, the bound, is far above what agreement leaves (0 on every scene run so far)
# and far below the smallest occluder a drop would lose that the clipping itself resolves (BETA_MIN 1e-7).
TOLERANCE = 1e-9
SETTINGS = [{}, {"sectors": 1, "bands": 1}, {"sectors": 2, "bands": 5}, {"sectors": 7, "bands": 3},
            {"sectors": 360, "bands": 64}]
SCENE_NAMES = ["fig15", "fig18b", "fig19c", "fig20", "fig21", "stress/near_line", "stress/knife_parallel",
               "stress/slivers_and_cracks", "stress/flush_tube_blocker", "stress/long_light_posts",
               "stress/crossed_nested", "stress/light_in_plane", "series/clutter_50"]


@pytest.fixture(scope="module", params=SCENE_NAMES)
def prepared_scene(request):
    return prepare(load_scene(SCENES / f"{request.param}.toml").with_resolution(48, 48))


def test_equals_exact_clipping_at_every_section_count(prepared_scene):
    exact = run_method("exact", prepared_scene).images
    for params in SETTINGS:
        tt = run_method("tanaka_takahashi_buffer", prepared_scene, params).images
        assert np.abs(tt["visibility"] - exact["visibility"]).max() <= TOLERANCE, params
        assert np.allclose(tt["radiance"], exact["radiance"], rtol=1e-9, atol=0), params


def soup(rng, n=80):
    light = Light(np.array([-1.0, 0.3, 2.0]), np.array([1.2, -0.2, 2.1]), np.ones(3))
    tris = rng.uniform(-1, 1, (n, 1, 3)) * [2.5, 2.5, 1.5] + [0, 0, 1] + rng.normal(0, 0.3, (n, 3, 3))
    tris[:4] = light.end0 + rng.normal(0, 0.4, (4, 3, 3))  # some around the light's line and its ends
    tris[4] = [light.end0 + [0.5, -1, -1], light.end0 + [0.5, 1, -1], light.end0 + [0.5, 0.1, 1]]  # pierced
    x = rng.uniform(-3, 3, (600, 3)) * [1, 1, 0.3]
    t = rng.uniform(-0.5, 1.5, 40)[:, None]  # points near the light's line, on it and on its extensions
    near = light.end0 + t * (light.end1 - light.end0) + rng.normal(0, 1, (40, 3)) * 10.0 ** rng.uniform(-12, -1, (40, 1))
    return light, tris, np.concatenate([x, near])


def buffer_for(light, tris, sectors, bands):
    m = TanakaTakahashiBuffer(sectors=sectors, bands=bands)
    scene = SimpleNamespace(light=light, triangles=tris)
    m.offsets, m.ids, m.bounds = build_buffer(light, tris, sectors, bands, 5.0)
    m.can_hide = ~light_line_in_plane(light, tris)
    return m, scene


def survivors(m, scene, x, enabled=(True,) * 5):
    """The (point, triangle) pairs the buffer sends to the pair test: its
    section lists and the enabled tests (the kernel itself, pair test off)."""
    lf, ax, pieces = m.device_buffer(scene)
    hits, counts = kernel.clip_block(lf, ax, pieces, upload(x, "v3"), upload(_own(np.full(len(x), -1)), "u32"), 0,
                                     len(x), test_pairs=False, enabled=enabled)
    p = download(hits.point)[:hits.found].astype(np.int64)
    t = download(hits.tri)[:hits.found].astype(np.int64)
    keep = np.zeros((len(x), len(scene.triangles)), bool)
    keep[p, t] = True
    return keep, counts


@pytest.mark.parametrize("sectors, bands", [(1, 1), (2, 4), (8, 8), (36, 16), (360, 90)])
def test_no_bounding_volume_test_rejects_an_occluder(rng, sectors, bands):
    """Brute force on a random soup: every (point, triangle) pair that the
    exact pair test finds occluding survives the section lists and each of
    the five tests alone and all five together; and each test does reject
    something (so that this can fail)."""
    light, tris, x = soup(rng)
    pp = np.repeat(np.arange(len(x)), len(tris))
    pt = np.tile(np.arange(len(tris)), len(x))
    lo, hi = occluded_intervals(light, x[pp], tris[pt])
    occluding = np.zeros((len(x), len(tris)), bool)
    occluding[pp, pt] = (hi > lo) & (hi > 0) & (lo < 1)
    assert occluding.sum() > 500 and occluding[-40:].sum() > 20  # near-line points occluded too
    m, scene = buffer_for(light, tris, sectors, bands)
    none, _ = survivors(m, scene, x, (False,) * 5)
    assert none[occluding].all(), "the section lists dropped an occluder"
    for i, name in enumerate(kernel.TESTS):
        alone = tuple(j == i for j in range(5))
        keep, counts = survivors(m, scene, x, alone)
        assert keep[occluding].all(), name
        assert counts[name] > 0 and keep.sum() < none.sum(), name  # it rejects something
    keep, counts = survivors(m, scene, x)
    assert keep[occluding].all()
    assert counts["pairs"] == keep.sum() < 0.8 * none.sum()  # together they prune the lists (to 0.62 at 360 x 90)


def test_result_does_not_depend_on_sections_and_lists_shrink(base_scene_dict, rng):
    d = base_scene_dict
    for _ in range(60):
        c = rng.uniform(-1.5, 1.5, 3) * [1, 1, 0.5] + [0, 0, 1.0]
        d["objects"].append({"type": "triangle", "points": (c + rng.normal(0, 0.25, (3, 3))).tolist(),
                             "material": "floor"})
    prepared = prepare(scene_from_dict(add_decoy(d)))
    exact = run_method("exact", prepared).images["visibility"]
    assert ((exact > 0) & (exact < 1)).sum() > 100
    listed = {}
    for sectors, bands in [(1, 1), (1, 16), (36, 1), (36, 16), (144, 32)]:
        r = run_method("tanaka_takahashi_buffer", prepared, {"sectors": sectors, "bands": bands})
        assert np.abs(r.images["visibility"] - exact).max() <= TOLERANCE
        listed[sectors, bands] = r.stages[1].detail["candidates_per_point"]
        assert r.stages[1].detail["pairs"] == r.work.pair_tests
    # more sectors, or more bands, list fewer pieces per point
    assert listed[1, 1] > listed[1, 16] and listed[1, 1] > listed[36, 1] > listed[36, 16] > listed[144, 32]


def test_scan_conversion_cuts_triangles_into_pieces_that_tile_them(rng):
    """The pieces of a triangle lie in their sector's wedge and their areas
    add up to the triangle's (an independent check of the clipping:
    shoelace areas of the pieces in the triangle's own plane)."""
    light, tris, _ = soup(rng, 60)
    sectors = 24
    _, _, b = build_buffer(light, tris, sectors, 4, 5.0)
    poly, n, sector, parent = b["polygons"], b["vertices"], b["sector"], b["parent"]
    assert set(np.unique(n)) >= {3, 4, 5}  # triangles, trapezia and the pentagons of a vertex inside a wedge
    angle = np.mod(np.arctan2(poly[..., 2], poly[..., 1]), 2 * np.pi)
    width = 2 * np.pi / sectors
    rel = np.mod(angle - sector[:, None] * width + 1e-6, 2 * np.pi)
    rho = np.hypot(poly[..., 1], poly[..., 2])
    assert np.all((rel <= width + 2e-6) | (rho < 1e-9))  # in its wedge (the axis belongs to every wedge)

    def area(p):  # [.., M, 3] planar polygon in order, padded by its first vertex
        c = np.cross(p - p[..., :1, :], np.roll(p, -1, -2) - p[..., :1, :])
        return 0.5 * np.linalg.norm(c.sum(-2), axis=-1)

    from methods.algorithms.tanaka_takahashi_buffer import cylindrical
    t, p1, p2 = cylindrical(light, tris)
    whole = area(np.stack([t, p1, p2], -1))
    pieces = np.bincount(parent, weights=area(poly), minlength=len(tris))
    assert np.allclose(pieces, whole, rtol=1e-6, atol=1e-12)


def test_stages_counts_and_no_blocker(base_scene_dict):
    r = run_method("tanaka_takahashi_buffer", prepare(scene_from_dict(add_decoy(base_scene_dict))),
                   {"sectors": 12, "bands": 5})
    assert np.all(r.images["visibility"][r.images["valid"]] == 1.0)
    assert [s.name for s in r.stages] == ["cylindrical buffer", "rendering", "shading"]
    assert r.stages[0].bytes > 0 and r.stages[0].work.texels == 60 and r.stages[0].detail["sections"] == 60


@pytest.mark.parametrize("given, words", [
    ({"sectors": 0}, "parameter 'sectors': must be >= 1"),
    ({"bands": 0}, "parameter 'bands': must be >= 1"),
    ({"bands": 5000}, "parameter 'bands': must be <= 4096"),
    ({"sectors": "many"}, "parameter 'sectors': cannot read 'many' as int"),
    ({"bands": 2.5}, "parameter 'bands': expected int"),
    ({"sectors": 65536, "bands": 4096}, "parameters 'sectors' x 'bands': 65536 x 4096"),
    ({"slices": 3}, "unknown parameter(s) ['slices']"),
])
def test_bad_parameters_are_named(given, words):
    with pytest.raises(ParameterError) as e:
        get_method("tanaka_takahashi_buffer").resolve_params(given)
    assert "tanaka_takahashi_buffer" in str(e.value) and words in str(e.value)


def test_memory_estimate_bounds_the_build_and_grows_with_bands():
    """The estimate (checked before any work, methods.limits) lies above the
    build's measured peak (tracemalloc sees numpy's allocations) and grows
    with the bands as the section entries do."""
    import tracemalloc

    scene = load_scene(SCENES / "series" / "complexity_968.toml")
    cls = get_method("tanaka_takahashi_buffer")
    for bands in (4, 64):
        params = {"sectors": 36, "bands": bands}
        tracemalloc.start()
        build_buffer(scene.light, scene.triangles, 36, bands, scene.scale)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak <= cls.estimated_bytes(scene, params), bands
    small = cls.estimated_bytes(scene, {"sectors": 36, "bands": 4})
    large = cls.estimated_bytes(scene, {"sectors": 36, "bands": 64})
    assert large / small == pytest.approx((1024 + 48 * 64) / (1024 + 48 * 4))
