"""The report's claims: every verdict branch of every claim on small
synthetic tables (only the columns the claims read), and the claims of a
real smoke store."""

import json

import numpy as np
import pandas as pd
import pytest

from reports import claims as C
from reports.claims import CONFIRMED, INCONCLUSIVE, NOT_MEASURED, PSM, REFUTED, VERDICTS


def stages(build=(0.1,), build_bytes=(1000,), render=1.0, shading=None, map0_detail=None):
    """A cell's stages: build stages with times and bytes, a rendering stage,
    and a shading stage where ``shading`` is given."""
    out = [{"name": f"build {i}", "kind": "build", "warm_median": t, "bytes": b, "detail": {}}
           for i, (t, b) in enumerate(zip(build, build_bytes))]
    if map0_detail is not None:
        out[0] = dict(out[0], name="shadow map 0", detail=map0_detail)
    out.append({"name": "rendering", "kind": "render", "warm_median": render, "bytes": 0, "detail": {}})
    if shading is not None:
        out.append({"name": "shading", "kind": "render", "warm_median": shading, "bytes": 0, "detail": {}})
    return out


def cell(scene="fig18a", method=PSM, size=256, params=None, info=None, stage_list=None, render=None, error=0.01,
         triangles=10, total=None):
    st = stage_list if stage_list is not None else stages()
    render = render if render is not None else sum(s["warm_median"] for s in st if s["kind"] == "render")
    return {"scene": scene, "method": method, "image_size": [size, size], "params": params or {}, "info": info or {},
            "stages": st, "render_seconds": render, "total_seconds": total if total is not None else render + 0.1,
            "pixels_total": size * size, "pixels": size * size, "triangles": triangles, "reason": None,
            C.ERROR: error}


def verdict(rows, claim_id):
    entry = next(e for e in C.evaluate(pd.DataFrame(rows)) if e["id"] == claim_id)
    assert entry["verdict"] in VERDICTS and entry["why"]
    json.dumps(entry, allow_nan=False)  # strict JSON: no NaN anywhere
    return entry


def resolution_sweep(build_times=None, bytes_=None, renders=None, errors=None, resolutions=(100, 200, 300, 500),
                     scene="fig18a", size=256, params=None):
    n = len(resolutions)
    build_times = build_times or [0.01 * (r / 100) ** 2 for r in resolutions]
    bytes_ = bytes_ or [8 * r * r for r in resolutions]
    renders = renders or [1.0] * n
    errors = errors or [0.01] * n
    return [cell(scene=scene, size=size, params={"resolution": r, **(params or {})},
                 stage_list=stages(build=(t,), build_bytes=(b,), render=rt), error=e)
            for r, t, b, rt, e in zip(resolutions, build_times, bytes_, renders, errors)]


# --- 1. build time and memory grow with resolution ---------------------------------------------------------------


def test_claim1_build_growth_all_branches():
    assert verdict(resolution_sweep(), 1)["verdict"] == CONFIRMED
    flat = verdict(resolution_sweep(build_times=[0.1, 0.1, 0.1, 0.1]), 1)
    assert flat["verdict"] == REFUTED and "slope 0," in flat["why"]
    slow = [0.1 * (r / 100) ** 0.3 for r in (100, 200, 300, 500)]  # rises, but slower than GROW_SLOPE
    assert verdict(resolution_sweep(build_times=slow), 1)["verdict"] == INCONCLUSIVE
    short = verdict(resolution_sweep(resolutions=(100, 200)), 1)
    assert short["verdict"] == NOT_MEASURED and "≥ 3 resolutions" in short["why"]
    assert short["numbers"]["most_resolutions_in_a_sweep"] == 2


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
    assert verdict(resolution_sweep(renders=[1.0, 1.1, 0.95, 1.05]), 2)["verdict"] == CONFIRMED
    rising = [r / 100 for r in (100, 200, 300, 500)]
    assert verdict(resolution_sweep(renders=rising), 2)["verdict"] == REFUTED
    mild = [(r / 100) ** 0.18 for r in (100, 200, 300, 500)]
    assert verdict(resolution_sweep(renders=mild), 2)["verdict"] == INCONCLUSIVE
    assert verdict(resolution_sweep(resolutions=(100, 300)), 2)["verdict"] == NOT_MEASURED


