"""The linear light buffer (Poulin & Amanatides 1990): space around the
light's axis is cut into angular sectors; each sector lists the triangles
that meet its wedge. A point is clipped only against its sector's list,
with the same exact clipping as ``exact``: the buffer prunes work and
changes no result.

A point's occluders lie in the half-plane through the axis that contains
the point, so they are all in the point's sector. A triangle's angular span
around the axis is the arc of its vertex angles (under pi, for a triangle
whose projection along the axis misses the axis) or every sector (when the
projection contains the axis).

The clipping of each point by its sector's list is exact clipping's kernel
(``methods.clipping.clip_visible_segments``: one lane a point, a loop over
its list); the lane finds the point's sector itself
(``methods.kernels.clipping.SectorLists``: its angle about the axis,
``atan2`` in ``axis_frame``'s (e1, e2), wrapped to [0, 2 pi); Dr.Jit's
atan2 is within a few ulps of numpy's, which ``ANGLE_SLACK`` covers), so
the render forms no per-point array in numpy (at 512^2 the numpy sector
lookup was a quarter of the stage: OpenBLAS's threaded matrix-vector
products alone 16 ms on 197 k points against 0.1 ms on 49 k; the numpy
formula is the tests' oracle now, ``tests/test_light_buffer.py``). The
sector lists themselves are built in numpy (O(S + T))."""

from __future__ import annotations

import numpy as np

from ..clipping import bounding_spheres, clip_visible_segments
from ..interface import MAX_CHUNK_PAIRS, Context, Method, Param
from ..kernels.clipping import SectorLists
from ..registry import register
from ..segments import expand_ranges
from ..shading import Shading, shade_segments
from ..work import count as count_work

# Angular slack on each side of a triangle's span: sector lookups of points
# exactly on a boundary never miss a candidate to rounding.
ANGLE_SLACK = 1e-9


def axis_frame(light) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u = light.axis
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, a)
    e1 /= np.linalg.norm(e1)
    return u, e1, np.cross(u, e1)


def sector_spans(px: np.ndarray, py: np.ndarray, sectors: int) -> tuple[np.ndarray, np.ndarray]:
    """Each triangle's span of sectors, from its vertices projected along
    the light's axis (``px, py``: ``[T, 3]``): the first sector (unwrapped)
    and the count, every sector where the projection holds the axis."""
    phi = np.arctan2(py, px)
    # does the projected triangle contain the axis (the 2-D origin)?
    cross = [px[:, i] * py[:, (i + 1) % 3] - py[:, i] * px[:, (i + 1) % 3] for i in range(3)]
    contains = ((cross[0] >= 0) & (cross[1] >= 0) & (cross[2] >= 0)) | \
               ((cross[0] <= 0) & (cross[1] <= 0) & (cross[2] <= 0))
    rel_phi = np.mod(phi - phi[:, :1] + np.pi, 2 * np.pi) - np.pi  # wrap to (-pi, pi] around vertex 0
    start = np.mod(phi[:, 0] + rel_phi.min(axis=1) - ANGLE_SLACK, 2 * np.pi)
    span = rel_phi.max(axis=1) - rel_phi.min(axis=1) + 2 * ANGLE_SLACK
    width = 2 * np.pi / sectors
    first = np.floor(start / width).astype(np.int64)
    last = np.floor((start + span) / width).astype(np.int64)
    count = np.where(contains, sectors, np.minimum(last - first + 1, sectors))
    return np.where(contains, 0, first), count


def sector_lists(light, triangles: np.ndarray, sectors: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR candidate lists: ``offsets [S+1]``, ``triangle ids``. The
    buffer's cells are its sectors: ``S`` texels written (``methods.work``)."""
    count_work(texels=sectors)
    _, e1, e2 = axis_frame(light)
    rel = triangles - light.end0  # [T, 3, 3]
    first, count = sector_spans(rel @ e1, rel @ e2, sectors)  # the projection along the axis, [T, 3]
    tri, sector = expand_ranges(first, count)
    sector = np.mod(sector, sectors)
    order = np.lexsort((tri, sector))
    offsets = np.zeros(sectors + 1, dtype=np.int64)
    np.cumsum(np.bincount(sector, minlength=sectors), out=offsets[1:])
    return offsets, tri[order].astype(np.int64)


@register
class LightBuffer(Method):
    name = "light_buffer"
    quality_param = "sectors"
    title = "linear light buffer"
    citation = "Poulin & Amanatides 1990; report §3.2, Table 2"
    analytic = True
    params = (
        Param("sectors", 36, "build", "angular sectors around the light's axis (Table 2 used 36)", int,
              minimum=1, maximum=1 << 16),
        Param("sphere_cull", True, "render", "also reject a sector's candidates whose bounding sphere misses "
              "the plane through the point and the light (a bounding-volume test in the spirit of Tanaka & "
              "Takahashi's; no effect on the result)", bool),
        Param("chunk_pairs", 1 << 20, "render", "point x candidate pairs clipped per vectorized block "
              "(memory against speed; no effect on the result)", int, minimum=1,
              maximum=MAX_CHUNK_PAIRS),
    )
    build_stages = ("light buffer",)
    render_stages = ("rendering", "shading")

    def build(self, ctx: Context) -> None:
        with ctx.stage("light buffer") as stage:
            self.offsets, self.candidates = sector_lists(ctx.scene.light, ctx.scene.triangles,
                                                         self.build_params["sectors"])
            self.centre, self.radius = bounding_spheres(ctx.scene.triangles)
            stage.bytes = self.offsets.nbytes + self.candidates.nbytes + self.centre.nbytes + self.radius.nbytes
            counts = np.diff(self.offsets)
            stage.detail = {"candidates_total": int(counts.sum()), "candidates_max": int(counts.max()),
                            "candidates_mean": float(counts.mean())}

    def render(self, ctx: Context, sphere_cull: bool, chunk_pairs: int) -> Shading:
        scene, gb = ctx.scene, ctx.gbuffer
        with ctx.stage(self.render_stage) as stage:
            # each point's candidates: its sector's list, the sector found in the lane (SectorLists:
            # the formula of angles() above), clipped by the exact clipping's kernel
            # (methods.clipping.clip_visible_segments: one lane a point, its loop over the list)
            _, e1, e2 = axis_frame(scene.light)
            lists = SectorLists(self.offsets, self.candidates, scene.light.end0, e1, e2)
            visible, counts = clip_visible_segments(scene.light, gb.position, scene.triangles, gb.triangle,
                                                    lists, sphere_cull, chunk_pairs, (self.centre, self.radius))
            stage.bytes = visible.nbytes
            stage.detail = {"sector_pairs": counts["visited"], "clipped_pairs": counts["candidate_pairs"],
                            "occluding_pairs": counts["occluding_pairs"]}
        # the shared shading apart, so that Table 2's comparison can be made on the visibility work alone
        with ctx.stage("shading") as stage:
            shading = shade_segments(scene, gb, visible)
            stage.bytes = shading.radiance.nbytes + shading.irradiance.nbytes
        return shading
