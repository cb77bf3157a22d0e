"""``penumbra study NAME``: every registered study runs on a tiny input
through the command line, prints its table, writes the same table as CSV
and JSON, and one of its numbers agrees with a fact computed apart (a
count from the scene, a closed form, or what two exact algorithms must
share). A new study without a check here fails ``test_every_study_has_a_check``."""

import json

import pandas as pd
import pytest

import cli.main as cli
from bench.studies import STUDIES, StudyError, parse_method, scene_path, studies
from bench.studies.command import csv_paths

@pytest.fixture
def tiny_store(_built_small_stores):
    """conftest's small matrix's finished store (fig15 at 16², exact and point_sampling), read only:
    the tests that change it copy it first."""
    return _built_small_stores(0) / "res"


def _shaded_points(scene: str, size: int) -> int:
    from methods.run import prepare
    from methods.scene_file import load_scene

    return prepare(load_scene(scene_path(scene)).with_resolution(size, size)).gbuffer.count


def _default(method: str, param: str):
    from methods.registry import get_method

    return get_method(method).param_map()[param].default


def check_depth_bias(t, tables, store):
    import numpy as np

    from methods.run import prepare, run_method
    from methods.scene_file import load_scene

    settings = ["slope (before)", "per_direction (default)", "self_test = id"]
    assert list(t["setting"]) == settings * 2
    assert list(t["method"]) == ["point_shadow_maps"] * 3 + ["polygonal_shadow_map"] * 3
    assert (t[t["setting"] == settings[0]]["change vs before"] == 0).all()
    # fig09's low core is in the umbra of the low blocker: a visibility of 0 is the truth there, which the
    # per-direction bias keeps and the rule before loses (the blocker within the bias: the PSM lit it all)
    assert (t["target"] == "fig09 low core").all()
    after = t[t["setting"] != settings[0]]
    assert (after["target value"] == 0).all()
    assert t.set_index(["method", "setting"]).loc[("polygonal_shadow_map", settings[0]), "target value"] == 1.0
    # the error is the mean |visibility - exact| over the valid pixels, recomputed here for one row
    prepared = prepare(load_scene(scene_path("fig09")).with_resolution(16, 16))
    exact = run_method("exact", prepared).images
    vis = run_method("polygonal_shadow_map", prepared, {"resolution": 100, "bias_rule": "slope", "bias": 1.5,
                                                        "bias_world": 0.0}).images["visibility"]
    err = float(np.abs(vis.astype(np.float64) - exact["visibility"])[exact["valid"]].mean())
    assert t["mean vis error"].iloc[3] == pytest.approx(err, rel=1e-9)
    worst = tables["worst"].iloc[0]
    assert all(worst[s] == pytest.approx(t[t["setting"] == s]["mean vis error"].max(), rel=1e-9) for s in settings)


def check_methods_table(t, tables, store):
    assert set(zip(t["method"], t["stage"])) == {("exact", "rendering"), ("exact", "shading"),
                                                 ("light_buffer", "light buffer"), ("light_buffer", "rendering"),
                                                 ("light_buffer", "shading"), ("point_sampling", "rendering"),
                                                 ("point_sampling", "shading")}
    errors = ["vis MAE vs exact", "vis RMSE vs exact", "radiance rel. MAE vs exact"]
    assert (t[t["method"] == "exact"][errors] == 0).all().all()  # exact against itself
    # the light buffer clips the same candidates exactly: it agrees with exact clipping to float32 rounding
    assert (t[t["method"] == "light_buffer"][errors] < 1e-6).all().all()
    assert (t[t["method"] == "point_sampling"]["vis RMSE vs exact"] > 0.01).all()  # 4 points: visibly stepped
    assert (t["bytes"] >= 0).all() and (t["warm s min"] <= t["warm s max"]).all()


def check_multijitter_bias(t, tables, store):
    assert list(t["sampler"]) == ["independent", "multijitter"]
    assert (t["pixels"] == _shaded_points("fig15", 16)).all()  # every shaded pixel has batch variance
    # an honest estimator leaves ~0.1% of pixels beyond |t| = 4 (31 degrees of freedom): at most 2 of 208 here
    assert t["|t|>4 (%)"].iloc[0] <= 100 * 2 / 208


