"""The benchmark matrix, result store, metrics, regression check and report."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from results import metrics
from infra.atomic import write_json
from cli.main import main
from bench.matrix import MatrixError, load_matrix
from bench.regression import check, make_baseline
from bench.runner import run_matrix
from results.store import read_store
from conftest import REPO, TRUTH_SPP, small_matrix_text

# the small matrix (conftest) with its truth, and a polygonal shadow map's render-parameter sweep (bias) that
# shares one build
TINY = small_matrix_text(TRUTH_SPP) + """[group.methods.polygonal_shadow_map]
resolution = [32]
bias = [1.0, 2.0]
"""


def load_records(out):
    return read_store(out).records


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return load_matrix(path)


@pytest.fixture(scope="module")
def _tiny_built(tmp_path_factory):
    """TINY run once for the tests that only read its store (they get copies: ``tiny_store``)."""
    root = tmp_path_factory.mktemp("tiny")
    (root / "tiny.toml").write_text(TINY)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PENUMBRA_CACHE", str(root / "cache"))
        run_matrix(load_matrix(root / "tiny.toml"), root / "res")
    return root / "res"


@pytest.fixture
def tiny_store(_tiny_built, tmp_path):
    """``tmp_path/res``: a copy of TINY's finished store."""
    import shutil

    return Path(shutil.copytree(_tiny_built, tmp_path / "res"))


def test_expansion(tiny):
    assert len(tiny.cells) == 1 + 2 + 2
    psm = [c for c in tiny.cells if c.method == "polygonal_shadow_map"]
    # a render-parameter sweep shares one build: same build params, adjacent
    assert psm[0].build_params == psm[1].build_params and psm[0].render_params != psm[1].render_params
    assert tiny.cells.index(psm[1]) == tiny.cells.index(psm[0]) + 1
    paper = load_matrix("paper")
    sizes = {c.image_size for c in paper.cells if c.group == "table2"}
    assert sizes == {100, 200, 300, 400, 500, 1000}
    res = sorted({c.params["resolution"] for c in paper.cells if c.group == "table1"})
    assert res == [100, 200, 300, 400, 500]


def test_the_smoke_matrix_runs_every_registered_method():
    """The smoke matrix is CI's run of the whole pipeline: for each light kind among its scenes it holds
    every method the registry has for that kind (a new method is added to it when it is registered),
    and no name the registry lacks. (Per kind: a polygon-light method joins it with a polygon scene.)"""
    from methods.registry import available
    from methods.scene_file import light_kind_of

    cells = load_matrix("smoke").cells
    kinds = {light_kind_of(c.scene_path) for c in cells}
    assert "line" in kinds
    for kind in kinds:
        got = {c.method for c in cells if light_kind_of(c.scene_path) == kind}
        assert got == set(available(kind)), kind


@pytest.mark.parametrize("text, key", [
    ("[[group]]\nscenes=['fig15']\n[group.methods.exact]\n[bogus]\n", "bogus"),
    ("[[group]]\nscenes=['nope']\n[group.methods.exact]\n", "group[0].scenes"),
    ("[[group]]\nscenes=['fig15']\n[group.methods.warp]\n", "group[0].methods.warp"),
    ("[[group]]\nscenes=['fig15']\n[group.methods.exact]\nwidth = 3\n", "group[0].methods.exact"),
    ("[truth]\nspp = 100\n[[group]]\nscenes=['fig15']\n[group.methods.exact]\n", "truth.spp"),
    ("[timing]\nrepeats = 0\n[[group]]\nscenes=['fig15']\n[group.methods.exact]\n", "timing.repeats"),
    ("name = 1\n[[group\n", "file"),
])
def test_validation_names_file_and_key(tmp_path, text, key):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(MatrixError) as err:
        load_matrix(path)
    assert str(err.value).startswith(f"{path}: {key}: "), str(err.value)


