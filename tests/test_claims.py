"""The report's claims: every verdict branch of every claim on small
synthetic tables (only the columns the claims read), and the claims of a
real smoke store."""

import json

import numpy as np
import pandas as pd
import pytest

from reports import claims as C
from reports.claims import CONFIRMED, INCONCLUSIVE, NOT_MEASURED, PSM, REFUTED, VERDICTS


def stages(build=(0.1,), build_bytes=(1000,), render=1.0, shading=None, map0_detail=None, build_work=None,
           render_work=None, build_samples=None, render_samples=None):
    """A cell's stages: build stages with times, bytes and work counts, a
    rendering stage, and a shading stage where ``shading`` is given;
    ``*_samples``: the timed samples of the (first) build and the rendering
    stage (bench.timing), none where not given (an old record)."""
    out = [{"name": f"build {i}", "kind": "build", "warm_median": t, "bytes": b, "detail": {},
            "work": {"texels": build_work if build_work is not None else 0}}
           for i, (t, b) in enumerate(zip(build, build_bytes))]
    if build_samples is not None:
        out[0]["samples"] = list(build_samples)
    if map0_detail is not None:
        out[0] = dict(out[0], name="shadow map 0", detail=map0_detail)
    out.append({"name": "rendering", "kind": "render", "warm_median": render, "bytes": 0, "detail": {},
                "work": {"pair_tests": render_work if render_work is not None else 1000}})
    if render_samples is not None:
        out[-1]["samples"] = list(render_samples)
    if shading is not None:
        out.append({"name": "shading", "kind": "render", "warm_median": shading, "bytes": 0, "detail": {},
                    "work": {"shading_evaluations": 500}})
        if render_samples is not None:
            out[-1]["samples"] = [shading] * len(render_samples)
    return out


def spread(t, n=10, width=0.05):
    """n samples of median t, evenly spread ±width relative (a known interval)."""
    return list(t * (1 + np.linspace(-width, width, n)))


def cell(scene="fig18a", method=PSM, size=256, params=None, info=None, stage_list=None, render=None, error=0.01,
         triangles=10, total=None, flip=None, hole_error=None, timed=True):
    st = stage_list if stage_list is not None else stages()
    render = render if render is not None else sum(s["warm_median"] for s in st if s["kind"] == "render")
    row = {"scene": scene, "method": method, "image_size": [size, size], "params": params or {}, "info": info or {},
           "stages": st, "render_seconds": render, "total_seconds": total if total is not None else render + 0.1,
           "pixels_total": size * size, "pixels": size * size, "triangles": triangles, "reason": None,
           C.RMSE_VISIBILITY_EXACT: error}
    if timed:  # the cell's samples: its stages' samples summed (bench.timing.record_fields)
        from bench.timing import total_samples

        row["build_samples"] = total_samples([s for s in st if s["kind"] == "build"])
        row["render_samples"] = total_samples([s for s in st if s["kind"] == "render"])
    if flip is not None:
        row[C.FLIP_COLUMN] = flip
    if hole_error is not None:
        row[C.HOLE_COLUMN], row["hole_pixels"] = hole_error, 1000
    return row


def verdict(rows, claim_id, paired=None):
    entry = next(e for e in C.evaluate(pd.DataFrame(rows), paired=paired) if e["id"] == claim_id)
    assert entry["verdict"] in VERDICTS and entry["why"]
    json.dumps(entry, allow_nan=False)  # strict JSON: no NaN anywhere
    return entry


def resolution_sweep(build_times=None, bytes_=None, renders=None, errors=None, resolutions=(100, 200, 300, 500),
                     scene="fig18a", size=256, params=None, build_work=None, render_work=None, timed=True,
                     flips=None):
    """A PSM map-resolution sweep. Defaults: build work and bytes ∝ R², flat
    render work; with ``timed`` each cell's build and render carry 10
    samples spread ±5% around their times."""
    n = len(resolutions)
    build_times = build_times or [0.01 * (r / 100) ** 2 for r in resolutions]
    bytes_ = bytes_ or [8 * r * r for r in resolutions]
    build_work = build_work or [2 * r * r for r in resolutions]
    render_work = render_work or [40_000] * n
    renders = renders or [1.0] * n
    errors = errors or [0.01] * n
    flips = flips or [None] * n
    return [cell(scene=scene, size=size, params={"resolution": r, **(params or {})}, error=e, flip=f,
                 stage_list=stages(build=(t,), build_bytes=(b,), render=rt, build_work=bw, render_work=rw,
                                   build_samples=spread(t) if timed else None,
                                   render_samples=spread(rt) if timed else None))
            for r, t, b, rt, e, bw, rw, f in zip(resolutions, build_times, bytes_, renders, errors, build_work,
                                                 render_work, flips)]


# --- the interval rule -------------------------------------------------------------------------------------------


def test_an_interval_confirms_inside_the_band_refutes_outside_and_is_inconclusive_across():
    assert C.in_band([0.5, 0.9], 0.0, 1.0) == CONFIRMED
    assert C.in_band([1.1, 1.3], 0.0, 1.0) == REFUTED
    assert C.in_band([0.9, 1.1], 0.0, 1.0) == INCONCLUSIVE
    assert C.in_band(None, 0.0, 1.0) == INCONCLUSIVE  # unknown: an old store without samples
    assert C.in_band([2.0, 3.0], 1.0) == CONFIRMED  # open above


def test_work_counts_sum_a_kinds_stages_and_a_null_count_is_unknown():
    st = stages(build=(0.1, 0.2), build_bytes=(1, 2), build_work=5, render_work=7, shading=1.0)
    assert C.stage_work(st, "build") == 10 and C.stage_work(st, "render") == 7 + 500
    st[0]["work"]["rays"] = None
    assert np.isnan(C.stage_work(st, "build"))
    assert np.isnan(C.stage_work([{"kind": "render"}], "render"))  # a record without counts


# --- 1. build time and memory grow with resolution ---------------------------------------------------------------


