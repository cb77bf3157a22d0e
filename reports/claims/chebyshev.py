"""Claim 14: §2.2's "if regular samples are taken on the curve, Chebyshev
approximation is assured to return the best (min-max) polynomial for a given
polynomial degree", judged on the min-max ratios the store holds
(``bench.claim_inputs.minimax_ratios``: Tanaka-Takahashi's own azimuth
integrands, each fit's maximum error over the Remez minimax error of the same
degree; the ``chebyshev-minimax`` study's measurement and rule)."""

from __future__ import annotations

import pandas as pd

from bench.studies.chebyshev_minimax import CONFIRM, REFUTE, verdict  # the study's rule, one copy

from .registry import claim
from .setup import SETUP, ClaimSetup
from .verdicts import Judgement, g3, not_measured

FITS = ("regular", "chebyshev nodes")


@claim(14, "If regular samples are taken on the curve, Chebyshev approximation is assured to return the best "
       "(min-max) polynomial for a given polynomial degree.",
       "§2.2",
       rule=lambda s: (
           f"{s.polygon_method}'s azimuth integrands (the pieces of the brightest highlight points of a pentagonal "
           "light over glossy planes of exponent 10, 100 and 1000), per degree: the degree-d interpolant at d + 1 "
           "regular (equispaced) samples, its maximum error over the Remez minimax polynomial's of the same degree "
           f"(>= 1; 1 is the min-max polynomial). Confirmed if the median ratio is ≤ {CONFIRM} at every degree; "
           f"refuted if it reaches {REFUTE} at some degree; inconclusive otherwise. The interpolant at Chebyshev "
           "nodes beside, with its own verdict by the same rule (not deciding)."),
       reading="\"The best (min-max) polynomial\" is read as the polynomial of best uniform approximation, which "
               "the Remez exchange algorithm computes; a Chebyshev fit from regular samples is the degree-d "
               "interpolant at the regular samples (what the method integrates).")
def claim_minimax(df: pd.DataFrame, s: ClaimSetup = SETUP, minimax: dict | None = None) -> Judgement:
    if not minimax or not minimax.get("table"):
        return not_measured(f"no min-max ratios in the store (they are measured after a run with "
                            f"{s.polygon_method} cells: bench.claim_inputs.minimax_ratios)")
    table = pd.DataFrame(minimax["table"]).sort_values("degree")
    table = table[table["pieces"] > 0]
    if table.empty:
        return not_measured("the stored min-max table has no degree with a converged Remez fit")
    medians = {f: [float(x) for x in table[f"{f}: median ratio"]] for f in FITS}
    verdicts = {f: verdict(pd.Series(m)) for f, m in medians.items()}
    degrees = [int(d) for d in table["degree"]]
    worst = max(range(len(degrees)), key=lambda i: medians["regular"][i])
    why = ("median ratio to the minimax at regular samples, by degree: "
           + ", ".join(f"{d}: {g3(m)}" for d, m in zip(degrees, medians["regular"]))
           + f" (worst at degree {degrees[worst]}); at Chebyshev nodes: "
           + ", ".join(f"{d}: {g3(m)}" for d, m in zip(degrees, medians["chebyshev nodes"]))
           + f" ({verdicts['chebyshev nodes']} by the same rule)")
    return Judgement(verdicts["regular"], why, {"degrees": degrees, "regular_median_ratio": medians["regular"],
                                                "chebyshev_nodes_median_ratio": medians["chebyshev nodes"],
                                                "pieces": [int(p) for p in table["pieces"]]})