# --- 3. rendering linear in image size ---------------------------------------------------------------------------


def size_sweep(render_of_pixels, sizes=(100, 200, 300, 400)):
    return [cell(scene="fig18b", size=s, params={"resolution": 300}, render=render_of_pixels(s * s),
                 stage_list=stages(render=render_of_pixels(s * s))) for s in sizes]


def test_claim3_linear_in_pixels_all_branches():
    e = verdict(size_sweep(lambda px: 2e-6 * px), 3)
    assert e["verdict"] == CONFIRMED
    assert e["numbers"]["groups"][0]["microseconds_per_pixel"] == pytest.approx(2.0)
    assert verdict(size_sweep(lambda px: 1.0), 3)["verdict"] == REFUTED
    # affine with a large fixed cost: a perfect line whose log-log slope is 0.7
    affine = verdict(size_sweep(lambda px: 1.0 + px / 1e4, sizes=(100, 200, 300)), 3)
    assert affine["verdict"] == INCONCLUSIVE and affine["numbers"]["groups"][0]["r2"] == pytest.approx(1.0)
    assert verdict(size_sweep(lambda px: 1e-6 * px, sizes=(100, 200)), 3)["verdict"] == NOT_MEASURED


# --- 4. rendering independent of scene complexity ----------------------------------------------------------------


def complexity(render_of_triangles, triangles=(100, 1000, 10_000, 100_000), shading=None, family="complexity"):
    return [cell(scene=f"{family}_{t}", size=64, triangles=t, params={"resolution": 200},
                 stage_list=stages(render=render_of_triangles(t), shading=shading)) for t in triangles]


def test_claim4_complexity_all_branches():
    assert verdict(complexity(lambda t: 1.0 + 0.02 * np.log10(t)), 4)["verdict"] == CONFIRMED
    assert verdict(complexity(lambda t: 0.01 * t ** 0.5), 4)["verdict"] == REFUTED
    assert verdict(complexity(lambda t: t ** 0.15), 4)["verdict"] == INCONCLUSIVE
    narrow = verdict(complexity(lambda t: 1.0, triangles=(100, 300, 900)), 4)
    assert narrow["verdict"] == NOT_MEASURED and "complexity_*" in narrow["why"]
    assert verdict([cell(scene="fig15")], 4)["verdict"] == NOT_MEASURED


def test_claim4_a_family_whose_time_grows_refutes():
    """A finer mesh of one surface keeps the time flat; more separate tiles
    (more silhouettes) make it grow: one counter-example family refutes."""
    flat = complexity(lambda t: 1.0)
    growing = complexity(lambda t: 0.01 * t ** 0.4, triangles=(8, 72, 648, 5832), family="clutter")
    e = verdict(flat + growing, 4)
    assert e["verdict"] == REFUTED and "clutter" in e["why"]
    assert sorted(g["verdict"] for g in e["numbers"]["groups"]) == [CONFIRMED, REFUTED]
    assert verdict(flat, 4)["verdict"] == CONFIRMED


def test_claim4_decides_on_the_visibility_stage_where_shading_is_apart():
    # the shading (10 s) hides a visibility stage that grows with the triangles
    e = verdict(complexity(lambda t: 0.001 * t ** 0.5, shading=10.0), 4)
    g = e["numbers"]["groups"][0]
    assert e["verdict"] == REFUTED and g["visibility_loglog_slope"] == pytest.approx(0.5, abs=0.01)
    assert abs(g["render_loglog_slope"]) < 0.1


# --- 5. PSM rendering about 68% of the light buffer's ------------------------------------------------------------


