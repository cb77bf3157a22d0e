"""The report's images of one scene, from its stored arrays: tone-mapped
radiance at full resolution (one exposure per scene, the truth's), error
maps on a shared log scale with a colour bar, and the windows that the
page shows zoomed in (``crop_windows``).

Error maps are the per-pixel absolute radiance error (mean over RGB)
against the truth where there is one, else against exact clipping, on a
logarithmic scale shared by every method of the scene: from the truth's
noise RMSE (the root of its pixel means' mean variance; errors below it
are not resolved and take the scale's lowest colour) or, without a truth,
1/1000 of the top, to the largest 99.9th percentile over the methods. Pixels where no surface was hit are grey."""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from results.tonemap import auto_exposure, tonemap
from infra.atomic import write_bytes, write_png
from reports.axes import legible_log_axis

ERROR_CMAP = "magma"
ERROR_TOP_PERCENTILE = 99.9
ERROR_DECADES_WITHOUT_NOISE = 3.0  # the scale's range when no truth noise sets its bottom
NO_SURFACE_GREY = 0.35


@dataclass(frozen=True)
class ErrorScale:
    low: float
    high: float
    against: str  # "truth" | "exact"
    low_is_noise: bool


def display_images(radiance: dict[str, np.ndarray], valid: np.ndarray, reference: np.ndarray) -> dict[str, np.ndarray]:
    """Each image in [0, 1] through the project's tone map, at the
    reference's exposure, so that brightness compares across images."""
    exposure = auto_exposure(reference, valid)
    return {k: tonemap(v, exposure) for k, v in radiance.items()}


def absolute_error(test: np.ndarray, reference: np.ndarray) -> np.ndarray:
    return np.abs(np.asarray(test, np.float64) - np.asarray(reference, np.float64)).mean(axis=-1)


def error_scale(errors: list[np.ndarray], valid: np.ndarray, noise_variance: np.ndarray | None,
                against: str) -> ErrorScale:
    """The shared log scale of a scene's error maps (module docstring)."""
    tops = [float(np.percentile(e[valid], ERROR_TOP_PERCENTILE)) for e in errors if valid.any()]
    high = max([t for t in tops if np.isfinite(t)] + [0.0])
    noise = float(np.sqrt(np.mean(noise_variance[valid]))) if noise_variance is not None and valid.any() else 0.0
    if noise > 0:
        low, from_noise = noise, True
    else:
        low, from_noise = (high if high > 0 else 1.0) * 10 ** -ERROR_DECADES_WITHOUT_NOISE, False
    if high <= low:
        high = low * 10.0  # every error is below the floor: a decade above it, all in the lowest colour
    return ErrorScale(low, high, against, from_noise)


def error_rgb(error: np.ndarray, valid: np.ndarray, scale: ErrorScale) -> np.ndarray:
    """``error`` [H, W] as colours of ``ERROR_CMAP`` on the log scale."""
    import matplotlib

    t = (np.log10(np.clip(error, scale.low, scale.high)) - np.log10(scale.low)) / \
        (np.log10(scale.high) - np.log10(scale.low))
    rgb = matplotlib.colormaps[ERROR_CMAP](np.nan_to_num(t, nan=0.0))[..., :3]
    rgb[~valid] = NO_SURFACE_GREY
    return rgb