def test_claim1_build_growth_all_branches():
    e = verdict(resolution_sweep(), 1)
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == CONFIRMED and g["build_work_loglog_slope"] == pytest.approx(2.0)
    assert g["time_slope"] == pytest.approx(2.0) and g["time_slope_ci"][0] <= 2.0 <= g["time_slope_ci"][1]
    assert "agrees" not in e["why"] or "disagrees" not in e["why"]
    linear = verdict(resolution_sweep(build_work=[100 * r for r in (100, 200, 300, 500)]), 1)  # slope 1
    assert linear["verdict"] == REFUTED and "slope 1" in linear["why"]
    cubic = [int(r ** 2.3) for r in (100, 200, 300, 500)]  # slope 2.3: beyond the tolerance, within the failure
    assert verdict(resolution_sweep(build_work=cubic), 1)["verdict"] == INCONCLUSIVE
    flat_bytes = verdict(resolution_sweep(bytes_=[5000] * 4), 1)
    assert flat_bytes["verdict"] == REFUTED and "do not rise" in flat_bytes["why"]
    short = verdict(resolution_sweep(resolutions=(100, 200)), 1)
    assert short["verdict"] == NOT_MEASURED and "≥ 3 resolutions" in short["why"]
    assert short["numbers"]["most_resolutions_in_a_sweep"] == 2


def test_claim1_the_time_beside_the_work_counts():
    # work grows as R², time flat: the verdict is the work's, and it says the time disagrees
    e = verdict(resolution_sweep(build_times=[0.1] * 4), 1)
    assert e["verdict"] == CONFIRMED and e["numbers"]["time_disagrees"] is True and "disagrees" in e["why"]
    # an old store: no samples; the work counts still decide, the time interval is unknown
    old = verdict(resolution_sweep(timed=False), 1)
    assert old["verdict"] == CONFIRMED and "unknown" in old["why"]
    assert old["numbers"]["groups"][0]["time_slope_ci"] is None


def test_claim1_one_refuting_sweep_refutes_and_settings_are_apart():
    good = resolution_sweep(scene="fig18a")
    bad = resolution_sweep(scene="fig18b", bytes_=[5000, 5000, 5000, 5000])
    e = verdict(good + bad, 1)
    assert e["verdict"] == REFUTED and "fig18b" in e["why"] and len(e["numbers"]["groups"]) == 2
    # two pairings on one scene are two sweeps, not one with duplicate resolutions
    two = resolution_sweep(params={"pairing": "report"}) + resolution_sweep(params={"pairing": "primitive"},
                                                                            bytes_=[5000, 5000, 5000, 5000])
    e = verdict(two, 1)
    # ... and only the report's own setting decides: the refuting primitive sweep is measured beside it
    assert e["verdict"] == CONFIRMED and len(e["numbers"]["groups"]) == 1
    assert [g["verdict"] for g in e["numbers"]["other_settings"]] == [REFUTED]
    assert "not deciding" in e["why"]
    only_ours = verdict(resolution_sweep(params={"pairing": "primitive"}), 1)
    assert only_ours["verdict"] == NOT_MEASURED and "report's own setting" in only_ours["why"]


# --- 2. rendering independent of map resolution ------------------------------------------------------------------


def test_claim2_render_flat_in_resolution_all_branches():
    # the sweep: render work 43,450 / 42,596 / 42,456 / 42,829 while the times wander
    e = verdict(resolution_sweep(render_work=[43_450, 42_596, 42_456, 42_829], renders=[0.024, 0.0165, 0.0155, 0.02]), 2)
    assert e["verdict"] == CONFIRMED and abs(e["numbers"]["groups"][0]["render_work_loglog_slope"]) < 0.02
    rising = [400 * r for r in (100, 200, 300, 500)]
    assert verdict(resolution_sweep(render_work=rising), 2)["verdict"] == REFUTED
    mild = [int(1e4 * (r / 100) ** 0.15) for r in (100, 200, 300, 500)]
    assert verdict(resolution_sweep(render_work=mild), 2)["verdict"] == INCONCLUSIVE
    assert verdict(resolution_sweep(resolutions=(100, 300)), 2)["verdict"] == NOT_MEASURED


def test_claim2_time_that_rises_is_shown_as_a_disagreement():
    rising = [r / 100 for r in (100, 200, 300, 500)]
    e = verdict(resolution_sweep(renders=rising), 2)
    assert e["verdict"] == CONFIRMED and e["numbers"]["groups"][0]["time_verdict"] == REFUTED
    assert "disagrees" in e["why"]


# --- 3. rendering linear in image size ---------------------------------------------------------------------------


def size_sweep(work_of_pixels, sizes=(100, 200, 300, 400), time_of_pixels=None):
    time_of_pixels = time_of_pixels or (lambda px: 2e-6 * px)
    return [cell(scene="fig18b", size=s, params={"resolution": 300}, render=time_of_pixels(s * s),
                 stage_list=stages(render=time_of_pixels(s * s), render_work=work_of_pixels(s * s),
                                   render_samples=spread(time_of_pixels(s * s)))) for s in sizes]


def test_claim3_linear_in_pixels_all_branches():
    e = verdict(size_sweep(lambda px: 3 * px), 3)
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == CONFIRMED and g["render_work_loglog_slope"] == pytest.approx(1.0)
    assert g["time_verdict"] == CONFIRMED
    assert verdict(size_sweep(lambda px: 1000), 3)["verdict"] == REFUTED
    assert verdict(size_sweep(lambda px: int(px ** 0.82)), 3)["verdict"] == INCONCLUSIVE
    assert verdict(size_sweep(lambda px: px, sizes=(100, 200)), 3)["verdict"] == NOT_MEASURED
    # a large fixed time cost: the work is linear, the time's slope 0.5 disagrees
    fixed = verdict(size_sweep(lambda px: px, time_of_pixels=lambda px: 100.0 + px / 1e4, sizes=(100, 400, 1600)), 3)
    assert fixed["verdict"] == CONFIRMED and "disagrees" in fixed["why"]


# --- 4. rendering independent of scene complexity ----------------------------------------------------------------


def complexity(work_of_triangles, triangles=(100, 1000, 10_000, 100_000), shading=None, family="complexity"):
    return [cell(scene=f"{family}_{t}", size=64, triangles=t, params={"resolution": 200},
                 stage_list=stages(render=1.0, render_work=work_of_triangles(t), shading=shading,
                                   render_samples=spread(1.0)))
            for t in triangles]


