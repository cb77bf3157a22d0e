"""The Tanaka-Takahashi cylindrical buffer (Tanaka & Takahashi 1995, "Fast
shadowing algorithm for linear light sources"; report §3.2): the light
buffer's sectors cut again by bands into sections, the triangles cut by a
cylindrical scan conversion into pieces stored in the sections they can
shadow, and five bounding-volume tests that reduce a point's candidates
before the exact light clipping of the survivors. Like the linear light
buffer it only prunes work: it equals exact clipping (tested to 1e-9).

Coordinates. About the light's axis u (from end0 E0, length L), a point y
has the angle theta around the axis (the light buffer's frame), the distance
rho to the axis' line and the coordinate t along it; in the half-plane
through the axis that holds y, its angles from u seen from the ends are
``a0 = atan2(rho, t)`` and ``a1 = atan2(rho, t - L)`` (a0 <= a1), and from
the light's centre ``psi = atan2(rho, t - L/2)`` (a0 <= psi <= a1).

What can shadow a point x: only the light triangle (x, E0, E1). It lies in
x's half-plane, and in that half-plane it is exactly the intersection of
the wedge at E0 between u and x (``a0 <= a0(x)``) and the wedge at E1
between -u and x (``a1 >= a1(x)``).

Sections. ``sectors`` half-planes through the axis split space into wedges
(theta, as the light buffer's sectors); ``bands`` split each wedge by psi,
the angle at the light's centre, into ``[k pi/B, (k+1) pi/B]``: inside one
sector the surfaces psi = const are flaps rotating, in the plane with the
light, about its centre. The seed (its Fig. 7 is not in our copy) says only
that a band is "bounded by a pair of flaps rotating in the plane with the
linear light source"; we chose the pair so that a band's shadowing region
is bounded by two flaps: every x of band k has ``a0(x) <= (k+1) pi/B`` and
``a1(x) >= k pi/B``, so its occluders lie between the end-0 flap at
(k+1) pi/B and the end-1 flap at k pi/B.

Cylindrical scan conversion. Each triangle is clipped, in numpy, to the
wedge of every sector its angular span meets (Sutherland-Hodgman against the
two half-planes, each widened by ``ANGLE_SLACK``): the pieces are the
triangles and trapezia of a scan conversion whose scan lines are the sector
planes (a pentagon where a vertex lies inside the wedge and both planes cut
the triangle; with ``sectors <= 2`` a wedge is not convex and the triangle
is its own piece). A piece keeps its parent triangle's id and its
cylindrical bounds, widened outward by ``SLACK`` (relative to the scene's
extent) and ``ANGLE_SLACK``: the theta arc, t_min/t_max, rho_min (the
distance from the axis to its projection along u, 0 when that projection
holds the axis) and rho_max, and from them ``a0_min = atan2(rho_min,
t_max)`` and ``a1_max = atan2(rho_min, t_min - L)`` (lower and upper
bounds of a0 and a1 over the piece's (t, rho) box: atan2(rho, t) falls as
t rises, and rises with rho where t > 0; where the corner's t is negative,
``a0_min`` takes rho_max, and where ``t_min - L`` is positive, ``a1_max``
takes rho_max).
A piece is stored in the bands k of its sector with ``a0_min <= (k+1)
pi/B`` and ``a1_max >= k pi/B``: a contiguous range, never empty.

The five bounding-volume tests, one lane a point in the render's kernel
(``methods.kernels.tanaka_takahashi``), each on the piece's cylindrical
bounds against the point's coordinates, each necessary for a piece to hold
a point of x's light triangle (derived from the seed's "five bounding-
volumes formulas", which it does not list; ours are the five faces of the
light triangle's cylindrical bound):

1. **half-plane** (theta): the piece's theta arc holds theta(x). Rejects
   pieces of x's sector that lie beside x's half-plane.
2. **radius** (rho): ``rho_min <= h(x)``. Rejects pieces farther from the
   light's line than x (behind x, seen from the light): no point of the
   light triangle is farther from the line than x.
3. **slab** (t): the piece's t range meets ``[min(0, t(x)), max(L,
   t(x))]``. Rejects pieces beyond both the light's end and x along the axis.
4. **end-0 flap**: ``a0_min <= a0(x)``. Rejects pieces beyond the flap from
   E0 through x (outside the light triangle's angle at E0).
5. **end-1 flap**: ``a1_max >= a1(x)``. Rejects pieces beyond the flap from
   E1 through x (outside its angle at E1).

The point's own triangle (every piece of it) is left out, as in exact
clipping. Points within ``H_EPS`` of the light's line get the clipping's
on-line limit, whose occluders (the crossings of the line through x along
u) are not inside x's light triangle: they skip the five tests (their
section's list still holds every such crossing: it has x's theta, and
rho = h(x) below every band bound). A survivor is clipped exactly: the
pair test of its PARENT triangle by the clipping kernel (x's half-plane
meets the triangle only inside the piece of x's sector, so the interval is
the piece's; clipping the parent keeps the clipping's own rules, the
in-plane mask and the own-triangle rule, per triangle and rounds no cut
vertices); the union is the clipping kernel's.

Counts: ``pair_tests`` are the survivors' pair tests (``methods.work``);
``texels`` the S x B sections written; the rendering stage's detail gives
the pieces listed per point (``candidates_per_point``) and what each test
rejected."""

