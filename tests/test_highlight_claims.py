"""Claims 15-16 (§2.2): the light's mirror image by closed form, and the highlight judges on images whose
answer is known by construction."""

import numpy as np
import pandas as pd
import pytest

from bench.claim_inputs import _mirror_hits, convex_corners, turned
from methods.polygon_light import PolygonLight
from reports.claims import evaluate
from reports.claims.highlights import claim_highlights_move, claim_light_shape, highlight_stats
from reports.claims.verdicts import CONFIRMED, NOT_MEASURED, REFUTED


def test_mirror_image_of_a_square_light_over_a_floor():
    a, h = 0.5, 2.0
    square = np.array([[-a, -a, h], [-a, a, h], [a, a, h], [a, -a, h]])  # clockwise from above: faces down
    light = PolygonLight(square, np.ones(3))
    rng = np.random.default_rng(3)
    eye = np.array([0.3, -3.0, 1.5])
    x = np.column_stack([rng.uniform(-2, 2, 4000), rng.uniform(-2, 2, 4000), np.zeros(4000)])
    v = eye - x
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    r = v * [-1, -1, 1]  # the floor's mirror: reflect about z
    # closed form: the ray from the eye's mirror image (below the floor) through x, continued to z = h
    image = eye * [1, 1, -1]
    q = image + (x - image) * ((h - image[2]) / (x[:, 2] - image[2]))[:, None]
    expected = (np.abs(q[:, 0]) < a) & (np.abs(q[:, 1]) < a)
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(_mirror_hits(light, x, r), expected)
    up = PolygonLight(square[::-1], np.ones(3))  # faces up: the floor sees its back, which does not emit
    assert not _mirror_hits(up, x, r).any()


def _geometry(mirror_masks, exponents, turned_masks=None):
    ids = np.full(mirror_masks[0].shape, -1, np.int32)
    mirror = np.zeros_like(ids, bool)
    turned = np.zeros_like(ids, bool)
    for k, m in enumerate(mirror_masks):
        ids[:, 20 * k:20 * (k + 1)] = k
        mirror |= m
        turned |= m if turned_masks is None else turned_masks[k]
    rows, cols = np.indices(ids.shape)
    position = np.stack([cols, rows, np.zeros_like(rows)], axis=-1).astype(float)
    return {"object_id": ids, "mirror": mirror, "mirror_turned": turned, "position": position,
            "object_names": np.array([f"panel {e}" for e in exponents]), "object_exponents": np.array(exponents, float)}


def _star_mask(shape, col, row, r_out=7, r_in=3, turn=0.0):
    rows, cols = np.indices(shape)
    ang = np.arctan2(rows - row, cols - col) - turn
    rad = np.hypot(rows - row, cols - col)
    # a 5-pointed star's radius, interpolated linearly in angle between the points and the notches
    phase = (ang / (2 * np.pi / 5)) % 1.0
    edge = r_in + (r_out - r_in) * np.abs(1 - 2 * phase)
    return rad <= edge


def _image(geometry, blur_radii):
    """Radiance = a diffuse floor + per panel a specular peak: the mirror image widened by ``blur`` pixels."""
    lum = np.full(geometry["object_id"].shape, 0.1)
    rows, cols = np.indices(lum.shape)
    for k, blur in enumerate(blur_radii):
        panel = geometry["object_id"] == k
        inside = geometry["mirror"] & panel  # the distance to it, brute force (the images are tiny)
        outside = np.hypot(rows[..., None] - rows[inside], cols[..., None] - cols[inside]).min(axis=-1)
        lum[panel] += (np.exp(-(outside / max(blur, 0.3)) ** 2))[panel]
    return np.repeat(lum[..., None], 3, axis=-1)


