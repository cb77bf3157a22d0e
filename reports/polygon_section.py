"""The report's section on polygonal lights (§2.2 of the seed): per scene lit
by a polygon, whether the truth agrees with the analytic reference (a
per-pixel t-test of the reference against the truth's mean and variance),
and each method's best setting (error against the truth and against the
reference, its render time). The scenes' own sections, further down, hold
their images (truth, reference, each method's best), error maps and error
against time; this one links to them.

Reads the store's records and reference arrays; runs nothing."""

from __future__ import annotations

import numpy as np
import pandas as pd

from results.store import StoreView
from reports.columns import EXACT_ERROR, HEADLINE_ERROR
from reports.extra_sections import given, scored, setting
from reports.section import Section
from reports.table import Table

T_LIMIT = 4.0  # |t| beyond this is a disagreement; the truth passes with at most T_SHARE of its pixels beyond
T_SHARE = 1e-3
FLOOR = 1e-6  # of the image's brightest truth value: the resolution term's stand-in (``reference_t_test``)


def light_kinds(df: pd.DataFrame) -> pd.Series:
    """Each record's light kind (``line`` for records written before polygon lights)."""
    if "light_kind" not in df:
        return pd.Series(["line"] * len(df), index=df.index)
    return df["light_kind"].map(lambda k: k if isinstance(k, str) else "line")


def reference_t_test(view: StoreView, reference_file: str) -> dict | None:
    """Share of the truth's valid pixels whose analytic reference lies beyond |t| = ``T_LIMIT`` of the truth's
    mean (radiance, every channel), and the values tested. t = (reference - mean) / sqrt(var of the mean +
    floor^2): the truth's own resolution term is not stored with the reference images, so ``FLOOR`` of the
    image's brightest truth value stands in for it: a pixel no sample reached (variance 0) whose reference is
    a few 1e-8 of the image's scale is not a disagreement."""
    try:
        with np.load(view.out / reference_file) as z:
            exact, mean, var = (np.asarray(z[k], float) for k in ("exact_radiance", "truth_radiance",
                                                                    "truth_radiance_var"))
            valid = np.asarray(z["truth_valid"], bool) & np.asarray(z["valid"], bool)
    except (OSError, ValueError, KeyError):
        return None
    diff, v = (exact - mean)[valid], var[valid]
    floor = FLOOR * float(np.abs(mean[valid]).max()) if diff.size else 0.0
    spread = np.sqrt(v + floor ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(spread > 0, np.abs(diff) / spread, np.where(diff == 0, 0.0, np.inf))
    return {"beyond": float((t > T_LIMIT).mean()) if t.size else float("nan"), "values": int(t.size)}


def polygon_lights(df: pd.DataFrame, view: StoreView) -> Section | None:
    d = scored(df)
    d = d[light_kinds(d) == "polygon"]
    if d.empty:
        return None
    accuracy = Table(["scene", "size", "truth spp", f"pixel values beyond |t| = {T_LIMIT:g}", "verdict"])
    best = Table(["scene", "size", "method", "settings", "best setting", "radiance RMSE vs truth",
                  "radiance RMSE vs reference", "render (s)"])
    for (scene, size), g in d.groupby(["scene", "size"]):
        ref = next((r["file"] for r in g.get("reference_arrays", []) if isinstance(r, dict) and r.get("file")), None)
        test = reference_t_test(view, ref) if ref else None
        spp = g["truth_spp"].dropna().max() if "truth_spp" in g else None
        if test is not None:
            verdict = "agrees" if test["beyond"] <= T_SHARE else "disagrees"
            accuracy.rows.append([scene, size, spp, f"{100 * test['beyond']:.3f}% of {test['values']}", verdict])
        else:
            accuracy.rows.append([scene, size, spp, "no truth stored", ""])
        for method, m in g.groupby("method"):
            # noise-free: the methods' errors against the reference lie far below the truth's noise (at 1024 spp
            # the truth's own RMSE is ~0.5% of the radiance), so ranking by the truth would rank its noise
            by = EXACT_ERROR if EXACT_ERROR in m and m[EXACT_ERROR].notna().any() else HEADLINE_ERROR
            if by not in m or m[by].isna().all():
                continue
            b = m.loc[m[by].idxmin()]
            best.rows.append([scene, size, method, len(m), setting(given(b)), b.get(HEADLINE_ERROR),
                              b.get(EXACT_ERROR), float(b["render_seconds"])])
    return Section(
        "polygon-lights", "Polygonal lights (§2.2): accuracy against the truth and the reference",
        text=("Scenes lit by a polygonal light, shaded unshadowed as the seed's §2.2 does (README, \"The model\"). "
              "First table: the analytic reference (`polygon_exact`, Arvo's irradiance tensors) against the "
              "Mitsuba truth (its own `area` emitter on the triangulated polygon), per pixel and channel: "
              f"t = (reference - truth mean) / the truth's standard error (with a floor of {FLOOR:g} of the image's "
              "brightest value for pixels no sample reached); the truth agrees when at most "
              f"{100 * T_SHARE:g}% of values lie beyond |t| = {T_LIMIT:g}. Second table: per scene and method, the "
              "setting with the lowest radiance error against the reference (noise-free: the methods' errors lie "
              "far below the truth's noise, which would rank its own noise), its error against the truth beside, "
              "and its render time (warm median). Each scene's images, error maps and error against time "
              "are in its own section below."),
        tables=[("Reference against truth", accuracy), ("Each method's best setting", best)])
