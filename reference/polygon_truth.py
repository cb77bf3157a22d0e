"""Pixel-centre ground truth for a polygon light (issue 26; the shared
model: unshadowed, the polygon seen only from its emitting side).

The pixel-centre rays and their hits, the replicates and the per-pixel
reductions are the line truth's (``reference.truth``: ``PixelRays``,
``run_replicates``); only a lane's sample differs. The light is Mitsuba's
own ``area`` emitter on the triangulated polygon, in scenes that hold the
light alone (``reference.convert.polygon_light_scenes``), so no surface
occludes it and the camera's rays do not meet it.

One lane (one of ``spp``) takes two samples at the hit x of its pixel's
centre ray, combined by multiple importance sampling with the power
heuristic (``_heuristic``; densities in solid angle):

- **emitter**: ``sample_direction`` of the area emitter on x's side (a
  uniform point on the polygon's area, pdf converted to solid angle;
  ``test_visibility`` off: nothing occludes), the Phong plugin's ``eval``
  (which holds the receiver's cosine) and ``pdf``;
- **BSDF**: the Phong plugin's ``sample`` (its cosine / Phong-lobe
  mixture), the ray traced against the light's scene only; on a hit from
  the emitting side the emitter's ``eval`` and ``pdf_direction``.

Inside a replicate a pixel's M lanes are jittered strata of the unit
square, an r x c grid (``grid``: r the largest divisor of M up to
sqrt(M), the finer axis on the coordinate Mitsuba's mesh reuses to pick a
triangle), for both strategies' 2-D samples; the warps map the square to
the polygon's area (or the lobe) preserving measure, so every lane's sample
is uniform on its stratum's image and a replicate stays unbiased whatever
the grid. The BSDF's choice between its cosine and Phong lobes is
stratified too (``_picks``): a random pick was the largest noise on a
highlight (per-sample relative sd 0.9 at exponent 1000). ``lobe_sampling =
False`` keeps the emitter strategy alone (weight 1).

Outputs per lane: ``radiance`` (the MIS sum), ``irradiance`` (the emitter
sample's weight times ``max(0, n . w)``: ``L * D`` estimated), and
``visibility`` (the emitter sample's point, uniform on the polygon's area:
1 where it lies above x's tangent plane, x on the emitting side).

``resolution`` is the line truth's rule, ``RESOLUTION_SAMPLES`` times the
pixel's largest sample over spp, with each emitter sample's magnitude taken
as if its point lay above x's horizon (the analogue of the line truth's
"were it unoccluded": a polygon that barely rises above the horizon can be
missed by all of a pixel's samples, which then agree on 0). The integrands
are discontinuous (the horizon, a BSDF ray that meets or misses an edge),
so replicates can agree by chance where few strata straddle a jump. Where
a pixel's integrand is smooth the rule is a floor of about 2 / spp of the
largest sample, near the stratified spread itself at 1024 spp (median
ratio 0.6 to 1.0 on the test scenes): it halves the t-tests' power there,
yet a reference 2% too bright puts 7% of the pixel-channels beyond
|t| = 4 (``tests/test_polygon_truth.py``).

The hard case: a lobe of exponent 1000 whose tail meets the light's edge
puts a contribution of order one in a region that both strategies reach
about once per 1000 samples (inferred from the pixel's variance at 8192
spp); where all of a pixel's samples miss it, its
mean is low and its replicates do not show it. Over four seeds of fig03 and
fig04 at 32^2, 1024 spp, one pixel of fig04 came out 13% low at |t| = 5.3;
none at 4096 spp (the paper matrix's).

Measured (one process on the 2-core machine under load, a star light over
a glossy floor at 64^2, ``kd = ks = 0.5``; the noise floor is the mean
relative standard error of the radiance over lit pixels): at 256 spp
1.9%, 2.3%, 3.1%, 2.6% for exponents 1, 10, 100, 1000; at 4096 spp 0.23%,
0.28%, 0.41%, 0.35%, about 1 s per 1000 spp at 64^2.
"""

