"""Multi-layer view interpolation (``multilayer_view_interpolation``):
against single-layer view interpolation where only first layers exist, the
hidden blocker of Fig. 21 that single-layer view interpolation misses,
block-size invariance of its kernels, its work counts and its parameters."""

import numpy as np
import pytest

from methods.interface import ParameterError
from methods.kernels import multilayer_view_interpolation as mlk
from methods.kernels import view_interpolation as vik
from methods.run import build_method, prepare, run_method
from methods.scene import Scene
from methods.scene_file import load_scene
from conftest import SCENES

MLVI = "multilayer_view_interpolation"


@pytest.fixture(scope="module")
def fig21():
    """Fig. 21 at 48^2 and the pixels only its hidden blocker shadows (exact
    visibility with and without it; the claims' hole mask, computed here)."""
    scene = load_scene(SCENES / "fig21.toml").with_resolution(48, 48)
    prepared = prepare(scene)
    exact = run_method("exact", prepared).images
    hidden = [o for o in scene.objects if o.name == "hidden blocker"][0]
    keep = np.ones(scene.triangle_count, dtype=bool)
    keep[hidden.first_triangle:hidden.first_triangle + hidden.triangle_count] = False
    without = Scene(scene.name, scene.source, scene.camera, scene.light, scene.materials, scene.triangles[keep],
                    scene.material_index[keep], scene.objects)
    no_hidden = run_method("exact", prepare(without)).images
    holes = exact["valid"] & no_hidden["valid"] & (no_hidden["visibility"] - exact["visibility"] > 0.05)
    assert holes.sum() > 20
    return prepared, exact, holes


def _maps(prepared, name, params):
    method, _, _, reason = build_method(name, prepared, params)
    assert reason is None
    return method


@pytest.mark.parametrize("params", [{}, {"quadrature": "trapezoid"}, {"holes": "nearest"}, {"self_test": "id"},
                                    {"holes": "nearest", "self_test": "id"}])
def test_one_layer_is_view_interpolation_bit_for_bit(fig21, params):
    # fig21 has up to 4 layers a cell; with max_layers = 1 only the first hits are cast, and the morph is
    # view interpolation's (same frame, same warp, ties to end 0): maps, ids, hole counts and images equal
    prepared, _, _ = fig21
    p = {"resolution": 96, "views": 5, **params}
    vi = _maps(prepared, "view_interpolation", p)
    ml = _maps(prepared, MLVI, {**p, "max_layers": 1})
    assert ml.info["layers"] == [1, 1]
    assert sum(vi.info["hole_texels"]) > 0  # the hidden blocker's holes, so the hole counts are compared
    assert ml.info["hole_texels"] == vi.info["hole_texels"]
    assert len(ml.maps) == len(vi.maps)
    for a, b in zip(ml.maps, vi.maps):
        assert a.dtype == b.dtype == np.float32 and np.array_equal(a, b)
    if params.get("self_test") == "id":
        for a, b in zip(ml.ids, vi.ids):
            assert np.array_equal(a, b)
    r_vi = run_method("view_interpolation", prepared, p).images["visibility"]
    r_ml = run_method(MLVI, prepared, {**p, "max_layers": 1}).images["visibility"]
    assert np.array_equal(r_vi, r_ml)


@pytest.mark.parametrize("holes", ["none", "nearest"])
def test_empty_deeper_layers_change_nothing(fig21, holes):
    # a scene of one layer: the end maps' first hits plus deeper layers with no hit anywhere (what a cell
    # whose ray hits one surface has); an empty layer lands no surface and covers no cell, so the morphed
    # maps and the hole counts are view interpolation's
    prepared, _, _ = fig21
    vi = _maps(prepared, "view_interpolation", {"resolution": 64, "views": 4})
    frame = vi.frame
    dx = (frame.x_range[1] - frame.x_range[0]) / frame.resolution
    empty = np.full((2, 64, 64), np.inf, dtype=np.float32)
    l0, l1 = np.concatenate([vi.map0[None], empty]), np.concatenate([vi.map1[None], empty[:1]])
    maps, _, hole_texels = mlk.morph(l0, l1, None, None, vi.positions, frame.length, dx, 0.05, holes)
    ref, _, ref_holes = vik.morph(vi.map0, vi.map1, None, None, vi.positions, frame.length, dx, 0.05, holes)
    assert sum(ref_holes) > 0
    assert hole_texels == ref_holes
    for a, b in zip(maps, ref):
        assert np.array_equal(a, b)


