"""The report sections that were stand-alone scripts reading a store
(``reports/extra_sections.py``), each on a small real store: every number
traced back to the records it came from, a failed cell named and left out,
a store without the cells a section needs gives no section, and Fig. 9's
cores against their closed forms."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from bench import runner
from bench.matrix import load_matrix
from results.store import read_store, write_record
from reports import extra_sections as xs
from reports.section import Section

MATRIX = """
name = "sections"
[truth]
spp = 0
[timing]
repeats = 1
[[group]]
name = "main"
scenes = ["fig09"]
image_sizes = [32]
[group.methods.exact]
[group.methods.light_buffer]
[group.methods.point_sampling]
points = [4]
[group.methods.pcf]
resolution = [256]
filter_size = [0.5, 1.0, 2.0]
[group.methods.pcss]
resolution = [256]
[group.methods.polygonal_shadow_map]
resolution = [50, 100]
pairing = ["report", "primitive"]
[[group]]
name = "options"
scenes = ["fig09"]
image_sizes = [32]
[group.methods.pcf]
resolution = [256]
kernel = ["cells"]
filter = [9]
receiver_plane = [false]
[group.methods.polygonal_shadow_map]
resolution = [50]
storage = ["compact"]
[[group]]
name = "self test"
scenes = ["fig09"]
image_sizes = [32]
[group.methods.pcf]
resolution = [256]
self_test = ["bias", "id"]
"""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sections")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PENUMBRA_CACHE", str(tmp / "cache"))
        (tmp / "m.toml").write_text(MATRIX)
        runner.run_matrix(load_matrix(tmp / "m.toml"), tmp / "res")
    return tmp / "res"


def _records(out):
    return [json.loads(p.read_text()) for p in sorted((out / "records").glob("*.json"))]


def _build(builder, out, **kw):
    view = read_store(out)
    return builder(view.table(), view, **kw)


def _column(table, name):
    return [row[table.header.index(name)] for row in table.rows]


def _value(x):
    return getattr(x, "sort", x)


def test_every_section_renders_from_the_store(store):
    sections = [_build(b, store) for b in xs.EXTRA_SECTIONS]
    assert all(isinstance(s, Section) for s in sections)
    assert len({s.id for s in sections}) == len(sections)  # unique anchors
    for s in sections:
        assert s.text and s.tables and all(t.rows for _, t in s.tables)
        for caption, t in s.tables:
            assert t.markdown().count("\n") == len(t.rows) + 2 and "<table" in t.html(caption)


def test_best_settings_are_the_lowest_error_of_each_method_with_its_exact_work_counts(store):
    (_, t), = _build(xs.best_settings, store).tables
    records = [r for r in _records(store) if not r.get("reason")]
    assert sorted(_column(t, "method")) == sorted({r["method"] for r in records})
    for row in t.rows:
        cells = dict(zip(t.header, row))
        mine = [r for r in records if r["method"] == cells["method"]]
        best = min(mine, key=lambda r: r["rmse_visibility_exact"])
        assert cells["settings"] == len(mine)
        assert cells["vis RMSE vs exact"] == best["rmse_visibility_exact"]
        for name, value in best["work"].items():  # whole integers, as counted (None: empty)
            assert cells[name.replace("_", " ")] == value and type(cells[name.replace("_", " ")]) is type(value)
    assert t.rows[0][t.header.index("vis RMSE vs exact")] == 0  # sorted by error: an exact method first


def test_fig09_cores_match_exact_clipping_and_pcf_gives_both_cores_one_value(store):
    (_, t), = _build(xs.fig09_cores, store).tables
    rows = {(r[0], r[1]): dict(zip(t.header, r)) for r in t.rows}
    exact = rows[("exact", "(the reference arrays)")]
    # the low blocker's core is in its umbra (penumbra 0.35 < the 0.3 margin around its 0.6 core on each side);
    # the high one's sees 0.4 of the light (README: 0.400 at 256^2)
    assert exact["low core (0.35)"] == pytest.approx(0.0, abs=1e-12)
    assert exact["high core (penumbra 2.0)"] == pytest.approx(0.4, abs=0.02)
    assert rows[("light_buffer", "defaults")]["high core (penumbra 2.0)"] == pytest.approx(
        exact["high core (penumbra 2.0)"], abs=1e-6)
    pcf = [r for (m, s), r in rows.items() if m == "pcf" and "filter_size" in s]
    assert len(pcf) == 3 and all(abs(r["difference"]) < 0.1 for r in pcf)  # one footprint, one penumbra
    assert abs(exact["difference"]) > 0.3


def test_fig09_core_masks_are_the_floor_pixels_of_each_core():
    from infra.paths import REPO_ROOT
    from methods.scene_file import load_scene

    scene = load_scene(REPO_ROOT / "scenes" / "fig09.toml").with_resolution(64, 64)
    pos = xs.first_hits(scene)
    high, low = xs.core_masks(scene)
    assert high.sum() > 10 and low.sum() > 10 and not (high & low).any()
    assert np.allclose(pos[high][:, 2], 0) and np.all(np.abs(pos[high][:, 0] + 1.6) < 0.3)
    # every hit lies on the camera ray through its pixel centre
    eye, d = scene.camera.primary_rays()
    hit = np.isfinite(pos.reshape(-1, 3)[:, 0])
    off = pos.reshape(-1, 3)[hit] - eye
    assert np.allclose(np.cross(off, d[hit]), 0, atol=1e-9)


def test_a_failed_fig09_cell_is_named_and_left_out(store, tmp_path):
    out = tmp_path / "res"
    shutil.copytree(store, out)
    for r in _records(out):
        if r["method"] == "pcss":
            for k in r["metric_fields"]:
                r.pop(k, None)
            r.pop("arrays", None)
            write_record(out, {**r, "failure": "non-finite output: 3 of 1024 pixels", "metric_fields": []})
    view = read_store(out)
    df = view.table()
    for cells in (df, df[df["failure"].isna()]):  # named whether or not the caller left failed cells out
        s = xs.fig09_cores(cells, view)
        assert "pcss" not in _column(s.tables[0][1], "method")
        assert "Left out, failed: pcss(resolution=256): non-finite output: 3 of 1024 pixels." in s.text


def test_cluster_projection_is_the_work_on_one_worker_and_the_longest_chain_on_many(store, tmp_path):
    records = _records(store)
    per_truth = xs.task_durations(records)
    cells = [c for cs in per_truth.values() for c in cs]
    # one build group per (method, build parameters) of the scene at its size
    assert len(cells) == len({(r["method"], json.dumps(r["build_params"], sort_keys=True)) for r in records})
    # the fixture's matrix has no truth: no record holds a truth's render time
    assert all(r.get("truth_render_seconds") is None for r in records)
    section = _build(xs.cluster_projection, store)
    (_, t), = section.tables
    rows = {r[0]: r for r in t.rows}
    assert rows[1][1] == pytest.approx(sum(cells), rel=1e-12)  # one worker never idles
    assert rows[64][1] == pytest.approx(max(cells), rel=1e-12)  # more workers than tasks: the longest task
    assert rows[64][2] >= rows[64][3] - 1e-9  # never below work / workers
    assert "truth renders not counted" in section.text
    # records that hold their truth's 100 s: its cells wait for it, so the chain is 100 s + the longest cell task
    stored = [{"truth_key": "k", "truth_render_seconds": 100.0}, {"truth_key": "k", "truth_render_seconds": 7.0},
              {"truth_key": "absent"}, {"truth_key": "nan", "truth_render_seconds": float("nan")},
              {"truth_key": None, "truth_render_seconds": 3.0}]
    truths = xs.truth_seconds(stored)
    assert truths == {"k": 100.0}  # a key's first record; none without a finite time or a key
    assert xs.schedule({"k": cells}, truths, 1, 64) == pytest.approx(100.0 + max(cells), rel=1e-12)
    assert xs.schedule({"k": cells}, truths, 1, 1) == pytest.approx(100.0 + sum(cells), rel=1e-12)


def test_records_keep_their_truths_render_time(smoke_store):
    """The runner stores in every cell's record the render seconds of the truth it was scored against (the
    report's cluster projection reads them there, not from the truth cache): on the smoke store, the same
    seconds as its truth cache's manifest holds for each key."""
    manifest = json.loads((smoke_store.parent / "cache" / "manifest.json").read_text())
    with_truth = [r for r in _records(smoke_store) if r.get("truth_key")]
    assert with_truth
    for r in with_truth:
        assert r["truth_render_seconds"] == manifest[r["truth_key"]]["seconds"] > 0
    assert xs.truth_seconds(with_truth) == {r["truth_key"]: manifest[r["truth_key"]]["seconds"] for r in with_truth}


