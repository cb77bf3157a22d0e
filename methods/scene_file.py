"""Reading and validating scene files (TOML). Every error names the file and
the field, e.g. ``scenes/fig15.toml: objects[1].points[2]: not a finite number``."""

from __future__ import annotations

import contextvars
import errno
import math
import os
import stat
import tomllib
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from infra.paths import safe_name  # noqa: F401  (one rule for every name made a path)
from . import limits
from .geometry import (MeshFormatError, box_triangles, icosphere_chord_error, load_mesh, quad_grid_triangles,
                       quad_triangles, rotation_matrix, sphere_triangles)
from .polygon_light import SIDES, PolygonLight, polygon_problem
from .scene import LIGHT_KINDS, Camera, Light, Material, Scene, SceneError, SceneObject

MAX_RESOLUTION = 16384
MAX_SPHERE_SUBDIVISIONS = 7
MAX_QUAD_SUBDIVISIONS = 1024  # 2 M triangles
DEFAULT_SPHERE_SUBDIVISIONS = 3
# 2*area / longest_edge^2 below this is a zero-area triangle, not a sliver.
DEGENERATE_TRIANGLE_RATIO = 1e-12
# Largest |coordinate| of any point of a scene (camera, light ends, object
# points, centres, sizes, radii, mesh vertices after their transform).
# Mitsuba casts rays in float32 and offsets each ray's start by an epsilon of
# about (1 + max|p|) * 8.9e-5 to avoid self-intersection: at 1e7 that offset
# is ~900 units, larger than any sane scene detail, and beyond it shadow
# boundaries are noise. float64 shading would still work; the truth and the
# ray-cast methods would not.
MAX_COORDINATE = 1e7
# Largest light intensity component. Stored images and Mitsuba's radiance are
# float32 (max 3.4e38). Radiance = I * BRDF * line integral: the normalized
# Phong peak is at most 1/pi + (n + 2) / (2 pi) < 1.6e6 for n <= 1e7, and the
# line integral of sin(phi) cos(theta) / r^2 is at most pi / h at distance h
# from the light's line, ~3e10 for h = 1e-10 (far below the ray epsilon
# above). 1e20 * 1.6e6 * 3e10 = 5e36 leaves float32 head room; 1e300 would
# give inf radiance.
MAX_INTENSITY = 1e20
# A light shorter than this times max(1, largest |coordinate| of its ends)
# is refused: float32 rounds each end by up to half a unit in the last place
# (2^-24 relative), so such a light keeps only a few float32 steps of length
# and its direction is not resolved in ray casting. 2^-21 (4.8e-7) is 4
# float32 steps at the scale of the coordinates; the stress case of a light
# of length 1e-6 at height 2 (scenes/stress/short_light.toml) stays in.
MIN_LIGHT_LENGTH_RATIO = 2.0 ** -21
# Longest scene, object, material (and matrix, group) name, in characters. Names
# are table labels and progress lines, and become folder and file names
# (shortened with a hash beyond infra.paths.MAX_NAME_PART).
MAX_NAME_LENGTH = 128
# Unicode categories refused in names: controls (newline, escape: they break
# progress lines and tables), format characters (bidirectional overrides that
# show a name other than its bytes), line and paragraph separators.
_NAME_REFUSED = ("Cc", "Cf", "Zl", "Zp", "Cs")
_COORD_WHY = (f"beyond +-{MAX_COORDINATE:g}, where float32 ray casting cannot resolve the scene (ray offset "
              f"~(1 + |p|) * 8.9e-5)")
_SIZE_WHY = "the float32 ray-casting bound on coordinates"

_TOP_KEYS = {"name", "description", "camera", "light", "materials", "objects"}
_CAMERA_KEYS = {"eye", "target", "up", "fov", "resolution"}
_LIGHT_KEYS = {"end0", "end1", "intensity"}
_POLYGON_LIGHT_KEYS = {"vertices", "radiance", "sides"}
MAX_POLYGON_VERTICES = 1024  # the self-intersection check is O(K^2), the triangulation O(K^3) at worst
_MATERIAL_KEYS = {"kd", "ks", "n"}
_OBJECT_KEYS = {
    "triangle": {"points"},
    "quad": {"points", "subdivisions", "tile_fill"},
    "box": {"center", "size", "rotation"},
    "mesh": {"path", "scale", "rotation", "translate"},
    "sphere": {"center", "radius", "subdivisions"},
}
_OBJECT_COMMON = {"type", "material", "name"}