def check_pcss_against_pcf(t, tables, store):
    assert list(t["method"]) == ["exact", "pcss", "pcf kernel=cells filter=9", "pcf kernel=cells filter=33", "pcf"]
    assert t["visibility RMSE"].iloc[0] == 0 and t["penumbra RMSE"].iloc[0] == 0
    # Reeves et al.'s kernel reads `filter` cells for every shaded point
    n = _shaded_points("fig15", 16)
    assert list(t["texel reads"].iloc[2:4]) == [9 * n, 33 * n]


def check_rates(t, tables, store):
    renders = tables["renders"]
    assert list(renders["method"]) == ["point_sampling", "path_traced"]
    assert renders["x path_traced(spp=64)"].iloc[1] == 1.0  # the reference against itself
    row = t[(t["method"] == "point_sampling") & (t["stage"] == "rendering")].iloc[0]
    # rate x warm median gives back the shadow rays: 4 per shaded point (all of fig15's face the light)
    assert row["rays (M/s)"] * 1e6 * row["warm s median"] == pytest.approx(4 * _shaded_points("fig15", 16), rel=1e-9)
    # the marginal table: the work at both sizes, the rate from their differences, the fixed time it leaves
    marginal = tables["marginal"].set_index(["method", "stage", "count"])
    rays = marginal.loc[("point_sampling", "rendering", "rays")]
    assert (rays["work"], rays["work at marginal size"]) == (4 * _shaded_points("fig15", 16),
                                                              4 * _shaded_points("fig15", 24))
    if rays["s at marginal size"] > rays["s"]:
        rate = (rays["work at marginal size"] - rays["work"]) / (rays["s at marginal size"] - rays["s"])
        assert rays["marginal (M/s)"] * 1e6 == pytest.approx(rate, rel=1e-12)
        assert rays["fixed s"] == pytest.approx(rays["s"] - rays["work"] / rate, rel=1e-9, abs=1e-12)
    else:  # a shared machine can time the larger render faster: then no rate is claimed
        assert pd.isna(rays["marginal (M/s)"]) and pd.isna(rays["fixed s"])
    pt = marginal.loc[("path_traced", "rendering", "rays")]
    if pd.notna(pt["marginal (M/s)"]):  # the path tracer against its own marginal rate
        assert pt["marginal / path tracer's marginal rays/s"] == pytest.approx(1.0)
    else:
        assert marginal["marginal / path tracer's marginal rays/s"].isna().all()


def check_store_parity(t, tables, store):
    assert list(t["method"]) == ["exact", "point_sampling"]
    assert t["cells"].sum() == len(list((store / "records").glob("*.json")))
    assert (t["largest error-metric change"] == 0).all() and (t["largest array change"] == 0).all()
    assert (t["work counts"] == "equal").all()


def check_specular_rules(t, tables, store):
    assert sorted(set(t["n"])) == [1, 1000]
    cheb = t[t["rule"] != "gauss_legendre"]
    assert (cheb["evaluations a segment"] == cheb["degree"] + 1).all()  # N + 1 nodes, by definition
    series = t[t["rule"] == "gauss_legendre"].set_index("n")["max relative error"]
    # n = 1: a trigonometric polynomial of frequency 3, which 16-point panels integrate to rounding; the
    # reference is mpmath's at 30 digits, computed apart from the kernel
    assert series[1] < 1e-13
    for (n, rule), g in cheb.groupby(["n", "rule"]):
        err = g.set_index("degree")["max relative error"]
        assert err[8] < err[2], (n, rule)  # the fit converges with its degree


def check_chebyshev_minimax(t, tables, store):
    assert list(t["degree"]) == [2, 6] and (t["pieces"] > 0).all()
    ratios = [c for c in t.columns if c.endswith("ratio")]
    assert len(ratios) == 6
    # the minimax polynomial is the best on the grid: no fit beats it (up to Remez's 1e-6 stopping rule)
    assert (t[ratios] >= 1 - 1e-6).all().all()
    pieces = tables["chebyshev_minimax_pieces"]
    assert (pieces["remez levelled error"] <= pieces["minimax error"] * (1 + 1e-12)).all()


def check_truth_estimators(t, tables, store):
    assert len(t) == 4 and (t["pixels"] == _shaded_points("fig15", 16)).all()
    # each estimator's error against exact clipping is the noise it claims (624 pixel-channels: chi^2 spread ~6%)
    assert ((t["RMSE"] / t["claimed RMSE"]).between(0.7, 1.4)).all(), t[["RMSE", "claimed RMSE"]]