def test_claim4_complexity_all_branches():
    e = verdict(complexity(lambda t: int(1e5 + 100 * np.log10(t))), 4)
    assert e["verdict"] == CONFIRMED and e["numbers"]["groups"][0]["time_verdict"] == CONFIRMED
    assert verdict(complexity(lambda t: int(10 * t ** 0.5)), 4)["verdict"] == REFUTED
    assert verdict(complexity(lambda t: int(1000 * t ** 0.15)), 4)["verdict"] == INCONCLUSIVE
    narrow = verdict(complexity(lambda t: 1, triangles=(100, 300, 900)), 4)
    assert narrow["verdict"] == NOT_MEASURED and "complexity_*" in narrow["why"]
    assert verdict([cell(scene="fig15")], 4)["verdict"] == NOT_MEASURED


def test_claim4_a_family_whose_work_grows_refutes():
    """A finer mesh of one surface keeps the work flat; more separate tiles
    (more silhouettes) make it grow: one counter-example family refutes."""
    flat = complexity(lambda t: 1000)
    growing = complexity(lambda t: int(100 * t ** 0.4), triangles=(8, 72, 648, 5832), family="clutter")
    e = verdict(flat + growing, 4)
    assert e["verdict"] == REFUTED and "clutter" in e["why"]
    assert sorted(g["verdict"] for g in e["numbers"]["groups"]) == [CONFIRMED, REFUTED]
    assert verdict(flat, 4)["verdict"] == CONFIRMED


def test_claim4_decides_on_the_visibility_stage_where_shading_is_apart():
    # the shading's counts (500 each) do not hide a visibility stage whose work grows with the triangles
    e = verdict(complexity(lambda t: int(10 * t ** 0.5), shading=10.0), 4)
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == REFUTED and g["visibility_work_loglog_slope"] == pytest.approx(0.5, abs=0.01)


# --- 5. PSM rendering less than the light buffer's ---------------------------------------------------------------


def versus_light_buffer(ratio, sectors=36, shading=None, timed=True, width=0.05, sizes=(100, 200, 300),
                        scene="fig18b"):
    """PSM and light-buffer cells on ``scene`` at ``sizes`` (Table 2's by
    default), the PSM's render ``ratio`` (one, or one per size) times the
    light buffer's 1 s; ``timed``: 10 samples spread ±``width`` each."""
    ratios = ratio if isinstance(ratio, (list, tuple)) else [ratio] * len(sizes)

    def samples(t):
        return spread(t, width=width) if timed else None

    rows = []
    for size, r in zip(sizes, ratios):
        rows += [cell(scene=scene, size=size, params={"resolution": 300}, timed=timed,
                      stage_list=stages(render=r, shading=shading, render_samples=samples(r))),
                 cell(scene=scene, size=size, method="light_buffer", params={"sectors": sectors}, timed=timed,
                      stage_list=stages(render=1.0, shading=shading, render_samples=samples(1.0)))]
    return rows


def interleaved(size, psm_samples, lb_samples, scene="fig18b"):
    """A store's interleaved timing of the two (bench.claim_inputs' pair format)."""
    return {"scene": scene, "image_size": [size, size], "method_a": PSM, "method_b": "light_buffer",
            "a": {"render_samples": list(psm_samples), "visibility_samples": []},
            "b": {"render_samples": list(lb_samples), "visibility_samples": []}}


def test_claim5_one_ratio_over_table2s_sizes_all_branches():
    e = verdict(versus_light_buffer(0.4), 5)  # far below 0.68: faster still confirms "less than"
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == CONFIRMED and g["ratio_render"] == pytest.approx(0.4) and g["ratio_render_ci"][1] < 1
    assert g["sizes"] == [100, 200, 300] and len(g["per_size"]) == 3
    assert "0.81-0.88" in e["why"] and "68%" in e["why"] and "disagrees with itself" in e["why"]
    assert e["numbers"]["seed_text_ratio"] == 0.68 and e["numbers"]["seed_table2_ratios"] == pytest.approx([0.81, 0.88], abs=0.005)
    assert verdict(versus_light_buffer(1.3), 5)["verdict"] == REFUTED
    across = verdict(versus_light_buffer(0.98, width=0.2), 5)  # the interval straddles 1
    assert across["verdict"] == INCONCLUSIVE and "interval" in across["why"]
    missing = verdict(versus_light_buffer(0.7, sectors=8), 5)
    assert missing["verdict"] == NOT_MEASURED and "sectors=36" in missing["why"]


def test_claim5_the_seeds_table2_pooled_the_same_way():
    """The seed's own Table 2 (its six rows, PSM / light buffer) as one ratio
    the way the rule pools: the geometric mean (0.849), printed beside."""
    table = [(2.6, 3.06), (9.95, 11.7), (22.48, 26.4), (40.18, 49.39), (68.45, 77.72), (248.87, 292.31)]
    pooled = float(np.prod([p / lb for p, lb in table]) ** (1 / 6))
    e = verdict(versus_light_buffer(0.5), 5)
    assert e["numbers"]["seed_table2_pooled"] == pytest.approx(pooled, abs=5e-4) and f"{pooled:.2f}" in e["why"]


def test_claim5_pools_the_sizes_into_one_geometric_mean():
    """Per-pair ratios constant within each size: every resample gives the same statistic, so the
    interval is the point, the geometric mean of the sizes' ratios."""
    rows = versus_light_buffer([0.5, 0.8, 1.25], timed=False)
    pairs = [interleaved(n, [r * t for t in np.linspace(1.0, 2.0, 10)], np.linspace(1.0, 2.0, 10))
             for n, r in ((100, 0.5), (200, 0.8), (300, 1.25))]
    g = verdict(rows, 5, paired=pairs)["numbers"]["groups"][0]
    expected = (0.5 * 0.8 * 1.25) ** (1 / 3)
    assert g["ratio_render"] == pytest.approx(expected, rel=1e-3)
    assert g["ratio_render_ci"] == pytest.approx([expected, expected], rel=1e-3)
    assert [s["ratio_render"] for s in g["per_size"]] == pytest.approx([0.5, 0.8, 1.25])


def test_claim5_a_ratio_near_one_is_decided_by_all_sizes_not_by_the_widest():
    """Each size's interval alone straddles 1; the pooled one (three sizes resampled apart, the mean
    of three independent log-ratios) is narrower than each and lies below 1."""
    rows = versus_light_buffer(0.9, width=0.15)
    e = verdict(rows, 5)
    g = e["numbers"]["groups"][0]
    widths = [s["ratio_render_ci"][1] - s["ratio_render_ci"][0] for s in g["per_size"]]
    assert all(s["verdict"] == INCONCLUSIVE for s in g["per_size"])
    assert g["ratio_render_ci"][1] - g["ratio_render_ci"][0] < min(widths)
    assert e["verdict"] == CONFIRMED and g["ratio_render_ci"][1] < 1


