"""The report's polygon-light section: its per-pixel test of the reference against the truth on arrays whose
answer is known, and the section built from the smoke store (whose polygon scene is fig04)."""

from types import SimpleNamespace

import numpy as np

from reports.polygon_section import T_LIMIT, polygon_lights, reference_t_test


def write_reference(tmp_path, exact, mean, var):
    valid = np.ones(mean.shape[:2], bool)
    np.savez(tmp_path / "ref.npz", exact_radiance=exact, truth_radiance=mean, truth_radiance_var=var,
             truth_valid=valid, valid=valid)
    return SimpleNamespace(out=tmp_path), "ref.npz"


def test_an_honest_truth_agrees_and_a_biased_one_does_not(tmp_path):
    rng = np.random.default_rng(5)
    exact = rng.uniform(0.1, 1.0, (40, 40, 3))
    sd = 0.01 * exact
    mean = exact + sd * rng.standard_normal(exact.shape)
    view, name = write_reference(tmp_path, exact, mean, sd ** 2)
    assert reference_t_test(view, name)["beyond"] < 1e-3  # |t| > 4 has probability 6e-5 for a normal
    view, name = write_reference(tmp_path, exact * 1.1, mean, sd ** 2)  # 10 sd off
    assert reference_t_test(view, name)["beyond"] > 0.99


def test_pixels_no_sample_reached_pass_only_below_the_floor(tmp_path):
    exact = np.full((4, 4, 3), 0.5)
    mean, var = exact.copy(), np.full(exact.shape, 1e-6)
    mean[0, 0] = var[0, 0] = 0.0  # no sample reached it ...
    exact[0, 0] = 1e-9  # ... and the reference is a few 1e-9 of the image's scale: no disagreement
    view, name = write_reference(tmp_path, exact, mean, var)
    assert reference_t_test(view, name)["beyond"] == 0
    exact[0, 0] = 1e-3  # a thousandth of the scale where the truth saw nothing: a disagreement
    view, name = write_reference(tmp_path, exact, mean, var)
    assert reference_t_test(view, name)["beyond"] == 3 / exact.size and T_LIMIT == 4.0


def test_the_section_on_the_smoke_store(smoke_store):
    from results.store import read_store

    view = read_store(smoke_store)
    section = polygon_lights(view.table(), view)
    accuracy, best = (t for _, t in section.tables)
    assert [row[0] for row in accuracy.rows] == ["fig04"] and accuracy.rows[0][2] == 256
    assert {row[2] for row in best.rows} == {"path_traced", "polygon_exact", "polygon_sampling", "tanaka_takahashi"}
    exact_row = next(row for row in best.rows if row[2] == "polygon_exact")
    assert exact_row[6] == 0  # the reference against itself
