"""Image metrics that need whole images (a spatial filter), not a list of
pixel values: FLIP (Andersson et al. 2020), computed by ``results.flip``,
a numpy port of NVIDIA's C++ FLIP that matches the ``flip-evaluator``
package's LDR map to float32 rounding (``tests/test_flip.py``).

**LDR-FLIP on the tone-mapped images, not HDR-FLIP on radiance.** The
images a user of the suite looks at (``radiance.png``, the report's grids)
are the project's one tone map (``results.tonemap``: an exposure that
puts the 99th percentile of the brightest channel at 0.9, then sRGB), and
FLIP is meant to score what a viewer sees flipping between two images.
HDR-FLIP instead tone-maps with its own curve (ACES by default) at a range
of exposures from the reference's maximum to its *median* luminance: our
images have black backgrounds and umbrae, so the median is often 0 and the
stop exposure infinite (measured: ``startExposure: inf`` on a test image),
and it costs one LDR-FLIP per exposure. Direct light on diffuse and glossy
surfaces with no visible emitter has a small dynamic range: one exposure
clips only pixels brighter than 1/0.9 of the 99th percentile. Both images
get the *reference's* exposure, so a method that is too bright or too dark
everywhere is scored for it (a per-image exposure would hide that).

Pixels outside ``valid`` (no surface, or not valid in either image) are
given the reference's value in the test image before FLIP runs, so they add
no difference of their own; the map is 0 there. FLIP is then a mean of the
map over the pixels a registry mask selects (``results.metrics``)."""

from __future__ import annotations

import math

import numpy as np

from .flip import check_image, ldr_flip
from .tonemap import auto_exposure, tonemap

# Pixels per degree of visual angle the FLIP observer sees: FLIP's default
# viewing condition, a 0.7 m wide 4K monitor (3840 pixels across) watched
# from 0.7 m: one degree there covers 0.7 m * pi/180 of screen (FLIP's
# small-angle rule), at 3840 / 0.7 pixels per metre: 67.02 pixels. It sets
# the width of FLIP's contrast-sensitivity and feature filters in pixels.
FLIP_VIEWING_DISTANCE_M = 0.7
FLIP_MONITOR_WIDTH_M = 0.7
FLIP_MONITOR_WIDTH_PX = 3840
FLIP_PPD = FLIP_VIEWING_DISTANCE_M * (FLIP_MONITOR_WIDTH_PX / FLIP_MONITOR_WIDTH_M) * math.pi / 180


def flip_error_map(test_radiance, reference_radiance, valid) -> np.ndarray:
    """Per-pixel LDR-FLIP error (float32 [H, W], in [0, 1]) of
    ``test_radiance`` against ``reference_radiance`` (linear RGB [H, W, 3]),
    both tone-mapped with the reference's exposure; 0 outside ``valid``
    ([H, W] bool)."""
    reference = check_image("reference_radiance", reference_radiance)
    test = check_image("test_radiance", test_radiance, reference.shape, "reference_radiance")
    valid = np.asarray(valid)
    if valid.shape != reference.shape[:2] or valid.dtype != bool:
        raise ValueError(f"valid: expected an [H, W] bool mask of shape {reference.shape[:2]}, got "
                         f"{valid.dtype} {valid.shape}")
    if not valid.any() or not (np.any(test != reference, axis=-1) & valid).any():
        # identical images where it counts (outside ``valid`` the test takes the reference's values): FLIP of an
        # image against itself is 0 at every pixel (tests/test_flip.py), so the evaluation is skipped
        # (exact's own cells, and a light buffer whose image is exact's, bit for bit)
        return np.zeros(valid.shape, dtype=np.float32)
    exposure = auto_exposure(reference, valid)
    reference_ldr = tonemap(reference, exposure).astype(np.float32)
    test_ldr = np.where(valid[..., None], tonemap(test, exposure), reference_ldr).astype(np.float32)
    return np.where(valid, ldr_flip(reference_ldr, test_ldr, FLIP_PPD), np.float32(0.0))