def test_dense_layers_hold_every_record():
    # cells 0..3 with 2, 0, 3, 1 records, at most 2 layers kept
    offsets = np.array([0, 2, 2, 5, 6])
    depth = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    tri = np.array([10, 11, 12, 13, 14, 15])
    layers, ids = mlk.dense_layers(offsets, depth, tri, 2, 2)
    assert layers.shape == (2, 2, 2)
    assert np.array_equal(layers[0].ravel(), [1.0, np.inf, 3.0, 6.0])
    assert np.array_equal(layers[1].ravel(), [2.0, np.inf, 4.0, np.inf])
    assert np.array_equal(ids[0].ravel(), [10, -1, 12, 15]) and np.array_equal(ids[1].ravel(), [11, -1, 13, -1])


def test_fills_the_hole_and_converges_with_views(fig21):
    # the hidden blocker is in no end map's first layer: single-layer VI misses its shadow at every view
    # count, the multi-layer maps carry it, and their error on those pixels falls towards point shadow maps'
    # at the same positions (the maps a warp approximates, exact as positions grow) as views grow
    prepared, exact, holes = fig21

    def err(name, params):
        v = run_method(name, prepared, {"resolution": 256, **params}).images["visibility"]
        return float(np.sqrt(np.mean((v[holes] - exact["visibility"][holes]) ** 2)))

    views = (2, 8, 32)
    ml = [err(MLVI, {"views": k}) for k in views]
    vi = [err("view_interpolation", {"views": k}) for k in views]
    points = [err("point_shadow_maps", {"points": k + 2}) for k in views]
    assert all(b < a for a, b in zip(ml, ml[1:])), ml
    assert all(m < 0.5 * v for m, v in zip(ml[1:], vi[1:])), (ml, vi)
    assert min(vi) > 0.1, vi  # VI's error there is the hole, not its quadrature
    # the warp's own error beyond the point maps' at 34 positions: measured 0.004 at map 256 (0.024 at
    # map 128, 0.002 at 512: it falls with the map's cells, not with views); bound: a twentieth of VI's
    # hole error
    assert ml[-1] - points[-1] < 0.05 * vi[-1], (ml, points, vi)


def test_block_size_does_not_change_the_maps(fig21, monkeypatch):
    prepared, _, _ = fig21
    p = {"resolution": 64, "views": 6, "self_test": "id", "holes": "nearest"}
    one = _maps(prepared, MLVI, p)
    # a few hundred lanes a block: one view a block (the 2 x layers maps of one view exceed it)
    monkeypatch.setattr(vik, "LANES", 500)
    assert vik.views_per_block(8, 2 * max(one.info["layers"]), 64) == 1
    many = _maps(prepared, MLVI, p)
    assert one.info["hole_texels"] == many.info["hole_texels"]
    for a, b in zip(one.maps, many.maps):
        assert np.array_equal(a, b)
    for a, b in zip(one.ids, many.ids):
        assert np.array_equal(a, b)


def test_work_counts(fig21):
    prepared, _, _ = fig21
    res, views = 40, 3
    r = run_method(MLVI, prepared, {"resolution": res, "views": views})
    layers = r.info["layers"]
    assert max(layers) > 1
    # two multi-level maps (R x R cells each), K + 2 morphed maps written; every layer of both ends read once
    # per morphed map
    assert r.work.texels == (2 + views + 2) * res ** 2
    st = next(s for s in r.stages if s.name == "interpolated maps")
    assert st.work.texels == (views + 2) * res ** 2
    assert st.work.texel_reads == (views + 2) * sum(layers) * res ** 2
    for name in ("multi-level map 0", "multi-level map 1"):
        stage = next(s for s in r.stages if s.name == name)
        assert stage.work.texels == res ** 2 and stage.work.rays >= res ** 2


@pytest.mark.parametrize("params, field", [({"max_layers": 0}, "max_layers"), ({"max_layers": 257}, "max_layers"),
                                           ({"max_layers": "many"}, "max_layers"), ({"views": -1}, "views"),
                                           ({"resolution": 4}, "resolution"), ({"holes": "all"}, "holes"),
                                           ({"layers": 3}, "layers")])
def test_bad_parameters_are_named(fig21, params, field):
    prepared, _, _ = fig21
    with pytest.raises(ParameterError, match=field):
        run_method(MLVI, prepared, params)


def test_registered_and_in_every_matrix_beside_view_interpolation():
    from bench.matrix import load_matrix
    from methods.registry import available

    assert {c.method for c in load_matrix("smoke").cells} >= set(available("line"))  # every line-light method
    for matrix in ("paper", "claims"):
        cells = load_matrix(matrix).cells
        ml = {(c.scene_path, c.image_size, c.params["views"]) for c in cells if c.method == MLVI}
        vi = {(c.scene_path, c.image_size, c.params["views"]) for c in cells if c.method == "view_interpolation"}
        assert ml and ml <= vi, matrix  # on fig21 at VI's image size and views
        assert {p for p, _, _ in ml} == {"scenes/fig21.toml"}