def versus_light_buffer(ratio, sectors=36, shading=None):
    lb_render = 1.0
    return [cell(scene="fig18b", params={"resolution": 300}, stage_list=stages(render=ratio * lb_render, shading=shading)),
            cell(scene="fig18b", method="light_buffer", params={"sectors": sectors},
                 stage_list=stages(render=lb_render, shading=shading))]


def test_claim5_ratio_all_branches():
    e = verdict(versus_light_buffer(0.7), 5)
    assert e["verdict"] == CONFIRMED and e["numbers"]["median_ratio_render"] == pytest.approx(0.7)
    assert "no separate shading stage" in e["numbers"]["median_ratio_visibility"]
    slower = verdict(versus_light_buffer(1.2), 5)
    assert slower["verdict"] == REFUTED and "slower" in slower["why"]
    assert verdict(versus_light_buffer(0.2), 5)["verdict"] == REFUTED
    assert verdict(versus_light_buffer(0.9), 5)["verdict"] == INCONCLUSIVE
    missing = verdict(versus_light_buffer(0.7, sectors=8), 5)
    assert missing["verdict"] == NOT_MEASURED and "sectors=36" in missing["why"]


def test_claim5_visibility_ratio_from_the_rendering_stage_when_shading_is_apart():
    e = verdict(versus_light_buffer(0.5, shading=1.0), 5)
    # totals: (0.5 + 1) / (1 + 1); visibility alone: 0.5 / 1
    assert e["numbers"]["median_ratio_render"] == pytest.approx(0.75)
    assert e["numbers"]["median_ratio_visibility"] == pytest.approx(0.5)
    assert e["verdict"] == CONFIRMED
    # the same rule stated on visibility time: 0.5 is outside 0.68 +- slack, but not below the lower limit
    assert e["numbers"]["verdict_visibility"] == INCONCLUSIVE and "visibility time alone" in e["why"]
    fast = verdict(versus_light_buffer(0.1, shading=1.0), 5)
    assert fast["numbers"]["verdict_visibility"] == REFUTED and "far faster" in fast["why"]


def test_claim5_compares_the_report_way_only():
    rows = versus_light_buffer(0.7) + [cell(scene="fig18b", params={"resolution": 300, "pairing": "primitive"},
                                            stage_list=stages(render=5.0))]
    assert verdict(rows, 5)["verdict"] == CONFIRMED


# --- 6. aliasing below 200x200 maps on 256x256 images ------------------------------------------------------------


def test_claim6_aliasing_all_branches():
    def sweep(e100, size=256, e400=0.0075):
        return resolution_sweep(resolutions=(100, 200, 300, 400), errors=[e100, 0.01, 0.008, e400], size=size)

    e = verdict(sweep(0.02), 6)  # halves from 100 to 200, then falls only 1.33x to 400: a knee of 1.5
    assert e["verdict"] == CONFIRMED and e["numbers"]["groups"][0]["ratio"] == pytest.approx(2.0)
    assert e["numbers"]["median_knee"] == pytest.approx(1.5)
    steady = verdict(sweep(0.02, e400=0.005), 6)  # halves on both sides: convergence, no threshold at 200
    assert steady["verdict"] == INCONCLUSIVE and "steady convergence" in steady["why"]
    no_knee = verdict(resolution_sweep(resolutions=(100, 200, 300), errors=[0.02, 0.01, 0.008]), 6)
    assert no_knee["verdict"] == INCONCLUSIVE and "twice that resolution" in no_knee["why"]
    assert verdict(sweep(0.0102), 6)["verdict"] == REFUTED
    assert verdict(sweep(0.013), 6)["verdict"] == INCONCLUSIVE
    assert verdict(sweep(0.02, size=128), 6)["verdict"] == NOT_MEASURED
    one_side = resolution_sweep(resolutions=(200, 300), errors=[0.01, 0.008])
    assert verdict(one_side, 6)["verdict"] == NOT_MEASURED
    # the median over scenes decides: one scene dominated by another error does not refute alone
    three = (resolution_sweep(scene="fig15", resolutions=(100, 200), errors=[0.03, 0.01])
             + resolution_sweep(scene="fig18a", resolutions=(100, 200), errors=[0.02, 0.01])
             + resolution_sweep(scene="fig18b", resolutions=(100, 200), errors=[0.1, 0.1]))
    e = verdict(three, 6)
    assert e["verdict"] == INCONCLUSIVE and e["numbers"]["median_ratio"] == pytest.approx(2.0)  # no knee known
    assert "fig18b" in e["why"]  # the lowest is named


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


