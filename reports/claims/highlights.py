"""Claims 15 and 16: what §2.2 says its polygon-light images show: the shape
of the light in the highlight as the Phong exponent rises (Figs. 3-4), and
highlights that move with the viewpoint (Fig. 2).

Both compare an image's highlight with the light's *mirror image*: the
pixels whose mirror ray (the viewer's direction reflected about the normal)
meets the light, what a perfect mirror would show, computed from the scene
alone (``bench.claim_inputs.highlight_geometry``, stored beside the scene's
reference images). A highlight is the set of an object's pixels brighter than
half-way between the object's darkest and brightest (channel mean): the
half-maximum contour of its specular peak above its diffuse floor.

``highlight_stats`` turns one image and the geometry into per-object numbers
(``store_inputs`` puts them in each polygon-scene cell's ``highlights``
column); the judges read the analytic reference's cells (``polygon_exact``,
noise-free) and show the seed's own method's (``tanaka_takahashi``) beside.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .records import method_cells
from .registry import claim
from .setup import SETUP, ClaimSetup
from .verdicts import CONFIRMED, INCONCLUSIVE, REFUTED, Judgement, g3, group, judge_groups, not_measured

HIGHLIGHTS = "highlights"  # the per-object numbers of a polygon-scene cell (a dict column)
SHAPE_IOU = 0.7  # claim 15: the sharpest highlight overlaps the light's mirror image at least this much ...
SHAPE_MARGIN = 0.05  # ... and by this much more than the mirror image of the light turned by half its corner angle
MOVE_MATCH = 0.25  # claim 16: each view's highlight within this share of the predicted move of its mirror image
MOVE_NONE = 0.25  # claim 16: a measured move below this share of the predicted one is no move


def highlight_stats(radiance: np.ndarray, geometry: dict) -> dict:
    """Per object (by name): its Phong ``exponent``, the ``iou`` of its highlight with its part of the light's
    mirror image, the ``turned_iou`` with the turned light's mirror image (where the geometry has it), the
    ``disc_iou`` with a disc of the mirror image's pixel count at the mirror image's pixel centroid, the
    world-space ``centroid`` of the highlight and ``mirror_centroid`` of the mirror image, and both pixel
    counts. Objects the mirror image misses get no ``iou``."""
    lum = np.asarray(radiance, float).mean(axis=-1)
    ids, mirror = geometry["object_id"], np.asarray(geometry["mirror"], bool)
    position = np.asarray(geometry["position"], float)
    rows, cols = np.indices(ids.shape)
    out = {}
    for k, (name, exponent) in enumerate(zip(geometry["object_names"], geometry["object_exponents"])):
        mask = (ids == k) & np.isfinite(lum)
        if not mask.any():
            continue
        lo, hi = float(lum[mask].min()), float(lum[mask].max())
        high = mask & (lum > lo + 0.5 * (hi - lo)) if hi > lo else np.zeros_like(mask)
        mirrored = mask & mirror
        entry = {"exponent": float(exponent), "highlight_pixels": int(high.sum()), "mirror_pixels": int(mirrored.sum())}
        if high.any():
            entry["centroid"] = position[high].mean(axis=0).tolist()
        if mirrored.any():
            entry["mirror_centroid"] = position[mirrored].mean(axis=0).tolist()
            entry["iou"] = float((high & mirrored).sum() / (high | mirrored).sum())
            if "mirror_turned" in geometry:
                turned = mask & np.asarray(geometry["mirror_turned"], bool)
                entry["turned_iou"] = float((high & turned).sum() / max(1, (high | turned).sum()))
            cr, cc = rows[mirrored].mean(), cols[mirrored].mean()
            disc = mask & ((rows - cr) ** 2 + (cols - cc) ** 2 <= mirrored.sum() / math.pi)
            entry["disc_iou"] = float((high & disc).sum() / max(1, (high | disc).sum()))
        out[str(name)] = entry
    return out


BEST_BY = "rmse_radiance_exact"  # a method's cells beside the reference: its most accurate setting last


def _cell_highlights(df: pd.DataFrame, method: str, scene: str) -> list[tuple[str, dict]]:
    """(size, highlights) of ``method``'s cells on ``scene``, the most accurate (``BEST_BY``) last."""
    cells = method_cells(df[df["scene"] == scene], method)
    if HIGHLIGHTS not in cells:
        return []
    if BEST_BY in cells:
        cells = cells.assign(_e=pd.to_numeric(cells[BEST_BY], errors="coerce").fillna(float("inf")))
        cells = cells.sort_values("_e", ascending=False, kind="stable")
    return [(size, h) for size, h in zip(cells["size"], cells[HIGHLIGHTS]) if isinstance(h, dict) and h]


def _shape_of(highlights: dict) -> list[dict]:
    """The objects the mirror image falls on, by rising exponent."""
    return sorted((dict(v, object=k) for k, v in highlights.items() if "iou" in v and v["exponent"] > 0),
                  key=lambda v: v["exponent"])