def test_claim5_is_decided_on_table2s_scene_and_sizes_only():
    table2 = versus_light_buffer(0.7)
    slower_elsewhere = versus_light_buffer(1.5, sizes=(256,)) + versus_light_buffer(1.5, scene="fig15", sizes=(100,))
    e = verdict(table2 + slower_elsewhere, 5)
    assert e["verdict"] == CONFIRMED and e["numbers"]["groups"][0]["sizes"] == [100, 200, 300]
    assert sorted(p["verdict"] for p in e["numbers"]["other_pairs"]) == [REFUTED, REFUTED]
    assert "not deciding" in e["why"]
    only_elsewhere = verdict(slower_elsewhere, 5)
    assert only_elsewhere["verdict"] == NOT_MEASURED and len(only_elsewhere["numbers"]["other_pairs"]) == 2


def test_claim5_without_samples_the_interval_is_unknown():
    e = verdict(versus_light_buffer(0.4, timed=False), 5)
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == INCONCLUSIVE and g["ratio_render_ci"] is None and "unknown" in e["why"]
    assert g["ratio_render"] == pytest.approx(0.4)


def test_claim5_prefers_the_interleaved_timing():
    rows = versus_light_buffer(0.4, timed=False)
    # per-pair ratios 0.5 exactly while both drift 2x over the run: interleaving cancels the drift
    drift = list(np.linspace(1.0, 2.0, 10))
    pairs = [interleaved(n, [0.5 * d for d in drift], drift) for n in (100, 200, 300)]
    e = verdict(rows, 5, paired=pairs)
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == CONFIRMED and g["ratio_render_ci"] == [0.5, 0.5]
    assert all("interleaved" in s["timing"] for s in g["per_size"])
    # a pair whose record keys are another cell's is not these cells' timing
    keyed = [dict(r, key=f"k{i}") for i, r in enumerate(rows)]
    stale = [dict(p, key_a="another", key_b="k1") for p in pairs]
    assert verdict(keyed, 5, paired=stale)["numbers"]["groups"][0]["ratio_render_ci"] is None


def test_claim5_visibility_ratio_beside():
    e = verdict(versus_light_buffer(0.5, shading=1.0), 5)
    g = e["numbers"]["groups"][0]
    # totals: (0.5 + 1) / (1 + 1); visibility alone: 0.5 / 1
    assert g["ratio_render"] == pytest.approx(0.75) and g["ratio_visibility"] == pytest.approx(0.5)
    assert g["verdict_visibility"] == CONFIRMED


def test_claim5_compares_the_report_way_only():
    rows = versus_light_buffer(0.7) + [cell(scene="fig18b", size=100, params={"resolution": 300, "pairing": "primitive"},
                                            stage_list=stages(render=5.0, render_samples=spread(5.0)))]
    assert verdict(rows, 5)["verdict"] == CONFIRMED


# --- 6. aliasing below 200x200 maps on 256x256 images ------------------------------------------------------------


def test_claim6_aliasing_by_flip_all_branches():
    def sweep(flips, size=256, scene="fig18a"):
        return resolution_sweep(resolutions=(100, 150, 200, 300), flips=flips, size=size, scene=scene)

    obvious = C.OBVIOUS_FLIP
    e = verdict(sweep([3 * obvious, 1.5 * obvious, 0.5 * obvious, 0.4 * obvious]), 6)
    assert e["verdict"] == CONFIRMED and "200: " in e["why"]
    assert verdict(sweep([0.5 * obvious, 0.4 * obvious, 0.3 * obvious, 0.2 * obvious]), 6)["verdict"] == REFUTED
    assert verdict(sweep([2 * obvious, 0.5 * obvious, 0.3 * obvious, 0.2 * obvious]), 6)["verdict"] == INCONCLUSIVE
    # steady convergence with no knee still confirms: the seed says only that below 200 it is obvious
    assert verdict(sweep([4 * obvious, 2 * obvious, obvious, 0.5 * obvious]), 6)["verdict"] == CONFIRMED
    assert verdict(sweep([3 * obvious] * 4, size=128), 6)["verdict"] == NOT_MEASURED
    assert verdict(resolution_sweep(resolutions=(200, 300), flips=[0.1, 0.1]), 6)["verdict"] == NOT_MEASURED
    assert verdict(resolution_sweep(resolutions=(100, 200, 300)), 6)["verdict"] == NOT_MEASURED  # no FLIP
    two = verdict(sweep([3 * obvious] * 4) + sweep([0.1 * obvious] * 4, scene="fig18b"), 6)
    assert two["verdict"] == REFUTED and "fig18b" in two["why"]


def test_claim6_threshold_is_flips_score_for_one_just_noticeable_difference():
    """C.OBVIOUS_FLIP is LDR-FLIP (the project's viewing condition) between two uniform grey patches one
    CIELAB JND apart (Delta E*ab = C.JND_DELTA_E; achromatic, so Delta L*), at several lightnesses: the
    constant is tied to its derivation."""
    import flip_evaluator

    from results.image_metrics import FLIP_PPD

    def srgb(lightness):  # CIE L* of a grey -> its sRGB value
        y = ((lightness + 16) / 116) ** 3 if lightness > 8 else lightness / 903.3
        return 12.92 * y if y <= 0.0031308 else 1.055 * y ** (1 / 2.4) - 0.055

    for lightness in (30.0, 50.0, 70.0):
        a = np.full((64, 64, 3), srgb(lightness), np.float32)
        b = np.full((64, 64, 3), srgb(lightness + C.JND_DELTA_E), np.float32)
        error, _, _ = flip_evaluator.evaluate(a, b, "LDR", inputsRGB=True, applyMagma=False, computeMeanError=False,
                                              parameters={"ppd": FLIP_PPD})
        centre = np.asarray(error)[16:48, 16:48].mean()  # away from the border's filter support
        assert centre == pytest.approx(C.OBVIOUS_FLIP, abs=1e-3), lightness


# --- 7. a 500^2 map with more than one element per cell needs >= 10 MB -------------------------------------------


