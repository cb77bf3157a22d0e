"""Reading a store and validating what it holds: corruption named,
skipped and recomputed; old, newer and malformed records, baselines and
store descriptions refused with a clean error naming the file and field;
a partial store's report says so."""

import json
import subprocess
import sys

import pytest

from bench import runner
from cli.main import main
from bench.matrix import load_matrix
from bench.regression import check, make_baseline
from results.store import RECORD_FORMAT, StoreError, read_store, record_path
from conftest import REPO, SMALL


def _corrupt(path, how):
    data = path.read_bytes()
    if how == "non-utf8":
        path.write_bytes(data[:40] + b"\xff\xfe" + data[40:])
    elif how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "digit":
        record = json.loads(data)
        record["rmse_visibility_exact"] = record["rmse_visibility_exact"] * 0.5 + 1e-3
        path.write_text(json.dumps(record, indent=2, sort_keys=True))
    elif how == "not-an-object":
        path.write_text("[1, 2, 3]")


@pytest.mark.usefixtures("figures_not_drawn")
@pytest.mark.parametrize("target, how", [("record", "non-utf8"), ("record", "truncated"), ("record", "digit"),
                                         ("record", "not-an-object"), ("arrays", "truncated"),
                                         ("reference", "truncated")])
def test_corruption_is_named_skipped_and_recomputed(small, small_store, tmp_path, capsys, target, how):
    out = small_store
    victim = next(r for r in read_store(out).records if r["method"] == "point_sampling")
    path = {"record": record_path(out, victim["identity"]), "arrays": out / victim["arrays"]["file"],
            "reference": out / victim["reference_arrays"]["file"]}[target]
    _corrupt(path, how)
    capsys.readouterr()
    if target == "reference":
        # the numbers stand; the report leaves the image grid out and says why, run rewrites the file
        assert not read_store(out).skipped
        assert main(["report", str(out)]) == 0
        assert "image grid left out" in capsys.readouterr().err
        assert runner.run_matrix(small, out)["skipped"] == len(small.cells)
        assert "rewriting it" in capsys.readouterr().err
        assert all(store_file_ok(out, r) for r in read_store(out).records)
        return
    view = read_store(out)
    assert view.skipped and any(str(record_path(out, victim["identity"])) == f for f, _ in view.skipped)
    assert not view.complete
    # the report names what it skipped and says the store is incomplete; no traceback
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    err = capsys.readouterr().err
    assert victim["identity"] in err and "of 3 cells recorded" in err
    index = (out / "report" / "index.md").read_text()
    assert "This store is incomplete" in index and "skipped" in index
    # run recomputes exactly what is not valid, and says which file it replaces
    summary = runner.run_matrix(small, out)
    err = capsys.readouterr().err
    assert "recomputing" in err and victim["identity"] in err
    assert summary["skipped"] == len(small.cells) - 1
    view = read_store(out)
    assert view.complete and not view.skipped and len(view.records) == len(small.cells)


def store_file_ok(out, record):
    from results.store import file_problem

    return file_problem(out, record["reference_arrays"]) is None


def test_check_fails_on_an_invalid_record(small_store, tmp_path):
    out = small_store
    base = tmp_path / "base.json"
    make_baseline(out, base)
    assert check(out, base)[0] == []
    victim = read_store(out).records[0]
    _corrupt(record_path(out, victim["identity"]), "digit")
    failures, _ = check(out, base)
    assert any("not a valid record" in f for f in failures) and any("missing from the run" in f for f in failures)
    with pytest.raises(StoreError, match="not valid"):
        make_baseline(out, tmp_path / "base2.json")


def test_check_fails_on_nan_on_either_side(small_store, tmp_path):
    out = small_store
    base = tmp_path / "base.json"
    make_baseline(out, base)
    data = json.loads(base.read_text())
    cid = next(iter(data["cells"]))
    data["cells"][cid]["errors"]["rmse_visibility_exact"] = float("nan")
    base.write_text(json.dumps(data))  # json writes NaN
    failures, _ = check(out, base)
    assert any(cid in f and "not a finite number" in f for f in failures)


def test_old_format_records_are_refused_then_replaced(small, small_store, tmp_path, capsys):
    out = small_store
    old = out / "records" / "0123abcd.json"  # a format-1 record: no format field, keyed by its key
    old.write_text(json.dumps({"key": "0123abcd", "scene": "fig15", "method": "exact"}))
    view = read_store(out)
    assert any("record format 1" in why for _, why in view.skipped)
    runner.run_matrix(small, out)
    assert "older format" in capsys.readouterr().err and not old.exists()
    assert all(r["format"] == RECORD_FORMAT for r in read_store(out).records)


def test_format_2_records_without_work_are_refused_then_recomputed(small, small_store, tmp_path, capsys):
    from results.store import _body_checksum

    out = small_store
    path = sorted((out / "records").glob("*.json"))[0]
    record = json.loads(path.read_text())
    del record["work"]  # what the previous penumbra wrote: no work counts, format 2, a sound checksum
    for st in record["stages"]:
        del st["work"]
    record["format"] = 2
    record["checksum"] = _body_checksum(record)
    path.write_text(json.dumps(record))
    view = read_store(out)
    assert any(f"record format 2 (this penumbra reads {RECORD_FORMAT})" in why for _, why in view.skipped)
    runner.run_matrix(small, out)
    assert "removed 1 record(s) of an older format" in capsys.readouterr().err
    records = read_store(out).records
    assert len(records) == len(small.cells) and all(isinstance(r["work"], dict) for r in records)