def crossed(error_19c, pairs=4):
    info = {} if pairs is None else {"crossed_line_pairs": pairs}
    others = [cell(scene=s, params={"resolution": 300}, error=0.01 + 0.001 * i)
              for i, s in enumerate(C.REPORT_SCENES)]
    return others + [cell(scene="fig19c", params={"resolution": 300}, error=error_19c, info=info)]


def test_claim10_crossed_orders_all_branches():
    e = verdict(crossed(0.015), 10)
    assert e["verdict"] == CONFIRMED and e["numbers"]["groups"][0]["crossed_line_pairs"] == 4
    assert verdict(crossed(0.05), 10)["verdict"] == REFUTED
    assert verdict(crossed(0.03), 10)["verdict"] == INCONCLUSIVE
    none = verdict(crossed(0.015, pairs=0), 10)
    assert none["verdict"] == INCONCLUSIVE and "0 crossed" in none["why"]
    missing = verdict(crossed(0.015, pairs=None), 10)
    assert missing["verdict"] == NOT_MEASURED and "crossed_line_pairs" in missing["why"]
    assert verdict(crossed(0.015)[-2:], 10)["verdict"] == NOT_MEASURED  # one other scene only


# --- 11. solves view interpolation's hole problem ----------------------------------------------------------------


def holes(psm_error, holed=(0.05, 0.08)):
    """PSM on fig21 beside view interpolation with holes (4 and 8 views) and
    without (0 views: no in-between maps, so none, and a lower error)."""
    rows = [cell(scene="fig21", params={"resolution": 300}, error=psm_error)]
    rows += [cell(scene="fig21", method="view_interpolation", params={"views": 4 * (i + 1)}, error=e,
                  info={"hole_texels": [3, 1]}) for i, e in enumerate(holed)]
    rows.append(cell(scene="fig21", method="view_interpolation", params={"views": 0}, error=0.01,
                     info={"hole_texels": []}))
    return rows


def test_claim11_holes_all_branches():
    e = verdict(holes(0.02), 11)
    assert e["verdict"] == CONFIRMED and e["numbers"]["groups"][0]["view_interpolation_hole_texels"] == [4, 4, 0]
    assert verdict(holes(0.09), 11)["verdict"] == REFUTED
    assert verdict(holes(0.06), 11)["verdict"] == INCONCLUSIVE
    no_holes = [cell(scene="fig21", params={"resolution": 300}, error=0.02),
                cell(scene="fig21", method="view_interpolation", params={"views": 4}, error=0.05,
                     info={"hole_texels": [0, 0]})]
    assert verdict(no_holes, 11)["verdict"] == INCONCLUSIVE
    assert verdict(holes(0.02)[1:], 11)["verdict"] == NOT_MEASURED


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
    low = verdict(resolution_sweep(errors=[0.04, 0.02, 0.01, 0.02]), 12)
    assert low["verdict"] == NOT_MEASURED and low["numbers"]["highest_resolution"] == 500


# --- 13. Tanaka-Takahashi over 10x faster than the light buffer --------------------------------------------------


def test_claim13_tanaka_takahashi_all_branches():
    lb = cell(scene="fig18b", method="light_buffer", params={"sectors": 36}, stage_list=stages(render=1.0))

    def tt(render):
        return cell(scene="fig18b", method=C.TANAKA_TAKAHASHI, stage_list=stages(render=render))

    e = verdict([lb], 13)
    assert e["verdict"] == NOT_MEASURED and "tanaka_takahashi" in e["why"]
    assert verdict([lb, tt(1 / 12)], 13)["verdict"] == CONFIRMED
    assert verdict([lb, tt(1 / 2)], 13)["verdict"] == REFUTED
    assert verdict([lb, tt(1 / 7)], 13)["verdict"] == INCONCLUSIVE
    assert verdict([tt(0.1)], 13)["verdict"] == NOT_MEASURED