@claim(15, "With a higher coefficient, the surface becomes smoother (less rough) and therefore the shape of the "
       "pentagonal light and star-shaped light can be observed from the image.",
       "§2.2 / Figs. 3-4",
       rule=lambda s: (
           f"On {' and '.join(s.shape_scenes)} (a pentagonal and a star light over panels of rising Phong exponent), "
           f"{s.polygon_reference}'s image (noise-free), per scene and image size: each panel's highlight (its "
           "pixels above half-way between its darkest and brightest) against its part of the light's mirror image "
           "(the pixels whose mirror ray meets the light) and against the mirror image of the light turned in its "
           "plane by half the angle between its convex corners (36° for a pentagon or a 5-pointed star: the same "
           "area and place, corners where the edges or notches were). Confirmed if the overlap (IoU) rises with "
           f"the exponent and at the highest exponent is ≥ {SHAPE_IOU} and exceeds the turned light's by ≥ "
           f"{SHAPE_MARGIN} (the highlight has the light's corners, not only its size and place); refuted if at "
           "the highest exponent it does not exceed the turned light's, or is no higher than at the lowest "
           "exponent; inconclusive otherwise. A disc of the mirror image's area and "
           f"{s.polygon_method}'s cells beside, not deciding."),
       reading="\"The shape of the light can be observed\" is read as: the highlight's outline follows the light's "
               "corners (it matches the light's mirror image better than the mirror image of the same light "
               "turned, which a round or shapeless highlight matches as well), and more so as the exponent rises.")
def claim_light_shape(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for scene in s.shape_scenes:
        for size, h in _cell_highlights(df, s.polygon_reference, scene):
            panels = [p for p in _shape_of(h) if "turned_iou" in p]
            if len(panels) < 2:
                continue
            ious = [p["iou"] for p in panels]
            margins = [p["iou"] - p["turned_iou"] for p in panels]
            top = panels[-1]
            rising = all(b > a for a, b in zip(ious, ious[1:]))
            because = ("IoU by exponent " + ", ".join(f"{p['exponent']:g}: {g3(p['iou'])} (turned light "
                                                      f"{g3(p['turned_iou'])})" for p in panels)
                       + f"; at {top['exponent']:g} a disc's {g3(top['disc_iou'])}")
            beside = _cell_highlights(df, s.polygon_method, scene)
            if beside:
                tt = [p for p in _shape_of(beside[-1][1]) if "turned_iou" in p]
                because += f" ({s.polygon_method}: " + ", ".join(f"{g3(p['iou'])}" for p in tt) + ")"
            if ious[-1] <= ious[0] or margins[-1] <= 0:
                verdict = REFUTED
            elif rising and top["iou"] >= SHAPE_IOU and margins[-1] >= SHAPE_MARGIN:
                verdict = CONFIRMED
            else:
                verdict = INCONCLUSIVE
            found.append(group(f"{scene} {size}", verdict, because, iou=ious, turned_iou=[p["turned_iou"] for p in panels],
                               disc_iou=top["disc_iou"], exponents=[p["exponent"] for p in panels]))
    if not found:
        return not_measured(f"no {s.polygon_reference} cells with highlight geometry on {', '.join(s.shape_scenes)} "
                            "(run the polygon group; `penumbra run` writes the geometry after the cells)")
    return judge_groups(found, "scenes")


def _moving_object(a: dict, b: dict) -> str | None:
    """The object both views see the light's mirror image on, the largest share of it."""
    both = [k for k in a if k in b and "iou" in a[k] and "iou" in b[k] and "centroid" in a[k] and "centroid" in b[k]]
    return max(both, key=lambda k: a[k]["mirror_pixels"] + b[k]["mirror_pixels"], default=None)


@claim(16, "Figure 2 (a) and (b) shows an office scene illuminated by an area light source from different view "
       "points. Highlight positions changed because they depends on the angle between the light source and the "
       "view point.",
       "§2.2 / Fig. 2",
       rule=lambda s: (
           f"{s.polygon_reference}'s images of {s.motion_scenes[0]} and {s.motion_scenes[1]} (one office, two "
           "viewpoints), same image size: on the object both views see the light's mirror image on (the largest), "
           "the world-space centroid of the highlight in each view against the centroid of the mirror image "
           "(where mirror geometry puts it). Confirmed if the predicted move is non-zero, each view's highlight lies "
           f"within {MOVE_MATCH:g} x the predicted move of its mirror image and the measured move is ≥ "
           f"{1 - MOVE_MATCH:g} x the predicted; refuted if the measured move is < {MOVE_NONE:g} x the predicted; "
           "inconclusive otherwise."),
       reading="\"Highlight positions changed because they depend on the angle\" is read as: the highlight moves, "
               "and by what the mirror geometry of each viewpoint predicts.")
def claim_highlights_move(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    first = dict(_cell_highlights(df, s.polygon_reference, s.motion_scenes[0]))
    second = dict(_cell_highlights(df, s.polygon_reference, s.motion_scenes[1]))
    found = []
    for size in sorted(set(first) & set(second)):
        a, b = first[size], second[size]
        name = _moving_object(a, b)
        if name is None:
            continue
        ca, cb = np.array(a[name]["centroid"]), np.array(b[name]["centroid"])
        ma, mb = np.array(a[name]["mirror_centroid"]), np.array(b[name]["mirror_centroid"])
        predicted, measured = float(np.linalg.norm(ma - mb)), float(np.linalg.norm(ca - cb))
        off = max(float(np.linalg.norm(ca - ma)), float(np.linalg.norm(cb - mb)))
        because = (f"on the {name!r}: the mirror image moves {g3(predicted)}, the highlight {g3(measured)}; the "
                   f"highlight lies {g3(off)} from the mirror image at most")
        if predicted <= 0:
            verdict = INCONCLUSIVE
        elif measured < MOVE_NONE * predicted:
            verdict = REFUTED
        elif off <= MOVE_MATCH * predicted and measured >= (1 - MOVE_MATCH) * predicted:
            verdict = CONFIRMED
        else:
            verdict = INCONCLUSIVE
        found.append(group(f"{name} {size}", verdict, because, predicted_move=predicted, measured_move=measured,
                           offset=off))
    if not found:
        return not_measured(f"no {s.polygon_reference} cells with highlight geometry on both "
                            f"{' and '.join(s.motion_scenes)} at one image size")
    return judge_groups(found, "image sizes")
