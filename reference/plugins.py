"""Mitsuba 3 plugins for the ground truth, registered from Python:

- ``penumbra_phong``: normalized modified Phong,
  ``f = kd/pi + ks (n+2)/(2 pi) max(0, cos alpha)^n``, alpha between the
  mirror direction of ``wi`` and ``wo``. Two-sided like every surface of the
  suite: the side ``wi`` comes from is shaded, light from behind it adds
  nothing. Sampling: a mixture of a cosine lobe and the Phong lobe about
  the mirror direction (``mitsuba.chi2`` checks sample and pdf agree).
- ``penumbra_line``: the thin-tube line light, a zero-area emitter with
  intensity per unit length ``I sin(phi)``. Direction samples are delta
  (``DeltaPosition``) with the light point drawn equiangularly (pdf
  proportional to 1/d^2 along the line), which makes the weight
  ``I (theta_b - theta_a) / d``.
"""

from __future__ import annotations

import drjit as dr

from methods.mitsuba_backend import mitsuba

_REGISTERED = False


def register() -> None:
    global _REGISTERED
    if _REGISTERED:
        return
    mi = mitsuba()

    class PhongBSDF(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.kd = mi.Color3f(props.get("kd", mi.ScalarColor3f(0.5)))
            self.ks = mi.Color3f(props.get("ks", mi.ScalarColor3f(0.0)))
            self.n = mi.Float(props.get("n", 1.0))
            kd_mean = float(dr.mean(props.get("kd", mi.ScalarColor3f(0.5))))
            ks_mean = float(dr.mean(props.get("ks", mi.ScalarColor3f(0.0))))
            total = kd_mean + ks_mean
            self.p_spec = mi.Float(ks_mean / total if total > 0 else 0.0)
            flags = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide \
                | mi.BSDFFlags.BackSide
            self.m_components = [flags]
            self.m_flags = flags

        @staticmethod
        def _two_sided(wi, wo):
            flip = wi.z < 0
            wi = mi.Vector3f(wi.x, wi.y, dr.select(flip, -wi.z, wi.z))
            wo = mi.Vector3f(wo.x, wo.y, dr.select(flip, -wo.z, wo.z))
            return wi, wo

        def _lobe(self, wi, wo):
            mirror = mi.Vector3f(-wi.x, -wi.y, wi.z)
            cos_a = dr.maximum(dr.dot(mirror, wo), 0.0)
            return dr.select(cos_a > 0, dr.power(cos_a, self.n), 0.0)

        def eval(self, ctx, si, wo, active=True):
            wi, wo = self._two_sided(si.wi, wo)
            ok = active & (wi.z > 0) & (wo.z > 0)
            f = self.kd * dr.inv_pi + self.ks * ((self.n + 2.0) * 0.5 * dr.inv_pi) * self._lobe(wi, wo)
            return dr.select(ok, f * wo.z, 0.0)

        def _pdf(self, wi, wo):
            diffuse = mi.warp.square_to_cosine_hemisphere_pdf(wo)
            spec = (self.n + 1.0) * 0.5 * dr.inv_pi * self._lobe(wi, wo)
            return (1.0 - self.p_spec) * diffuse + self.p_spec * spec

        def pdf(self, ctx, si, wo, active=True):
            wi, wo = self._two_sided(si.wi, wo)
            ok = active & (wi.z > 0) & (wo.z > 0)
            return dr.select(ok, self._pdf(wi, wo), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            flip = si.wi.z < 0
            wi = mi.Vector3f(si.wi.x, si.wi.y, dr.abs(si.wi.z))
            # Phong lobe about the mirror direction: cos alpha = u^(1/(n+1))
            cos_a = dr.power(sample2.x, 1.0 / (self.n + 1.0))
            sin_a = dr.safe_sqrt(1.0 - cos_a * cos_a)
            phi = 2.0 * dr.pi * sample2.y
            local = mi.Vector3f(sin_a * dr.cos(phi), sin_a * dr.sin(phi), cos_a)
            mirror = mi.Vector3f(-wi.x, -wi.y, wi.z)
            wo_spec = mi.Frame3f(mirror).to_world(local)
            wo_diff = mi.warp.square_to_cosine_hemisphere(sample2)
            pick_spec = sample1 < self.p_spec
            wo = dr.select(pick_spec, wo_spec, wo_diff)
            ok = active & (wi.z > 0) & (wo.z > 0)
            pdf = self._pdf(wi, wo)
            f = self.kd * dr.inv_pi + self.ks * ((self.n + 2.0) * 0.5 * dr.inv_pi) * self._lobe(wi, wo)
            bs = mi.BSDFSample3f()
            bs.wo = mi.Vector3f(wo.x, wo.y, dr.select(flip, -wo.z, wo.z))
            bs.pdf = dr.select(ok, pdf, 0.0)
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(+mi.BSDFFlags.GlossyReflection)
            bs.sampled_component = mi.UInt32(0)
            weight = dr.select(ok & (pdf > 0), f * wo.z / pdf, 0.0)
            return bs, weight

        def traverse(self, callback):
            pass

        def parameters_changed(self, keys):
            pass

        def to_string(self):
            return "PenumbraPhong[]"

    class LineEmitter(mi.Emitter):
        def __init__(self, props):
            mi.Emitter.__init__(self, props)
            self.end0 = mi.Point3f(props.get("end0"))
            self.end1 = mi.Point3f(props.get("end1"))
            self.intensity = mi.Color3f(props.get("intensity"))
            self.m_flags = mi.EmitterFlags.DeltaPosition

        def _frame(self, x):
            axis = self.end1 - self.end0
            length = dr.norm(axis)
            u = axis / length
            rel = x - self.end0
            along = dr.dot(rel, u)
            foot = self.end0 + along * u
            h = dr.maximum(dr.norm(foot - x), 1e-12 * length)
            sa = -along
            sb = length - along
            return u, length, h, foot, dr.atan2(sa, h), dr.atan2(sb, h)

        def sample_direction(self, it, sample, active=True):
            u, length, h, foot, ta, tb = self._frame(it.p)
            theta = ta + sample.x * (tb - ta)
            p = foot + h * dr.tan(theta) * u
            d = p - it.p
            dist = dr.norm(d)
            ds = mi.DirectionSample3f()
            ds.p = p
            ds.n = mi.Normal3f(0.0, 0.0, 0.0)
            ds.uv = mi.Point2f(0.0, 0.0)
            ds.time = it.time
            ds.pdf = mi.Float(1.0)
            ds.delta = mi.Bool(True)
            ds.d = d / dist
            ds.dist = dist
            ds.emitter = mi.EmitterPtr(self)
            weight = self.intensity * ((tb - ta) / dist)
            return ds, dr.select(active, weight, 0.0)

        def pdf_direction(self, it, ds, active=True):
            return mi.Float(0.0)

        def eval_direction(self, it, ds, active=True):
            return mi.Color3f(0.0)

        def eval(self, si, active=True):
            return mi.Color3f(0.0)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            raise NotImplementedError("penumbra_line supports direct illumination only")

        def sample_position(self, time, sample, active=True):
            raise NotImplementedError("penumbra_line supports direct illumination only")

        def pdf_position(self, ps, active=True):
            return mi.Float(0.0)

        def sample_wavelengths(self, si, sample, active=True):
            return mi.Spectrum(0.0), self.intensity

        def bbox(self):
            return mi.ScalarBoundingBox3f(mi.ScalarPoint3f(dr.minimum(self.end0, self.end1).numpy().reshape(3)),
                                          mi.ScalarPoint3f(dr.maximum(self.end0, self.end1).numpy().reshape(3)))

        def traverse(self, callback):
            pass

        def parameters_changed(self, keys):
            pass

        def to_string(self):
            return "PenumbraLine[]"

    mi.register_bsdf("penumbra_phong", lambda props: PhongBSDF(props))
    mi.register_emitter("penumbra_line", lambda props: LineEmitter(props))
    _REGISTERED = True