def map500(records, bytes_40=None):
    detail = {"records": records, "bytes_report_40": 40 * records if bytes_40 is None else bytes_40,
              "bytes_ours": 8 * records + 4 * 500 * 500}
    return [cell(params={"resolution": 500}, stage_list=stages(map0_detail=detail))]


def test_claim7_memory_all_branches():
    e = verdict(map500(600_000), 7)
    assert e["verdict"] == CONFIRMED and e["numbers"]["maps"][0]["records_per_cell"] == pytest.approx(2.4)
    assert e["numbers"]["maps"][0]["bytes_report_40"] == 24_000_000
    assert verdict(map500(600_000, bytes_40=5_000_000), 7)["verdict"] == REFUTED
    sparse = verdict(map500(200_000), 7)
    assert sparse["verdict"] == INCONCLUSIVE and "premise" in sparse["why"]
    assert verdict(resolution_sweep(), 7)["verdict"] == NOT_MEASURED  # no 500 with record counts
    assert verdict([cell(params={"resolution": 300})], 7)["verdict"] == NOT_MEASURED


# --- 8. fails on curved surfaces ---------------------------------------------------------------------------------


def curved_vs_flat(curved, flat, pairing=None):
    params = {"resolution": 300, **({"pairing": pairing} if pairing else {})}
    info = {"unmatched_critical_points": 30, "critical_points_total": 100}
    return [cell(scene="fig20", params=params, error=curved, info=info),
            cell(scene="fig20_flat", params=params, error=flat, info={"unmatched_share": 0.01})]


def test_claim8_curved_all_branches():
    e = verdict(curved_vs_flat(0.3, 0.05), 8)  # no pairing recorded: the report's, the default
    assert e["verdict"] == CONFIRMED
    g = e["numbers"]["groups"][0]
    assert g["ratio"] == pytest.approx(6.0) and g["unmatched_share_curved"] == pytest.approx(0.3)
    assert g["unmatched_share_flat"] == pytest.approx(0.01)
    assert verdict(curved_vs_flat(0.06, 0.05), 8)["verdict"] == REFUTED
    assert verdict(curved_vs_flat(0.1, 0.05), 8)["verdict"] == INCONCLUSIVE
    assert verdict(curved_vs_flat(0.3, 0.05)[:1], 8)["verdict"] == NOT_MEASURED


def test_claim8_a_box_of_the_same_extent_is_measured_beside():
    rows = curved_vs_flat(0.3, 0.01) + [cell(scene="fig20_box", params={"resolution": 300}, error=0.25)]
    e = verdict(rows, 8)
    assert e["verdict"] == CONFIRMED and e["numbers"]["groups"][0]["box_over_flat"] == pytest.approx(25.0)
    assert "not specific to curvature" in e["why"]


def test_claim8_primitive_pairing_is_given_beside_not_judged():
    rows = curved_vs_flat(0.3, 0.05, pairing="report") + curved_vs_flat(0.05, 0.05, pairing="primitive")
    e = verdict(rows, 8)
    assert e["verdict"] == CONFIRMED and len(e["numbers"]["other_settings"]) == 1
    only_primitive = verdict(curved_vs_flat(0.05, 0.05, pairing="primitive"), 8)
    assert only_primitive["verdict"] == NOT_MEASURED and only_primitive["numbers"]["other_settings"]


# --- 9. fails for very long lights -------------------------------------------------------------------------------


def lengths(errors, with_length=True):
    return [cell(scene=f"light_length_{L}", size=64, params={"resolution": 200}, error=e,
                 info={"light_length": L, "unmatched_share": 0.01 * L} if with_length else {})
            for L, e in zip((1, 2, 4, 8), errors)]


def test_claim9_long_lights_all_branches():
    e = verdict(lengths([0.01, 0.02, 0.05, 0.1]), 9)
    assert e["verdict"] == CONFIRMED and e["numbers"]["groups"][0]["unmatched_shares"] == [0.01, 0.02, 0.04, 0.08]
    assert verdict(lengths([0.01, 0.01, 0.011, 0.01]), 9)["verdict"] == REFUTED
    assert verdict(lengths([0.01, 0.012, 0.015, 0.02]), 9)["verdict"] == INCONCLUSIVE
    missing = verdict(lengths([0.01, 0.02, 0.05, 0.1], with_length=False), 9)
    assert missing["verdict"] == NOT_MEASURED and "light_length" in missing["why"]


def test_claim9_growth_must_exceed_the_primitive_control():
    """Longer lights widen every penumbra: with primitive pairing growing as
    fast on the same scenes, the report pairing's growth is no failure of its own."""
    report = lengths([0.01, 0.02, 0.05, 0.1])  # x10
    control = [dict(c, params={**c["params"], "pairing": "primitive"}) for c in lengths([0.01, 0.02, 0.04, 0.08])]
    e = verdict(report + control, 9)
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == INCONCLUSIVE and g["growth_over_control"] == pytest.approx(1.25)
    mild = [dict(c, params={**c["params"], "pairing": "primitive"}) for c in lengths([0.01, 0.01, 0.02, 0.02])]
    assert verdict(report + mild, 9)["verdict"] == CONFIRMED  # x10 against the control's x2


# --- 10. crossed critical-point orders ---------------------------------------------------------------------------


def crossed(error_19c, pairs=900, control_pairs=500, control_error=0.01, resolution=300):
    """fig19c and its control at one map resolution; the errors are claim 10's (C.CROSSED_COLUMN)."""
    info = {} if pairs is None else {"crossed_line_pairs": pairs}
    rows = [cell(scene="fig19c_control", params={"resolution": resolution}, info={"crossed_line_pairs": control_pairs}),
            cell(scene="fig19c", params={"resolution": resolution}, info=info)]
    rows[0][C.CROSSED_COLUMN], rows[1][C.CROSSED_COLUMN] = control_error, error_19c
    return rows