def check_vi_quadrature(t, tables, store):
    assert list(t["rule"]) == ["view_interpolation midpoint", "view_interpolation trapezoid",
                               "view_interpolation midpoint, combine=visibility", "point_sampling, 6 lights"]
    lit = t["lit irradiance error (%)"]
    # in fully lit pixels the midpoint rule on K + 2 positions is point sampling's K + 2 uniform lights
    assert lit.iloc[0] == pytest.approx(lit.iloc[3], rel=1e-4)
    assert lit.iloc[2] < 1e-9  # combine=visibility: a visible fraction of 1 times the exact unshadowed shading


def check_work_counts(t, tables, store):
    from methods.registry import available

    assert sorted(t["method"]) == sorted(available("line"))
    w = t.set_index("method")
    assert w.loc["exact", "rays"] == 0
    assert w.loc["pcf", "texels"] == _default("pcf", "resolution") ** 2  # one map of R^2 cells
    assert w.loc["point_sampling", "rays"] == _default("point_sampling", "points") * _shaded_points("fig15", 16)
    assert pd.isna(w.loc["path_traced", "shading_evaluations"])  # shaded inside Mitsuba: not counted


CHECKS = {"chebyshev-minimax": check_chebyshev_minimax, "depth-bias": check_depth_bias,
          "methods-table": check_methods_table, "multijitter-bias": check_multijitter_bias,
          "pcss-against-pcf": check_pcss_against_pcf, "rates": check_rates, "specular-rules": check_specular_rules,
          "store-parity": check_store_parity,
          "truth-estimators": check_truth_estimators, "vi-quadrature": check_vi_quadrature,
          "work-counts": check_work_counts}


def test_every_study_has_a_check():
    assert set(studies()) == set(CHECKS)


def _table_rows(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("| ") or line.startswith("|---")]


