"""Mitsuba 3 path-traced ground truth: scene conversion, the Phong BSDF and
line-emitter plugins, pixel-centre rendering with per-pixel variance, the
checksummed on-disk cache, and the statistics that compare renders."""
