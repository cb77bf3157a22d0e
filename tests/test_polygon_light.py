"""Polygon lights in the scene interface (issue 26, item 1): geometry by closed forms, scene-file
validation naming the file and field, and the matrix pairing methods with the light kinds they shade."""

import copy

import numpy as np
import pytest

from methods import registry
from methods.interface import Method, ParameterError
from methods.polygon_light import PolygonLight, ear_clip, polygon_problem
from methods.run import prepare, run_method
from methods.scene import SceneError
from methods.scene_file import light_kind_of, scene_from_dict


def star(k=5, r_out=1.0, r_in=0.4, z=2.0, phase=0.3):
    """A star polygon (2k vertices, simple, non-convex) in the plane z, counter-clockwise from +z."""
    a = phase + np.arange(2 * k) * np.pi / k
    r = np.where(np.arange(2 * k) % 2 == 0, r_out, r_in)
    return np.stack([r * np.cos(a), r * np.sin(a), np.full(2 * k, z)], axis=1)


def star_area(k, r_out, r_in):
    # 2k triangles (centre, outer, inner) of sides r_out, r_in at angle pi/k
    return 2 * k * 0.5 * r_out * r_in * np.sin(np.pi / k)


def polygon_scene_dict(base, vertices, **light):
    d = copy.deepcopy(base)
    d["light"] = {"kind": "polygon", "vertices": vertices if isinstance(vertices, list) else vertices.tolist(), "radiance": [1.0, 2.0, 3.0], **light}
    return d


@pytest.mark.parametrize("k", [3, 5, 8])
def test_star_area_normal_and_triangulation(k):
    rot = np.linalg.qr(np.random.default_rng(k).normal(size=(3, 3)))[0]
    rot *= np.sign(np.linalg.det(rot))  # a rotation, so the orientation is kept
    light = PolygonLight(star(k, z=0.0) @ rot.T + [0.3, -1.0, 4.0], np.ones(3))
    assert light.area == pytest.approx(star_area(k, 1.0, 0.4), rel=1e-12)
    assert np.allclose(light.normal, rot[:, 2], atol=1e-12)  # counter-clockwise about +z, rotated
    tris = light.triangles()
    assert tris.shape == (2 * k - 2, 3, 3)
    vec = 0.5 * np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    assert np.all(vec @ light.normal > 0)  # every triangle faces the polygon's own way
    assert vec.sum(axis=0) @ light.normal == pytest.approx(light.area, rel=1e-12)  # and they tile it
    assert np.allclose(light.centroid, [0.3, -1.0, 4.0], atol=1e-12)  # a star's centroid is its centre


def test_clockwise_polygon_is_triangulated_in_its_own_orientation():
    v = star(5)[::-1]
    light = PolygonLight(v, np.ones(3))
    assert np.allclose(light.normal, [0, 0, -1])
    tris = light.triangles()
    vec = 0.5 * np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    assert np.all(vec[:, 2] < 0) and -vec[:, 2].sum() == pytest.approx(star_area(5, 1.0, 0.4))
    assert sorted(np.unique(ear_clip(v))) == list(range(10))


@pytest.mark.parametrize("sides, toward, lit", [("front", [0, 0, -1], False), ("front", [0, 0, 1], True),
                                                ("back", [0, 0, -1], True), ("both", [0, 0, -1], True)])
def test_emitting_side(sides, toward, lit):
    assert bool(PolygonLight(star(), np.ones(3), sides).emits(np.array(toward, float))) is lit


@pytest.mark.parametrize("vertices, field, words", [
    ([[0, 0, 2], [1, 0, 2]], "light.vertices", "at least 3 vertices"),
    ([[0, 0, 2], [1, 0, 2], [2, 0, 2]], "light.vertices", "zero area"),
    ([[0, 0, 2], [1, 0, 2], [1, 1, 2.01], [0, 1, 2]], "light.vertices[", "not planar"),
    ([[0, 0, 2], [3, 0, 2], [3, 2, 2], [1, -1, 2], [0, 2, 2]], "light.vertices", "self-intersecting"),
    ([[0, 0, 2], [1, 0, 2], [1, 0, 2], [0, 1, 2]], "light.vertices[2]", "zero-length edge"),
    ([[0, 0, 2], [1, 0, 2], ["x", 1, 2]], "light.vertices[2]", ""),
])
def test_bad_polygons_name_the_field(base_scene_dict, vertices, field, words):
    with pytest.raises(SceneError) as info:
        scene_from_dict(polygon_scene_dict(base_scene_dict, vertices), source="bad.toml")
    assert str(info.value).startswith(f"bad.toml: {field}") and words in str(info.value)