def test_claim10_crossed_orders_against_the_control_all_branches():
    e = verdict(crossed(0.015), 10)
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == CONFIRMED and g["crossed_line_pairs"] == [900] and g["ratio"] == pytest.approx(1.5)
    assert verdict(crossed(0.05), 10)["verdict"] == REFUTED
    assert verdict(crossed(0.025), 10)["verdict"] == INCONCLUSIVE
    none = verdict(crossed(0.015, pairs=0), 10)
    assert none["verdict"] == INCONCLUSIVE and "more crossed line pairs" in none["why"]
    not_a_control = verdict(crossed(0.015, control_pairs=900), 10)  # as many crossings as the crossed scene
    assert not_a_control["verdict"] == INCONCLUSIVE and "more crossed line pairs" in not_a_control["why"]
    assert verdict(crossed(0.015, pairs=None), 10)["verdict"] == INCONCLUSIVE  # no count: cannot tell
    assert verdict(crossed(0.015)[1:], 10)["verdict"] == NOT_MEASURED  # no control


def test_claim10_reads_the_99th_percentile_not_the_rmse():
    """The rule reads C.CROSSED_COLUMN: a whole-image RMSE ratio of 10 (a line of pixels) does not decide."""
    rows = crossed(0.015)
    rows[0][C.RMSE_VISIBILITY_EXACT], rows[1][C.RMSE_VISIBILITY_EXACT] = 0.002, 0.02
    assert verdict(rows, 10)["verdict"] == CONFIRMED
    no_p99 = [{k: v for k, v in r.items() if k != C.CROSSED_COLUMN} for r in rows]
    assert verdict(no_p99, 10)["verdict"] == NOT_MEASURED


def test_claim10_median_over_the_shared_resolutions_at_or_above_200():
    """Per image size, the median over the resolutions both scenes have (>= 200): one unlucky resolution
    does not decide, resolutions below 200 (the seed's own aliasing) and unshared ones are left out."""
    rows = (crossed(0.04, resolution=300) + crossed(0.012, resolution=500) + crossed(0.011, resolution=1000)
            + crossed(0.5, resolution=100))  # 100: below 200, left out
    rows += crossed(0.9, resolution=400)[1:]  # fig19c alone at 400: not shared, left out
    e = verdict(rows, 10)
    g = e["numbers"]["groups"][0]
    assert g["resolutions"] == [300, 500, 1000]
    assert g["median_crossed"] == pytest.approx(0.012) and g["ratio"] == pytest.approx(1.2)
    assert e["verdict"] == CONFIRMED
    only_low = crossed(0.015, resolution=100) + crossed(0.015, resolution=150)
    assert verdict(only_low, 10)["verdict"] == NOT_MEASURED


# --- 11. solves view interpolation's hole problem ----------------------------------------------------------------


def holes(psm, vi=0.174, points=0.062, views=16):
    """fig21 with each method's error on the hole pixels (the issue's 128² numbers by default)."""
    rows = [cell(scene="fig21", size=128, params={"resolution": 300}, hole_error=psm),
            cell(scene="fig21", size=128, method="view_interpolation", params={"views": views}, hole_error=vi)]
    if points is not None:
        rows.append(cell(scene="fig21", size=128, method="point_shadow_maps", params={"points": views + 2},
                         hole_error=points))
    return rows


def test_claim11_holes_all_branches():
    e = verdict(holes(0.006), 11)
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == CONFIRMED and g["point_shadow_maps_points"] == [18] and "1000 hole pixels" in e["why"]
    assert verdict(holes(0.2), 11)["verdict"] == REFUTED
    assert verdict(holes(0.1), 11)["verdict"] == INCONCLUSIVE  # below VI, above the computed maps
    assert verdict(holes(0.006, vi=0.1), 11)["verdict"] == INCONCLUSIVE  # VI's error there is no hole
    assert verdict(holes(0.006, points=None), 11)["verdict"] == CONFIRMED
    other_positions = holes(0.006, points=0.062)
    other_positions[2]["params"] = {"points": 7}
    assert verdict(other_positions, 11)["numbers"]["groups"][0]["point_shadow_maps_points"] == []
    no_mask = [dict(r) for r in holes(0.006)]
    for r in no_mask:
        r.pop(C.HOLE_COLUMN)
    missing = verdict(no_mask, 11)
    assert missing["verdict"] == NOT_MEASURED and "hole mask" in missing["why"]


# --- 12. a higher resolution may show other artifacts ------------------------------------------------------------


def test_claim12_higher_resolution_all_branches():
    res = (100, 200, 300, 500, 1000)
    e = verdict(resolution_sweep(resolutions=res, errors=[0.04, 0.02, 0.01, 0.012, 0.008]), 12)
    assert e["verdict"] == CONFIRMED
    assert e["numbers"]["sweeps"][0]["rises"] == [{"from": 300, "to": 500, "ratio": 1.2}]
    monotone = verdict(resolution_sweep(resolutions=res, errors=[0.04, 0.02, 0.01, 0.0102, 0.005]), 12)
    assert monotone["verdict"] == REFUTED  # a 2% rise is within the tolerance
    short = resolution_sweep(resolutions=(250, 500, 1000), errors=[0.02, 0.01, 0.005])
    assert verdict(short, 12)["verdict"] == INCONCLUSIVE
    # a sweep that stops short of 1000 can confirm (a rise is a counter-example), never refute
    assert verdict(resolution_sweep(errors=[0.04, 0.02, 0.01, 0.02]), 12)["verdict"] == CONFIRMED
    assert verdict(resolution_sweep(errors=[0.04, 0.02, 0.01, 0.005]), 12)["verdict"] == INCONCLUSIVE
    assert verdict(resolution_sweep(resolutions=(100, 200)), 12)["verdict"] == NOT_MEASURED


# --- 13. Tanaka-Takahashi over 10x faster than the light buffer --------------------------------------------------


def test_claim13_tanaka_takahashi_all_branches():
    scene = "complexity_968"
    lb = cell(scene=scene, method="light_buffer", params={"sectors": 36},
              stage_list=stages(render=1.0, render_samples=spread(1.0)))

    def tt(render, where=scene):
        return cell(scene=where, method=C.TANAKA_TAKAHASHI, stage_list=stages(render=render,
                                                                             render_samples=spread(render)))

    e = verdict([lb], 13)
    assert e["verdict"] == NOT_MEASURED and "no tanaka_takahashi_buffer records on the complexity and clutter series" in e["why"]
    assert verdict([lb, tt(1 / 12)], 13)["verdict"] == CONFIRMED
    assert verdict([lb, tt(1 / 5)], 13)["verdict"] == REFUTED
    assert verdict([lb, tt(1 / 10)], 13)["verdict"] == INCONCLUSIVE  # the interval straddles 10
    assert verdict([tt(0.1)], 13)["verdict"] == NOT_MEASURED
    assert verdict([lb, tt(1 / 12, where="fig18b")], 13)["verdict"] == NOT_MEASURED  # not on the series