def test_run_resume_and_interruption(tiny, tmp_path, monkeypatch):
    out = tmp_path / "res"
    from methods.algorithms import point_sampling

    calls = {"n": 0}
    real = point_sampling.PointSampling.render

    def flaky(self, ctx, **kw):
        calls["n"] += 1
        if kw["points"] == 4:
            raise KeyboardInterrupt  # the run is stopped in this cell
        return real(self, ctx, **kw)

    monkeypatch.setattr(point_sampling.PointSampling, "render", flaky)
    with pytest.raises(KeyboardInterrupt):
        run_matrix(tiny, out)
    done_before = {r["key"]: r for r in load_records(out)}
    assert 0 < len(done_before) < len(tiny.cells)
    assert not list((out / "records").glob(".*.tmp"))
    monkeypatch.setattr(point_sampling.PointSampling, "render", real)
    mtimes = {p.name: p.stat().st_mtime_ns for p in (out / "records").glob("*.json")}
    summary = run_matrix(tiny, out)
    assert summary["skipped"] == len(done_before)
    records = load_records(out)
    assert len(records) == len(tiny.cells) == len({r["key"] for r in records})
    for p in (out / "records").glob("*.json"):
        if p.name in mtimes:
            assert p.stat().st_mtime_ns == mtimes[p.name]  # finished cells were not redone
    table = pd.read_csv(out / "results.csv")
    assert len(table) == len(tiny.cells) and table["key"].is_unique and table["identity"].is_unique
    r = [x for x in records if x["method"] == "polygonal_shadow_map"][0]
    assert [s["name"] for s in r["stages"]] == ["shadow map 0", "shadow map 1", "polygonal s.m.", "rendering", "shading"]
    assert all(s["warm_min"] <= s["warm_median"] <= s["warm_max"] for s in r["stages"])
    assert r["truth_key"] and r["method_source"] and r["rmse_visibility_exact"] >= 0
    run_files = list((out / "runs").glob("run-*.json"))
    assert len(run_files) == 2  # one per run, never shared
    prov = json.loads(run_files[0].read_text())["provenance"]
    assert {"git", "machine", "versions"} <= set(prov) and prov["versions"]["drjit"] == "1.5.0"


def test_atomic_record(tmp_path, monkeypatch):
    target = tmp_path / "records" / "k.json"
    write_json(target, {"a": 1})

    class Boom:
        pass

    with pytest.raises(TypeError):
        write_json(target, {"a": Boom()})
    assert json.loads(target.read_text()) == {"a": 1}  # the old record is intact
    assert not list(target.parent.glob(".*.tmp"))


def test_metrics_by_hand():
    t = np.array([1.0, 2.0, 4.0])
    r = np.array([1.0, 1.0, 1.0])
    m = metrics.BASE_METRICS
    assert m["rmse"].fn(t, r) == pytest.approx(np.sqrt((0 + 1 + 9) / 3))
    assert m["mse"].fn(t, r) == pytest.approx(10 / 3)
    assert m["mae"].fn(t, r) == pytest.approx(4 / 3)
    assert m["max"].fn(t, r) == 3.0
    assert m["p99"].fn(t, r) == pytest.approx(np.percentile([0, 1, 3], 99))
    # relMSE on mean-normalized values: r/mean(r) = 1, so (t - r)^2 / (1 + eps)
    assert m["relmse"].fn(t, r) == pytest.approx((0 + 1 + 9) / 3 / (1 + metrics.RELMSE_EPS))
    for name, info in metrics.registry().items():
        assert info["worse"] in ("higher", "lower") and info["description"]
    # masks: penumbra = PENUMBRA_EPS < exact visibility < 1 - PENUMBRA_EPS
    vis = np.array([[0.0, 0.5], [1.0, 0.25]])
    img = lambda v: {"radiance": np.repeat(v[..., None], 3, -1), "visibility": v,  # noqa: E731
                     "valid": np.ones(v.shape, bool)}
    truth = {"mean": {"radiance": np.repeat(vis[..., None], 3, -1), "visibility": vis},
             "var": {"radiance": np.full((2, 2, 3), 0.01), "visibility": np.full((2, 2), 0.01)},
             "valid": np.ones((2, 2), bool)}
    out = metrics.compute(img(vis + 0.1), img(vis), truth)
    assert out["penumbra_pixels"] == 2
    assert out["rmse_visibility_exact"] == pytest.approx(0.1)
    assert out["mae_radiance_truth_penumbra"] == pytest.approx(0.1)
    assert out["bias_corrected_mse_visibility_truth"] == pytest.approx(0.01 - 0.01, abs=1e-12)


def test_check_fails_on_a_better_baseline(tiny_store, tmp_path):
    out = tiny_store
    base = tmp_path / "base.json"
    make_baseline(out, base)
    assert check(out, base)[0] == []
    data = json.loads(base.read_text())
    cid = next(k for k in data["cells"] if "point_sampling" in k)
    data["cells"][cid]["errors"]["rmse_visibility_exact"] *= 0.5
    data["cells"]["fig15@16x16 warp {}"] = {"scene_hash": "x", "errors": {}, "times": {}}
    base.write_text(json.dumps(data))
    failures, _ = check(out, base)
    assert any(cid in f and "rmse_visibility_exact rose" in f for f in failures)
    assert any("missing from the run: fig15@16x16 warp" in f for f in failures)
    assert main(["check", str(out), "--baseline", str(base)]) == 1