@pytest.mark.parametrize("name", sorted(CHECKS))
def test_every_study_runs_on_a_tiny_input(name, tiny_store, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    s = studies()[name]
    argv = [a.replace("{store}", str(tiny_store)) for a in s.tiny]
    csv, js = tmp_path / "t.csv", tmp_path / "t.json"
    assert cli.main(["study", name, *argv, "--csv", str(csv), "--json", str(js)]) == 0
    out = capsys.readouterr().out
    doc = json.loads(js.read_text())
    tables, stored = {}, {t["id"]: t for t in doc["tables"]}
    for path, ident in csv_paths(csv, _Tables(doc)):
        tables[ident] = pd.read_csv(path)
        assert len(tables[ident]) == len(stored[ident]["data"]) > 0
    first = doc["tables"][0]["id"]
    # what is printed is the same table: a header, a rule and one line a row, for every table
    assert len(_table_rows(out)) == sum(len(t) + 2 for t in tables.values())
    assert doc["study"] == name and list(tables[first].columns) == stored[first]["columns"]
    CHECKS[name](tables[first], tables, tiny_store)


def test_rates_measures_each_methods_two_sizes_one_after_the_other(tmp_path, monkeypatch):
    """``--marginal``: a method's renders at the larger size follow its own at ``--size`` before the next method
    renders at all (a load change then weighs on both sizes of a method alike)."""
    import methods.run

    renders, real = [], methods.run.render_method
    monkeypatch.setattr(methods.run, "render_method", lambda method, prepared, params: (
        renders.append((type(method).__name__, prepared.gbuffer.count)), real(method, prepared, params))[1])
    assert cli.main(["study", "rates", *studies()["rates"].tiny, "--json", str(tmp_path / "r.json")]) == 0
    order = [k for i, k in enumerate(renders) if i == 0 or renders[i - 1] != k]  # runs of one (method, size)
    assert len(order) == 4 and [m for m, _ in order][::2] == [m for m, _ in order][1::2]  # a, a, b, b
    assert order[0][1] < order[1][1] and order[2][1] < order[3][1]  # each: --size, then the larger size


class _Tables:
    """A study output's table ids, as ``csv_paths`` needs them, read back from the JSON."""

    def __init__(self, doc):
        self.tables = [(t["id"], None) for t in doc["tables"]]


def test_store_parity_names_a_changed_cell_and_fails(tiny_store, tmp_path, capsys):
    import shutil

    out = tmp_path / "res"
    shutil.copytree(tiny_store, out)
    path = next(p for p in (out / "records").glob("*.json") if json.loads(p.read_text())["method"] == "point_sampling")
    record = json.loads(path.read_text())
    record["rmse_visibility_exact"] += 2e-6
    record["work"]["rays"] += 1
    path.write_text(json.dumps(record))
    csv = tmp_path / "p.csv"
    assert cli.main(["study", "store-parity", str(tiny_store), str(out), "--csv", str(csv)]) == 1
    assert "FAIL: tolerance 1e-06" in capsys.readouterr().out
    t = pd.read_csv(csv).set_index("method")
    assert t.loc["point_sampling", "largest error-metric change"] == pytest.approx(2e-6, rel=1e-6)
    assert t.loc["point_sampling", "(field)"] == "rmse_visibility_exact"
    assert t.loc["point_sampling", "work counts"] == "DIFFER" and t.loc["exact", "work counts"] == "equal"
    assert t.loc["exact", "largest error-metric change"] == 0


@pytest.mark.parametrize("argv, words", [
    (["work-counts", "--scene", "no_such_scene"], ["--scene no_such_scene", "scenes/"]),
    (["work-counts", "--scene", "nothing/here.toml"], ["--scene nothing/here.toml", "no such scene file"]),
    (["methods-table", "--scenes", "fig15", "--method", "exact:points"], ["--method exact:points", "key=value"]),
    (["truth-estimators", "--spp", "100"], ["--spp 100", "32 times a power of 4"]),
    (["truth-estimators", "--spp", "256"], ["--spp 256", "32 times a power of 4"]),  # 8 a replicate: refused first
    (["multijitter-bias", "--spp", "320"], ["--spp 320", "cube"]),
    (["work-counts", "--csv", "no/such/folder/t.csv"], ["--csv no/such/folder/t.csv", "no such folder"]),
    (["store-parity", "nowhere", "nowhere"], ["BEFORE nowhere", "not a result folder"]),
    (["specular-rules", "--degrees", "1", "8"], ["--degrees [1, 8]", "[2, 1024]"]),
    (["specular-rules", "--exponents", "0.5"], ["--exponents [0.5]", ">= 1"]),
    (["chebyshev-minimax", "--degrees", "0"], ["--degrees [0]", "[1, 64]"]),
    (["depth-bias", "--methods", "exact"], ["--methods exact", "not a map method"]),
    (["depth-bias", "--scenes", "no_such_scene"], ["--scenes no_such_scene", "scenes/"]),
    (["rates", "--size", "32", "--marginal", "16"], ["--marginal 16", "larger than --size 32"]),
])
def test_bad_study_input_is_one_clear_error(argv, words, capsys):
    assert cli.main(["study", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"penumbra: error: study {argv[0]}: ")
    assert all(w in err for w in words) and "Traceback" not in err


@pytest.mark.parametrize("name, option", [("methods-table", "--resolution"), ("multijitter-bias", "--size"),
                                          ("depth-bias", "--size"),
                                          ("pcss-against-pcf", "--size"), ("truth-estimators", "--sizes"),
                                          ("vi-quadrature", "--size"), ("work-counts", "--size"),
                                          ("rates", "--size"), ("chebyshev-minimax", "--size")])
def test_a_study_size_beyond_the_pixel_limit_is_a_usage_error(name, option, capsys):
    from methods import limits

    extra = ["--method", "exact"] if name == "methods-table" else []
    assert cli.main(["study", name, *extra, option, "4097"]) == 2
    err = capsys.readouterr().err
    assert "must be in 1..4096" in err and str(limits.MAX_PIXELS) in err and "Traceback" not in err


def test_a_study_registered_twice_under_one_name_is_refused():
    from bench.studies import study

    studies()
    with pytest.raises(ValueError, match="registered twice"):
        study("work-counts", "again")(lambda args: None)
    assert STUDIES["work-counts"].run.__module__ == "bench.studies.work_counts"


def test_method_specs_are_read_as_typed():
    assert parse_method("pcf:resolution=256,kernel=cells") == ("pcf", {"resolution": "256", "kernel": "cells"})
    assert parse_method("exact") == ("exact", {})
    with pytest.raises(StudyError, match="key=value"):
        parse_method("pcf:256")


def test_table_text_keeps_counts_whole_and_marks_nothing():
    import numpy as np

    from bench.studies import cell_text, markdown

    assert [cell_text(x) for x in (None, float("nan"), pd.NA, np.int64(12_345_678), 7, 0.123456, np.float32(2.5),
                                   True, "a|b")] == ["-", "-", "-", "12345678", "7", "0.1235", "2.5", "True", "a\\|b"]
    t = pd.DataFrame({"n": pd.array([1, None], dtype="Int64"), "|t|": [0.5, 2.0]})
    assert markdown(t) == "| n | \\|t\\| |\n|---|---|\n| 1 | 0.5 |\n| - | 2 |\n"
