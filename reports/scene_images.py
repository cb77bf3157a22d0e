"""A scene's images for its section, from the stored arrays: truth, exact
clipping and each method at its most accurate setting as full-resolution
PNGs, their error maps on one log scale with a colour bar, FLIP maps, the
penumbra crops' windows, and one grid PNG of them all for ``index.md``
(``reports.images`` draws; this module picks what to draw and names the
files)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from results.store import file_problem
from reports import images as scene_images_lib
from reports.columns import file_part, noise_rmse, scene_error
from reports.plots import pyplot

CROP_FRACTION = 5  # a penumbra crop is 1/5 of the image's smaller side ...
CROP_MIN = 16  # ... and at least 16 pixels,
CROP_ZOOM_MIN = 4  # shown at least 4x,
CROP_TARGET_PX = 240  # and at least this wide on the page


@dataclass
class SceneImages:
    """What a scene's section shows, as files under the report folder."""

    scene: str
    size: str
    width: int
    height: int
    tiles: list[dict] = field(default_factory=list)  # {"key", "title", "label", "error", "image", "error_map"}
    truth: str | None = None  # the truth's image, which every tile can flip to
    against: str = "truth"
    scale: scene_images_lib.ErrorScale | None = None
    colour_bar: str | None = None
    windows: list[dict] = field(default_factory=list)
    zoom: int = CROP_ZOOM_MIN
    grid: str | None = None  # the Markdown's image grid
    # FLIP error maps, one per method tile, {"key", "label", "image", "mean"}: written by _flip_maps
    # (results.image_metrics.flip_error_map of the stored arrays), shown on the page under "FLIP error maps"
    flip: list[dict] = field(default_factory=list)


def _flip_maps(images: SceneImages, radiance: dict[str, np.ndarray], reference: np.ndarray, valid: np.ndarray,
               out: Path) -> list[dict]:
    """FLIP maps (``results.image_metrics.flip_error_map``: LDR-FLIP of the
    tone-mapped images at the reference's exposure) of each tile against the
    reference (the truth, else exact), drawn on FLIP's 0..1 scale; computed
    from the stored arrays, as the error maps are."""
    from results.image_metrics import flip_error_map

    folder = Path(images.tiles[0]["image"]).parent.as_posix() if images.tiles else None
    maps = []
    for t in images.tiles:
        key = t["key"]
        if key == images.against or key not in radiance or folder is None:
            continue
        flip = flip_error_map(radiance[key], reference, valid)
        name = f"{folder}/flip_{key}.png"
        scene_images_lib.write_image(out / name, scene_images_lib.flip_rgb(flip, valid))
        maps.append({"key": t["title"], "label": t["label"], "image": name,
                     "mean": float(flip[valid].mean()) if valid.any() else None})
    return maps