from __future__ import annotations

import math
import time

import drjit as dr
import numpy as np

from methods.interface import ParameterError
from methods.mitsuba_backend import mitsuba
from methods.scene import Scene

from .convert import mitsuba_scene, polygon_light_scenes
from .truth import (DEFAULT_SAMPLER, POLYGON_REPLICATES, PixelRays, Truth, _shading_frame, light_sampling,
                    opaque_point, replicate_count, run_replicates)

STRATEGIES = ("mis", "emitter", "bsdf")
# the largest float32 below 1: a stratum's jittered coordinate never reaches 1.0
_BELOW_ONE = float(np.nextafter(np.float32(1.0), np.float32(0.0)))


def grid(per_batch: int) -> tuple[int, int]:
    """``(rows, cols)`` of a pixel's strata: rows the largest divisor of ``per_batch`` not above its root."""
    rows = max(r for r in range(1, math.isqrt(per_batch) + 1) if per_batch % r == 0)
    return rows, per_batch // rows


def polygon_prebuilt(scene: Scene, per_batch: int = 1):
    """``(mitsuba scene, shift, emitting sides)``: what a render converts, built once (the ``path_traced``
    method's build stage passes it as ``prebuilt``)."""
    mscene, shift = mitsuba_scene(scene, per_batch)
    return mscene, shift, polygon_light_scenes(scene, shift)


def render_polygon_truth(scene: Scene, spp: int, seed: int = 0, sampler: str = DEFAULT_SAMPLER,
                         light_model: str = "line", tube_radius: float | None = None, batches: int | None = None,
                         progress=None, estimator: str = "stratified", purpose: str = "truth",
                         lobe_sampling: bool = True, prebuilt=None, strategies: str | None = None) -> Truth:
    """The truth of a polygon-light scene at the pixel centres (module
    docstring). ``prebuilt``: ``polygon_prebuilt``'s tuple. ``render_truth``'s arguments that describe a line light
    (``light_model``, ``tube_radius``) or another estimator must keep their
    defaults. ``strategies``: ``mis`` (the default with ``lobe_sampling``),
    ``emitter`` (the default without) or ``bsdf`` (BSDF sampling alone for
    the radiance: a cross-check of the MIS weights)."""
    if estimator != "stratified":
        raise ParameterError(f"estimator {estimator!r} does not render a polygon light: its truth is the "
                             "'stratified' estimator of reference.polygon_truth (Mitsuba's integrator would "
                             "shadow the light, and the polygon model is unshadowed)")
    if light_model != "line" or tube_radius is not None:
        raise ParameterError("light_model and tube_radius describe a line light; a polygon light's scene takes "
                             "neither")
    if sampler != DEFAULT_SAMPLER:
        raise ParameterError(f"the polygon truth draws its jitter from Mitsuba's {DEFAULT_SAMPLER!r} sampler; "
                             f"sampler {sampler!r} is not used by it")
    strategies = strategies or ("mis" if lobe_sampling else "emitter")
    if strategies not in STRATEGIES:
        raise ParameterError(f"unknown strategies {strategies!r} (known: {', '.join(STRATEGIES)})")
    batches = replicate_count(spp, POLYGON_REPLICATES if batches is None else batches)
    mi = mitsuba()
    start = time.perf_counter()
    per_batch = spp // batches
    mscene, shift, sides = prebuilt or polygon_prebuilt(scene, per_batch)
    rays = PixelRays(mi, mscene, scene, shift)
    light = scene.light
    normal = mi.Vector3f(*(dr.opaque(mi.Float, float(c)) for c in light.normal))
    plane_point = opaque_point(mi, light.centroid - shift)

    def one_pass(msampler, ray, lanes, pixel):
        return _polygon_pass(mi, sides, normal, plane_point, msampler, ray, lanes, per_batch, rays.hit(pixel),
                             strategies)

    msampler = mi.load_dict({"type": "independent", "sample_count": per_batch})
    mean, var, resolution, hit = run_replicates(mi, scene, rays, msampler, one_pass, spp, batches, purpose, seed,
                                                progress)
    settings = {"spp": spp, "seed": seed, "estimator": estimator, "batches": batches, "light_model": light_model,
                "lobe_sampling": bool(lobe_sampling), "tube_radius": tube_radius, "sampler": DEFAULT_SAMPLER,
                "light_sampling": light_sampling("polygon", light_model, lobe_sampling)}
    if strategies != ("mis" if lobe_sampling else "emitter"):
        settings["strategies"] = strategies
    return Truth(mean, var, hit, spp, time.perf_counter() - start, settings, resolution)


