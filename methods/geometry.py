"""Turning scene objects into float64 triangles ``[T, 3, 3]``."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def rotation_matrix(degrees_xyz) -> np.ndarray:
    """Rotation by Euler angles (degrees) about x, then y, then z."""
    ax, ay, az = np.radians(np.asarray(degrees_xyz, dtype=np.float64))
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def quad_triangles(points: np.ndarray) -> np.ndarray:
    """Split a planar convex quad ``p0 p1 p2 p3`` along ``p0-p2``."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[[0, 1, 2]], p[[0, 2, 3]]])


def quad_grid_triangles(points: np.ndarray, n: int, fill: float = 1.0) -> np.ndarray:
    """A planar convex quad cut into ``n x n`` bilinear cells, two triangles
    each (``2 n^2``): one flat surface whose complexity is a parameter. The
    grid's vertices are computed once, so neighbouring cells share them to
    the last bit. With ``fill < 1`` each cell shrinks about its centre to
    that fraction of its size: ``n^2`` separate tiles, as many silhouettes."""
    p = np.asarray(points, dtype=np.float64)
    a = np.linspace(0.0, 1.0, n + 1)
    u, v = np.meshgrid(a, a, indexing="ij")
    grid = ((1 - u) * (1 - v))[..., None] * p[0] + (u * (1 - v))[..., None] * p[1] \
        + (u * v)[..., None] * p[2] + ((1 - u) * v)[..., None] * p[3]
    c00, c10, c11, c01 = grid[:-1, :-1], grid[1:, :-1], grid[1:, 1:], grid[:-1, 1:]
    cells = np.stack([c00, c10, c11, c01], axis=2).reshape(-1, 4, 3)
    if fill != 1.0:
        centre = cells.mean(axis=1, keepdims=True)
        cells = centre + fill * (cells - centre)
    return np.concatenate([cells[:, [0, 1, 2]], cells[:, [0, 2, 3]]], axis=0)