def crop_geometry(width: int, height: int) -> tuple[int, int]:
    """(window size in pixels, zoom) of a scene's penumbra crops."""
    size = max(CROP_MIN, min(width, height) // CROP_FRACTION)
    return size, max(CROP_ZOOM_MIN, math.ceil(CROP_TARGET_PX / size))


def scene_images(df: pd.DataFrame, results: Path, err: str, out: Path, sizes: dict, say=print) -> dict:
    """Per scene at its section's size: truth, exact and each method at its
    most accurate setting as full-resolution PNGs, their error maps on one
    log scale, the penumbra windows, and the Markdown's image grid."""
    plt = pyplot()
    found: dict[str, SceneImages] = {}
    for (scene, size), g in df.groupby(["scene", "size"]):
        if sizes.get(scene) != size:
            continue
        e = scene_error(g, err)
        g = g[g["reason"].isna() & g[e].notna()]
        refs = [r for r in g["reference_arrays"] if isinstance(r, dict)] if "reference_arrays" in g else []
        if g.empty or not refs:
            continue
        problem = file_problem(results, refs[0])
        if problem:
            say(f"{scene} {size}: image grid left out: {problem}")
            continue
        with np.load(results / refs[0]["file"]) as z:
            arrays = {k: z[k] for k in z.files}
        valid = arrays["valid"]
        against = "truth" if "truth_radiance" in arrays else "exact"
        reference = arrays[f"{against}_radiance"]
        height, width = valid.shape
        folder = f"img/{file_part(scene)}_{size}"
        (out / folder).mkdir(parents=True, exist_ok=True)
        images = SceneImages(scene, size, width, height, against=against)
        radiance = {"exact": arrays["exact_radiance"]}
        if against == "truth":
            radiance["truth"] = reference
        polygon = "light_kind" in g and (g["light_kind"] == "polygon").any()
        reference_method = "polygon_exact" if polygon else "exact"
        titles = {"truth": ("truth", "Mitsuba path-traced truth"),
                  "exact": ("exact", "polygon_exact (Arvo; the reference)" if polygon
                            else "exact light clipping (the noise-free reference)")}
        best = g.loc[g.groupby("method")[e].idxmin()]
        same_as_exact = []
        for _, r in best.sort_values("method").iterrows():
            problem = file_problem(results, r["arrays"]) if isinstance(r.get("arrays"), dict) else "no arrays"
            if problem:
                say(f"{scene} {size}: {r['method']} left out of the images: {problem}")
                continue
            with np.load(results / r["arrays"]["file"]) as z:
                img = z["radiance"].copy()
            if np.array_equal(img, arrays["exact_radiance"]):
                if r["method"] != reference_method:  # the reference itself is what the panel shows
                    same_as_exact.append(f"{r['method']} ({r['short']})")  # shown once, as exact
                continue
            key = f"m_{file_part(r['method'])}"
            radiance[key] = img
            titles[key] = (r["method"], r["short"], r[e], noise_rmse(r))
        if same_as_exact:
            titles["exact"] = ("exact", titles["exact"][1] + "; bit-identical: " + ", ".join(same_as_exact))
        shown = scene_images_lib.display_images(radiance, valid, reference)
        errors = {k: scene_images_lib.absolute_error(v, reference) for k, v in radiance.items() if k != against}
        noise_variance = arrays["truth_radiance_var"].mean(axis=-1) if "truth_radiance_var" in arrays else None
        images.scale = scene_images_lib.error_scale(list(errors.values()), valid, noise_variance, against)
        for key in [k for k in ("truth", "exact") if k in shown] + [k for k in shown if k.startswith("m_")]:
            scene_images_lib.write_image(out / folder / f"{key}.png", shown[key])
            tile = {"key": key, "image": f"{folder}/{key}.png", "title": titles[key][0], "label": titles[key][1],
                    "error": titles[key][2] if len(titles[key]) > 2 else None,
                    "noise": titles[key][3] if len(titles[key]) > 3 else None, "error_map": None}
            if key in errors:
                scene_images_lib.write_image(out / folder / f"error_{key}.png",
                                             scene_images_lib.error_rgb(errors[key], valid, images.scale))
                tile["error_map"] = f"{folder}/error_{key}.png"
            images.tiles.append(tile)
        images.truth = f"{folder}/{against}.png"
        images.colour_bar = f"{folder}/error_scale.png"
        scene_images_lib.write_colour_bar(out / images.colour_bar, images.scale)
        window, images.zoom = crop_geometry(width, height)
        images.windows = scene_images_lib.crop_windows(arrays["exact_visibility"], valid,
                                                       {k: e for k, e in errors.items() if k != "exact"}, window)
        images.flip = _flip_maps(images, radiance, reference, valid, out)
        images.grid = _image_grid(plt, images, shown, errors, valid, out)
        found[scene] = images
    return found


def _image_grid(plt, images: SceneImages, shown: dict, errors: dict, valid: np.ndarray, out: Path) -> str:
    """One PNG of the scene's images over their error maps, for ``index.md``."""
    n = len(images.tiles)
    fig, axes = plt.subplots(2, n, figsize=(2.2 * n, 4.8), squeeze=False)
    for j, tile in enumerate(images.tiles):
        axes[0, j].imshow(shown[tile["key"]], interpolation="nearest")
        axes[0, j].set_title(f"{tile['title']}\n{tile['label']}", fontsize=6)
        if tile["key"] in errors:
            axes[1, j].imshow(scene_images_lib.error_rgb(errors[tile["key"]], valid, images.scale),
                              interpolation="nearest")
            axes[1, j].set_title(f"|error| vs {images.against}" + (f", rmse {tile['error']:.2g}"
                                                                    if tile["error"] is not None else ""), fontsize=6)
        else:
            axes[1, j].axis("off")
    for a in axes.ravel():
        a.set_xticks([])
        a.set_yticks([])
    from matplotlib.colors import LogNorm
    import matplotlib

    mappable = matplotlib.cm.ScalarMappable(norm=LogNorm(images.scale.low, images.scale.high),
                                            cmap=scene_images_lib.ERROR_CMAP)
    fig.colorbar(mappable, ax=axes[1, :].tolist(), shrink=0.7, label="|error| (log)")
    name = f"images_{file_part(images.scene)}_{images.size}.png"
    fig.savefig(out / name, dpi=100)
    plt.close(fig)
    return name