def test_pcf_filter_sizes_mark_the_lowest_error_of_each_row(store):
    (_, t), = _build(xs.pcf_filter_sizes, store).tables
    assert t.header[3:] == ["0.5", "1", "2"] and len(t.rows) == 1
    stored = {r["params"]["filter_size"]: r["rmse_visibility_exact"] for r in _records(store)
              if r["method"] == "pcf" and r["params"]["kernel"] == "light" and r["params"]["self_test"] == "bias"}
    values = [_value(c) for c in t.rows[0][3:]]
    assert values == [stored[0.5], stored[1.0], stored[2.0]]
    bold = [c for c in t.rows[0][3:] if getattr(c, "text", "").startswith("**")]
    assert len(bold) == 1 and bold[0].sort == min(values) and "<strong>" in bold[0].markup


def test_pcss_against_pcf_shows_each_variants_best(store):
    (_, t), = _build(xs.pcss_against_pcf, store).tables
    assert _column(t, "variant") == ["pcf (cells, own depth)", "pcf (light kernel)", "pcss"]
    records = [r for r in _records(store) if r["method"] == "pcf" and r["params"]["kernel"] == "light"]
    assert _column(t, "settings")[1] == len(records)
    assert _column(t, "vis RMSE vs exact")[1] == min(r["rmse_visibility_exact"] for r in records)


