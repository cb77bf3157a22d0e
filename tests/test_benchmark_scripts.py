"""The stand-alone benchmark scripts that read a store (bench/benchmarks/best_settings.py,
fig09_cores.py): every count exact, failed cells and empty selections answered in words."""

import json

import pytest

from bench import runner
from bench.benchmarks import best_settings, fig09_cores
from bench.matrix import load_matrix
from results.store import read_store, write_record

MATRIX = """
name = "scripts"
[truth]
spp = 0
[timing]
repeats = 1
[[group]]
scenes = ["fig09"]
image_sizes = [16]
[group.methods.exact]
[group.methods.point_sampling]
points = [64]
[group.methods.pcss]
resolution = [32]
[group.methods.path_traced]
spp = [1]
"""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("scripts")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PENUMBRA_CACHE", str(tmp / "cache"))
        (tmp / "m.toml").write_text(MATRIX)
        runner.run_matrix(load_matrix(tmp / "m.toml"), tmp / "res")
    return tmp / "res"


def _fail_cell(out, method):
    """Turn ``method``'s record into a failed cell, as a run that got non-finite output writes it."""
    for r in read_store(out).records:
        if r["method"] == method:
            for k in r["metric_fields"]:
                r.pop(k, None)
            r.pop("arrays", None)
            write_record(out, {**r, "failure": "non-finite output: 3 of 256 pixels", "metric_fields": []})


def _rows(text):
    return [[c.strip() for c in line.strip("|").split("|")] for line in text.splitlines() if line.startswith("| ")]


def test_best_settings_prints_every_work_count_exactly(store, capsys):
    # path_traced's shading_evaluations is null: the other methods' counts in that column stay integers
    assert best_settings.main([str(store), "--size", "16x16"]) == 0
    header, *rows = _rows(capsys.readouterr().out)
    work = {r["method"]: r["work"] for r in read_store(store).records}
    assert work["point_sampling"]["shading_evaluations"] >= 10_000  # where a 4-digit float format would round
    for row in rows:
        cells = dict(zip(header, row))
        for name, value in work[cells["method"]].items():
            assert cells[name] == ("-" if value is None else str(value)), (cells["method"], name)


def test_best_settings_with_nothing_selected_says_so(store):
    for argv in (["--size", "64x64"], ["--size", "16x16", "--metric", "no_such_metric"]):
        with pytest.raises(SystemExit) as exc:
            best_settings.main([str(store), *argv])
        assert "no scored cells" in str(exc.value) and str(store) in str(exc.value)


def test_best_settings_on_no_store_is_a_clean_error(tmp_path):
    with pytest.raises(SystemExit) as exc:
        best_settings.main([str(tmp_path / "nothing")])
    assert "not a result folder" in str(exc.value)


def test_fig09_cores_leaves_a_failed_cell_out_and_names_it(store, tmp_path, capsys):
    import shutil

    out = tmp_path / "res"
    shutil.copytree(store, out)
    _fail_cell(out, "pcss")
    assert fig09_cores.main([str(out), "--size", "16x16"]) == 0
    captured = capsys.readouterr()
    methods = [r[0] for r in _rows(captured.out)]
    assert "pcss" not in methods and {"exact", "point_sampling", "path_traced"} <= set(methods)
    assert "pcss" in captured.err and "failed" in captured.err


def test_fig09_cores_on_no_store_is_a_clean_error(tmp_path):
    with pytest.raises(SystemExit) as exc:
        fig09_cores.main([str(tmp_path / "nothing")])
    assert "not a result folder" in str(exc.value)


def test_store_parity_finds_no_change_in_a_copy_and_names_the_changed_cell(store, tmp_path, capsys):
    import shutil

    from bench.benchmarks import store_parity

    assert store_parity.main([str(store), str(store)]) == 0
    rows = {r[0]: r for r in _rows(capsys.readouterr().out)[1:]}
    assert set(rows) == {"exact", "point_sampling", "pcss", "path_traced"}
    assert all(r[2] == "0" and r[4] == "0" and r[5] == "equal" for r in rows.values())
    out = tmp_path / "res"
    shutil.copytree(store, out)
    path = next(p for p in (out / "records").glob("*.json") if json.loads(p.read_text())["method"] == "point_sampling")
    record = json.loads(path.read_text())
    record["rmse_visibility_exact"] += 2e-6
    record["work"]["rays"] += 1
    path.write_text(json.dumps(record))
    assert store_parity.main([str(store), str(out)]) == 1
    rows = {r[0]: r for r in _rows(capsys.readouterr().out)[1:]}
    assert float(rows["point_sampling"][2]) == pytest.approx(2e-6, rel=1e-6)
    assert rows["point_sampling"][3] == "rmse_visibility_exact" and rows["point_sampling"][5] == "DIFFER"
    assert rows["exact"][2] == "0" and rows["exact"][5] == "equal"