def _strata(mi, msampler, lanes, per_batch):
    """Per lane a point of the unit square, jittered in its pixel's stratum (lane k of ``per_batch``: row
    ``k // cols``, column ``k % cols`` of ``grid(per_batch)``)."""
    rows, cols = grid(per_batch)
    # the layout as kernel parameters (one kernel for every spp); the divisions as the products with the
    # reciprocals that Dr.Jit made of them when the counts were literals
    opaque_cols = dr.opaque(mi.UInt32, cols)
    k = dr.arange(mi.UInt32, lanes) % dr.opaque(mi.UInt32, per_batch)
    xi = msampler.next_2d()
    u = (mi.Float(k // opaque_cols) + xi.x) * dr.opaque(mi.Float, 1.0 / rows)
    v = (mi.Float(k % opaque_cols) + xi.y) * dr.opaque(mi.Float, 1.0 / cols)
    return mi.Point2f(dr.minimum(u, _BELOW_ONE), dr.minimum(v, _BELOW_ONE))


def lattice_step(per_batch: int) -> int:
    """The multiplier a of the rank-1 lattice ``k -> a k mod M`` that orders the lobe choice's strata: the
    integer coprime to M nearest to M times the golden ratio's fraction (so any run of consecutive
    lattice strata is spread over the rows and columns of the 2-D grid)."""
    if per_batch <= 2:
        return 1
    target = (math.sqrt(5.0) - 1.0) / 2.0 * per_batch
    return min((a for a in range(1, per_batch) if math.gcd(a, per_batch) == 1), key=lambda a: (abs(a - target), a))


def _picks(mi, msampler, lanes, per_batch):
    """Per lane the BSDF's component choice (``sample1``), stratified across a pixel's lanes: lane k takes
    stratum ``a k mod M`` of [0, 1) (``lattice_step``), jittered, shifted by one uniform offset per pixel
    and replicate (the first lane's draw). Given its lane, each choice is uniform on [0, 1) (the shift) and
    independent of the lane's 2-D stratum, so every lane's sample stays uniform on its share of the domain;
    within a replicate the choices are stratified, so a glossy pixel's lobe and cosine samples keep the
    mixture's proportions instead of a binomial draw of them."""
    m = dr.opaque(mi.UInt32, per_batch)  # kernel parameters, as in _strata
    k = dr.arange(mi.UInt32, lanes) % m
    xi = msampler.next_1d()
    first = dr.arange(mi.UInt32, lanes) // m * m
    offset = dr.gather(mi.Float, xi, first)
    jitter = msampler.next_1d()
    value = (mi.Float((k * dr.opaque(mi.UInt32, lattice_step(per_batch))) % m) + jitter) \
        * dr.opaque(mi.Float, 1.0 / per_batch) + offset
    return dr.minimum(value - dr.floor(value), _BELOW_ONE)


def _polygon_pass(mi, sides, normal, plane_point, msampler, ray, lanes, per_batch, si, strategies):
    """One sample per lane of each output (module docstring), the hit mask, and each sample's magnitude were
    its light point above x's horizon (``run_replicates`` makes the resolution of it): the emitter sample's
    direction mirrored to the lit side of x's tangent plane where it lies below. The horizon is the only
    thing here that zeroes a sample (nothing occludes), and a polygon that barely rises above it can be
    missed by every sample of a pixel; its unclipped magnitude then still gives the pixel a resolution."""
    valid = si.is_valid()
    n_face = _shading_frame(mi, si, ray)
    s_emit = _strata(mi, msampler, lanes, per_batch)
    s_bsdf = _strata(mi, msampler, lanes, per_batch)
    pick = _picks(mi, msampler, lanes, per_batch)
    bsdf = si.bsdf(ray)
    ctx = mi.BSDFContext()
    height = dr.dot(normal, si.p - plane_point)  # x's side of the light's plane
    use_emitter, use_bsdf = strategies != "bsdf", strategies != "emitter"
    zero3, zero = mi.Color3f(0.0), mi.Float(0.0)
    values = {"radiance": zero3, "irradiance": zero3, "visibility": zero}
    potential = dict(values)
    for side in sides:  # one side or two; at most one faces x
        facing = valid & (side.sign * height > 0)
        ds, weight = side.emitter.sample_direction(si, s_emit, facing)
        lit = facing & (ds.pdf > 0)
        cos = dr.dot(n_face, ds.d)
        above = cos > 0
        irr = dr.select(lit, weight * dr.abs(cos), 0.0)
        values["irradiance"] = values["irradiance"] + dr.select(above, irr, 0.0)
        potential["irradiance"] = potential["irradiance"] + irr
        # ds.p is uniform on the polygon's area whatever x
        values["visibility"] = values["visibility"] + dr.select(facing & (dr.dot(n_face, ds.p - si.p) > 0), 1.0, 0.0)
        potential["visibility"] = potential["visibility"] + dr.select(facing, 1.0, 0.0)
        if use_emitter:
            wo = si.to_local(ds.d)
            # the lit side of the plugin's two-sided frame is the side wi comes from
            up = mi.Vector3f(wo.x, wo.y, dr.select(si.wi.z < 0, -dr.abs(wo.z), dr.abs(wo.z)))
            f = bsdf.eval(ctx, si, up, lit)  # the plugin's f times the receiver's cosine
            share = mi.Float(1.0)
            if use_bsdf:
                p_bsdf = bsdf.pdf(ctx, si, up, lit)
                share = _heuristic(ds.pdf, p_bsdf)
            rad = dr.select(lit, weight * f * share, 0.0)
            values["radiance"] = values["radiance"] + dr.select(above, rad, 0.0)
            potential["radiance"] = potential["radiance"] + rad
        if use_bsdf:
            bs, b_weight = bsdf.sample(ctx, si, pick, s_bsdf, facing)
            sampled = facing & (bs.pdf > 0)
            # the light's scene holds nothing else: the ray may start on the surface itself
            hit = side.scene.ray_intersect(mi.Ray3f(si.p, si.to_world(bs.wo)), sampled)
            arrived = sampled & hit.is_valid()
            emitted = side.emitter.eval(hit, arrived)  # zero where the ray meets the polygon's back
            share = mi.Float(1.0)
            if use_emitter:
                p_emit = side.emitter.pdf_direction(si, mi.DirectionSample3f(side.scene, hit, si), arrived)
                share = _heuristic(bs.pdf, p_emit)
            rad = dr.select(arrived, b_weight * emitted * share, 0.0)
            values["radiance"] = values["radiance"] + rad
            potential["radiance"] = potential["radiance"] + rad
    return values, valid, potential



def _heuristic(own, other):
    """Veach's power heuristic (exponent 2) for one sample of each strategy, ``own^2 / (own^2 + other^2)``
    of the two densities (solid angle) at the sample. On the glossy test floors it was as good as the
    balance heuristic or better (the radiance's RMS standard error at 256 spp, 64^2: 2.1% vs 2.9% at
    exponent 1, 8.9% vs 9.2% at 1000)."""
    ratio = other / own  # written so an infinite density (a grazing light point) gives 0 or 1, not inf / inf
    return dr.select(own > 0, 1.0 / (1.0 + ratio * ratio), 0.0)
