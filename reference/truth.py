"""Pixel-centre ground truth: Mitsuba's ``direct`` integrator evaluated on
the suite's own primary rays (one through each pixel centre).

``spp`` samples per pixel are split into ``batches`` independent batches
(different seeds; lanes of one pixel are consecutive and the sampler is told
so with ``set_samples_per_wavefront``). The variance of each pixel's mean is
the spread of the batch means (``var(batch means) / batches``, ``batches - 1``
degrees of freedom), which stays right for samplers that stratify within a
pixel, where the plain sample variance would not.

The default sampler is ``independent``. ``multijitter`` converges far faster
per sample, but measured here (fig15, 64x64, pixel-centre rays) its batch
means agreed with each other to 1e-5 while sitting up to 0.7% below the
exact value in penumbra pixels (and below a 4M-sample independent estimate
by 12 standard errors): a bias that its own variance cannot show, so it is
not used for truth until that is understood.

Per pixel it returns the mean and the variance of the mean of

- ``radiance``: ``integrator.sample()`` (Phong plugin, line emitter,
  Mitsuba's shadow rays and ray offsets);
- ``irradiance``: the emitter sample's weight (``sample_emitter_direction``
  with visibility) times ``max(0, n . d)``, RGB like the light;
- ``visibility``: a light point drawn uniformly in length, a Mitsuba shadow
  ray (``spawn_ray_to`` + ``ray_test``), counted if unoccluded and above the
  tangent plane.
"""

from __future__ import annotations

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


def render_truth(scene: Scene, spp: int, seed: int = 0, sampler: str = DEFAULT_SAMPLER, light_model: str = "line",
                 tube_radius: float | None = None, batches: int = DEFAULT_BATCHES, progress=None) -> Truth:
    if spp < batches or spp % batches:
        raise ParameterError(f"spp ({spp}) must be a positive multiple of batches ({batches})")
    mi = mitsuba()
    start = time.perf_counter()
    per_batch = spp // batches
    mscene, shift = mitsuba_scene(scene, per_batch, sampler, light_model, tube_radius)
    integrator = mscene.integrator()
    msampler = mi.load_dict({"type": sampler, "sample_count": per_batch})
    eye, directions = scene.camera.primary_rays()
    n_pix = len(directions)
    dirs = mi.Vector3f(np.ascontiguousarray(directions.T, dtype=np.float32))
    origin = mi.Point3f(*[float(c) for c in (eye - shift)])
    e0 = mi.Point3f(*[float(c) for c in (scene.light.end0 - shift)])
    e1 = mi.Point3f(*[float(c) for c in (scene.light.end1 - shift)])
    if not dr.any(mscene.ray_intersect_preliminary(mi.Ray3f(origin, dirs)).is_valid()):
        # refuse before the sampling, so no truth (and no cache entry) exists for nothing
        raise SceneError(scene.source, "camera", f"sees no surface at {scene.camera.width}x{scene.camera.height} "
                                                 "(every pixel misses the scene): the truth has nothing to render")
    sums = {k: np.zeros((batches, n_pix, 3 if k != "visibility" else 1)) for k in OUTPUTS}
    hit = np.zeros(n_pix, dtype=bool)
    pix_per_call = max(1, LANES_PER_CALL // per_batch)
    total_calls = batches * -(-n_pix // pix_per_call)
    calls = 0
    for b in range(batches):
        for lo in range(0, n_pix, pix_per_call):
            hi = min(n_pix, lo + pix_per_call)
            lanes = (hi - lo) * per_batch
            pixel = dr.arange(mi.UInt32, lanes) // per_batch + lo
            ray = mi.Ray3f(origin, dr.gather(mi.Vector3f, dirs, pixel))
            msampler.set_samples_per_wavefront(per_batch)
            msampler.seed(dr.opaque(mi.UInt32, (seed * 1_000_003 + b * 7919 + lo) & 0xFFFFFFFF), lanes)
            rad, _, _ = integrator.sample(mscene, msampler, ray)
            si = mscene.ray_intersect(ray)
            valid = si.is_valid()
            n_face = dr.select(dr.dot(si.n, ray.d) < 0, si.n, -si.n)
            ds, weight = mscene.sample_emitter_direction(si, msampler.next_2d(), True, valid)
            irr = weight * dr.maximum(dr.dot(n_face, ds.d), 0.0)
            p = e0 + msampler.next_1d() * (e1 - e0)
            vis = valid & ~mscene.ray_test(si.spawn_ray_to(p), valid) & (dr.dot(n_face, p - si.p) > 0)
            values = {"radiance": rad, "irradiance": irr, "visibility": dr.select(vis, 1.0, 0.0)}
            reduced = {k: dr.block_sum(v, per_batch) for k, v in values.items()}
            hits = dr.block_sum(dr.select(valid, 1, 0), per_batch)
            dr.eval(*reduced.values(), hits)
            for k, v in reduced.items():
                arr = np.asarray(v, dtype=np.float64)
                sums[k][b, lo:hi] = (arr.T if arr.ndim == 2 else arr.reshape(-1, 1)) / per_batch
            hit[lo:hi] |= np.asarray(hits) > 0
            calls += 1
            if progress:
                progress(calls / total_calls)
    h, w = scene.camera.height, scene.camera.width
    mean, var = {}, {}
    for k, batch_means in sums.items():
        m = batch_means.mean(axis=0)
        v = batch_means.var(axis=0, ddof=1) / batches
        shape = (h, w, 3) if k != "visibility" else (h, w)
        mean[k] = m.reshape(shape).astype(np.float32)
        var[k] = v.reshape(shape).astype(np.float32)
    settings = {"spp": spp, "seed": seed, "sampler": sampler, "batches": batches, "light_model": light_model,
                "tube_radius": tube_radius,
                "light_sampling": "equiangular" if light_model == "line" else "mitsuba area emitter"}
    return Truth(mean, var, hit.reshape(h, w), spp, time.perf_counter() - start, settings)
