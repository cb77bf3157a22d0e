"""Polygon sampling: N points on the polygon light, stratified over its
area, each shaded as a Lambertian point light of intensity L (A/N)
cos(theta) (its stratum's area in place of A/N: below) (the point-light analogue of Verbeck & Greenberg 1984 for
polygon lights, seed §2.1-2.2). Unshadowed, as every polygon-light method
(README "The model"); the full integrand, diffuse and specular, both clips
of the shared model in its max(0, .) (``methods.kernels.polygon_points``).

The pattern (``polygon_samples``): the ear-clipping triangles share the N
points, one each (when N is at least their number) and the rest in
proportion to their areas (largest remainders; with fewer points than
triangles, the smallest get none and their light is missed). A triangle's
N_t points fill N_t equal-area strata of the unit square (``rows =
round(sqrt N_t)`` rows of heights n_i/N_t holding n_i = floor or ceil of
N_t/rows cells of width 1/n_i: near-square cells of area exactly 1/N_t for any
N_t) mapped area-preservingly onto the triangle by Shirley's square-to-
triangle map (barycentrics 1 - sqrt(s), t sqrt(s)); each light point stands
for its stratum's area a_t/N_t (A/N up to the rounding of the allocation).
``uniform`` puts each point at its cell's centre (deterministic: a midpoint
rule, whose error for a smooth integrand falls like 1/N); ``stratified`` at one
random position per cell (``seed``), the same pattern for every pixel.

Work (``shading_evaluations``): one per (point, light point) pair."""

from __future__ import annotations

import numpy as np

from ..interface import Context, Method, Param
from ..kernels import polygon_points
from ..polygon_shading import material_terms, polygon_outputs
from ..registry import register
from ..shading import Shading, ShadingWork

PLACEMENTS = ("uniform", "stratified")


def strata(points: int, placement: str, seed: int) -> np.ndarray:
    """``[N, 2]`` positions in the unit square, one in each of N equal-area cells (module doc)."""
    if placement not in PLACEMENTS:
        raise ValueError(f"unknown placement {placement!r} (known: {', '.join(PLACEMENTS)})")
    rows = max(1, int(round(np.sqrt(points))))
    per_row = np.full(rows, points // rows)
    per_row[: points % rows] += 1
    jitter = np.random.default_rng(seed).random((points, 2)) if placement == "stratified" else np.full((points, 2), 0.5)
    out, k, v0 = np.empty((points, 2)), 0, 0.0
    for n_i in per_row:
        height = n_i / points
        j = np.arange(n_i)
        out[k:k + n_i, 0] = (j + jitter[k:k + n_i, 0]) / n_i
        out[k:k + n_i, 1] = v0 + height * jitter[k:k + n_i, 1]
        k, v0 = k + n_i, v0 + height
    return np.clip(out, 0.0, 1.0)


def allocation(areas: np.ndarray, points: int) -> np.ndarray:
    """Points per triangle: one each (when there are at least as many points as triangles), the rest in
    proportion to the areas by largest remainders."""
    areas = np.asarray(areas, np.float64)
    base = np.ones(len(areas), dtype=np.int64) if points >= len(areas) else np.zeros(len(areas), dtype=np.int64)
    rest = points - int(base.sum())
    quota = rest * areas / areas.sum()
    extra = np.floor(quota).astype(np.int64)
    order = np.argsort(-(quota - extra), kind="stable")
    extra[order[: rest - int(extra.sum())]] += 1
    return base + extra


def polygon_samples(light, points: int, placement: str = "uniform", seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(q [N, 3], weight [N])``: light points on the polygon ``light``, one per equal-area stratum of its
    triangle, and the area each stands for (module doc; the weights sum to the light's area)."""
    tris = light.triangles()
    areas = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    counts = allocation(areas, points)
    rng_seeds = np.random.SeedSequence(seed).spawn(len(tris))
    q, w = [], []
    for tri, area, n_t, ss in zip(tris, areas, counts, rng_seeds):
        if n_t == 0:
            continue
        uv = strata(int(n_t), placement, int(ss.generate_state(1)[0]))
        root = np.sqrt(uv[:, 0])
        b0, b1 = 1.0 - root, uv[:, 1] * root
        q.append(b0[:, None] * tri[0] + b1[:, None] * tri[1] + (1.0 - b0 - b1)[:, None] * tri[2])
        w.append(np.full(n_t, area / n_t))
    return np.concatenate(q), np.concatenate(w)


@register
class PolygonSampling(Method):
    name = "polygon_sampling"
    title = "polygon sampling (N stratified point lights on the polygon)"
    citation = "Verbeck & Greenberg 1984 (their point lights on an area light); report §2.1-2.2"
    light_kinds = ("polygon",)
    segment_shading = False  # shades point samples: no specular rule (methods.interface.SHADING_PARAMS)
    quality_param = "points"
    params = (
        Param("points", 64, "render", "number of point lights N on the polygon, one per equal-area stratum",
              int, minimum=1, maximum=65536),
        Param("placement", "uniform", "render", "uniform (each stratum's centre) | stratified (one random "
              "position per stratum, the same pattern for every pixel)", str, choices=PLACEMENTS),
        Param("seed", 0, "render", "random seed of the stratified placement", int, minimum=0),
    )

    def render(self, ctx: Context, points: int, placement: str, seed: int) -> Shading:
        scene, gb = ctx.scene, ctx.gbuffer
        with ctx.stage(self.render_stage) as stage:
            light = scene.light
            samples, weights = polygon_samples(light, points, placement, seed)
            stage.bytes = samples.nbytes + weights.nbytes
            _, _, n_exp = material_terms(scene, gb)
            D, S, visibility = polygon_points.shade(light, samples, weights, gb.position, gb.normal, gb.view, n_exp)
            work = ShadingWork(diffuse_segments=gb.count * points, specular_evaluations=0)
            return polygon_outputs(scene, gb, D, S, visibility, work)
