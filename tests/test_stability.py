"""The stability suite runs, states a correct result for every case, and the
analytic methods pass every case; nothing anywhere is non-finite."""

import numpy as np
import pytest

from bench.stability import CASES, run_stability
from methods.registry import available


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("stab")
    return run_stability(None, out), out


def test_every_case_and_method_has_a_row(rows):
    rows, out = rows
    assert len(rows) == len(CASES) * len(available("line"))
    assert {r["status"] for r in rows} <= {"passed", "failed", "not applicable"}
    assert (out / "stability.md").is_file() and (out / "stability.json").is_file()
    numbers = {c.number for c in CASES}
    assert {str(i) for i in range(1, 17)} <= numbers  # the sixteen cases of the issue


def test_no_non_finite_output(rows):
    assert all(r["nonfinite"] == 0 for r in rows[0])


def test_analytic_methods_pass_everything(rows):
    for r in rows[0]:
        if r["method"] in ("exact", "light_buffer"):
            assert r["status"] == "passed", r


def test_polygonal_shadow_map_says_it_does_not_apply_to_curved(rows):
    psm = [r for r in rows[0] if r["method"] == "polygonal_shadow_map" and r["case"] == "16"]
    assert psm and psm[0]["status"] == "not applicable" and "curved" in psm[0]["reason"]


def test_closed_form_cases_hold_to_1e6(rows):
    for r in rows[0]:
        if r["case"] in ("8", "9", "11") and "error_rad" in r and r["name"] != "light through the horizon":
            assert r["error_rad"] <= 1e-6, r


def test_contact_gap_is_measured_against_one_map_cell(rows):
    box = [r for r in rows[0] if r["case"] == "5"]
    assert all("contact_gap" in r for r in box)
    for r in box:
        if r["method"] in ("exact", "light_buffer", "point_sampling"):
            assert r["contact_gap"] == 0.0  # no map: no peter-panning
        if r["status"] == "passed" and r.get("texel"):
            assert r["contact_gap"] <= r["texel"]
