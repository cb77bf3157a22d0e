"""Claims 1-4: how the build and the render scale, with the map resolution,
the image size and the scene's complexity. Decided on the deterministic
work counts (``methods.work``), the time's bootstrap interval beside as
corroboration."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .fits import loglog_slope
from .records import (MIN_SWEEP, groups, is_report_way, method_cells, most_values, per_value, per_value_samples,
                      per_value_stage_samples, psm_sweeps, visibility_samples, with_timings, with_work)
from .registry import claim
from .setup import REPORT_WAY_RULE, SETUP, ClaimSetup
from .verdicts import (CONFIRMED, INCONCLUSIVE, REFUTED, Judgement, contains, g3, group, judge_report_way, not_measured,
                       note_disagreements, slope_verdict, time_corroboration)

# Scaling claims (1-4) are decided on the work counts (methods.work: deterministic), so their slopes
# are exact numbers and the tolerances below allow for the counts' own small variation (layers per cell,
# points per row), not for timing noise; the time's slope is judged by its bootstrap interval beside.
GROW_EXPONENT = 2.0  # claim 1: "proportional to their resolutions": R x R cells (Table 1's slope: 2.04)
GROW_TOL, GROW_FAIL = 0.15, 0.5  # claim 1: work slope within 2 ± 0.15 confirms; beyond 2 ± 0.5 refutes
FLAT_TOL, FLAT_FAIL = 0.05, 0.25  # claims 2, 4: |work slope| ≤ 0.05 is flat; > 0.25 is a dependence
LINEAR_TOL, LINEAR_FAIL = 0.1, 0.25  # claim 3: work slope against pixels within 1 ± 0.1; beyond 1 ± 0.25
TIME_FLAT = 0.1  # claims 2, 4: the time slope's interval inside ±0.1 agrees (wholly outside: disagrees)
TIME_LINEAR = 0.2  # claim 3: the time slope's interval inside 1 ± 0.2 agrees
COMPLEXITY_RANGE = 100.0  # claim 4: the triangle counts must span this factor
TIME_NOTE = ("The time's log-log slope and its bootstrap 95% interval (bench.timing: calibrated samples) are "
             "given beside as corroboration, judged by the band stated; where they disagree with the work "
             "counts, the verdict says so and stays the work counts'. ")


def _no_resolution_sweep(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    return not_measured(f"no {s.psm} resolution sweep with ≥ {MIN_SWEEP} resolutions (one scene, image size and "
                        "setting)", most_resolutions_in_a_sweep=most_values(df, "resolution", s=s))


@claim(1, "The computational time and required memory for constructing the shadow maps and polygonal shadow "
       "maps are proportional to their resolutions.",
       "§5 / Table 1",
       rule=lambda s: (
           f"Per {s.psm} resolution sweep (one scene, image size and setting, ≥ {MIN_SWEEP} resolutions R), "
           "decided on the build stages' work counts (methods.work: rays + texels + pair tests; deterministic): "
           f"confirmed if their log-log slope against R is within {GROW_EXPONENT:g} ± {GROW_TOL} and the build "
           f"bytes rise at every step; refuted if the slope is beyond {GROW_EXPONENT:g} ± {GROW_FAIL} or the "
           f"bytes do not grow over the sweep; inconclusive otherwise. Time beside: agrees if the build time "
           f"slope's interval contains {GROW_EXPONENT:g}, disagrees if it lies outside "
           f"{GROW_EXPONENT - GROW_FAIL:g}..{GROW_EXPONENT + GROW_FAIL:g}. " + TIME_NOTE
           + "All sweeps confirm: confirmed; any refutes: refuted. " + REPORT_WAY_RULE),
       reading="\"Resolution\" is a map's R x R cells (\"a 500*500 resolution shadow map\", §4.5), so "
               "proportional means growth as R² (Table 1's build times grow with slope 2.04); memory must "
               "rise at every step.")
def claim_build_growth(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in psm_sweeps(with_work(df), "resolution", s=s):
        per = per_value(g, "resolution", ["build_s", "build_bytes", "build_work"])
        res, b, w = per.index.to_numpy(float), per["build_bytes"].to_numpy(), per["build_work"].to_numpy()
        work_slope = loglog_slope(res, w)
        bytes_rise = bool(np.all(np.diff(b) > 0))
        verdict = slope_verdict(work_slope, GROW_EXPONENT, GROW_TOL, GROW_FAIL)
        if not bytes_rise and b[-1] <= b[0]:
            verdict = REFUTED
        elif not bytes_rise and verdict == CONFIRMED:
            verdict = INCONCLUSIVE
        x, samples = per_value_samples(g, "resolution", "build_samples")
        time = time_corroboration(x, samples, (GROW_EXPONENT - GROW_FAIL, GROW_EXPONENT + GROW_FAIL), verdict,
                                  judge=contains(GROW_EXPONENT, GROW_EXPONENT - GROW_FAIL, GROW_EXPONENT + GROW_FAIL))
        because = (f"build work log-log slope {g3(work_slope)} (R² growth: {GROW_EXPONENT:g}); bytes "
                   f"{'rise at every step' if bytes_rise else 'do not rise at every step'} "
                   f"(x{g3(b[-1] / b[0] if b[0] else np.nan)} over the sweep); {time['time_note']}")
        found.append(group(label, verdict, because, resolutions=res, build_work=w, build_work_loglog_slope=work_slope,
                           build_bytes=b, bytes_loglog_slope=loglog_slope(res, b),
                           build_seconds_median=per["build_s"].to_numpy(), **time, report_way=is_report_way(g)))
    if not found:
        return _no_resolution_sweep(df, s)
    return note_disagreements(judge_report_way(found, "resolution sweeps"))


@claim(2, "Table 1: the rendering time is 17.26-19.45 s at every map resolution from 100 to 500 (the report's "
       "column of rendering times, flat while the build times grow 27-fold)",
       "§4.5 / Table 1",
       rule=lambda s: (
           f"Per {s.psm} resolution sweep (≥ {MIN_SWEEP} resolutions), decided on the render stages' work counts "
           f"(every count summed: deterministic): confirmed if |log-log slope| ≤ {FLAT_TOL}; refuted if > "
           f"{FLAT_FAIL}; inconclusive otherwise. Time beside: the render time slope's interval inside "
           f"±{TIME_FLAT} agrees, wholly outside disagrees. " + TIME_NOTE
           + "All sweeps confirm: confirmed; any refutes: refuted. " + REPORT_WAY_RULE),
       reading="\"after the shadow maps have been constructed, the rendering time of shadows is ...\" "
               "(§5): Table 1's rendering column stays at 17.24-19.45 s while the maps grow from 100 to 500.")
def claim_render_flat_in_resolution(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in psm_sweeps(with_work(df), "resolution", s=s):
        per = per_value(g, "resolution", ["render_seconds", "render_work"])
        res, w = per.index.to_numpy(float), per["render_work"].to_numpy()
        work_slope = loglog_slope(res, w)
        verdict = slope_verdict(work_slope, 0.0, FLAT_TOL, FLAT_FAIL)
        x, samples = per_value_samples(g, "resolution", "render_samples")
        time = time_corroboration(x, samples, (-TIME_FLAT, TIME_FLAT), verdict)
        because = f"render work log-log slope {g3(work_slope)} (max/min x{g3(np.nanmax(w) / np.nanmin(w))}); " \
                  f"{time['time_note']}"
        found.append(group(label, verdict, because, resolutions=res, render_work=w, render_work_loglog_slope=work_slope,
                           render_seconds_median=per["render_seconds"].to_numpy(), **time,
                           report_way=is_report_way(g)))
    if not found:
        return _no_resolution_sweep(df, s)
    return note_disagreements(judge_report_way(found, "resolution sweeps"))


@claim(3, "the rendering time of shadows is linear in the resolution of the image",
       "§5 / Table 2",
       rule=lambda s: (
           f"Per {s.psm} image-size sweep (one scene and setting, ≥ {MIN_SWEEP} sizes), decided on the render "
           f"work counts: confirmed if their log-log slope against pixels is within 1 ± {LINEAR_TOL}; refuted if "
           f"beyond 1 ± {LINEAR_FAIL}; inconclusive otherwise. Time beside: the render time slope's interval "
           f"inside 1 ± {TIME_LINEAR} agrees, wholly outside disagrees. " + TIME_NOTE + REPORT_WAY_RULE),
       reading="\"resolution of the image\" is its pixel count (Table 2: 100*100 ... 1000*1000); linear: "
               "the work per pixel does not change with size (log-log slope 1).")
def claim_render_linear_in_pixels(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    found = []
    for label, g in psm_sweeps(with_work(df), "pixels_total", by=("scene",), s=s):
        per = per_value(g, "pixels_total", ["render_seconds", "render_work"])
        px, w = per.index.to_numpy(float), per["render_work"].to_numpy()
        work_slope = loglog_slope(px, w)
        verdict = slope_verdict(work_slope, 1.0, LINEAR_TOL, LINEAR_FAIL)
        x, samples = per_value_samples(g, "pixels_total", "render_samples")
        time = time_corroboration(x, samples, (1.0 - TIME_LINEAR, 1.0 + TIME_LINEAR), verdict)
        because = f"render work log-log slope {g3(work_slope)} against pixels; {time['time_note']}"
        found.append(group(label, verdict, because, pixels=px, render_work=w, render_work_loglog_slope=work_slope,
                           render_seconds_median=per["render_seconds"].to_numpy(), **time,
                           report_way=is_report_way(g)))
    if not found:
        return not_measured(f"no {s.psm} image-size sweep with ≥ {MIN_SWEEP} sizes (one scene and setting)",
                            most_sizes_in_a_sweep=most_values(df, "pixels_total", by=("scene",), s=s))
    return note_disagreements(judge_report_way(found, "image-size sweeps"))


@claim(4, "The obvious advantage is the rendering time is independent from the scene complexity.",
       "§4.5 / §5",
       rule=lambda s: (
           f"{s.psm} on each scene family ({', '.join(f + '_*' for f in s.complexity_families)}: one plate cut into "
           f"ever more triangles, and into ever more separate tiles; ≥ {MIN_SWEEP} triangle counts spanning "
           f"≥ {COMPLEXITY_RANGE:g}x), per family, image size and setting, decided on the visibility stage's "
           f"work counts (the 'rendering' stage where shading is its own stage; else the whole render): "
           f"confirmed if |log-log slope against triangles| ≤ {FLAT_TOL} for every family; refuted if the slope "
           f"is > {FLAT_FAIL} for any (one family where the work grows is a counter-example); inconclusive "
           f"otherwise. Time beside: the visibility time slope's interval inside ±{TIME_FLAT} agrees. "
           + TIME_NOTE + REPORT_WAY_RULE),
       reading="\"scene complexity\" is the number of triangles (with the same shadow, and with more "
               "silhouettes); \"independent\": a flat slope.")
def claim_render_flat_in_complexity(df: pd.DataFrame, s: ClaimSetup = SETUP) -> Judgement:
    psm = method_cells(df, s.psm)
    family = psm["scene"].map(lambda name: next((f for f in s.complexity_families if name.startswith(f + "_")), None))
    psm = with_work(with_timings(psm.assign(family=family)[family.notna()]))
    found = []
    for label, g in groups(psm, ("family", "size")):
        per = per_value(g, "triangles", ["render_seconds", "visibility_work", "render_work"])
        tri = per.index.to_numpy(float)
        if len(tri) < MIN_SWEEP or tri.max() < COMPLEXITY_RANGE * tri.min():
            continue
        vis_slope = loglog_slope(tri, per["visibility_work"].to_numpy())
        whole = loglog_slope(tri, per["render_work"].to_numpy())
        decisive, what = (vis_slope, "visibility") if math.isfinite(vis_slope) else (whole, "whole render")
        verdict = CONFIRMED if abs(decisive) <= FLAT_TOL else REFUTED if decisive > FLAT_FAIL else INCONCLUSIVE
        x, samples = per_value_stage_samples(g, "triangles", visibility_samples)
        if not all(samples):
            x, samples = per_value_samples(g, "triangles", "render_samples")
        time = time_corroboration(x, samples, (-TIME_FLAT, TIME_FLAT), verdict)
        because = f"{what} work log-log slope {g3(decisive)} over {g3(tri.min())}..{g3(tri.max())} triangles; " \
                  f"{time['time_note']}"
        found.append(group(label, verdict, because, triangles=tri, visibility_work=per["visibility_work"].to_numpy(),
                           render_work=per["render_work"].to_numpy(), visibility_work_loglog_slope=vis_slope,
                           render_work_loglog_slope=whole, render_seconds_median=per["render_seconds"].to_numpy(),
                           **time, report_way=is_report_way(g)))
    if not found:
        return not_measured(f"no {s.psm} cells on ≥ {MIN_SWEEP} scenes of one family ({', '.join(f + '_*' for f in s.complexity_families)}) spanning "
                            f"≥ {COMPLEXITY_RANGE:g}x in triangles (one image size and setting)")
    return note_disagreements(judge_report_way(found, "complexity sweeps"))