from __future__ import annotations

import numpy as np

from ..clipping import BETA_MIN, H_EPS, _own, concatenate
from ..in_plane import light_line_in_plane
from ..interface import MAX_CHUNK_PAIRS, Context, Method, Param, ParameterError
from ..kernels import LANES, upload
from ..kernels import clipping as clip_kernel
from ..kernels import tanaka_takahashi as kernel
from ..registry import register
from ..segments import Segments, blocks, expand_ranges
from ..shading import Shading, shade_segments
from ..work import count as count_work
from .light_buffer import ANGLE_SLACK, axis_frame, sector_spans

# Outward widening of every bound: angles in radians, lengths relative to the scene's extent. Bounds are
# formed in float64 from the same inputs as the kernel's point coordinates; 1e-9 is ~1e7 ulps.
SLACK = 1e-9
MAX_VERTICES = 5  # a triangle clipped to a wedge of two half-planes


def cylindrical(light, points: np.ndarray):
    """``(t, p1, p2)``: the coordinate along the axis from end0 and the two
    across it (the light buffer's frame), for points ``[..., 3]``."""
    u, e1, e2 = axis_frame(light)
    rel = points - light.end0
    return rel @ u, rel @ e1, rel @ e2


def _clip_half_plane(poly: np.ndarray, n: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Sutherland-Hodgman: the convex polygons ``poly [N, M, 3]`` (counts
    ``n``; coordinates t, p1, p2) clipped to ``a p1 + b p2 >= 0``. Returns
    ``[N, M + 1, 3]`` and the new counts."""
    N, M = poly.shape[:2]
    idx = np.arange(M)
    f = a[:, None] * poly[..., 1] + b[:, None] * poly[..., 2]
    nxt = (idx[None, :] + 1) % np.maximum(n, 1)[:, None]
    valid = idx[None, :] < n[:, None]
    fj = np.take_along_axis(f, nxt, 1)
    pj = np.take_along_axis(poly, nxt[..., None], 1)
    inside, inside_j = f >= 0.0, fj >= 0.0
    keep = valid & inside
    cross = valid & (inside != inside_j)
    lam = np.where(cross, f / np.where(cross, f - fj, 1.0), 0.0)
    q = poly + lam[..., None] * (pj - poly)
    emit = np.stack([keep, cross], 2).reshape(N, 2 * M)
    pts = np.stack([poly, q], 2).reshape(N, 2 * M, 3)
    pos = np.cumsum(emit, 1) - 1
    out = np.zeros((N, M + 1, 3))
    rows = np.broadcast_to(np.arange(N)[:, None], emit.shape)
    out[rows[emit], pos[emit]] = pts[emit]
    return out, emit.sum(1)


def _rho_min(p1: np.ndarray, p2: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Distance from the axis (the 2-D origin) to the convex polygons
    ``(p1, p2) [N, M]`` (padded with their first vertex): 0 when the
    polygon holds the origin (or is degenerate), else the nearest edge."""
    M = p1.shape[1]
    q1, q2 = np.roll(p1, -1, 1), np.roll(p2, -1, 1)
    crs = p1 * q2 - p2 * q1
    holds = np.all(crs >= 0.0, 1) | np.all(crs <= 0.0, 1)
    d1, d2 = q1 - p1, q2 - p2
    ll = d1 * d1 + d2 * d2
    s = np.clip(np.where(ll > 0, -(p1 * d1 + p2 * d2) / np.where(ll > 0, ll, 1.0), 0.0), 0.0, 1.0)
    dist = np.hypot(p1 + s * d1, p2 + s * d2).min(1)
    del M
    return np.where(holds, 0.0, dist)


def build_buffer(light, triangles: np.ndarray, sectors: int, bands: int, scale: float):
    """The cylindrical buffer: ``(offsets [S*B + 1], ids, bounds)``, the
    section lists (section ``s * B + b``) of piece ids and, per piece, its
    parent triangle and widened cylindrical bounds (module docstring), with
    ``polygons [N, 5, 3]`` its vertices in ``(t, p1, p2)`` (``vertices`` of
    them; the rest repeat the first)."""
    t, p1, p2 = cylindrical(light, triangles)  # [T, 3] each
    first, count = sector_spans(p1, p2, sectors)
    parent, sector = expand_ranges(first, count)
    sector = np.mod(sector, sectors)
    poly = np.zeros((len(parent), MAX_VERTICES, 3))
    poly[:, :3] = np.stack([t[parent], p1[parent], p2[parent]], 2)
    n = np.full(len(parent), 3)
    if sectors >= 3:  # a wedge under pi + slack is convex: clip to it
        width = 2 * np.pi / sectors
        lo = sector * width - ANGLE_SLACK
        hi = (sector + 1) * width + ANGLE_SLACK
        poly3, n = _clip_half_plane(poly[:, :3], n, -np.sin(lo), np.cos(lo))  # left of the lower boundary
        poly4, n = _clip_half_plane(poly3, n, np.sin(hi), -np.cos(hi))  # right of the upper one
        poly = poly4
        keep = n > 0
        parent, sector, poly, n = parent[keep], sector[keep], poly[keep], n[keep]
    M = poly.shape[1]
    pad = np.arange(M)[None, :] >= n[:, None]
    poly = np.where(pad[..., None], poly[:, :1], poly)  # unused slots: the first vertex
    pt, q1, q2 = poly[..., 0], poly[..., 1], poly[..., 2]
    eps = SLACK * max(scale, 1e-300)
    t_min, t_max = pt.min(1) - eps, pt.max(1) + eps
    rho = np.hypot(q1, q2)
    rho_max = rho.max(1) + eps
    rho_min = np.maximum(_rho_min(q1, q2, n) - eps, 0.0)
    phi = np.arctan2(q2, q1)
    rel = np.mod(phi - phi[:, :1] + np.pi, 2 * np.pi) - np.pi
    theta_lo = np.mod(phi[:, 0] + rel.min(1) - ANGLE_SLACK, 2 * np.pi)
    theta_span = rel.max(1) - rel.min(1) + 2 * ANGLE_SLACK
    theta_span = np.where(rho_min > 0.0, theta_span, 4 * np.pi)  # near or around the axis: every theta
    # the box's corners: atan2(rho, t) falls as t rises; it rises with rho where t > 0, falls where t < 0
    a0_min = np.arctan2(np.where(t_max > 0.0, rho_min, rho_max), t_max) - ANGLE_SLACK
    a1_max = np.arctan2(np.where(t_min - light.length < 0.0, rho_min, rho_max), t_min - light.length) + ANGLE_SLACK
    dpsi = np.pi / bands
    band_lo = np.clip(np.ceil(a0_min / dpsi).astype(np.int64) - 1, 0, bands - 1)
    band_hi = np.clip(np.floor(a1_max / dpsi).astype(np.int64), 0, bands - 1)
    piece, band = expand_ranges(band_lo, band_hi - band_lo + 1)
    cell = sector[piece] * bands + band
    order = np.argsort(cell, kind="stable")
    offsets = np.zeros(sectors * bands + 1, dtype=np.int64)
    np.cumsum(np.bincount(cell, minlength=sectors * bands), out=offsets[1:])
    bounds = {"parent": parent, "sector": sector, "vertices": n, "polygons": poly, "theta_lo": theta_lo, "theta_span": theta_span,
              "rho_min": rho_min, "rho_max": rho_max, "t_min": t_min, "t_max": t_max, "a0_min": a0_min,
              "a1_max": a1_max}
    return offsets, piece[order].astype(np.int64), bounds


# Sections at most: the section offsets are 8 bytes each (32 MiB at the cap).
MAX_SECTIONS = 1 << 22
# The build's memory (estimated_bytes): a piece's clipping temporaries (~10 arrays of up to 10 vertices x 3
# float64), a section entry's int64 arrays (expand_ranges' two, the cell, its sort order, the ids, the
# device copy). Measured (tracemalloc's peak of build_buffer, numpy's allocations): 0.42-0.67 of this
# estimate on complexity_100352 at 360 x 16 and 1440 x 64, fig18b 360 x 16, fig20 360 x 64, clutter_1800
# 4096 x 256 (136 MiB, 297 MiB, 0.6 MiB, 7.3 MiB, 95 MiB).
PIECE_BYTES = 1024
ENTRY_BYTES = 48


@register
class TanakaTakahashiBuffer(Method):
    name = "tanaka_takahashi_buffer"
    quality_param = "sectors"
    title = "Tanaka-Takahashi cylindrical buffer"
    citation = "Tanaka & Takahashi 1995; report §3.2"
    analytic = True
    params = (
        Param("sectors", 360, "build", "sectors around the light's axis (half-planes through it; the light "
              "buffer's, finer: its lists are cheaper to walk)", int,
              minimum=1, maximum=1 << 16),
        Param("bands", 16, "build", "bands in each sector (the angle at the light's centre, 0..pi)", int,
              minimum=1, maximum=1 << 12),
        Param("chunk_pairs", 1 << 20, "render", "point x listed-piece pairs per vectorized block "
              "(memory against speed; no effect on the result)", int, minimum=1, maximum=MAX_CHUNK_PAIRS),
    )
    build_stages = ("cylindrical buffer",)
    render_stages = ("rendering", "shading")

    @classmethod
    def resolve_params(cls, given: dict | None) -> tuple[dict, dict]:
        build, render = super().resolve_params(given)
        if build["sectors"] * build["bands"] > MAX_SECTIONS:
            raise ParameterError(f"method {cls.name!r}, parameters 'sectors' x 'bands': {build['sectors']} x "
                                 f"{build['bands']} = {build['sectors'] * build['bands']:,} sections, more than "
                                 f"{MAX_SECTIONS:,} (the section offsets alone would take "
                                 f"{8 * build['sectors'] * build['bands'] / 2**20:,.0f} MiB)")
        return build, render

    @classmethod
    def estimated_bytes(cls, scene, params: dict) -> int:
        """The build's peak, bounded from the sector spans (O(T)): up to
        ``PIECE_BYTES`` a piece (the clipping's temporaries) and
        ``ENTRY_BYTES`` a section entry, as if every piece spanned every band."""
        if len(scene.triangles) == 0:
            return 0
        _, p1, p2 = cylindrical(scene.light, scene.triangles)
        pieces = int(sector_spans(p1, p2, params["sectors"])[1].sum())
        return pieces * (PIECE_BYTES + ENTRY_BYTES * params["bands"])

    def build(self, ctx: Context) -> None:
        scene = ctx.scene
        sectors, bands = self.build_params["sectors"], self.build_params["bands"]
        with ctx.stage("cylindrical buffer") as stage:
            count_work(texels=sectors * bands)
            self.offsets, self.ids, self.bounds = build_buffer(scene.light, scene.triangles, sectors, bands,
                                                               scene.scale)
            del self.bounds["polygons"]  # the pieces' vertices: only their bounds are kept
            self.can_hide = ~light_line_in_plane(scene.light, scene.triangles)
            self.device = self.device_buffer(scene)  # the buffer on the device, once (the same layout as kept)
            kept = ("parent", "theta_lo", "theta_span", "rho_min", "t_min", "t_max", "a0_min", "a1_max")
            stage.bytes = self.offsets.nbytes + self.ids.nbytes + sum(self.bounds[k].nbytes for k in kept)
            listed = np.diff(self.offsets)
            shapes = np.bincount(self.bounds["vertices"], minlength=MAX_VERTICES + 1)
            stage.detail = {"pieces": int(len(self.bounds["parent"])), "sections": sectors * bands,
                            "section_entries": int(listed.sum()), "section_max": int(listed.max()),
                            "section_mean": float(listed.mean()),
                            "pieces_by_vertices": {str(k): int(shapes[k]) for k in range(3, MAX_VERTICES + 1)}}

    def render(self, ctx: Context, chunk_pairs: int) -> Shading:
        scene, gb = ctx.scene, ctx.gbuffer
        with ctx.stage(self.render_stage) as stage:
            visible, counts = self.visible_segments(scene, gb.position, gb.triangle, chunk_pairs)
            stage.bytes = visible.nbytes
            points = max(1, len(gb.position))
            stage.detail = counts | {"candidates_per_point": counts["listed"] / points,
                                     "pair_tests_per_point": counts["pairs"] / points}
        with ctx.stage("shading") as stage:
            shading = shade_segments(scene, gb, visible)
            stage.bytes = shading.radiance.nbytes + shading.irradiance.nbytes
        return shading

    def device_buffer(self, scene):
        """The buffer on the device (built once, in the build stage):
        ``(LightFrame, Axis, Pieces)``."""
        _, e1, e2 = axis_frame(scene.light)
        sectors, bands = self.build_params["sectors"], self.build_params["bands"]
        pieces = kernel.Pieces(scene.triangles, self.can_hide, self.offsets, self.ids, self.bounds)
        return (clip_kernel.LightFrame(scene.light, H_EPS, BETA_MIN), kernel.Axis(e1, e2, sectors, bands), pieces)

    def visible_segments(self, scene, x: np.ndarray, own: np.ndarray, chunk_pairs: int = 1 << 20,
                         bounding_tests: bool = True):
        """Exact visible segments of the points ``x`` (own triangles ``own``)
        through the buffer, and the counts (``listed``, each test's
        rejections, ``pairs``, ``occluding_pairs``). Points go in blocks of
        consecutive points whose lists hold at most ``chunk_pairs`` pieces
        (at least one point, at most ``LANES``): each point's section comes
        from a first kernel (``kernels.tanaka_takahashi.sections``)."""
        points = len(x)
        counts = {"listed": 0, **{name: 0 for name in kernel.TESTS}, "pairs": 0, "occluding_pairs": 0}
        if len(self.ids) == 0 or points == 0:
            return Segments.full(points), counts
        if getattr(self, "device", None) is None:
            self.device = self.device_buffer(scene)
        lf, ax, pieces = self.device
        x_dr, own_dr = upload(x, "v3"), upload(_own(own), "u32")
        listed = kernel.listed(lf, ax, pieces, x_dr)
        parts = []
        for first, stop in blocks(listed, chunk_pairs):
            for p0 in range(first, stop, LANES):
                lanes = min(LANES, stop - p0)
                hits, c = kernel.clip_block(lf, ax, pieces, x_dr, own_dr, p0, lanes,
                                            bounding_tests=bounding_tests, longest=int(listed[p0:p0 + lanes].max()))
                seg_point, t0, t1 = clip_kernel.union_complement(hits)
                parts.append((p0, Segments(seg_point, t0, t1, lanes)))
                counts["occluding_pairs"] += hits.found
                for k, v in c.items():
                    counts[k] += v
        count_work(pair_tests=counts["pairs"])
        return concatenate(parts, points), counts