# --- everything together -----------------------------------------------------------------------------------------


def test_every_registered_claim_in_order_with_the_reports_words():
    entries = C.evaluate(pd.DataFrame([cell()]))
    assert [e["id"] for e in entries] == C.claim_ids() == sorted(C.REGISTRY)
    assert all(set(e) == {"id", "claim", "source", "reading", "numbers", "rule", "verdict", "why"} for e in entries)
    assert all(e["reading"] and e["rule"] and e["claim"] and e["source"] for e in entries)
    by_id = {e["id"]: e for e in entries}
    assert "68%" in by_id[5]["claim"] and "10 Mbytes" in by_id[7]["claim"]


@pytest.fixture
def toy_claim():
    """A claim registered the way every claim is (one decorated judge), and
    taken out of the registry after the test."""
    toy_id = max(C.claim_ids()) + 1
    limit = 2.0

    @C.claim(toy_id, "Shadows take at most two seconds.", "nowhere",
             rule=lambda s: f"every {s.psm} cell's render time ≤ {limit:g} s", reading="a toy")
    def judge_toy(df, s):
        psm = df[df["method"] == s.psm]
        if psm.empty:
            return C.not_measured(f"no {s.psm} cells")
        worst = float(psm["render_seconds"].max())
        return C.Judgement(CONFIRMED if worst <= limit else REFUTED, f"slowest {worst:g} s", {"slowest_s": worst})

    try:
        yield toy_id
    finally:
        C.REGISTRY.pop(toy_id)


def test_a_claim_registered_in_one_place_is_evaluated_and_printed(toy_claim):
    entries = C.evaluate(pd.DataFrame([cell(render=1.5), cell(scene="fig18b", render=0.5)]))
    assert [e["id"] for e in entries][-1] == toy_claim
    toy = entries[-1]
    assert toy["verdict"] == CONFIRMED and toy["numbers"] == {"slowest_s": 1.5}
    assert toy["rule"] == "every polygonal_shadow_map cell's render time ≤ 2 s" and toy["reading"] == "a toy"
    # the rule is stated for the setup's names
    other = C.evaluate(pd.DataFrame([cell(method="my_psm", render=3.0)]), C.ClaimSetup(psm="my_psm"))[-1]
    assert other["verdict"] == REFUTED and other["rule"].startswith("every my_psm cell's")
    md = C.claims_markdown(entries)
    row = next(line for line in md.splitlines() if line.startswith(f"| {toy_claim} |"))
    assert "Shadows take at most two seconds." in row and "**confirmed**: slowest 1.5 s" in row


def test_a_claim_id_is_registered_once_and_needs_its_words(toy_claim):
    with pytest.raises(ValueError, match=f"claim {toy_claim}: registered twice"):
        C.claim(toy_claim, "again", "nowhere", "a rule")(lambda df, s: None)
    with pytest.raises(ValueError, match="rule is empty"):
        C.claim(toy_claim + 1, "words", "nowhere", " ")
    with pytest.raises(ValueError, match="positive integer"):
        C.claim(0, "words", "nowhere", "a rule")
    assert toy_claim + 1 not in C.REGISTRY


def test_the_report_reads_the_one_copy_of_the_record_accessors():
    """The report's tables take their stage accessors from
    reports.claims.records: no second definition to drift apart."""
    from reports import tables
    from reports.claims import records

    for name in ("visibility_seconds", "visibility_ci", "time_interval", "stage_named", "fallback_share",
                 "unmatched_share"):
        assert getattr(tables, name) is getattr(records, name), name
    shaded = stages(render=0.3, shading=0.2)
    shaded[-2]["warm_ci"] = [0.25, 0.35]
    assert records.visibility_seconds(shaded) == 0.3 and records.visibility_ci(shaded) == [0.25, 0.35]
    alone = stages(render=0.3)  # no shading stage: the rendering stage is not the visibility work alone
    assert np.isnan(records.visibility_seconds(alone)) and records.visibility_ci(alone) is None


def test_verdicts_ignore_warnings_and_cells_that_did_not_apply():
    rows = curved_vs_flat(0.3, 0.05)
    warned = [dict(r, warnings=["the polygonal shadow map does not apply to curved surfaces"]) for r in rows]
    refused = warned + [dict(cell(scene="fig20", params={"resolution": 100}), reason="does not apply",
                                  **{C.RMSE_VISIBILITY_EXACT: None})]
    assert C.evaluate(pd.DataFrame(rows)) == C.evaluate(pd.DataFrame(warned)) == C.evaluate(pd.DataFrame(refused))


def test_the_markdown_section_is_one_table_with_every_claim():
    entries = C.evaluate(pd.DataFrame(resolution_sweep() + versus_light_buffer(0.7)))
    md = C.claims_markdown(entries)
    assert md.startswith("## The report's claims in our numbers")
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert rows[0] == "| # | claim | numbers | rule | verdict |" and len(rows) == 1 + len(C.claim_ids())
    assert all(line.count(" | ") == 4 for line in rows[1:])  # no unescaped | inside a cell
    assert "**confirmed**" in md and "**not measured**" in md


# --- a real store ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def smoke_report(smoke_store, tmp_path_factory):
    from reports.build import build_report

    return build_report(smoke_store, tmp_path_factory.mktemp("smoke-report"), say=lambda m: None).parent


def test_smoke_report_writes_claims_json(smoke_report):
    entries = json.loads((smoke_report / "claims.json").read_text())
    assert [e["id"] for e in entries] == C.claim_ids()
    assert all(e["verdict"] in VERDICTS and e["why"] and e["rule"] and e["claim"] for e in entries)
    by_id = {e["id"]: e for e in entries}
    # the smoke matrix: fig15 at 64x64, PSM at resolutions 100 and 200, the light buffer at 8 and 36 sectors
    for i in (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13):
        assert by_id[i]["verdict"] == NOT_MEASURED, by_id[i]
    # claim 5 is decided on Table 2's scene and sizes; the two fig15 pairs (one per PSM setting) are beside
    assert "Table 2's scene fig18b" in by_id[5]["why"] and len(by_id[5]["numbers"]["other_pairs"]) == 2
    index = (smoke_report / "index.md").read_text()
    assert "The report's claims in our numbers" in index and "[claims.json](claims.json)" in index
    assert "## Unmatched critical points and fallback points" in index