def test_flip_against_rmse_is_the_spearman_correlation_of_the_records(store):
    s = _build(xs.flip_against_rmse, store)
    (_, t), = s.tables
    assert "against the exact" in s.text  # no truth in this store: both against exact clipping
    records = pd.DataFrame([r for r in _records(store) if not r.get("reason")])
    ranks = records[["flip_radiance_exact", "rmse_radiance_exact"]].rank()  # ties averaged
    rho = float(np.corrcoef(ranks.iloc[:, 0], ranks.iloc[:, 1])[0, 1])
    assert _column(t, "cells") == [len(records)] and _column(t, "Spearman(FLIP, RMSE)")[0] == pytest.approx(rho)


def test_psm_tables_come_from_the_records(store):
    s = _build(xs.psm_tables, store)
    tables = {caption.split(",")[0].split(":")[0]: t for caption, t in s.tables}
    t1 = tables["Table 1 of the report"]
    psm = {(r["params"]["resolution"], r["params"]["pairing"]): r for r in _records(store)
           if r["method"] == "polygonal_shadow_map" and r["params"]["storage"] == "records"}
    assert sorted(zip(_column(t1, "res"), _column(t1, "pairing"))) == sorted(psm)
    for row in t1.rows:
        cells = dict(zip(t1.header, row))
        r = psm[(cells["res"], cells["pairing"])]
        assert cells["build MB"] == sum(st["bytes"] for st in r["stages"] if st["kind"] == "build") / 1e6
        assert cells["vis RMSE vs exact"] == r["rmse_visibility_exact"]
    options = tables["The other options (storage"]
    assert _column(options, "options (not at their default)") == ["storage=compact"]
    self_test = tables["Self-shadow test"]
    assert _column(self_test, "method") == ["pcf"]


def test_a_store_without_the_cells_gives_no_section(store):
    view = read_store(store)
    df = view.table()
    exact_only = df[df["method"] == "exact"]
    for builder in (xs.psm_tables, xs.pcf_filter_sizes, xs.pcss_against_pcf):
        assert builder(exact_only, view) is None
    assert xs.fig09_cores(df[df["scene"] != "fig09"], view) is None
    assert xs.best_settings(df.iloc[0:0], view) is None