def test_report_reads_only_stored_results(tiny_store, tmp_path):
    out = tiny_store
    # infra.atomic (writes), methods.work (the work counts' names and checks), infra.paths (the
    # repository root and safe_name, the rule for a name made a file name) and methods.limits (the depth-
    # and size-checked JSON reader): plain Python, no method code, are the only project modules outside
    # reports/ and bench/ a report may load
    code = ("import sys; from reports.build import build_report; p = build_report(sys.argv[1]); "
            "bad = [m for m in sys.modules if (m.startswith('methods.') and m not in ('infra.atomic', "
            "'methods.work', 'infra.paths', 'methods.limits')) "
            "or m.startswith('mitsuba') or m.startswith('drjit')];"
            "assert not bad, bad; print(p)")
    res = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0, res.stderr
    report = out / "report"
    index = (report / "index.md").read_text()
    assert "The report's claims in our numbers" in index and "polygonal_shadow_map" in index
    for name in ("table1_stages.csv", "table2_sizes.csv", "summary.png"):
        assert (report / name).is_file()
    assert list(report.glob("error_vs_total_*.png")) and list(report.glob("error_vs_render_*.png"))
    assert list(report.glob("images_*.png")) and list(report.glob("convergence_*.png"))
    # stage columns only where the method has the stage
    t1 = pd.read_csv(report / "table1_stages.csv")
    exact_rows = t1[t1["method"] == "exact"]
    assert exact_rows["shadow map 0 (s)"].isna().all()
    assert t1[t1["method"] == "polygonal_shadow_map"]["shadow map 0 (s)"].notna().all()


@pytest.mark.usefixtures("figures_not_drawn")
def test_a_method_that_does_not_apply_is_recorded_with_its_reason(tmp_path, monkeypatch):
    from methods import registry
    from methods.interface import Method

    class NeverApplies(Method):
        name = "never_applies"
        title = "test stand-in"
        citation = "none"

        @classmethod
        def not_applicable(cls, scene, params):
            return "this method needs a scene it will never get"

        def render(self, ctx):
            raise AssertionError("must not run")

    registry.available()
    monkeypatch.setitem(registry._REGISTRY, "never_applies", NeverApplies)
    monkeypatch.setenv("PENUMBRA_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "m.toml"
    path.write_text('[truth]\nspp = 0\n[timing]\nrepeats = 1\n[[group]]\nscenes = ["fig15"]\nimage_sizes = [16]\n'
                    '[group.methods.exact]\n[group.methods.never_applies]\n')
    out = tmp_path / "res"
    run_matrix(load_matrix(path), out)
    rec = [r for r in load_records(out) if r["method"] == "never_applies"][0]
    assert rec["reason"].startswith("this method needs") and "rmse_visibility_exact" not in rec
    from reports.build import build_report

    index = build_report(out).read_text()
    # in Table 1 under the method, and in the scene's section
    assert "### never_applies (0 cells)\n\nnot applicable: fig15 (16x16): this method needs a scene it will never get" \
        in index
    assert "not applicable: never_applies: this method needs a scene it will never get" in index


def test_the_penumbra_mask_does_not_move_with_rounding():
    """Exact visibility a few float32 ulps from 1, or a 1e-16 sliver of light
    (what the union of intervals leaves between the cuts of two triangles
    sharing an edge), is umbra or lit, not penumbra; a millionth of the light
    and more is penumbra. So two roundings of one exact image give one mask."""
    from results import metrics

    ulp = float(np.spacing(np.float32(1.0)) / 2)  # float32's step just below 1
    v = np.array([0.0, 1e-16, 2e-15, 1.0 - ulp, 1.0 - 8 * ulp, 1.0, 2e-6, 0.5, 1.0 - 2e-6], dtype=np.float64)
    mask = metrics.penumbra_mask(v, np.ones(v.shape, bool))
    assert mask.tolist() == [False] * 6 + [True] * 3
    rounded = v.astype(np.float32).astype(np.float64)
    assert (metrics.penumbra_mask(rounded, np.ones(v.shape, bool)) == mask).all()