# --- everything together -----------------------------------------------------------------------------------------


def test_thirteen_claims_in_order_with_the_reports_words():
    entries = C.evaluate(pd.DataFrame([cell()]))
    assert [e["id"] for e in entries] == list(range(1, 14))
    assert all(set(e) == {"id", "claim", "source", "numbers", "rule", "verdict", "why"} for e in entries)
    assert "68%" in entries[4]["claim"] and "10 Mbytes" in entries[6]["claim"]


def test_verdicts_ignore_warnings_and_cells_that_did_not_apply():
    rows = curved_vs_flat(0.3, 0.05)
    warned = [dict(r, warnings=["the polygonal shadow map does not apply to curved surfaces"]) for r in rows]
    refused = warned + [dict(cell(scene="fig20", params={"resolution": 100}), reason="does not apply", **{C.ERROR: None})]
    assert C.evaluate(pd.DataFrame(rows)) == C.evaluate(pd.DataFrame(warned)) == C.evaluate(pd.DataFrame(refused))


def test_the_markdown_section_is_one_table_with_every_claim():
    entries = C.evaluate(pd.DataFrame(resolution_sweep() + versus_light_buffer(0.7)))
    md = C.claims_markdown(entries)
    assert md.startswith("## The report's claims in our numbers")
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert rows[0] == "| # | claim | numbers | rule | verdict |" and len(rows) == 1 + 13
    assert all(line.count(" | ") == 4 for line in rows[1:])  # no unescaped | inside a cell
    assert "**confirmed**" in md and "**not measured**" in md


# --- a real store ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def smoke_report(tmp_path_factory):
    from bench.matrix import load_matrix
    from bench.runner import run_matrix
    from reports.build import build_report

    root = tmp_path_factory.mktemp("smoke")
    mp = pytest.MonkeyPatch()
    try:
        mp.setenv("PENUMBRA_CACHE", str(root / "cache"))
        run_matrix(load_matrix("smoke"), root / "store")
    finally:
        mp.undo()
    return build_report(root / "store", say=lambda m: None).parent


def test_smoke_report_writes_claims_json(smoke_report):
    entries = json.loads((smoke_report / "claims.json").read_text())
    assert [e["id"] for e in entries] == list(range(1, 14))
    assert all(e["verdict"] in VERDICTS and e["why"] and e["rule"] and e["claim"] for e in entries)
    by_id = {e["id"]: e for e in entries}
    # the smoke matrix: fig15 at 64x64, PSM at resolutions 100 and 200, the light buffer at 8 and 36 sectors
    for i in (1, 2, 3, 4, 6, 7, 8, 9, 10, 11, 12, 13):
        assert by_id[i]["verdict"] == NOT_MEASURED, by_id[i]
    assert by_id[5]["verdict"] != NOT_MEASURED and len(by_id[5]["numbers"]["pairs"]) == 2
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

    for psm_error, expected in ((0.02, CONFIRMED), (0.09, REFUTED)):
        assert judged(renamed(holes(psm_error)), 11, setup)["verdict"] == expected
        assert judged(renamed(holes(psm_error)), 11, C.SETUP)["verdict"] == NOT_MEASURED
    # claim 5 compares with the light buffer at the setup's sector count, and its rule says which
    e = judged(renamed(versus_light_buffer(0.7, sectors=8)), 5, setup)
    assert e["verdict"] == CONFIRMED and "sectors=8" in e["rule"] and "my_lb" in e["rule"]
    assert judged(renamed(versus_light_buffer(0.7, sectors=36)), 5, setup)["verdict"] == NOT_MEASURED
