"""Claim 14 (§2.2's min-max claim): the judge's rule on tables whose answer is known, and the store pass that
measures the ratios after a run (once per code version)."""

import shutil

import pandas as pd
import pytest

from bench.claim_inputs import MINIMAX_SETTINGS, minimax_ratios, read_minimax
from reports.claims import evaluate
from reports.claims.chebyshev import claim_minimax
from reports.claims.verdicts import CONFIRMED, INCONCLUSIVE, NOT_MEASURED, REFUTED


def table(regular, nodes=None):
    nodes = nodes or regular
    return {"table": [{"degree": d, "pieces": 10, "regular: median ratio": r, "chebyshev nodes: median ratio": n}
                      for d, r, n in zip((2, 4, 8), regular, nodes)]}


@pytest.mark.parametrize("regular, verdict", [([1.0, 1.05, 1.1], CONFIRMED), ([1.0, 1.5, 1.2], INCONCLUSIVE),
                                              ([1.9, 2.5, 7.0], REFUTED)])
def test_the_rule_on_known_ratios(regular, verdict):
    j = claim_minimax(pd.DataFrame(), minimax=table(regular, [1.0, 1.0, 1.0]))
    assert j.verdict == verdict and j.numbers["regular_median_ratio"] == regular
    assert "(confirmed by the same rule)" in j.why  # the nodes beside, not deciding


def test_without_ratios_the_claim_is_not_measured():
    assert claim_minimax(pd.DataFrame()).verdict == NOT_MEASURED
    entry = next(e for e in evaluate(pd.DataFrame([{"method": "exact", "scene": "fig15", "image_size": [8, 8],
                                                    "params": {}}])) if e["id"] == 14)
    assert entry["verdict"] == NOT_MEASURED
    entry = next(e for e in evaluate(pd.DataFrame([{"method": "exact", "scene": "fig15", "image_size": [8, 8],
                                                    "params": {}}]), minimax=table([3.0, 3.0, 3.0])) if e["id"] == 14)
    assert entry["verdict"] == REFUTED


def test_the_store_pass_measures_once_per_code(smoke_store, tmp_path):
    store = tmp_path / "store"
    shutil.copytree(smoke_store, store)
    assert minimax_ratios(store) == 1  # the smoke matrix has tanaka_takahashi cells
    data = read_minimax(store)
    assert data["settings"] == MINIMAX_SETTINGS
    rows = pd.DataFrame(data["table"])
    assert set(rows["degree"]) <= set(MINIMAX_SETTINGS["degrees"]) and (rows["pieces"] > 0).any()
    converged = rows[rows["pieces"] > 0]
    # a fit's error is at least the minimax error of its degree (up to the Remez bracket, 1e-3)
    assert (converged["regular: median ratio"] >= 1 - 1e-3).all()
    assert (converged["chebyshev nodes: median ratio"] >= 1 - 1e-3).all()
    assert minimax_ratios(store) == 0  # current: not measured again
    j = claim_minimax(pd.DataFrame(), minimax=data)
    regular = converged["regular: median ratio"]
    # the verdict follows the stored table by the rule (<= 1.1 everywhere confirms, >= 2 anywhere refutes)
    assert j.verdict == (CONFIRMED if (regular <= 1.1).all() else REFUTED if (regular >= 2).any() else INCONCLUSIVE)
    assert j.numbers["regular_median_ratio"] == pytest.approx(list(regular))