@pytest.mark.parametrize("light, field", [({"sides": "left"}, "light.sides"), ({"radiance": [0, 0, 0]}, "light.radiance"),
                                          ({"radiance": [1, -1, 1]}, "light.radiance[1]"), ({"end0": [0, 0, 1]}, "light.end0"),
                                          ({"kind": "sphere"}, "light.kind")])
def test_bad_polygon_light_fields(base_scene_dict, light, field):
    with pytest.raises(SceneError) as info:
        scene_from_dict(polygon_scene_dict(base_scene_dict, star(), **light), source="bad.toml")
    assert str(info.value).startswith(f"bad.toml: {field}")


def test_planarity_tolerance_is_relative():
    v = star()
    v[3, 2] += 1e-7 * 2.0  # a tenth of the tolerance (1e-6 x diameter 2)
    assert polygon_problem(v) is None
    v[3, 2] += 2e-5
    assert "not planar" in polygon_problem(v)[1]


def test_polygon_scene_hash_and_transform(base_scene_dict):
    a = scene_from_dict(polygon_scene_dict(base_scene_dict, star()))
    assert a.light_kind == "polygon"
    b = scene_from_dict(polygon_scene_dict(base_scene_dict, star(), sides="both"))
    assert a.content_hash() != b.content_hash()
    moved = a.transformed(2.0, (1.0, 0.0, 0.0))
    assert moved.light.area == pytest.approx(4 * a.light.area) and moved.light.sides == a.light.sides
    assert a.scale >= np.linalg.norm(star().max(axis=0) - star().min(axis=0))


def test_line_scene_hash_form_is_unchanged(base_scene_dict):
    line = scene_from_dict(base_scene_dict).light
    assert line.kind == "line" and line.meta() == [line.end0.tolist(), line.end1.tolist(), line.intensity.tolist()]


def test_line_methods_refuse_polygon_scenes(base_scene_dict):
    prepared = prepare(scene_from_dict(polygon_scene_dict(base_scene_dict, star())))
    with pytest.raises(ParameterError, match="shades line lights; scene .* has a polygon light"):
        run_method("exact", prepared)


def test_matrix_leaves_out_pairs_that_do_not_fit(tmp_path, monkeypatch, base_scene_dict):
    from bench.matrix import load_matrix

    class Toy(Method):
        name, title, citation = "toy_polygon", "toy", "none"
        light_kinds = ("polygon",)

        def render(self, ctx, **render_params):
            raise NotImplementedError

    registry.available()
    monkeypatch.setitem(registry._REGISTRY, "toy_polygon", Toy)
    poly = tmp_path / "poly.toml"
    d = polygon_scene_dict(base_scene_dict, star())
    poly.write_text(_toml(d))
    assert light_kind_of(poly) == "polygon"
    matrix = tmp_path / "m.toml"
    matrix.write_text(f'[[group]]\nscenes = ["{poly}", "fig15"]\n[group.methods.exact]\n'
                      f'[group.methods.toy_polygon]\n')
    m = load_matrix(matrix)
    assert sorted((c.method, c.scene_path.endswith("poly.toml")) for c in m.cells) == \
        [("exact", False), ("toy_polygon", True)]
    assert sorted((name, kind) for name, _, kind in m.left_out) == [("exact", "polygon"), ("toy_polygon", "line")]


def _toml(d: dict) -> str:
    """Enough TOML for a scene dict (tables of scalars and lists, an array of object tables)."""
    import json

    out = []
    for key in ("name", "description"):
        if key in d:
            out.append(f"{key} = {json.dumps(d[key])}")
    for table in ("camera", "light"):
        out.append(f"[{table}]")
        out += [f"{k} = {json.dumps(v)}" for k, v in d[table].items()]
    for name, mat in d["materials"].items():
        out.append(f"[materials.{name}]")
        out += [f"{k} = {json.dumps(v)}" for k, v in mat.items()]
    for obj in d["objects"]:
        out.append("[[objects]]")
        out += [f"{k} = {json.dumps(v)}" for k, v in obj.items()]
    return "\n".join(out) + "\n"


POLYGON_SCENES = ["fig02a", "fig02b", "fig03", "fig04", "fig05a", "fig05b"]


@pytest.mark.parametrize("name", POLYGON_SCENES)
def test_section_2_2_scenes_load_with_a_downward_light(name):
    from conftest import SCENES
    from methods.scene_file import load_scene

    scene = load_scene(SCENES / "polygon" / f"{name}.toml")
    assert scene.name == name and scene.light_kind == "polygon" and scene.light.sides == "front"
    assert np.allclose(scene.light.normal, [0.0, 0.0, -1.0])  # a ceiling light, emitting down onto the scene
    assert light_kind_of(SCENES / "polygon" / f"{name}.toml") == "polygon"

