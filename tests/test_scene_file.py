"""Scene files: the report's scenes load; every class of bad input gets an
error that names the file and the field."""

import copy

import numpy as np
import pytest

from methods.scene import SceneError
from methods.scene_file import load_scene, scene_from_dict
from methods.geometry import icosphere, icosphere_chord_error
from conftest import SCENES

REPORT_SCENES = ["fig15", "fig18a", "fig18b", "fig19a", "fig19b", "fig19c", "fig19d", "fig20", "fig21"]


@pytest.mark.parametrize("name", REPORT_SCENES)
def test_report_scenes_load(name):
    scene = load_scene(SCENES / f"{name}.toml")
    assert scene.name == name
    assert scene.triangles.shape[1:] == (3, 3) and np.isfinite(scene.triangles).all()
    assert len(scene.content_hash()) == 64


def test_hash_ignores_name_but_not_geometry(base_scene_dict):
    a = scene_from_dict(base_scene_dict, default_name="a")
    d = copy.deepcopy(base_scene_dict)
    d["description"] = "other words"
    assert scene_from_dict(d, default_name="b").content_hash() == a.content_hash()
    d["objects"][0]["points"][0][2] = 1e-9
    d["objects"][0]["points"][1][2] = 1e-9
    d["objects"][0]["points"][2][2] = 1e-9
    d["objects"][0]["points"][3][2] = 1e-9
    assert scene_from_dict(d).content_hash() != a.content_hash()


def test_sphere_tessellation_is_stated_and_shared():
    scene = load_scene(SCENES / "fig20.toml")
    sphere = [o for o in scene.objects if o.type == "sphere"][0]
    assert sphere.curved and sphere.triangle_count == 20 * 4 ** 3
    assert "1280 flat triangles" in sphere.tessellation
    # the icosphere's vertices lie on the unit sphere; facets within the stated chord error
    v, f = icosphere(3)
    assert np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-15)
    assert 0.0 < icosphere_chord_error(3) < 0.01
    assert icosphere_chord_error(4) < icosphere_chord_error(3) / 3.5  # error falls ~4x per level


def _bad(d, path, value, delete=False):
    d = copy.deepcopy(d)
    node = d
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


BAD_INPUTS = [
    ("unknown top key", ["lights"], {"x": 1}, "lights", "unknown key"),
    ("unknown camera key", ["camera", "zoom"], 2.0, "camera.zoom", "unknown key"),
    ("missing light", ["light"], None, "light", "missing"),
    ("wrong vector length", ["camera", "eye"], [0.0, 1.0], "camera.eye", "expected 3 numbers"),
    ("NaN", ["light", "end0"], [float("nan"), 0.0, 2.0], "light.end0[0]", "not a finite number"),
    ("infinity", ["camera", "fov"], float("inf"), "camera.fov", "not a finite number"),
    ("string for number", ["camera", "fov"], "wide", "camera.fov", "expected a number"),
    ("zero-length light", ["light", "end1"], [-1.0, 0.0, 2.0], "light.end1", "zero-length light"),
    ("negative intensity", ["light", "intensity"], [1.0, -1.0, 1.0], "light.intensity[1]", ">= 0.0"),
    ("camera looking along up", ["camera", "up"], [0.0, 4.0, -3.0], "camera.up", "parallel"),
    ("camera at target", ["camera", "target"], [0.0, -4.0, 3.0], "camera.target", "coincides"),
    ("fov out of range", ["camera", "fov"], 180.0, "camera.fov", "<= 179"),
    ("resolution not ints", ["camera", "resolution"], [64.5, 64], "camera.resolution[0]", "integer"),
    ("kd above 1", ["materials", "floor", "kd"], [1.2, 0.5, 0.5], "materials.floor.kd[0]", "<= 1.0"),
    ("energy creating material", ["materials", "floor", "ks"], [0.5, 0.5, 0.5], "materials.floor", "kd + ks"),
    ("unknown material key", ["materials", "floor", "roughness"], 0.3, "materials.floor.roughness", "unknown key"),
    ("unknown material", ["objects", 0, "material"], "steel", "objects[0].material", "unknown material"),
    ("unknown object type", ["objects", 0, "type"], "cone", "objects[0].type", "unknown object type"),
    ("quad with 3 points", ["objects", 0, "points"], [[0, 0, 0], [1, 0, 0], [1, 1, 0]], "objects[0].points",
     "expected 4 points"),
    ("degenerate quad", ["objects", 0, "points"], [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]],
     "objects[0].points", "degenerate"),
    ("non-planar quad", ["objects", 0, "points"], [[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0]],
     "objects[0].points", "not coplanar"),
    ("non-convex quad", ["objects", 0, "points"], [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]],
     "objects[0].points", "not convex"),
    ("unknown object key", ["objects", 0, "colour"], "red", "objects[0].colour", "unknown key"),
]