def box_triangles(center, size, rotation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The 12 triangles of a box with half-extents ``size/2``, rotated about its centre."""
    h = np.asarray(size, dtype=np.float64) / 2.0
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64) * h
    corners = corners @ rotation_matrix(rotation).T + np.asarray(center, dtype=np.float64)
    # corner index = 4*ix + 2*iy + iz
    faces = [
        (0, 1, 3, 2), (4, 6, 7, 5),  # x = -, x = +
        (0, 4, 5, 1), (2, 3, 7, 6),  # y = -, y = +
        (0, 2, 6, 4), (1, 5, 7, 3),  # z = -, z = +
    ]
    return np.concatenate([quad_triangles(corners[list(f)]) for f in faces])


def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere: ``20 * 4**subdivisions`` triangles, vertices on the sphere."""
    t = (1.0 + 5.0 ** 0.5) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
             (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = np.array(verts, dtype=np.float64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array(faces, dtype=np.int64)
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = v[unique[:, 0]] + v[unique[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = inverse.reshape(3, -1) + len(v)  # midpoints of edges 01, 12, 20
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        f = np.concatenate([np.stack([a, m[0], m[2]], 1), np.stack([b, m[1], m[0]], 1),
                            np.stack([c, m[2], m[1]], 1), np.stack([m[0], m[1], m[2]], 1)])
        v = np.concatenate([v, mid])
    return v, f


def sphere_triangles(center, radius: float, subdivisions: int) -> np.ndarray:
    v, f = icosphere(subdivisions)
    return v[f] * radius + np.asarray(center, dtype=np.float64)


def icosphere_chord_error(subdivisions: int) -> float:
    """Largest distance (relative to the radius) between the unit sphere and
    the icosphere's facets, measured at the facet centroids."""
    v, f = icosphere(subdivisions)
    return float(1.0 - np.linalg.norm(v[f].mean(axis=1), axis=1).min())


class MeshFormatError(ValueError):
    pass


def load_mesh(path: Path) -> np.ndarray:
    """Triangles of an OBJ (v/f, polygons fan-split) or ASCII PLY file, of
    at most ``methods.limits.MAX_MESH_BYTES`` (checked before reading)."""
    from .limits import MAX_MESH_BYTES, file_size_problem

    too_large = file_size_problem(path, MAX_MESH_BYTES)
    if too_large:
        raise MeshFormatError(f"{too_large}: not read")
    suffix = path.suffix.lower()
    if suffix == ".obj":
        return _load_obj(path)
    if suffix == ".ply":
        return _load_ply(path)
    raise MeshFormatError(f"unsupported mesh format {suffix!r} (use .obj or ASCII .ply)")


def _fan(vertices: np.ndarray, polygons: list[list[int]]) -> np.ndarray:
    tris = [(poly[0], poly[i], poly[i + 1]) for poly in polygons for i in range(1, len(poly) - 1)]
    if not tris:
        raise MeshFormatError("no faces")
    flat = [i for t in tris for i in t]
    if min(flat) < 0 or max(flat) >= len(vertices):  # Python ints: no overflow before the check
        raise MeshFormatError(f"face index out of range (mesh has {len(vertices)} vertices)")
    idx = np.array(tris, dtype=np.int64)
    return vertices[idx]


def _decode(data: bytes, offset: int = 0) -> str:
    """Strict UTF-8: an ASCII mesh format with a byte that is not UTF-8 is
    corrupt or binary, and silently replacing the byte would hide that."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MeshFormatError(f"not valid UTF-8 (byte 0x{data[exc.start]:02x} at offset {offset + exc.start})") \
            from None


def _number(kind, token: str, what: str, lineno: int):
    """``kind(token)``, or a MeshFormatError that names the line and what was
    expected, never the token: a parse error must not print the contents of
    the file read (a mesh path may name any file)."""
    try:
        return kind(token)
    except ValueError:
        raise MeshFormatError(f"line {lineno}: {what}") from None


def _load_obj(path: Path) -> np.ndarray:
    vertices, polygons = [], []
    for lineno, line in enumerate(_decode(path.read_bytes()).splitlines(), 1):
        parts = line.split("#", 1)[0].split()
        if not parts:
            continue
        try:
            if parts[0] == "v":
                if len(parts) < 4:  # x y z, then optional w or colours
                    raise MeshFormatError(f"line {lineno}: a vertex needs 3 coordinates, got {len(parts) - 1}")
                what = "vertex coordinate {} is not a number"
                vertices.append([_number(float, x, what.format(k), lineno) for k, x in enumerate(parts[1:4], 1)])
            elif parts[0] == "f":
                poly = []
                for k, tok in enumerate(parts[1:], 1):
                    i = _number(int, tok.split("/")[0], f"face vertex {k} is not an integer index", lineno)
                    if i == 0:
                        raise MeshFormatError(f"line {lineno}: face index 0 (OBJ indices start at 1)")
                    poly.append(i - 1 if i > 0 else len(vertices) + i)
                if len(poly) < 3:
                    raise MeshFormatError(f"line {lineno}: a face needs 3 or more vertices")
                polygons.append(poly)
        except MeshFormatError:
            raise
        except ValueError:  # never the exception's text: it quotes the file's contents
            raise MeshFormatError(f"line {lineno}: not readable") from None
    v = np.array(vertices, dtype=np.float64).reshape(-1, 3)
    return _fan(v, polygons)


def _ply_count(parts: list[str], lineno: int) -> int:
    if len(parts) != 3:
        raise MeshFormatError(f"line {lineno}: expected 'element {parts[1]} COUNT', got {' '.join(parts)!r}")
    try:
        n = int(parts[2])
    except ValueError:
        raise MeshFormatError(f"line {lineno}: element {parts[1]} count {parts[2]!r} is not an integer") from None
    if n < 0:
        raise MeshFormatError(f"line {lineno}: element {parts[1]} count {n} is negative")
    return n


def _load_ply(path: Path) -> np.ndarray:
    data = path.read_bytes()
    raw_lines = data.splitlines(keepends=True)
    if not raw_lines or raw_lines[0].strip() != b"ply":
        raise MeshFormatError("not a PLY file (the first line must be 'ply')")
    # the header is ASCII whatever the format; the body is decoded only once
    # the header says it is ASCII (a binary body is refused, not misread)
    n_vertex = n_face = 0
    body = None
    offset = len(raw_lines[0])
    for i, raw in enumerate(raw_lines[1:], 1):
        parts = _decode(raw, offset).split()
        offset += len(raw)
        lineno = i + 1
        if parts[:1] == ["format"]:
            if len(parts) < 2:
                raise MeshFormatError(f"line {lineno}: 'format' without a value (expected 'format ascii 1.0')")
            if parts[1] != "ascii":
                raise MeshFormatError(f"PLY format {parts[1]!r} is not supported (ASCII only)")
        if parts[:2] == ["element", "vertex"]:
            n_vertex = _ply_count(parts, lineno)
        if parts[:2] == ["element", "face"]:
            n_face = _ply_count(parts, lineno)
        if parts[:1] == ["end_header"]:
            body = i + 1
            break
    if body is None:
        raise MeshFormatError("PLY header has no end_header")
    lines = _decode(b"".join(raw_lines[body:]), offset).splitlines()
    if len(lines) < n_vertex + n_face:
        raise MeshFormatError(f"PLY body has {len(lines)} lines, the header declares {n_vertex} vertices and "
                              f"{n_face} faces")
    vertices, polygons = [], []
    for k in range(n_vertex + n_face):
        lineno = body + 1 + k
        try:
            if k < n_vertex:
                nums = [float(x) for x in lines[k].split()]
                if len(nums) < 3:
                    raise MeshFormatError(f"line {lineno}: a vertex needs 3 coordinates, got {len(nums)}")
                vertices.append(nums[:3])
            else:
                tokens = lines[k].split()
                count = int(tokens[0]) if tokens else 0
                if count < 3 or len(tokens) < 1 + count:  # further per-face properties may follow
                    raise MeshFormatError(f"line {lineno}: a face line is 'COUNT i1 ... iCOUNT' with COUNT >= 3, "
                                          f"got {lines[k].strip()!r}")
                polygons.append([int(x) for x in tokens[1:1 + count]])
        except ValueError as exc:
            if isinstance(exc, MeshFormatError):
                raise
            raise MeshFormatError(f"line {lineno}: {exc}") from None
    return _fan(np.array(vertices, dtype=np.float64).reshape(-1, 3), polygons)
