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
    # values float32 ray casting / float32 radiance cannot carry
    ("camera eye beyond the coordinate bound", ["camera", "eye"], [0.0, -4e7, 3.0], "camera.eye[1]",
     "float32 ray casting"),
    ("camera target beyond the coordinate bound", ["camera", "target"], [0.0, 0.0, -1e300], "camera.target[2]",
     "float32 ray casting"),
    ("camera up overflowing", ["camera", "up"], [0.0, 0.0, 1e308], "camera.up[2]", "<= 1e+07"),
    ("light end at 1e308", ["light", "end0"], [-1e308, 0.0, 2.0], "light.end0[0]", "float32 ray casting"),
    ("light ends at +-1e308", ["light"], {"end0": [-1e308, 0.0, 2.0], "end1": [1e308, 0.0, 2.0],
                                           "intensity": [1.0, 1.0, 1.0]}, "light.end0[0]", "float32 ray casting"),
    ("intensity 1e300", ["light", "intensity"], [1e300, 1.0, 1.0], "light.intensity[0]",
     "float32 radiance would overflow"),
    ("light too short for float32", ["light", "end1"], [-1.0 + 1e-7, 0.0, 2.0], "light.end1",
     "light too short to resolve in float32 ray casting"),
    ("light too short far out", ["light"], {"end0": [1e6, 0.0, 2.0], "end1": [1e6 + 0.1, 0.0, 2.0],
                                            "intensity": [1.0, 1.0, 1.0]}, "light.end1", "too short"),
    ("quad at 1e308", ["objects", 0, "points"], [[-1e308, -3, 0], [1e308, -3, 0], [1e308, 3, 0], [-1e308, 3, 0]],
     "objects[0].points[0][0]", "float32 ray casting"),
    ("box size beyond the bound", ["objects", 0], {"type": "box", "center": [0, 0, 0], "size": [1, 1, 3e7],
                                                   "material": "floor"}, "objects[0].size[2]", "<= 1e+07"),
    ("box corners beyond the bound", ["objects", 0], {"type": "box", "center": [9e6, 0, 0], "size": [9e6, 1, 1],
                                                      "material": "floor"}, "objects[0]", "reach 1.35e+07"),
    ("sphere radius beyond the bound", ["objects", 0], {"type": "sphere", "center": [0, 0, 0], "radius": 1e9,
                                                        "material": "floor"}, "objects[0].radius", "<= 1e+07"),
    ("sphere centre beyond the bound", ["objects", 0], {"type": "sphere", "center": [0, 2e7, 0], "radius": 1,
                                                        "material": "floor"}, "objects[0].center[1]",
     "float32 ray casting"),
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


def test_light_length_bounds(base_scene_dict):
    d = copy.deepcopy(base_scene_dict)
    # the stress case: length 1e-6 at height 2 is resolvable (a few float32 steps) and stays accepted
    d["light"]["end0"], d["light"]["end1"] = [-5e-7, 0.0, 2.0], [5e-7, 0.0, 2.0]
    assert scene_from_dict(d).light.length == pytest.approx(1e-6)
    d["light"]["end1"] = [-5e-7, 0.0, 2.0]
    with pytest.raises(SceneError, match=r"light\.end1: zero-length light: end1 equals end0"):
        scene_from_dict(d)
    d["light"]["end1"] = [-5e-7 + 5e-7, 0.0, 2.0]  # 5e-7 < 2^-21 * 2
    with pytest.raises(SceneError, match=r"light\.end1: light too short to resolve in float32 ray casting"):
        scene_from_dict(d)


def test_coordinate_bound_is_inclusive(base_scene_dict):
    from methods.scene_file import MAX_COORDINATE, MAX_INTENSITY

    d = copy.deepcopy(base_scene_dict)
    d["camera"]["eye"] = [0.0, -MAX_COORDINATE, 3.0]
    d["light"]["intensity"] = [MAX_INTENSITY, 1.0, 1.0]
    scene_from_dict(d)