def _bound(x: float) -> str:
    return f"{x:g}" if abs(x) >= 1e5 else f"{x}"  # 1e+07, not 10000000.0; 1.0 stays 1.0


class _Reader:
    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, message: str):
        raise SceneError(self.source, field, message)

    def table(self, data, field: str, allowed: set[str], required: set[str]) -> dict:
        if not isinstance(data, dict):
            self.fail(field, f"expected a table, got {type(data).__name__}")
        for key in data:
            if key not in allowed:
                self.fail(f"{field}.{key}" if field else key, f"unknown key (allowed: {', '.join(sorted(allowed))})")
        for key in sorted(required):
            if key not in data:
                self.fail(f"{field}.{key}" if field else key, "missing")
        return data

    def number(self, value, field: str, lo=None, hi=None, lo_open=False, why: str = "") -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(field, f"expected a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            self.fail(field, f"not a finite number ({value!r})")
        why = f" ({why})" if why else ""
        if lo is not None and (x < lo or (lo_open and x == lo)):
            self.fail(field, f"must be {'>' if lo_open else '>='} {_bound(lo)}{why}, got {x:g}")
        if hi is not None and x > hi:
            self.fail(field, f"must be <= {_bound(hi)}{why}, got {x:g}")
        return x

    def integer(self, value, field: str, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(field, f"expected an integer, got {value!r}")
        if not lo <= value <= hi:
            self.fail(field, f"must be in [{lo}, {hi}], got {value}")
        return int(value)

    def vector(self, value, field: str, length: int = 3, lo=None, hi=None, why: str = "") -> np.ndarray:
        if not isinstance(value, list):
            self.fail(field, f"expected a list of {length} numbers, got {value!r}")
        if len(value) != length:
            self.fail(field, f"expected {length} numbers, got {len(value)}")
        return np.array([self.number(v, f"{field}[{i}]", lo, hi, why=why) for i, v in enumerate(value)],
                        dtype=np.float64)

    def position(self, value, field: str) -> np.ndarray:
        """A point: three finite numbers within +-MAX_COORDINATE."""
        p = self.vector(value, field)
        for i, x in enumerate(p):
            if abs(x) > MAX_COORDINATE:
                self.fail(f"{field}[{i}]", f"{x:g} is {_COORD_WHY}")
        return p

    def points(self, value, field: str, count: int) -> np.ndarray:
        if not isinstance(value, list):
            self.fail(field, f"expected a list of {count} points, got {value!r}")
        if len(value) != count:
            self.fail(field, f"expected {count} points, got {len(value)}")
        return np.stack([self.position(p, f"{field}[{i}]") for i, p in enumerate(value)])

    def string(self, value, field: str) -> str:
        if not isinstance(value, str):
            self.fail(field, f"expected a string, got {value!r}")
        return value

    def name(self, value, field: str, what: str = "") -> str:
        """A string that names something: bounded in length, no control characters."""
        problem = name_problem(self.string(value, field))
        if problem:
            self.fail(field, problem + what)
        return value


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot name a scene, object, material, matrix or group,
    or None: longer than ``MAX_NAME_LENGTH`` characters, or holding a
    control or format character (named by code point, never printed)."""
    import unicodedata

    if len(name) > MAX_NAME_LENGTH:
        return f"too long: {len(name)} characters (at most {MAX_NAME_LENGTH})"
    for i, c in enumerate(name):
        if unicodedata.category(c) in _NAME_REFUSED:
            return f"holds the control character U+{ord(c):04X} at position {i} (names must be printable)"
    return None


# Mesh paths outside the scene file's folder (absolute, or leading out by
# ``..`` or a symbolic link) are refused unless the command was given
# ``--allow-outside-meshes``: a scene file from elsewhere must not read the
# user's other files.
_OUTSIDE_MESHES = contextvars.ContextVar("penumbra_allow_outside_meshes", default=False)


@contextmanager
def outside_meshes(allow: bool = True):
    """Within this block, mesh paths may lie outside the scene's folder (``--allow-outside-meshes``)."""
    token = _OUTSIDE_MESHES.set(bool(allow))
    try:
        yield
    finally:
        _OUTSIDE_MESHES.reset(token)


def not_a_regular_file(path: str | Path) -> str | None:
    """What ``path`` is when it exists but is no regular file (after
    symbolic links): "is a directory", "is a FIFO", ... (reading a FIFO would
    block, a directory cannot be read); None for a regular file or nothing."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "is a loop of symbolic links"
        return "is a dangling symbolic link" if os.path.islink(path) else None  # missing: the reader says so
    except ValueError:
        return None  # a NUL in the name: the reader says so
    if stat.S_ISREG(mode):
        return None
    for test, kind in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return f"is {kind}, not a regular file"
    return "is not a regular file"


def load_scene(path: str | Path) -> Scene:
    """Read, validate and tessellate a scene file."""
    path = Path(path)
    source = str(path)
    kind = not_a_regular_file(path)
    if kind:
        raise SceneError(source, "file", kind)
    too_large = limits.file_size_problem(path, limits.MAX_SCENE_BYTES)
    if too_large:
        raise SceneError(source, "file", f"{too_large}: not a scene file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SceneError(source, "file", f"cannot read ({exc.strerror or exc})") from exc
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneError(source, "file", f"not valid UTF-8 (byte 0x{raw[exc.start]:02x} at offset {exc.start})") \
            from None
    try:
        data = limits.loads_toml(text, source)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(source, "file", f"not valid TOML ({exc})") from exc
    except limits.NestingError:
        raise SceneError(source, "file", f"nested deeper than {limits.MAX_NESTING} levels (the limit on "
                                         "nesting)") from None
    return scene_from_dict(data, source=source, base_dir=path.parent, default_name=path.stem)


def scene_from_dict(data: dict, source: str = "<dict>", base_dir: Path | None = None,
                    default_name: str = "scene") -> Scene:
    r = _Reader(source)
    r.table(data, "", _TOP_KEYS, {"camera", "light", "materials", "objects"})
    name = r.name(data.get("name", default_name), "name", "" if "name" in data else
                  " (the scene has no name: its file name's stem stands in)")
    description = r.string(data.get("description", ""), "description")
    camera = _camera(r, data["camera"])
    light = _light(r, data["light"])
    materials, material_ids = _materials(r, data["materials"])
    if not isinstance(data["objects"], list) or not data["objects"]:
        r.fail("objects", "expected a non-empty array of tables ([[objects]])")
    triangles, mat_index, objects = [], [], []
    first = 0
    for i, obj in enumerate(data["objects"]):
        tris, info = _object(r, obj, f"objects[{i}]", base_dir or Path("."), material_ids)
        _check_triangles(r, tris, f"objects[{i}]")
        objects.append(SceneObject(name=info["name"], type=info["type"], curved=info["curved"],
                                   first_triangle=first, triangle_count=len(tris),
                                   tessellation=info.get("tessellation", "")))
        first += len(tris)
        triangles.append(tris)
        mat_index.append(np.full(len(tris), material_ids[info["material"]], dtype=np.int32))
    return Scene(name=name, source=source, camera=camera, light=light, materials=materials,
                 triangles=np.concatenate(triangles), material_index=np.concatenate(mat_index),
                 objects=tuple(objects), description=description)


def _camera(r: _Reader, data) -> Camera:
    r.table(data, "camera", _CAMERA_KEYS, _CAMERA_KEYS)
    eye = r.position(data["eye"], "camera.eye")
    target = r.position(data["target"], "camera.target")
    up = r.vector(data["up"], "camera.up", lo=-MAX_COORDINATE, hi=MAX_COORDINATE,
                  why="a direction: any length will do, but its norm must not overflow")
    fov = r.number(data["fov"], "camera.fov", lo=0.0, lo_open=True, hi=179.0)
    res = data["resolution"]
    if not isinstance(res, list) or len(res) != 2:
        r.fail("camera.resolution", f"expected [width, height], got {res!r}")
    width = r.integer(res[0], "camera.resolution[0]", 1, MAX_RESOLUTION)
    height = r.integer(res[1], "camera.resolution[1]", 1, MAX_RESOLUTION)
    if width * height > limits.MAX_PIXELS:
        r.fail("camera.resolution", f"{width}x{height} = {width * height} pixels, more than the limit of "
                                    f"{limits.MAX_PIXELS} (4096x4096)")
    forward = target - eye
    dist = np.linalg.norm(forward)
    if dist <= 1e-12 * max(1.0, np.abs(eye).max()):
        r.fail("camera.target", "coincides with camera.eye")
    if np.linalg.norm(up) == 0.0:
        r.fail("camera.up", "is the zero vector")
    sin_angle = np.linalg.norm(np.cross(forward / dist, up / np.linalg.norm(up)))
    if sin_angle < 1e-6:
        r.fail("camera.up", "is parallel to the viewing direction (target - eye)")
    return Camera(eye, target, up, fov, width, height)


def _light(r: _Reader, data):
    kind = data.get("kind", "line") if isinstance(data, dict) else "line"
    if kind not in LIGHT_KINDS:
        r.fail("light.kind", f"unknown light kind {kind!r} (known: {', '.join(LIGHT_KINDS)})")
    if kind == "polygon":
        return _polygon_light(r, data)
    r.table(data, "light", _LIGHT_KEYS | {"kind"}, _LIGHT_KEYS)
    end0 = r.position(data["end0"], "light.end0")
    end1 = r.position(data["end1"], "light.end1")
    intensity = _emission(r, data["intensity"], "light.intensity")
    length = np.linalg.norm(end1 - end0)
    if np.array_equal(end0, end1):
        r.fail("light.end1", "zero-length light: end1 equals end0")
    bound = MIN_LIGHT_LENGTH_RATIO * max(1.0, np.abs(end0).max(), np.abs(end1).max())
    if length < bound:
        r.fail("light.end1", f"light too short to resolve in float32 ray casting: length {length:.3g} < {bound:.3g} "
                             f"(2^-21 x max(1, largest |coordinate| of the ends))")
    return Light(end0, end1, intensity)


def _emission(r: _Reader, value, field: str) -> np.ndarray:
    """An RGB intensity or radiance: non-negative, not all zero, within float32 range."""
    rgb = r.vector(value, field, lo=0.0)
    for i, x in enumerate(rgb):
        if x > MAX_INTENSITY:
            r.fail(f"{field}[{i}]", f"must be <= {MAX_INTENSITY:g} (float32 radiance would overflow), got {x:g}")
    if not rgb.any():
        r.fail(field, "all components are zero: the scene would be black")
    return rgb


def _polygon_light(r: _Reader, data) -> PolygonLight:
    """``[light] kind = "polygon"``: ``vertices`` (planar, simple), ``radiance`` (RGB, W m^-2 sr^-1) and the
    emitting ``sides`` (``front``: along the right-hand normal of the vertex order; ``back``; ``both``)."""
    r.table(data, "light", _POLYGON_LIGHT_KEYS | {"kind"}, {"vertices", "radiance"})
    raw = data["vertices"]
    if not isinstance(raw, list):
        r.fail("light.vertices", f"expected an array of [x, y, z] points, got {type(raw).__name__}")
    if len(raw) > MAX_POLYGON_VERTICES:
        r.fail("light.vertices", f"{len(raw)} vertices, more than the limit of {MAX_POLYGON_VERTICES}")
    vertices = np.array([r.position(v, f"light.vertices[{i}]") for i, v in enumerate(raw)],
                        dtype=np.float64).reshape(-1, 3)
    problem = polygon_problem(vertices)
    if problem:
        r.fail(f"light.{problem[0]}", problem[1])
    radiance = _emission(r, data["radiance"], "light.radiance")
    sides = data.get("sides", "front")
    if sides not in SIDES:
        r.fail("light.sides", f"expected one of {', '.join(SIDES)}, got {sides!r}")
    return PolygonLight(vertices, radiance, sides)


def light_kind_of(path: str | Path) -> str:
    """The light kind a scene file declares (``line`` unless ``[light] kind`` says otherwise), read without
    building the scene: the matrix pairs methods with scenes by it. The file's full check comes when it loads."""
    try:
        with open(path, "rb") as f:
            light = tomllib.load(f).get("light", {})
    except (OSError, tomllib.TOMLDecodeError):
        return "line"  # the scene's own load reports what is wrong with the file
    kind = light.get("kind", "line") if isinstance(light, dict) else "line"
    return kind if kind in LIGHT_KINDS else "line"


def _materials(r: _Reader, data) -> tuple[tuple[Material, ...], dict[str, int]]:
    if not isinstance(data, dict) or not data:
        r.fail("materials", "expected at least one [materials.NAME] table")
    materials, ids = [], {}
    for i, (name, m) in enumerate(data.items()):
        problem = name_problem(name)
        if problem:
            r.fail("materials", f"material {i + 1} (in file order): its name {problem}")
        field = f"materials.{name}"
        r.table(m, field, _MATERIAL_KEYS, {"kd"})
        kd = r.vector(m["kd"], f"{field}.kd", lo=0.0, hi=1.0)
        ks = r.vector(m.get("ks", [0.0, 0.0, 0.0]), f"{field}.ks", lo=0.0, hi=1.0)
        n = r.number(m.get("n", 1.0), f"{field}.n", lo=0.0, hi=1e7)
        if np.any(kd + ks > 1.0 + 1e-12):
            r.fail(field, f"kd + ks exceeds 1 in a channel ({(kd + ks).tolist()}): the material would create energy")
        ids[name] = len(materials)
        materials.append(Material(name, kd, ks, n))
    return tuple(materials), ids


def _object(r: _Reader, obj, field: str, base_dir: Path, material_ids: dict[str, int]):
    if not isinstance(obj, dict):
        r.fail(field, "expected a table")
    kind = obj.get("type")
    if kind not in _OBJECT_KEYS:
        r.fail(f"{field}.type", f"unknown object type {kind!r} (known: {', '.join(sorted(_OBJECT_KEYS))})")
    keys = _OBJECT_KEYS[kind]
    required = {"type", "material"} | ({"points"} if kind in ("triangle", "quad") else set())
    required |= {"center", "size"} if kind == "box" else set()
    required |= {"path"} if kind == "mesh" else set()
    required |= {"center", "radius"} if kind == "sphere" else set()
    r.table(obj, field, keys | _OBJECT_COMMON, required)
    material = r.string(obj["material"], f"{field}.material")
    if material not in material_ids:
        r.fail(f"{field}.material", f"unknown material {material!r} (defined: {', '.join(material_ids)})")
    info = {"type": kind, "material": material, "curved": False,
            "name": r.name(obj.get("name", f"{kind}{field[len('objects'):]}"), f"{field}.name")}
    if kind == "triangle":
        return r.points(obj["points"], f"{field}.points", 3)[None], info
    if kind == "quad":
        p = r.points(obj["points"], f"{field}.points", 4)
        _check_quad(r, p, f"{field}.points")
        n = r.integer(obj.get("subdivisions", 1), f"{field}.subdivisions", 1, MAX_QUAD_SUBDIVISIONS)
        fill = r.number(obj.get("tile_fill", 1.0), f"{field}.tile_fill", lo=0.0, lo_open=True, hi=1.0)
        if fill == 1.0:
            return (quad_triangles(p) if n == 1 else quad_grid_triangles(p, n)), info
        return quad_grid_triangles(p, n, fill), info
    if kind == "box":
        size = r.vector(obj["size"], f"{field}.size", lo=0.0, hi=MAX_COORDINATE, why=_SIZE_WHY)
        if np.any(size == 0.0):
            r.fail(f"{field}.size", "a box needs three positive extents")
        rot = r.vector(obj.get("rotation", [0.0, 0.0, 0.0]), f"{field}.rotation")
        return box_triangles(r.position(obj["center"], f"{field}.center"), size, rot), info
    if kind == "sphere":
        radius = r.number(obj["radius"], f"{field}.radius", lo=0.0, lo_open=True, hi=MAX_COORDINATE, why=_SIZE_WHY)
        sub = r.integer(obj.get("subdivisions", DEFAULT_SPHERE_SUBDIVISIONS), f"{field}.subdivisions",
                        0, MAX_SPHERE_SUBDIVISIONS)
        info["curved"] = True
        info["tessellation"] = (f"icosphere, {sub} subdivisions, {20 * 4 ** sub} flat triangles, "
                                f"max facet-to-sphere distance {icosphere_chord_error(sub) * radius:.3g}")
        return sphere_triangles(r.position(obj["center"], f"{field}.center"), radius, sub), info
    # mesh
    rel = r.string(obj["path"], f"{field}.path")
    if "\0" in rel:
        r.fail(f"{field}.path", "holds a NUL character (no file name can)")
    path = (base_dir / rel) if not Path(rel).is_absolute() else Path(rel)
    if not _OUTSIDE_MESHES.get():  # checked before the file is looked at: says nothing of files outside
        folder = Path(os.path.realpath(base_dir))  # realpath, not resolve(): a symbolic link loop is no error here
        if Path(rel).is_absolute() or not Path(os.path.realpath(path)).is_relative_to(folder):
            lexical = Path(os.path.normpath(folder / rel)).is_relative_to(folder)
            what = ("is an absolute path" if Path(rel).is_absolute() else "leads outside the scene's folder"
                    + (" through a symbolic link" if lexical else ""))
            r.fail(f"{field}.path", f"{rel!r} {what}: mesh paths are relative to the scene's folder "
                                    f"({folder}) and stay in it, unless the command is given --allow-outside-meshes")
    kind = not_a_regular_file(path)
    if kind:
        r.fail(f"{field}.path", f"mesh file {str(path)!r} {kind}")
    if not path.is_file():
        r.fail(f"{field}.path", f"mesh file {str(path)!r} not found")
    try:
        tris = load_mesh(path)
    except (MeshFormatError, OSError) as exc:
        r.fail(f"{field}.path", f"{path}: {exc}")
    scale = obj.get("scale", 1.0)
    scale = (r.vector(scale, f"{field}.scale") if isinstance(scale, list)
             else np.full(3, r.number(scale, f"{field}.scale")))
    if np.any(scale == 0.0):
        r.fail(f"{field}.scale", "a zero scale flattens the mesh")
    rot = rotation_matrix(r.vector(obj.get("rotation", [0.0, 0.0, 0.0]), f"{field}.rotation"))
    translate = r.position(obj.get("translate", [0.0, 0.0, 0.0]), f"{field}.translate")
    if not np.all(np.isfinite(tris)):
        r.fail(f"{field}.path", f"{path}: vertex coordinates are not finite")
    with np.errstate(over="ignore", invalid="ignore"):
        placed = (tris * scale) @ rot.T + translate
        reach = np.abs(placed).max()
    if not reach <= MAX_COORDINATE:  # also catches inf / NaN from an overflowing scale
        r.fail(f"{field}.scale", f"{path}: vertex coordinates after scale, rotation and translate reach {reach:g}, "
                                 f"{_COORD_WHY}")
    return placed, info


def _check_quad(r: _Reader, p: np.ndarray, field: str):
    # the corner with the largest cross product fixes the plane (a bow-tie
    # has a zero Newell normal, so that cannot be used)
    corners = [np.cross(p[(i + 1) % 4] - p[i], p[(i + 3) % 4] - p[i]) for i in range(4)]
    normal = max(corners, key=np.linalg.norm)
    size = max(np.linalg.norm(p[i] - p[j]) for i in range(4) for j in range(i))
    if np.linalg.norm(normal) <= DEGENERATE_TRIANGLE_RATIO * size ** 2:
        r.fail(field, "degenerate quad (zero area)")
    normal /= np.linalg.norm(normal)
    off_plane = np.abs((p - p[0]) @ normal).max()
    if off_plane > 1e-9 * size:
        r.fail(field, f"the 4 points are not coplanar (off the plane by {off_plane:.3g})")
    turns = [np.dot(np.cross(p[(i + 1) % 4] - p[i], p[(i + 2) % 4] - p[(i + 1) % 4]), normal) for i in range(4)]
    if min(turns) <= 0.0:
        r.fail(field, "the quad is not convex, or its points are not in order around it")


def _check_triangles(r: _Reader, tris: np.ndarray, field: str):
    if tris.size == 0:
        r.fail(field, "no triangles")
    if not np.all(np.isfinite(tris)):
        r.fail(field, "non-finite vertex coordinates")
    if np.abs(tris).max() > MAX_COORDINATE:  # e.g. a box whose centre and size are each in range
        r.fail(field, f"vertex coordinates reach {np.abs(tris).max():g}, {_COORD_WHY}")
    e0, e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 1], tris[:, 0] - tris[:, 2]
    longest = np.sqrt(np.max([np.einsum("ij,ij->i", e, e) for e in (e0, e1, e2)], axis=0))
    twice_area = np.linalg.norm(np.cross(e0, -e2), axis=1)
    bad = np.nonzero(twice_area <= DEGENERATE_TRIANGLE_RATIO * longest ** 2)[0]
    if bad.size:
        r.fail(field, f"degenerate triangle(s) with zero area: index {bad[:5].tolist()} of this object")