@pytest.fixture
def stars():
    shape = (20, 60)
    panel = [np.indices(shape)[1] // 20 == k for k in range(3)]
    masks = [_star_mask(shape, 10 + 20 * k, 10) & panel[k] for k in range(3)]
    turned = [_star_mask(shape, 10 + 20 * k, 10, turn=np.pi / 5) & panel[k] for k in range(3)]  # half of 72°
    return _geometry(masks, [10, 100, 1000], turned)


def _df(highlights_by_scene, method="polygon_exact"):
    return pd.DataFrame([{"method": method, "scene": scene, "image_size": [60, 20], "size": "60x20", "params": {},
                          "highlights": h} for scene, h in highlights_by_scene.items()])


def test_sharper_highlights_take_the_light_shape(stars):
    h = highlight_stats(_image(stars, [8.0, 3.0, 0.3]), stars)
    ious = [h[f"panel {e}"]["iou"] for e in (10, 100, 1000)]
    assert ious[0] < ious[1] < ious[2] and ious[2] > 0.9
    assert h["panel 1000"]["disc_iou"] < ious[2]  # a star is not a disc ...
    assert h["panel 1000"]["turned_iou"] < ious[2] - 0.2  # ... nor the same star turned by 36°
    assert abs(h["panel 10"]["turned_iou"] - ious[0]) < 0.05  # a blob matches either as well
    j = claim_light_shape(_df({"fig03": h}))
    assert j.verdict == CONFIRMED, j.why


def test_blobs_that_do_not_sharpen_refute_the_shape_claim(stars):
    h = highlight_stats(_image(stars, [3.0, 3.0, 3.0]), stars)
    j = claim_light_shape(_df({"fig03": h}))
    assert j.verdict == REFUTED, j.why


def test_highlight_motion_against_the_mirror_geometry():
    shape = (20, 60)
    rows, cols = np.indices(shape)

    def view(centre):
        m = (rows - 10) ** 2 + (cols - centre) ** 2 <= 16
        g = _geometry([m], [50])
        g["object_id"][:] = 0  # one floor across the image
        return g

    a, b = view(15), view(45)
    moved = _df({"fig02a": highlight_stats(_image(a, [1.0]), a), "fig02b": highlight_stats(_image(b, [1.0]), b)})
    assert claim_highlights_move(moved).verdict == CONFIRMED
    still = _df({"fig02a": highlight_stats(_image(a, [1.0]), a), "fig02b": highlight_stats(_image(a, [1.0]), b)})
    assert claim_highlights_move(still).verdict == REFUTED  # the image's highlight stayed where view a had it


def test_without_polygon_cells_the_claims_are_not_measured():
    empty = pd.DataFrame(columns=["method", "scene", "size", "params"])
    assert claim_light_shape(empty).verdict == NOT_MEASURED
    assert claim_highlights_move(empty).verdict == NOT_MEASURED
    ids = [e["id"] for e in evaluate(pd.DataFrame([{"method": "exact", "scene": "fig15", "image_size": [8, 8],
                                                    "params": {}}]))]
    assert {15, 16} <= set(ids)


def test_the_store_pass_and_claim_15_on_the_smoke_store(smoke_store, tmp_path):
    """End to end on a real store: the geometry is written once per polygon scene's reference, the cells get
    their per-panel numbers, and claim 15 is measured on fig04 (the smoke matrix's polygon scene)."""
    import shutil

    from bench.claim_inputs import highlight_geometries
    from reports.claims import store_inputs
    from results.store import read_store

    store = tmp_path / "store"
    shutil.copytree(smoke_store, store)
    assert highlight_geometries(store) == 1 and highlight_geometries(store) == 0  # kept once written
    path = next((store / "arrays").glob("*.highlight.npz"))
    with np.load(path) as z:
        old = {k: z[k] for k in z.files if k != "mirror_turned"}
    np.savez(path, **old)  # a file of the version before the turned light: written again
    assert highlight_geometries(store) == 1
    cells, _ = store_inputs(store, read_store(store).table())
    exact = cells[(cells["method"] == "polygon_exact")]
    panels = exact["highlights"].iloc[0]
    assert sorted(v["exponent"] for v in panels.values() if "iou" in v) == [10.0, 100.0, 1000.0]
    entry = next(e for e in evaluate(cells) if e["id"] == 15)
    assert entry["verdict"] != NOT_MEASURED and "fig04" in entry["why"]


@pytest.mark.parametrize("k, inner, corners", [(5, None, 5), (5, 0.4, 5), (4, None, 4), (8, 0.5, 8)])
def test_convex_corners_and_turning(k, inner, corners):
    a = 0.2 + np.arange(2 * k if inner else k) * np.pi / (k if inner else k / 2)
    r = np.where(np.arange(len(a)) % 2 == 0, 1.0, inner) if inner else np.ones(len(a))
    light = PolygonLight(np.stack([r * np.cos(a), r * np.sin(a), np.full(len(a), 2.0)], axis=1), np.ones(3))
    assert convex_corners(light) == corners
    once = turned(light, np.pi / corners)
    assert once.area == pytest.approx(light.area) and np.allclose(once.centroid, light.centroid)
    assert np.allclose(once.normal, light.normal)
    # turned by half the corner angle, no corner lands on a corner; by the whole angle, every one does
    dist = lambda p, q: np.linalg.norm(p[:, None] - q[None], axis=-1).min(axis=1)  # noqa: E731
    assert dist(once.vertices, light.vertices).min() > 0.1
    assert dist(turned(light, 2 * np.pi / corners).vertices, light.vertices).max() < 1e-12