def test_non_utf8_scene_file(tmp_path):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(SceneError) as err:
        load_scene(bad)
    assert str(err.value) == f"{bad}: file: not valid UTF-8 (byte 0xe9 at offset 11)"


PLY_HEADER = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
              "element face 1\nproperty list uchar int vertex_indices\nend_header\n")
BAD_MESHES = [
    ("ply vertex count not a number", "m.ply", "ply\nformat ascii 1.0\nelement vertex abc\nend_header\n",
     "line 3: element vertex count 'abc' is not an integer"),
    ("ply bare format", "m.ply", "ply\nformat\nelement vertex 3\nend_header\n", "line 2: 'format' without a value"),
    ("ply binary", "m.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nend_header\n\xff\xfe\x00",
     "'binary_little_endian' is not supported"),
    ("ply vertex with 2 numbers", "m.ply", PLY_HEADER + "0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
     "line 10: a vertex needs 3 coordinates, got 2"),
    ("ply face shorter than its count", "m.ply", PLY_HEADER + "0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "line 13: a face line"),
    ("ply body too short", "m.ply", PLY_HEADER + "0 0 0\n1 0 0\n0 1 0\n", "PLY body has 3 lines"),
    ("ply non-utf8", "m.ply", PLY_HEADER.encode() + b"0 0 0\n1 0 0\n0 1 0 \xe9\n3 0 1 2\n",
     f"not valid UTF-8 (byte 0xe9 at offset {len(PLY_HEADER) + 18})"),
    ("obj vertex with 2 numbers", "m.obj", "v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n", "line 1: a vertex needs 3 coordinates"),
    ("obj face index 0", "m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "line 4: face index 0"),
    ("obj non-utf8", "m.obj", b"v 0 0 0\nv 1 0 0 \xff\nv 0 1 0\nf 1 2 3\n", "not valid UTF-8 (byte 0xff at offset 16)"),
]


@pytest.mark.parametrize("what, name, content, words", BAD_MESHES, ids=[b[0] for b in BAD_MESHES])
def test_bad_mesh_names_scene_mesh_and_line(tmp_path, base_scene_dict, what, name, content, words):
    (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    d = copy.deepcopy(base_scene_dict)
    d["objects"].append({"type": "mesh", "path": name, "material": "floor"})
    with pytest.raises(SceneError) as err:
        scene_from_dict(d, source="s.toml", base_dir=tmp_path)
    message = str(err.value)
    assert message.startswith(f"s.toml: objects[1].path: {tmp_path / name}: "), message
    assert words in message, message


def test_obj_extra_vertex_numbers_and_ply_face_properties(tmp_path, base_scene_dict):
    (tmp_path / "w.obj").write_text("v 0 0 1 1\nv 1 0 1 1 0.5 0.5\nv 0 1 1\nf 1 2 3\n")
    (tmp_path / "c.ply").write_text(PLY_HEADER + "0 0 1\n1 0 1\n0 1 1\n3 0 1 2 255 0 0\n")
    d = copy.deepcopy(base_scene_dict)
    d["objects"] += [{"type": "mesh", "path": "w.obj", "material": "floor"},
                     {"type": "mesh", "path": "c.ply", "material": "floor"}]
    scene = scene_from_dict(d, base_dir=tmp_path)
    assert scene.triangle_count == 4
    assert np.array_equal(scene.triangles[2], [[0, 0, 1], [1, 0, 1], [0, 1, 1]])


def test_mesh_placed_beyond_the_coordinate_bound(tmp_path, base_scene_dict):
    (tmp_path / "t.obj").write_text("v 0 0 1\nv 1 0 1\nv 0 1 1\nf 1 2 3\n")
    d = copy.deepcopy(base_scene_dict)
    d["objects"].append({"type": "mesh", "path": "t.obj", "material": "floor", "scale": 1e300})
    with pytest.raises(SceneError, match=r"objects\[1\]\.scale: .*t\.obj: vertex coordinates after scale"):
        scene_from_dict(d, source="s.toml", base_dir=tmp_path)
    d["objects"][-1]["scale"] = 1e6
    d["objects"][-1]["translate"] = [0.0, 0.0, 9.5e6]
    with pytest.raises(SceneError, match=r"objects\[1\]\.scale: .*reach 1.05e\+07"):
        scene_from_dict(d, source="s.toml", base_dir=tmp_path)


@pytest.mark.parametrize("name, stem, want", [
    ("fig15", "x", "fig15"), ("../../x", "f", "_.._x"), ("a b/c", "f", "a_b_c"), ("...", "stem", "stem"),
    ("", "my scene", "my_scene"), ("", "", "scene"), ("ümlaut", "f", "_mlaut"), (".hidden", "f", "hidden"),
])
def test_safe_name(name, stem, want):
    from methods.scene_file import safe_name

    assert safe_name(name, stem) == want


@pytest.mark.parametrize("n", [1, 2, 5])
def test_quad_subdivisions_tile_the_quad(base_scene_dict, n):
    """A subdivided quad: 2 n^2 triangles on the quad's plane whose areas
    sum to the quad's, sharing vertices bit for bit (each grid vertex is used
    by up to 6 triangles, never as two nearly equal copies)."""
    d = copy.deepcopy(base_scene_dict)
    quad = [[-1.0, -0.5, 1.0], [0.5, -1.0, 1.2], [1.0, 0.5, 1.0], [-0.5, 1.0, 0.8]]
    d["objects"].append({"type": "quad", "points": quad, "material": "floor", "subdivisions": n})
    scene = scene_from_dict(d)
    tris = scene.triangles[2:]
    assert len(tris) == 2 * n * n
    area = lambda t: 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    q = np.array(quad)
    whole = area(np.stack([q[[0, 1, 2]], q[[0, 2, 3]]]))
    assert np.isclose(area(tris).sum(), whole.sum(), rtol=1e-12)
    normal = np.cross(q[1] - q[0], q[2] - q[0])
    assert np.allclose((tris.reshape(-1, 3) - q[0]) @ normal, 0.0, atol=1e-12)
    verts = np.unique(tris.reshape(-1, 3), axis=0)
    assert len(verts) == (n + 1) ** 2


@pytest.mark.parametrize("value", [0, 1025, 2.5, "4"])
def test_quad_subdivisions_out_of_range(base_scene_dict, value):
    d = copy.deepcopy(base_scene_dict)
    d["objects"][0]["subdivisions"] = value
    with pytest.raises(SceneError, match=r"objects\[0\]\.subdivisions"):
        scene_from_dict(d)


def test_quad_tiles_are_separate_and_shrunk(base_scene_dict):
    """tile_fill < 1: n^2 separate tiles, each the given fraction of its cell
    (area fill^2), sharing no vertex."""
    d = copy.deepcopy(base_scene_dict)
    quad = [[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]]
    d["objects"].append({"type": "quad", "points": quad, "material": "floor", "subdivisions": 3, "tile_fill": 0.5})
    tris = scene_from_dict(d).triangles[2:]
    assert len(tris) == 18
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    assert np.isclose(area.sum(), 4.0 * 0.25, rtol=1e-12)
    assert len(np.unique(tris.reshape(-1, 3), axis=0)) == 9 * 4


@pytest.mark.parametrize("value", [0.0, -0.5, 1.5, "half"])
def test_quad_tile_fill_out_of_range(base_scene_dict, value):
    d = copy.deepcopy(base_scene_dict)
    d["objects"][0]["tile_fill"] = value
    with pytest.raises(SceneError, match=r"objects\[0\]\.tile_fill"):
        scene_from_dict(d)
