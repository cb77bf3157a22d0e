"""Pixel-centre ground truth: Mitsuba's direct illumination evaluated on the
suite's own primary rays (one through each pixel centre).

With the ray fixed at the pixel centre the only random dimension is the
light point, a 1-D integral. ``spp`` samples per pixel are split into
``batches`` independent *replicates*; the variance of each pixel's mean is
the spread of the replicate means (``var / batches``, ``batches - 1``
degrees of freedom), which is honest whatever happens inside a replicate,
as long as each replicate is an unbiased estimate independent of the others.

Estimators (``estimator=``):

- ``stratified`` (default, 16 replicates): inside a replicate, lane k of M
  takes the light parameter ``(k + xi) / M`` with xi uniform and
  independent (jittered strata), through the calls Mitsuba's ``direct``
  integrator makes for a delta emitter: ``sample_emitter_direction`` (the
  ``penumbra_line`` plugin maps it equiangularly), a Mitsuba shadow ray,
  the Phong plugin's ``eval``. Smooth parts converge like M^-1.5 and each
  visibility jump costs one stratum, so at 2048 spp its noise RMSE was 13x
  below ``independent``'s on fig15. Glossy points also sample the Phong lobe
  (``LOBE_*`` below, MIS). Shadow rays start ``SHADOW_RAY_OFFSET`` off the
  surface instead of at Mitsuba's spawn offset (see there).
- ``independent`` (32 replicates): ``integrator.sample()`` with a Mitsuba
  sampler (default ``independent``) for every dimension — the estimator of
  the first release, kept to cross-check the new one and for the native
  ``cylinder`` light model; samplers ``independent`` or ``stratified``.
  ``multijitter`` and ``ldsampler`` are refused as truth for now: their replicate means were correlated in this lane layout,
  so their variance is too small (1% of pixels beyond |t| = 4, ``penumbra
  study multijitter-bias``).

A polygon light's scene goes to ``reference.polygon_truth`` (the same
pixel rays and replicates, its own lane sample and 32 replicates).

Per pixel it returns the mean, the variance of the mean and a resolution
(``RESOLUTION_SAMPLES``) of

- ``radiance``: the direct light reflected toward the camera;
- ``irradiance``: the emitter sample's weight times ``max(0, n . d)``;
- ``visibility``: a light point drawn uniformly in length (stratified
  likewise), a Mitsuba shadow ray, counted if unoccluded and above the
  tangent plane.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field

import drjit as dr
import numpy as np

from methods.interface import ParameterError
from methods.mitsuba_backend import mitsuba
from methods.scene import Scene, SceneError

from .convert import mitsuba_scene

LANES_PER_CALL = 1 << 22
DEFAULT_BATCHES = 32
DEFAULT_SAMPLER = "independent"
OUTPUTS = ("radiance", "irradiance", "visibility")


@dataclass
class Truth:
    mean: dict[str, np.ndarray]  # radiance [H,W,3], irradiance [H,W,3], visibility [H,W]
    var: dict[str, np.ndarray]  # variance of each pixel's mean
    valid: np.ndarray  # [H,W]
    spp: int
    seconds: float
    settings: dict = field(default_factory=dict)
    # per pixel, RESOLUTION_SAMPLES times the largest single sample (were it
    # unoccluded) divided by spp: what a sample more or less in a visible part
    # changes, also where no sample happened to see the light. Replicates of a discontinuous
    # integrand can all agree (zero spread) while the mean is off by up to
    # about this much, so a per-pixel test takes sqrt(var + resolution^2).
    resolution: dict = field(default_factory=dict)

    @property
    def dof(self) -> int:
        """Degrees of freedom of ``var``: replicates - 1."""
        return int(self.settings.get("batches", DEFAULT_BATCHES)) - 1

    def noise_floor(self, key: str = "radiance") -> float:
        """Mean relative standard error over lit pixels (channel mean)."""
        if not self.valid.any():
            return 0.0
        m = self.mean[key][self.valid]
        v = self.var[key][self.valid]
        if m.ndim > 1:
            m, v = m.mean(axis=-1), v.mean(axis=-1)
        lit = m > 1e-3 * max(float(m.max()), 1e-300)
        return float((np.sqrt(v[lit]) / m[lit]).mean()) if lit.any() else 0.0


# A per-pixel test takes sqrt(var + resolution^2), resolution = this many of
# the pixel's largest samples over spp. Why 2: where a discontinuity falls in
# one stratum, each replicate's mean moves by a whole stratum's worth when its
# sample there flips. All R replicates agree (zero spread) with probability
# (1 - p)^R even when the flip probability p is sizeable, and the mean is then
# off by p / M = p R / N. At R = 16 agreement has probability >= 1e-3 up to
# p = 0.35, a shortfall of 5.5 samples / N: twice the sample over 4 (the
# |t| threshold) covers it. Measured: with 1 sample, 0.16% of fig18b's pixels
# beyond |t| = 4 against exact clipping; with 2, none (0.1% was the bar).
RESOLUTION_SAMPLES = 2

ESTIMATORS = ("stratified", "independent")
VALIDATED_SAMPLERS = ("independent", "stratified")  # for estimator "independent"
DEFAULT_ESTIMATOR = "stratified"
DEFAULT_REPLICATES = {"stratified": 16, "independent": DEFAULT_BATCHES}
# A polygon light's truth (reference.polygon_truth) takes 32 replicates: with 15 degrees of freedom Student's t
# puts 0.12% of honest pixels beyond |t| = 4, above the 0.1% the per-pixel tests allow; with 31, 0.04%.
POLYGON_REPLICATES = 32


def lane_seed(purpose: str, seed: int, replicate: int, first_pixel: int) -> int:
    """A 32-bit seed for one call's lanes, distinct for every (purpose,
    seed, replicate, chunk): a hash, so no two streams of one render, or of
    the truth and the ``path_traced`` method, can coincide by arithmetic."""
    digest = hashlib.sha256(f"{purpose}:{seed}:{replicate}:{first_pixel}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


def render_truth(scene: Scene, spp: int, seed: int = 0, sampler: str = DEFAULT_SAMPLER, light_model: str = "line",
                 tube_radius: float | None = None, batches: int | None = None, progress=None,
                 estimator: str = DEFAULT_ESTIMATOR, purpose: str = "truth", lobe_sampling: bool = True,
                 unvalidated_sampler: bool = False, prebuilt=None) -> Truth:
    """The truth at the pixel centres. ``batches`` is the number of
    independent replicates (default per estimator: 16 stratified, 32
    independent); ``spp`` must be a multiple of it. ``batches = 1`` (no
    variance: ``var`` is zero) serves the ``path_traced`` method, which also
    passes its ``prebuilt`` ``(mitsuba scene, shift)`` from its build stage.
    A polygon light's scene goes to ``reference.polygon_truth`` (its own
    estimator; the line-light settings must keep their defaults there)."""
    if estimator not in ESTIMATORS:
        raise ParameterError(f"unknown truth estimator {estimator!r} (known: {', '.join(ESTIMATORS)})")
    if scene.light_kind == "polygon":
        from .polygon_truth import render_polygon_truth

        return render_polygon_truth(scene, spp, seed, sampler=sampler, light_model=light_model,
                                    tube_radius=tube_radius, batches=batches, progress=progress,
                                    estimator=estimator, purpose=purpose, lobe_sampling=lobe_sampling,
                                    prebuilt=prebuilt)
    if estimator == "stratified" and light_model != "line":
        raise ParameterError("the stratified estimator samples the line light's parameter; "
                             f"light model {light_model!r} needs estimator 'independent'")
    if estimator == "independent" and sampler not in VALIDATED_SAMPLERS and not unvalidated_sampler:
        raise ParameterError(f"sampler {sampler!r} is not validated as truth (its replicates were correlated in "
                             f"this lane layout; see reference/truth.py); use one of {list(VALIDATED_SAMPLERS)}")
    batches = replicate_count(spp, DEFAULT_REPLICATES[estimator] if batches is None else batches)
    per = spp // batches
    if estimator == "independent" and sampler == "stratified" and not square_power_of_two(per):
        raise ParameterError(f"sampler 'stratified' needs spp / replicates ({per}) to be a square power of two "
                             "(4, 16, 64, ...): Mitsuba rounds other counts")
    mi = mitsuba()
    start = time.perf_counter()
    per_batch = spp // batches
    mscene, shift = prebuilt or mitsuba_scene(scene, per_batch, sampler, light_model, tube_radius)
    e0, e1 = opaque_point(mi, scene.light.end0 - shift), opaque_point(mi, scene.light.end1 - shift)
    # every sample of a pixel shares its centre's ray: the stratified estimator intersects it once per pixel and
    # gathers the hit per lane (bit-identical to intersecting each lane's copy of the ray)
    rays = PixelRays(mi, mscene, scene, shift, full=estimator == "stratified")
    if estimator == "stratified":
        lobes = _LobeTable(mi, mscene, scene) if lobe_sampling else None
        offset = dr.opaque(mi.Float, SHADOW_RAY_OFFSET * scene.scale)

        def one_pass(msampler, ray, lanes, pixel):
            si = rays.hit(pixel)
            return _stratified_pass(mi, mscene, msampler, ray, e0, e1, per_batch, lanes, lobes, offset, si)
    else:
        def one_pass(msampler, ray, lanes, pixel):
            return _independent_pass(mi, mscene, msampler, ray, e0, e1, per_batch, lanes)
    msampler = mi.load_dict({"type": sampler if estimator == "independent" else "independent",
                             "sample_count": per_batch})
    mean, var, resolution, hit = run_replicates(mi, scene, rays, msampler, one_pass, spp, batches, purpose, seed,
                                                progress)
    settings = {"spp": spp, "seed": seed, "estimator": estimator, "batches": batches, "light_model": light_model,
                "lobe_sampling": bool(lobe_sampling and estimator == "stratified"), "tube_radius": tube_radius,
                "sampler": sampler if estimator == "independent" else "independent",
                "light_sampling": light_sampling("line", light_model, lobe_sampling)}
    return Truth(mean, var, hit, spp, time.perf_counter() - start, settings, resolution)


def square_power_of_two(n: int) -> bool:
    """Whether ``n`` is 1, 4, 16, 64, ...: the per-replicate sample counts Mitsuba's ``stratified`` sampler
    takes as they are (it rounds others)."""
    return n >= 1 and not n & (n - 1) and round(n ** 0.5) ** 2 == n


def opaque_point(mi, p):
    """A point as an opaque ``Point3f``: kernel parameters, not literals. With the lane layout's counts
    (``run_replicates``, ``_stratified_pass``) also opaque, a scene's truth and ``path_traced`` at every
    spp run one set of kernels (each spp and each chunk of pixels compiled its own before; the glossy
    materials' table and Mitsuba's BSDFs still bake a scene's own values)."""
    return mi.Point3f(*(dr.opaque(mi.Float, float(c)) for c in p))


def light_sampling(light_kind: str, light_model: str = "line", lobe_sampling: bool = True) -> str:
    """How the truth samples the light, as its settings (and cache key) name it."""
    if light_kind == "polygon":
        return "area emitter, stratified" + (" + Phong lobe, balance heuristic" if lobe_sampling else "")
    return "equiangular" if light_model == "line" else "mitsuba area emitter"


def replicate_count(spp, batches) -> int:
    """``batches`` (the replicates) as an int, refused (``ParameterError``) unless both are integers and
    ``spp`` a positive multiple of it."""
    for name, value in (("spp", spp), ("replicates", batches)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ParameterError(f"{name} must be an integer, got {value!r}")
    batches = int(batches)
    if batches < 1:
        raise ParameterError(f"replicates ({batches}) must be at least 1")
    if spp < batches or spp % batches:
        raise ParameterError(f"spp ({spp}) must be a positive multiple of the replicates ({batches})")
    return batches


class PixelRays:
    """The suite's primary rays (one through each pixel centre) in Mitsuba's shifted coordinates and, with
    ``full``, each pixel's full intersection with ``mscene`` (``hit(pixel)`` gathers it per lane). Refuses
    (``SceneError``) a camera that sees no surface, before any sampling, so no truth (and no cache entry)
    exists for nothing."""

    def __init__(self, mi, mscene, scene: Scene, shift, full: bool = True):
        eye, directions = scene.camera.primary_rays()
        self.count = len(directions)
        self.dirs = mi.Vector3f(np.ascontiguousarray(directions.T, dtype=np.float32))
        self.origin = opaque_point(mi, eye - shift)
        self.si = None
        self.valid = None
        if full:
            self.si = mscene.ray_intersect(mi.Ray3f(self.origin, self.dirs))
            dr.eval(self.si)
            self.valid = np.asarray(self.si.is_valid(), dtype=bool)
            seen = bool(self.valid.any())
        else:
            seen = dr.any(mscene.ray_intersect_preliminary(mi.Ray3f(self.origin, self.dirs)).is_valid())
        if not seen:
            raise SceneError(scene.source, "camera", f"sees no surface at {scene.camera.width}x{scene.camera.height}"
                                                     " (every pixel misses the scene): the truth has nothing to render")

    def ray(self, mi, pixel):
        return mi.Ray3f(self.origin, dr.gather(mi.Vector3f, self.dirs, pixel))

    def hit(self, pixel):
        return dr.gather(type(self.si), self.si, pixel)


def run_replicates(mi, scene: Scene, rays: PixelRays, msampler, one_pass, spp: int, batches: int, purpose: str,
                   seed: int, progress=None):
    """The replicates: ``spp / batches`` lanes per pixel, in calls of at most ``LANES_PER_CALL`` lanes, each
    seeded by ``lane_seed``; ``one_pass(msampler, ray, lanes, pixel)`` returns per lane the sample of each
    output, the hit mask and each sample's magnitude were it unoccluded. Returns per pixel ``(mean, var of
    the mean, resolution, hit)``, shaped as the image."""
    n_pix = rays.count
    per_batch = spp // batches
    sums = {k: np.zeros((batches, n_pix, 3 if k != "visibility" else 1)) for k in OUTPUTS}
    peaks = {k: np.zeros((n_pix, 3 if k != "visibility" else 1)) for k in OUTPUTS}
    hit = np.zeros(n_pix, dtype=bool)
    pix_per_call = max(1, LANES_PER_CALL // per_batch)
    # the lane layout as kernel parameters: one kernel for every spp, chunk and scene size
    per_batch_u = dr.opaque(mi.UInt32, per_batch)
    total_calls = batches * -(-n_pix // pix_per_call)
    calls = 0
    for b in range(batches):
        for lo in range(0, n_pix, pix_per_call):
            hi = min(n_pix, lo + pix_per_call)
            lanes = (hi - lo) * per_batch
            pixel = dr.arange(mi.UInt32, lanes) // per_batch_u + dr.opaque(mi.UInt32, lo)
            ray = rays.ray(mi, pixel)
            msampler.set_samples_per_wavefront(per_batch)
            msampler.seed(lane_seed(purpose, seed, b, lo), lanes)
            values, valid, potential = one_pass(msampler, ray, lanes, pixel)
            magnitude = {k: dr.abs(v) for k, v in potential.items()}
            # a pixel's lanes share its validity: where the pixel's intersection is at hand, it gives the hits
            counted = rays.valid is None
            # one kernel for the shared ray casts (and the magnitudes), before the reductions read them
            dr.eval(values, magnitude, valid) if counted else dr.eval(values, magnitude)
            reduced = {k: dr.block_sum(v, per_batch) for k, v in values.items()}
            largest = {k: dr.block_reduce(dr.ReduceOp.Max, v, per_batch) for k, v in magnitude.items()}
            hits = dr.block_sum(dr.select(valid, 1, 0), per_batch) if counted else None
            dr.eval(*reduced.values(), *largest.values(), *([hits] if counted else []))
            for k, v in reduced.items():
                arr = np.asarray(v, dtype=np.float64)
                sums[k][b, lo:hi] = (arr.T if arr.ndim == 2 else arr.reshape(-1, 1)) / per_batch
                top = np.asarray(largest[k], dtype=np.float64)
                top = top.T if top.ndim == 2 else top.reshape(-1, 1)
                peaks[k][lo:hi] = np.maximum(peaks[k][lo:hi], top)
            hit[lo:hi] |= np.asarray(hits) > 0 if counted else rays.valid[lo:hi]
            calls += 1
            if progress:
                progress(calls / total_calls)
    h, w = scene.camera.height, scene.camera.width
    mean, var, resolution = {}, {}, {}
    for k, batch_means in sums.items():
        m = batch_means.mean(axis=0)
        v = batch_means.var(axis=0, ddof=1) / batches if batches > 1 else np.zeros_like(m)
        shape = (h, w, 3) if k != "visibility" else (h, w)
        mean[k] = m.reshape(shape).astype(np.float32)
        var[k] = v.reshape(shape).astype(np.float32)
        resolution[k] = (RESOLUTION_SAMPLES * peaks[k] / spp).reshape(shape).astype(np.float32)
    return mean, var, resolution, hit.reshape(h, w)


def _shading_frame(mi, si, ray):
    # two-sided: the side the camera sees is shaded
    return dr.select(dr.dot(si.n, ray.d) < 0, si.n, -si.n)


# The stratified estimator's shadow rays start SHADOW_RAY_OFFSET times the
# scene's extent (bounding-box diagonal) off the surface, along the normal the
# camera sees, not at Mitsuba's own spawn offset of ~1.8e-4 * (1 + max|p|):
# that offset is a robustness margin of the renderer, not part of the light
# transport, and at the stratified estimator's precision it was its largest
# systematic error (fig19d: a blocker edge grazed by the shadow rays moved by
# 2.2e-3 of the light's length). Relative to the extent, so a scene and its
# scaled copies get the same image (Mitsuba's "1 +" made a 1e-4-scale scene
# 0.3% too bright); Mitsuba's coordinates are centred on the scene, so
# |p| <= extent and 1e-6 of it is >= 16 float32 steps: no self-shadowing on
# an open plane (tests/test_reference.py).
SHADOW_RAY_OFFSET = 1e-6


def _unoccluded(mi, mscene, si, n_face, p, valid, offset):
    """Mitsuba shadow ray from the shading point to the light point ``p``,
    starting ``offset`` (world units) off the surface; ``None``: Mitsuba's own
    ``spawn_ray_to``."""
    if offset is None:
        return valid & ~mscene.ray_test(si.spawn_ray_to(p), valid)
    origin = si.p + n_face * offset
    ray = mi.Ray3f(origin, p - origin)
    ray.maxt = 1.0 - 1e-6
    return valid & ~mscene.ray_test(ray, valid)


def _visibility(mi, mscene, si, n_face, e0, e1, t, valid, offset=None):
    p = e0 + t * (e1 - e0)
    vis = _unoccluded(mi, mscene, si, n_face, p, valid, offset) & (dr.dot(n_face, p - si.p) > 0)
    return dr.select(vis, 1.0, 0.0)


def _independent_pass(mi, mscene, msampler, ray, e0, e1, per_batch, lanes):
    """Mitsuba's ``direct`` integrator (``integrator.sample``) with the
    scene's sampler: every sample dimension from the sampler."""
    rad, _, _ = mscene.integrator().sample(mscene, msampler, ray)
    si = mscene.ray_intersect(ray)
    valid = si.is_valid()
    n_face = _shading_frame(mi, si, ray)
    ds, weight = mscene.sample_emitter_direction(si, msampler.next_2d(), True, valid)
    irr = weight * dr.maximum(dr.dot(n_face, ds.d), 0.0)
    vis = _visibility(mi, mscene, si, n_face, e0, e1, msampler.next_1d(), valid)
    values = {"radiance": rad, "irradiance": irr, "visibility": vis}
    return values, valid, values


# Glossy points (ks > 0, n >= LOBE_MIN_N) take LOBE_SHARE of their strata from a
# second strategy aimed at the Phong lobe: a Cauchy density in the angle theta
# along the light, centred where the mirror direction meets the light's
# plane, of width 1/sqrt(n) (cos^n x ~ exp(-n x^2 / 2)). Its CDF is an atan,
# so sampling and pdf agree to rounding (a Gaussian's erfinv would not in
# float32 tails), and its heavy tails keep the MIS weights bounded. The two
# sets are combined by the balance heuristic for their sample counts, each
# sample weighted p_eq / ((1 - s) p_eq + s p_lobe) with s = LOBE_SHARE:
# unbiased for any integrand. s = 3/4 and width 1/sqrt(n) were the best of
# five combinations on fig19d.
LOBE_MIN_N = 10.0
LOBE_MIN_RATIO = 1.0
LOBE_SHARE = 0.75
LOBE_WIDTH = 1.0


class _LobeTable:
    """Per Mitsuba mesh (``mesh_<material id>``, one per material): its Phong exponent where the
    lobe strategy applies, else 0."""

    def __init__(self, mi, mscene, scene):
        kd, ks, n = scene.material_arrays()
        self.entries = []
        for shape in mscene.shapes():
            ident = shape.id()
            if ident.startswith("mesh_"):  # reference.convert: mesh_<material id>
                m = int(ident.split("_", 1)[1])
                if ks[m].max() > 0 and n[m] >= LOBE_MIN_N:
                    self.entries.append((mi.ShapePtr(shape), float(n[m]),
                                         float(ks[m].mean() * (n[m] + 2) / 2 / max(kd[m].mean(), 1e-12))))

    def exponent(self, mi, si):
        """Per lane: the exponent (0 where the strategy does not apply) and
        the ratio of the lobe's peak to the diffuse term, ``ks (n+2) / (2 kd)``."""
        n, ratio = mi.Float(0.0), mi.Float(0.0)
        for ptr, value, peak_ratio in self.entries:
            on = si.shape == ptr
            n = dr.select(on, dr.opaque(mi.Float, value), n)
            ratio = dr.select(on, dr.opaque(mi.Float, peak_ratio), ratio)
        return n, ratio


def _stratified_pass(mi, mscene, msampler, ray, e0, e1, per_batch, lanes, lobes=None, offset=0.0, si=None):
    """The calls the ``direct`` integrator makes for a delta emitter
    (``sample_emitter_direction``, a Mitsuba shadow ray, the BSDF's
    ``eval``; the MIS weight of a delta emitter is 1 and BSDF sampling cannot
    hit a zero-area line), with the light's one sample dimension stratified:
    lane k of a pixel's ``per_batch`` lanes draws ``(k + xi) / per_batch``, xi
    uniform and independent per lane. Each replicate is an unbiased
    estimate (every lane's sample is uniform on its stratum), and replicates
    are independent, so the spread of their means is an honest variance.
    Glossy points split their strata between equiangular and lobe sampling
    (``LOBE_MIN_N``). ``si``: each lane's intersection of ``ray`` where the
    caller has it (``render_truth`` gathers its pixel's), else traced here."""
    # 1 / strata as a kernel parameter (run_replicates); a product, as Dr.Jit made of a division by the literal
    per_stratum = dr.opaque(mi.Float, 1.0 / per_batch)
    stratum = mi.Float(dr.arange(mi.UInt32, lanes) % dr.opaque(mi.UInt32, per_batch))
    si = mscene.ray_intersect(ray) if si is None else si
    valid = si.is_valid()
    n_face = _shading_frame(mi, si, ray)
    u = (stratum + msampler.next_1d()) * per_stratum
    factor = mi.Float(1.0)
    if lobes is not None and lobes.entries and per_batch >= 4:
        u, factor = _lobe_strata(mi, si, ray, n_face, e0, e1, stratum, per_batch, lobes, msampler.next_1d(), u)
    ds, weight = mscene.sample_emitter_direction(si, mi.Point2f(u, msampler.next_1d()), False, valid)
    lit = _unoccluded(mi, mscene, si, n_face, ds.p, valid, offset)
    weight = weight * factor
    bsdf = si.bsdf(ray)
    f = bsdf.eval(mi.BSDFContext(), si, si.to_local(ds.d), valid & (ds.pdf > 0))
    open_rad = dr.select(valid, weight * f, 0.0)  # what the sample would add were it unoccluded
    open_irr = dr.select(valid, weight * dr.maximum(dr.dot(n_face, ds.d), 0.0), 0.0)
    t = (stratum + msampler.next_1d()) * per_stratum
    p = e0 + t * (e1 - e0)
    above = valid & (dr.dot(n_face, p - si.p) > 0)
    vis = dr.select(above & _unoccluded(mi, mscene, si, n_face, p, valid, offset), 1.0, 0.0)
    values = {"radiance": dr.select(lit, open_rad, 0.0), "irradiance": dr.select(lit, open_irr, 0.0),
              "visibility": vis}
    potential = {"radiance": open_rad, "irradiance": open_irr, "visibility": dr.select(above, 1.0, 0.0)}
    return values, valid, potential


def _lobe_strata(mi, si, ray, n_face, e0, e1, stratum, per_batch, lobes, xi, u_plain):
    """Equiangular parameter ``u`` and MIS factor per lane: glossy lanes of
    the first half take ``u`` from their stratum of that half, lanes of the
    second half from the lobe strategy (module constants above)."""
    n, peak_ratio = lobes.exponent(mi, si)
    equiangular = per_batch - int(round(LOBE_SHARE * per_batch))
    # the strata counts as kernel parameters, so that every spp runs one kernel
    n_eq = dr.opaque(mi.Float, equiangular)
    # Dr.Jit turned the division by the literal counts into a product with their reciprocals: kept, so that
    # the samples are the ones they were
    inv_eq, inv_lobe = dr.opaque(mi.Float, 1.0 / equiangular), dr.opaque(mi.Float, 1.0 / (per_batch - equiangular))
    second = stratum >= n_eq
    v = dr.select(second, (stratum - n_eq + xi) * inv_lobe, (stratum + xi) * inv_eq)
    # the emitter's own frame (penumbra_line._frame): theta = ta + u (tb - ta)
    axis = e1 - e0
    length = dr.norm(axis)
    ax = axis / length
    along = dr.dot(si.p - e0, ax)
    foot = e0 + along * ax
    toward = foot - si.p
    h = dr.maximum(dr.norm(toward), 1e-12 * length)
    vdir = toward / h
    ta, tb = dr.atan2(-along, h), dr.atan2(length - along, h)
    wi = -ray.d
    mirror = 2.0 * dr.dot(n_face, wi) * n_face - wi
    mu, mv = dr.dot(mirror, ax), dr.dot(mirror, vdir)
    peak = dr.atan2(mu, mv)
    # the lobe strategy only where the lobe's largest value on the light's
    # line (cos^n of the mirror direction's angle to the line's plane) can
    # outweigh the diffuse term; elsewhere it would halve the useful strata
    reach = dr.power(dr.minimum(dr.sqrt(mu * mu + mv * mv), 1.0), n) * peak_ratio
    glossy = si.is_valid() & (n > 0) & (reach >= LOBE_MIN_RATIO) & (mv > 0)
    width = LOBE_WIDTH * dr.rsqrt(dr.maximum(n, 1.0))
    ca, cb = dr.atan((ta - peak) / width), dr.atan((tb - peak) / width)
    theta_lobe = dr.clip(peak + width * dr.tan(ca + v * (cb - ca)), ta, tb)
    theta_eq = ta + v * (tb - ta)
    theta = dr.select(second, theta_lobe, theta_eq)
    span = dr.maximum(tb - ta, 1e-30)
    z = (theta - peak) / width
    p_eq = 1.0 / span
    p_lobe = 1.0 / (width * (1.0 + z * z) * dr.maximum(cb - ca, 1e-30))
    u = dr.select(glossy, dr.clip((theta - ta) / span, 0.0, 1.0), u_plain)
    share = (per_batch - equiangular) / per_batch
    keep, share = dr.opaque(mi.Float, 1.0 - share), dr.opaque(mi.Float, share)  # 1 - share in float64, as before
    factor = dr.select(glossy, p_eq / (keep * p_eq + share * p_lobe), 1.0)
    return u, factor