def test_a_newer_store_format_is_refused_not_deleted(small, small_store, tmp_path):
    out = small_store
    newer = out / "records" / "future.json"
    newer.write_text(json.dumps({"format": RECORD_FORMAT + 1}))
    with pytest.raises(StoreError, match="newer penumbra"):
        runner.run_matrix(small, out)
    assert newer.exists()


@pytest.mark.usefixtures("figures_not_drawn")
def test_a_resealed_record_missing_a_field_is_not_valid(small_store, tmp_path):
    from results.store import write_record

    out = small_store
    record = read_store(out).records[0]
    del record["stages"]
    write_record(out, record)  # a valid checksum over a record that lacks what readers need
    view = read_store(out)
    assert any("'stages' missing" in why for _, why in view.skipped)
    assert main(["report", str(out)]) == 0


def test_a_record_with_malformed_work_counts_is_not_valid(small_store, tmp_path):
    from results.store import write_record

    out = small_store
    record = read_store(out).records[0]
    record["work"]["rays"] = -3
    write_record(out, record)  # a valid checksum over counts no run can produce
    view = read_store(out)
    assert any("field 'work'" in why and "'rays' must be an integer >= 0" in why for _, why in view.skipped)


def test_a_record_that_is_not_a_regular_file_is_skipped(small_store, tmp_path):
    out = small_store
    victim = record_path(out, read_store(out).records[0]["identity"])
    victim.unlink()
    victim.symlink_to("/dev/zero")
    view = read_store(out)
    assert any("not a regular file" in why for _, why in view.skipped)


@pytest.mark.usefixtures("figures_not_drawn")
def test_report_of_a_partial_store_says_so(small_store, tmp_path, capsys):
    out = small_store
    gone = read_store(out).records[0]
    record_path(out, gone["identity"]).unlink()
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    assert "2 of 3 cells recorded" in capsys.readouterr().err
    assert "2 of 3 cells recorded" in (out / "report" / "index.md").read_text()


def test_report_cli_never_shows_a_traceback(tmp_path):
    out = tmp_path / "res"
    (out / "records").mkdir(parents=True)
    (out / "records" / "x.json").write_bytes(b"\xff\xfe garbage")
    res = subprocess.run([sys.executable, "-m", "cli.main", "report", str(out)], capture_output=True, text=True,
                         cwd=REPO)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "x.json" in res.stderr and "not valid UTF-8" in res.stderr


@pytest.mark.parametrize("edit, field", [
    (lambda b: b.update(rel_tol=float("nan")), "rel_tol"),
    (lambda b: b.update(noise_sigmas=float("inf")), "noise_sigmas"),
    (lambda b: b.update(rel_tol="abc"), "rel_tol"),
    (lambda b: b["cells"].update({next(iter(b["cells"])): 5}), "expected an object"),
    (lambda b: next(iter(b["cells"].values())).update(errors=[1, 2]), "errors: expected an object"),
    (lambda b: next(iter(b["cells"].values())).update(truth_noise_rmse_radiance=float("nan")),
     "truth_noise_rmse_radiance"),
])
def test_a_malformed_baseline_is_a_clean_error(small_store, tmp_path, capsys, edit, field):
    out = small_store
    base = tmp_path / "base.json"
    make_baseline(out, base)
    data = json.loads(base.read_text())
    edit(data)
    base.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["check", str(out), "--baseline", str(base)]) == 2
    err = capsys.readouterr().err
    assert str(base) in err and field in err and "Traceback" not in err


@pytest.mark.usefixtures("figures_not_drawn")
@pytest.mark.parametrize("meta", ['{"matrices": {"m": {"cells": 5}}}', '{"matrices": {"m": "x"}}',
                                  '{"format": 9, "matrices": {}}'])
def test_a_malformed_store_description_is_a_clean_error(small, small_store, tmp_path, capsys, meta):
    out = small_store
    (out / "store.json").write_text(meta)
    for command in (["report", str(out)], ["run", str(tmp_path / "small.toml"), "--out", str(out)]):
        capsys.readouterr()
        assert main(command) == 2, command
        err = capsys.readouterr().err
        assert "store.json" in err and "Traceback" not in err


def test_timing_repeats_are_bounded(tmp_path):
    from bench.matrix import MatrixError

    path = tmp_path / "m.toml"
    path.write_text(SMALL.replace("repeats = 1", "repeats = 99999999999999999"))
    with pytest.raises(MatrixError, match="timing.repeats"):
        load_matrix(path)


def test_a_face_index_beyond_int64_is_a_clean_error(tmp_path, capsys):
    mesh = tmp_path / "big.obj"
    mesh.write_text("v 0 0 1\nv 1 0 1\nv 0 1 1\nf 1 2 99999999999999999999\n")
    scene = tmp_path / "s.toml"
    scene.write_text((REPO / "scenes" / "fig15.toml").read_text()
                     + '\n[[objects]]\ntype = "mesh"\npath = "big.obj"\nmaterial = "floor"\n')
    assert main(["check-scene", str(scene)]) == 2
    err = capsys.readouterr().err
    assert "big.obj" in err and "out of range" in err and "Traceback" not in err