@pytest.mark.parametrize("what, path, value, field, words", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_names_file_and_field(base_scene_dict, what, path, value, field, words):
    d = _bad(base_scene_dict, path, value, delete=value is None)
    with pytest.raises(SceneError) as err:
        scene_from_dict(d, source="scenes/bad.toml")
    message = str(err.value)
    assert message.startswith("scenes/bad.toml: "), message
    assert f": {field}: " in message, message
    assert words in message, message


def test_degenerate_triangle(base_scene_dict):
    d = copy.deepcopy(base_scene_dict)
    d["objects"].append({"type": "triangle", "points": [[0, 0, 1], [1, 1, 1], [2, 2, 1]], "material": "floor"})
    with pytest.raises(SceneError, match=r"objects\[1\]: degenerate triangle"):
        scene_from_dict(d, source="x.toml")


def test_sliver_triangle_is_accepted(base_scene_dict):
    d = copy.deepcopy(base_scene_dict)
    d["objects"].append({"type": "triangle", "points": [[0, 0, 1], [1, 0, 1], [0.5, 1e-8, 1]], "material": "floor"})
    assert scene_from_dict(d).triangle_count == 3


def test_malformed_toml_and_missing_file(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("[camera\neye = [0, 0]")
    with pytest.raises(SceneError, match=r"broken\.toml: file: not valid TOML"):
        load_scene(bad)
    with pytest.raises(SceneError, match=r"nope\.toml: file: cannot read"):
        load_scene(tmp_path / "nope.toml")


def test_mesh_objects(tmp_path, base_scene_dict):
    (tmp_path / "tet.obj").write_text("v 0 0 1\nv 1 0 1\nv 0 1 1\nv 0 0 2\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4 \n")
    (tmp_path / "quad.ply").write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n"
                                       "property float y\nproperty float z\nelement face 1\n"
                                       "property list uchar int vertex_indices\nend_header\n"
                                       "0 0 1\n1 0 1\n1 1 1\n0 1 1\n4 0 1 2 3\n")
    d = copy.deepcopy(base_scene_dict)
    d["objects"].append({"type": "mesh", "path": "tet.obj", "material": "floor", "scale": 0.5,
                         "translate": [0.0, 0.0, 0.1]})
    d["objects"].append({"type": "mesh", "path": "quad.ply", "material": "floor"})
    scene = scene_from_dict(d, source=str(tmp_path / "s.toml"), base_dir=tmp_path)
    assert scene.triangle_count == 2 + 4 + 2
    assert np.isclose(scene.triangles[2:6].reshape(-1, 3)[:, 2].max(), 1.1)
    d["objects"].append({"type": "mesh", "path": "missing.obj", "material": "floor"})
    with pytest.raises(SceneError, match=r"objects\[3\]\.path: mesh file .*not found"):
        scene_from_dict(d, source="s.toml", base_dir=tmp_path)
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    d["objects"][-1]["path"] = "bad.obj"
    with pytest.raises(SceneError, match=r"objects\[3\]\.path: .*out of range"):
        scene_from_dict(d, source="s.toml", base_dir=tmp_path)