def write_colour_bar(path: Path, scale: ErrorScale, width_px: int = 512) -> None:
    """A horizontal colour bar of the scale, labelled with its quantity."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    dpi = 100
    fig = plt.figure(figsize=(width_px / dpi, 0.9), dpi=dpi)
    ax = fig.add_axes((0.03, 0.55, 0.94, 0.3))
    mappable = matplotlib.cm.ScalarMappable(norm=LogNorm(scale.low, scale.high), cmap=ERROR_CMAP)
    bar = fig.colorbar(mappable, cax=ax, orientation="horizontal")
    legible_log_axis(bar.ax.xaxis)
    bar.ax.tick_params(labelsize=8)
    floor = "truth's noise RMSE" if scale.low_is_noise else f"1/{10 ** ERROR_DECADES_WITHOUT_NOISE:g} of the top"
    bar.set_label(f"|radiance − {scale.against}|, mean over RGB (log; left end: {floor})", fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    write_bytes(path, buf.getvalue())


def best_windows(score: np.ndarray, size: int, count: int, taken: list[dict] = ()) -> list[tuple[int, int, float]]:
    """Up to ``count`` ``size`` x ``size`` windows (top-left x, y, summed
    score) with the largest sums of ``score``, best first, overlapping
    neither each other nor the windows in ``taken``; only windows whose sum
    is positive."""
    h, w = score.shape
    size = int(min(size, h, w))
    integral = np.zeros((h + 1, w + 1), dtype=np.float64)
    integral[1:, 1:] = np.asarray(score, np.float64).cumsum(0).cumsum(1)
    # the sum of the window whose top-left corner is (y, x), for every corner at once
    sums = integral[size:, size:] - integral[:-size, size:] - integral[size:, :-size] + integral[:-size, :-size]

    def exclude(x, y, s):  # every corner whose window would overlap the window at (x, y) of side s
        sums[max(0, y - size + 1):y + s, max(0, x - size + 1):x + s] = -np.inf

    for t in taken:
        exclude(t["x"], t["y"], t["size"])
    out = []
    for _ in range(count):
        y, x = np.unravel_index(int(np.argmax(sums)), sums.shape)
        if not sums[y, x] > 0:
            break
        out.append((int(x), int(y), float(sums[y, x])))
        exclude(x, y, size)
    return out


def penumbra_mask(exact_visibility: np.ndarray, valid: np.ndarray) -> np.ndarray:
    from results.metrics import penumbra_mask as mask  # the metrics' own mask, so crops and scores agree

    return mask(exact_visibility, valid)


def crop_windows(exact_visibility: np.ndarray, valid: np.ndarray, errors: dict[str, np.ndarray], size: int) -> list[dict]:
    """The scene's zoomed crops, each ``{"x", "y", "size", "penumbra_pixels", "why"}``:

    - where the penumbra has the most structure: the largest sum of the
      exact visibility's gradient magnitude over penumbra pixels
      (0 < visibility < 1), e.g. a contact shadow's fast edge, or the most
      penumbra pixels where the visibility is constant across them;
    - where the methods are most wrong: the largest sum over methods of each
      method's error map over its own mean, so every method counts alike,
      not overlapping the first."""
    penumbra = penumbra_mask(exact_visibility, valid)
    gy, gx = np.gradient(np.where(valid, exact_visibility, 0.0).astype(np.float64))
    structure = np.where(penumbra, np.hypot(gx, gy), 0.0)
    if not structure.any():
        structure = penumbra.astype(np.float64)
    count = np.zeros((exact_visibility.shape[0] + 1, exact_visibility.shape[1] + 1), dtype=np.int64)
    count[1:, 1:] = penumbra.astype(np.int64).cumsum(0).cumsum(1)

    def entry(x, y, s, why):
        pixels = count[y + s, x + s] - count[y, x + s] - count[y + s, x] + count[y, x]
        return {"x": x, "y": y, "size": s, "penumbra_pixels": int(pixels), "why": why}

    size = int(min(size, *exact_visibility.shape))
    out = [entry(x, y, size, "the most penumbra structure (sum of the exact visibility's gradient over "
                             "penumbra pixels)") for x, y, _ in best_windows(structure, size, 1)]
    wrong = np.zeros(exact_visibility.shape, dtype=np.float64)
    for e in errors.values():
        mean = float(e[valid].mean()) if valid.any() else 0.0
        if mean > 0:
            wrong += np.where(valid, e / mean, 0.0)
    out += [entry(x, y, size, "where the methods are most wrong (sum over methods of each error map over its "
                              "mean)") for x, y, _ in best_windows(wrong, size, 1, out)]
    return out


FLIP_CMAP = "magma"  # FLIP's own error maps are drawn in magma, 0 (black) to 1


def flip_rgb(flip: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """A FLIP error map [H, W] (values in [0, 1]) as colours of ``FLIP_CMAP``
    on FLIP's linear 0..1 scale, the same for every method and scene."""
    import matplotlib

    rgb = matplotlib.colormaps[FLIP_CMAP](np.clip(np.nan_to_num(flip, nan=0.0), 0.0, 1.0))[..., :3]
    rgb[~valid] = NO_SURFACE_GREY
    return rgb


def write_image(path: Path, rgb: np.ndarray) -> None:
    write_png(path, rgb)
