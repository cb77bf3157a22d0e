"""Mitsuba 3 path-traced ground truth (scene conversion, Phong BSDF plugin,
line emitter, pixel-centre rendering, cache). Not built yet: see issue 3."""
