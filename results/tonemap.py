"""The project's one tone map, for every PNG it writes (``render``'s and
``reference``'s ``radiance.png``, the report's images): linear radiance
times an exposure, clipped to [0, 1], then the sRGB transfer curve
(IEC 61966-2-1: linear below 0.0031308, a 1/2.4 power above). The default
exposure puts the 99th percentile of the brightest channel over the valid
pixels at 0.9, so a few specular peaks do not darken the image. It is also
what FLIP scores (``results.image_metrics``). Its own module, importing
nothing of the project, so that the metric code's hash
(``results.metrics.metrics_code``) covers it and nothing else."""

from __future__ import annotations

import numpy as np

EXPOSURE_PERCENTILE = 99.0
EXPOSURE_TARGET = 0.9


def srgb(linear: np.ndarray) -> np.ndarray:
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def auto_exposure(radiance: np.ndarray, valid: np.ndarray) -> float:
    """Scale that puts the 99th percentile of the brightest channel at 0.9."""
    values = radiance[valid].max(axis=-1) if valid.any() else np.zeros(1)
    top = float(np.percentile(values, EXPOSURE_PERCENTILE)) if values.size else 0.0
    return EXPOSURE_TARGET / top if top > 0 else 1.0


def tonemap(radiance: np.ndarray, exposure: float) -> np.ndarray:
    """Display values in [0, 1] of linear ``radiance`` at ``exposure``."""
    return srgb(radiance * exposure)
