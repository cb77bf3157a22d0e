"""Light-aligned shadow maps, shared by every map-based method.

One planar projection per light, whose image plane is parallel to the
light's axis u: for a light position ``E(s) = end0 + s l u`` a point p maps
to

    depth = (p - E(s)) . w,   column x = (p - E(s)) . u / depth,
    row   y = (p - E(s)) . e / depth          (e = w x u)

Row y does not depend on s (u is perpendicular to e and w): a row is a
plane through the light's line, the same plane in every map of the light
(report §4.2). Column x moves by ``-l s / depth``: linear in s, which the
report's formula ``s = (a0 - p0) / ((a0 - p0) + (p1 - a1))`` relies on.

The field of view is fitted to the G-buffer points (the points that need
shading) as seen from both ends; points behind the maps' plane, or beyond
``MAX_TAN``, are out of range and each method says what it does with them.

The maps' casts and every lookup into them run as Dr.Jit kernels
(``methods.kernels.depth_maps``): ``render_depth_map`` and ``depth_test``
here are their numpy-facing entry points, ``depth_bias`` evaluates the
kernels' depth bias (``DepthBias``, one definition for every map method);
the frame (``MapFrame``, ``fit_frame``) stays numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .interface import Param
from .raycast import RayCaster

# Half-angle cap of the maps' field of view (tan 84.3 deg); farther points
# are out of range.
MAX_TAN = 10.0
# Points closer to the maps' plane than this fraction of the light's length
# are out of range (their projection blows up).
MIN_DEPTH = 1e-6
# cells of margin around the fitted points on every side of the maps
PAD_CELLS = 1.5
# Peak memory of ray casting one map, per cell, beside the map itself: the cell directions (float64) and
# the caster's ray and hit buffers of the numpy caster. Measured (peak RSS, pcf on fig15): 74 B per cell
# between 1024^2 and 2048^2 cells. The kernel (``kernels.depth_maps.render_depth_maps``) keeps only its
# outputs (4-8 B a lane) per block of up to LANES cells, so for one map this is likely an upper bound now
# (not re-measured). The methods' ``estimated_bytes`` (methods.limits) use it.
CAST_BYTES_PER_CELL = 80


def map_cell_bytes(self_test: str) -> int:
    """Bytes a stored map keeps per cell: float32 depth, and an int32
    triangle id with ``self_test = id``."""
    return 8 if self_test == "id" else 4

# How every map method keeps a surface from shadowing itself: ``bias`` (a
# depth comparison with the depth bias ``DepthBias``, as the report and Reeves et
# al. do) or ``id`` (the cells also store the triangle each record belongs
# to, and a point is never shadowed by its own triangle; the bias still
# applies to every other record, since neighbouring triangles of one mesh
# meet at equal depth). One parameter and one default for all map methods,
# so that no method is compared with a self-test the others lack. A build
# parameter: ``id`` stores 4 more bytes per record, which the memory tables
# show.
SELF_TEST_CHOICES = ("bias", "id")
SELF_TEST = Param("self_test", "bias", "build", "how a surface avoids shadowing itself: bias (depth "
                  "comparison with the depth bias) | id (also skip the point's own triangle; "
                  "stores a triangle id per record)", str, choices=SELF_TEST_CHOICES)
# The depth bias, one definition for every map method (``DepthBias``; the
# kernels' ``Frame.depth_bias``): a rule, a factor in cells and a constant in
# world units. Three render parameters, the same for every map method. The
# defaults (per_direction, 3 cells, 1e-3 of the scene's scale) were chosen
# by ``penumbra study depth-bias`` (README, "Shared light-aligned maps"): of
# 825 cells (33 scenes x 5 maps x 5 methods at 64^2) against the rule before
# (slope, 1.5, 0), 63 better and 2 worse by more than 0.002 of mean
# visibility error; 1.5 cells with 1e-4 left 21 worse (acne on
# grazing_open_plane: the constant matters), 6 cells began to lose contact
# shadows (curved_long_light).
BIAS_RULES = ("per_direction", "slope")
BIAS_RULE = Param("bias_rule", "per_direction", "render", "depth bias rule: per_direction (the depth change of "
                  "the point's tangent plane across one cell, in each map axis apart, times `bias`) | slope "
                  "(the rule before: `bias` x the larger cell side x (1 + tan incidence))", str, choices=BIAS_RULES)
BIAS = Param("bias", 3.0, "render", "depth bias factor in cells (see bias_rule; the slope rule before used 1.5)",
             float, minimum=0.0)
BIAS_WORLD = Param("bias_world", 1e-3, "render", "constant depth bias added to the rule's, as a fraction of the "
                   "scene's scale (its bounding-box diagonal)", float, minimum=0.0, maximum=1.0)
# what a map method's params splice in, in this order
BIAS_PARAMS = (BIAS_RULE, BIAS, BIAS_WORLD)
# Cap of the per-direction rule's slope terms |n.a| |q| / |n.q| (a = u, e): a
# tangent plane that grazes the ray from the light changes depth without
# bound across a cell; as the slope rule caps tan(incidence) at 20.
MAX_BIAS_SLOPE = 20.0
# The filtering methods' tap comparison (see receiver_plane_depth), one
# definition for pcf and pcss.
RECEIVER_PLANE = Param("receiver_plane", True, "render", "compare each filter tap with the depth of the point's "
                       "tangent plane there (receiver-plane depth bias, Isidoro 2006), not the point's own depth "
                       "(the original), which shadows a tilted receiver under a wide filter", bool)


@dataclass(frozen=True)
class MapFrame:
    end0: np.ndarray
    u: np.ndarray  # light axis: columns
    e: np.ndarray  # rows
    w: np.ndarray  # depth
    length: float
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    resolution: int

    def light_position(self, s) -> np.ndarray:
        return self.end0 + np.asarray(s, dtype=np.float64)[..., None] * self.length * self.u

    def project(self, p: np.ndarray, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Continuous ``(column, row, depth)`` of points p seen from E(s);
        cell k covers ``[k, k+1)``."""
        q = p - self.light_position(s)
        depth = q @ self.w
        with np.errstate(divide="ignore", invalid="ignore"):
            x = (q @ self.u) / depth
            y = (q @ self.e) / depth
        col = (x - self.x_range[0]) / (self.x_range[1] - self.x_range[0]) * self.resolution
        row = (y - self.y_range[0]) / (self.y_range[1] - self.y_range[0]) * self.resolution
        return col, row, depth

    def in_range(self, col, row, depth) -> np.ndarray:
        r = self.resolution
        return (depth > MIN_DEPTH * self.length) & (col >= 0) & (col < r) & (row >= 0) & (row < r)

    def cell_directions(self, cells: np.ndarray | None = None) -> np.ndarray:
        """Unit ray directions through the cell centres, ``[R*R, 3]`` row-major
        (or of the given flat cell indices only)."""
        r = self.resolution
        cells = np.arange(r * r) if cells is None else np.asarray(cells, dtype=np.int64)
        xx = self.x_range[0] + (cells % r + 0.5) / r * (self.x_range[1] - self.x_range[0])
        yy = self.y_range[0] + (cells // r + 0.5) / r * (self.y_range[1] - self.y_range[0])
        d = xx[:, None] * self.u + yy[:, None] * self.e + self.w
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def column_size(self, depth: np.ndarray) -> np.ndarray:
        """World width of one column (a cell along the light's axis) at ``depth``."""
        return (self.x_range[1] - self.x_range[0]) / self.resolution * np.asarray(depth)

    def texel_size(self, depth: np.ndarray) -> np.ndarray:
        """World size of the larger side of a cell at ``depth``."""
        dx = (self.x_range[1] - self.x_range[0]) / self.resolution
        dy = (self.y_range[1] - self.y_range[0]) / self.resolution
        return max(dx, dy) * depth


def fit_frame(light, points: np.ndarray, resolution: int, occluders: np.ndarray | None = None) -> MapFrame:
    """A frame whose maps see as many of ``points`` as possible from both
    ends. With ``occluders`` (vertices), the columns also reach the
    vertices that can lie between a point and the light (up to
    ``MAX_TAN``): a blocker between a point and the light can lie beyond the
    point's own columns, and a method that pairs silhouettes seen from the
    two ends needs to see both. In a row's plane a vertex V lies in the
    triangle (P, E0, E1) when it is nearer than P and its column from end 0
    is right of P's (from end 1, left of P's); the test takes the extreme
    points, so it keeps a superset of those vertices, and far fewer than
    all of them (a floor's far corners are not between anything and the
    light, and including them would waste the maps' resolution)."""
    from .kernels.depth_maps import frame_extents, frame_points, frame_sums

    u = light.axis
    centre = 0.5 * (light.end0 + light.end1)
    x = frame_points(points)  # on the device once, for both kernels
    # the points' side of the light: the mean of their unit perpendiculars from its line (a kernel's sums)
    mean = frame_sums(x, centre, u) / len(points) if len(points) else np.zeros(3)
    if np.linalg.norm(mean) < 1e-9:  # no preferred side: any perpendicular
        a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        mean = np.cross(u, a)
    w = mean / np.linalg.norm(mean)
    e = np.cross(w, u)
    # per end, the extreme tangents of the points ahead within MAX_TAN (a kernel's min and max)
    views = frame_extents(x, (light.end0, light.end1), u, e, w, MIN_DEPTH * light.length, MAX_TAN)
    kept = [v[0] for v in views]
    x_lo, x_hi = min(v[1] for v in views), max(v[2] for v in views)
    y_lo, y_hi = min(v[3] for v in views), max(v[4] for v in views)
    if occluders is not None and len(occluders) and all(kept):
        depth = (occluders - light.end0) @ w  # the same from both ends
        ahead = depth > MIN_DEPTH * light.length
        q = occluders[ahead]
        nearer = depth[ahead] < max(views[0][5], 0.0)  # nearer than end 0's deepest point
        x0 = ((q - light.end0) @ u) / depth[ahead]
        x1 = ((q - light.end1) @ u) / depth[ahead]
        for extra in (x0[nearer & (x1 <= views[1][2])], x1[nearer & (x0 >= views[0][1])]):
            if extra.size:
                extra = np.clip(extra, -MAX_TAN, MAX_TAN)
                x_lo, x_hi = min(x_lo, float(extra.min())), max(x_hi, float(extra.max()))
    if not sum(kept):
        x_lo, x_hi, y_lo, y_hi = -1.0, 1.0, -1.0, 1.0
    # a cell and a half of margin: the extreme points fall inside, at least one
    # whole cell from the border, so that an edge seen there still changes a
    # row's element count between two cells of the map (a border cell has no
    # neighbour beyond it, and the polygonal shadow map makes no critical
    # point there)
    pad_x = PAD_CELLS * (x_hi - x_lo + 1e-12) / max(resolution - 2 * PAD_CELLS, 1.0)
    pad_y = PAD_CELLS * (y_hi - y_lo + 1e-12) / max(resolution - 2 * PAD_CELLS, 1.0)
    return MapFrame(light.end0.copy(), u, e, w, light.length, (x_lo - pad_x, x_hi + pad_x),
                    (y_lo - pad_y, y_hi + pad_y), resolution)


def receiver_texel(frame: MapFrame, points: np.ndarray) -> float:
    """World size of a map cell at the median depth of the shaded points."""
    _, _, depth = frame.project(points, 0.5)
    return float(frame.texel_size(np.median(depth))) if len(points) else 0.0


def render_depth_map(caster: RayCaster, frame: MapFrame, s: float, with_ids: bool = False):
    """An ordinary shadow map from E(s): planar depth of the first hit per
    cell, ``[R, R]`` float32, ``inf`` where the ray hits nothing. With
    ``with_ids`` also the hit triangle per cell, ``[R, R]`` int32 (``-1``
    where nothing is hit): ``(depth, ids)``, for ``self_test = id``. Its
    work counts (``methods.work``): R x R texels, and the caster counts its
    R x R rays. The Dr.Jit kernel ``kernels.depth_maps.render_depth_maps``
    (which renders several maps in one go)."""
    from .kernels.depth_maps import render_depth_maps

    out = render_depth_maps(caster, frame, np.array([float(s)]), with_ids)
    return (out[0][0], out[1][0]) if with_ids else out[0]


def centre_map(caster: RayCaster, light, points: np.ndarray, resolution: int, self_test: str):
    """The filtering methods' one ordinary map from the light's centre, in a
    frame fitted to ``points``: ``(frame, depth, ids)``, ``ids`` the triangle
    per cell with ``self_test = id`` (else None)."""
    frame = fit_frame(light, points, resolution)
    if self_test == "id":
        depth, ids = render_depth_map(caster, frame, 0.5, with_ids=True)
    else:
        depth, ids = render_depth_map(caster, frame, 0.5), None
    return frame, depth, ids


@dataclass(frozen=True)
class DepthBias:
    """The depth bias of every map method: a point p (normal n) at planar
    depth ``d = q.w`` from E(s) (``q = p - E(s)``) is lit by a map cell whose
    stored depth is at least ``d - bias``, with

    ``per_direction``:  ``bias = cells * (dz_u + dz_e) + world``,
        ``dz_a = min(|n.a| |q| / |n.q|, MAX_BIAS_SLOPE) * (c_a d) * (d / |q|)``
    ``slope``:          ``bias = cells * max(c_u, c_e) d * (1 + min(tan theta, 20)) + world``

    (a = u, e the map's column and row axes; ``c_u = (x1 - x0) / R`` and
    ``c_e`` the cells' widths in the maps' tangent coordinates, so ``c_a d``
    is a cell's world width at depth d; theta the angle between n and
    E(s) - p).

    The per-direction term is the depth change of p's tangent plane across
    one cell. The ray through tangent coordinates (x, y) is ``E + z D``,
    ``D = x u + y e + w`` (``D.w = 1``: z is the planar depth), and meets
    the plane ``n.(X - p) = 0`` at ``z = n.q / n.D``. At p, ``D = q / d``, so
    ``dz/dx = -z (n.u) / (n.D) = -d^2 (n.u) / (n.q)`` and one cell (``c_u``
    in x) changes the depth by ``d^2 c_u |n.u| / |n.q| = (c_u d) (d / |q|)
    |n.u| / |n.q^|``: the cell's world width, times the cosine of the ray's
    angle off the maps' axis, times the plane's slope along that axis seen
    from the eye. Row axis the same with e. The stored depth was sampled at
    the cell's centre, at most half a cell from p in each axis, so the
    first-order change between them is at most ``(dz_u + dz_e) / 2``:
    ``cells = 1`` already covers it twice, ``cells = 1.5`` three times (the
    plane's depth along a row is not linear in x; the margin covers that
    away from grazing). Where the plane grazes the ray (``|n.q| -> 0``) the
    change grows without bound; each slope term is capped at
    ``MAX_BIAS_SLOPE`` (as the slope rule caps tan theta), so a grazing
    receiver may show acne there.

    A receiver that faces the eye (n along q) gets no slope term: the
    constant ``world`` (``bias_world`` x the scene's scale: one number for
    translated and scaled copies alike) covers what the tangent plane does
    not: float32 depths and hits (relative 6e-8, the caster works about the
    scene's centre), and the facets of a tessellated curved surface. The
    slope rule gives every point at least ``cells`` larger cell sides, which
    at low resolution can exceed the gap to a low blocker (the reason for
    the per-direction rule)."""

    rule: str = "slope"
    cells: float = 1.5
    world: float = 0.0  # world units

    def __post_init__(self):
        if self.rule not in BIAS_RULES:
            raise ValueError(f"depth bias rule {self.rule!r} is not one of {list(BIAS_RULES)}")

    @classmethod
    def of(cls, scene, bias_rule: str, bias: float, bias_world: float) -> "DepthBias":
        """From a method's render parameters (``BIAS_PARAMS``) on ``scene``."""
        return cls(bias_rule, float(bias), float(bias_world) * scene.scale)

    @classmethod
    def coerce(cls, bias) -> "DepthBias":
        """A ``DepthBias`` as is; a number as the slope rule with that many cells and no constant."""
        return bias if isinstance(bias, DepthBias) else cls("slope", float(bias), 0.0)


def depth_bias(frame: MapFrame, p: np.ndarray, normal: np.ndarray, s, depth: np.ndarray, bias) -> np.ndarray:
    """``DepthBias`` ``bias`` (or a number: the slope rule) at points p with
    normals ``normal`` and planar depths ``depth`` seen from E(s). Its one
    implementation is the kernels' (``kernels.depth_maps.Frame.depth_bias``);
    this evaluates it for numpy callers (the tests and studies; the
    polygonal shadow map takes ``larger_end_bias``)."""
    from .kernels.depth_maps import depth_bias as kernel_bias

    return kernel_bias(frame, p, normal, float(s), depth, bias)


def larger_end_bias(frame: MapFrame, p: np.ndarray, normal: np.ndarray, depth: np.ndarray, bias) -> np.ndarray:
    """``max(depth_bias(.., 0, ..), depth_bias(.., 1, ..))`` in one kernel
    (``kernels.depth_maps.larger_end_bias``): the margin of a test against
    both ends' maps."""
    from .kernels.depth_maps import larger_end_bias as kernel_larger

    return kernel_larger(frame, p, normal, depth, bias)


def slope_scaled_bias(frame: MapFrame, p: np.ndarray, normal: np.ndarray, s, depth: np.ndarray,
                      bias: float) -> np.ndarray:
    """The slope rule alone, ``bias * texel(depth) * (1 + min(tan(theta),
    20))``, theta the angle between the surface normal and the direction to
    E(s) (``depth_bias`` with ``DepthBias("slope", bias)``)."""
    return depth_bias(frame, p, normal, s, depth, DepthBias("slope", float(bias), 0.0))


def depth_test(frame: MapFrame, depth_map: np.ndarray, p: np.ndarray, normal: np.ndarray, s, bias,
               offset: tuple = (0.0, 0.0), ids: np.ndarray | None = None,
               own: np.ndarray | None = None, receiver_plane: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The ordinary shadow-map test of points p against the map of E(s),
    looked up ``offset`` = (columns, rows) cells away (scalars or per point):
    ``(lit, in_range)``. Taps outside the map count as lit. With the map's
    ``ids`` and the points' ``own`` triangles, a point's own triangle never
    shadows it (``self_test = id``); every other record still gets the
    bias. With ``receiver_plane``, a tap off the point compares the depth of
    the point's tangent plane at the tap cell's centre (receiver-plane
    depth bias, Isidoro 2006; capped at ``MAX_TAN`` times the tap's lateral
    distance), not the point's. The Dr.Jit kernel
    ``kernels.depth_maps.depth_test``, one lane a point; the map methods'
    filters run the same tap test in loops of their own
    (``kernels.depth_maps``)."""
    from .kernels.depth_maps import depth_test as kernel_test

    return kernel_test(frame, depth_map, p, normal, float(s), bias, offset, ids, own, receiver_plane)