def test_the_claims_measure_the_methods_and_scenes_their_setup_names():
    """Method names, scenes and the light buffer's Table 2 setting are
    parameters (``ClaimSetup``): the same cells under other names give the
    same verdicts when the setup names them, and none without it."""
    rename = {PSM: "my_psm", "view_interpolation": "my_vi", "light_buffer": "my_lb"}
    setup = C.ClaimSetup(psm="my_psm", view_interpolation="my_vi", light_buffer="my_lb", holes_scene="holes",
                         light_buffer_sectors=8)

    def renamed(rows):
        return [dict(r, method=rename.get(r["method"], r["method"]),
                     scene="holes" if r["scene"] == "fig21" else r["scene"]) for r in rows]

    def judged(rows, claim_id, s):
        return next(e for e in C.evaluate(pd.DataFrame(rows), s) if e["id"] == claim_id)

    for psm_error, expected in ((0.006, CONFIRMED), (0.2, REFUTED)):
        assert judged(renamed(holes(psm_error)), 11, setup)["verdict"] == expected
        assert judged(renamed(holes(psm_error)), 11, C.SETUP)["verdict"] == NOT_MEASURED
    # claim 5 compares with the light buffer at the setup's sector count, and its rule says which
    e = judged(renamed(versus_light_buffer(0.7, sectors=8)), 5, setup)
    assert e["verdict"] == CONFIRMED and "sectors=8" in e["rule"] and "my_lb" in e["rule"]
    assert judged(renamed(versus_light_buffer(0.7, sectors=36)), 5, setup)["verdict"] == NOT_MEASURED


def test_report_times_show_their_interval_and_old_records_their_median():
    from reports.tables import timed_cell
    from reports.claims.records import time_interval

    assert timed_cell(0.5, [0.45, 0.6]).text == "0.5 ± 0.1" and timed_cell(0.5, [0.45, 0.6]).sort == 0.5
    assert timed_cell(0.5, None).text == "0.5"  # a record written before samples were kept
    assert timed_cell(None, [0, 1]) is None
    r = {"render_ci": [1.0, 2.0], "build_ci": [0.5, 0.7], "build_seconds": 0.6}
    assert time_interval(r, "render_seconds") == (1.0, 2.0)
    assert time_interval(r, "total_seconds") == (1.5, 2.7)
    assert time_interval({"render_ci": [1.0, 2.0], "build_seconds": 0.6}, "total_seconds") is None
    assert time_interval({"render_ci": [1.0, 2.0], "build_seconds": 0.0}, "total_seconds") == (1.0, 2.0)
    assert time_interval({}, "render_seconds") is None


# --- claim 10's control scene: the geometry its comment states --------------------------------------------------


def _scene_dicts():
    import tomllib

    from infra.paths import REPO_ROOT

    with open(REPO_ROOT / "scenes" / "fig19c.toml", "rb") as f:
        crossed_scene = tomllib.load(f)
    with open(REPO_ROOT / "scenes" / "fig19c_control.toml", "rb") as f:
        control = tomllib.load(f)
    return crossed_scene, control


def _plane_slopes(points, light_z=2.0):
    """The planes through the light's line (the x axis at z = light_z) that meet a z-constant quad: the
    slope t = y / (light_z - z) of its vertices, as an interval."""
    t = [p[1] / (light_z - p[2]) for p in points]
    return min(t), max(t)


def test_claim10_control_differs_from_fig19c_only_in_the_blockers_placement():
    crossed_scene, control = _scene_dicts()
    for key in ("camera", "light", "materials"):
        assert control[key] == crossed_scene[key]
    objects = {o["name"]: o for o in crossed_scene["objects"]}
    moved = {o["name"]: o for o in control["objects"]}
    assert moved["floor"] == objects["floor"]
    for name in ("high blocker", "low blocker"):
        a, b = np.array(objects[name]["points"]), np.array(moved[name]["points"])
        assert np.array_equal(a[:, [0, 2]], b[:, [0, 2]])  # the same x range and height
        shift = b[:, 1] - a[:, 1]
        assert np.allclose(shift, shift[0])  # moved in y only, as a whole: the same size


def test_claim10_control_no_plane_through_the_light_meets_both_blockers():
    """A map row is a plane through the light's line. In fig19c every plane through the low blocker meets
    the high one (their critical lines can cross); in the control none meets both. Each blocker's shadow
    on the floor (y scaled by 2 / (2 - z) from any point of the light, which lies at y = 0) stays on the
    floor's y range, so each casts fig19c's shadow whole."""
    crossed_scene, control = _scene_dicts()
    assert crossed_scene["light"]["end0"][1:] == [0.0, 2.0] and crossed_scene["light"]["end1"][1:] == [0.0, 2.0]
    for scene, disjoint in ((crossed_scene, False), (control, True)):
        o = {x["name"]: x for x in scene["objects"]}
        (h0, h1), (l0, l1) = _plane_slopes(o["high blocker"]["points"]), _plane_slopes(o["low blocker"]["points"])
        assert (h1 < l0 or l1 < h0) == disjoint
        floor_y = [p[1] for p in o["floor"]["points"]]
        for name in ("high blocker", "low blocker"):
            t0, t1 = _plane_slopes(o[name]["points"])
            assert min(floor_y) <= 2.0 * t0 and 2.0 * t1 <= max(floor_y), (scene["name"], name)


def test_claim10_control_has_no_blocker_crossings_without_the_floor():
    """The PSM's own count: with the floor taken out (its edges' lines shade no point: nothing lies behind
    the floor), the control's blockers have no crossed line pairs and fig19c's have."""
    from methods.run import build_method, prepare
    from methods.scene_file import scene_from_dict

    counts = {}
    for scene in _scene_dicts():
        scene = dict(scene, objects=[o for o in scene["objects"] if o["name"] != "floor"])
        prepared = prepare(scene_from_dict(scene, scene["name"]).with_resolution(64, 64))
        method, *_ = build_method(PSM, prepared, {"resolution": 200})
        counts[scene["name"]] = method.info["crossed_line_pairs"]
    assert counts["fig19c"] > 0 and counts["fig19c_control"] == 0, counts
