"""Verdicts and how they combine: an interval against a claim's band
(``in_band``), a deterministic slope against its tolerance, groups (scenes,
sizes, settings) into one verdict (``judge_groups``, ``judge_report_way``),
the time's interval beside the work counts (``time_corroboration``), and
the numbers as JSON-safe text."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .fits import TIME_UNKNOWN
from .setup import PSM_DEFAULTS

CONFIRMED, REFUTED, INCONCLUSIVE, NOT_MEASURED = "confirmed", "refuted", "inconclusive", "not measured"
VERDICTS = (CONFIRMED, REFUTED, INCONCLUSIVE, NOT_MEASURED)


@dataclass
class Judgement:
    verdict: str
    why: str
    numbers: dict = field(default_factory=dict)


def not_measured(missing: str, **numbers) -> Judgement:
    return Judgement(NOT_MEASURED, missing, numbers)


# --- numbers as text and JSON -------------------------------------------------------------------------------------


def clean(x):
    """JSON-safe numbers: 4 significant digits, non-finite as None."""
    if isinstance(x, dict):
        return {k: clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [clean(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if not math.isfinite(x):
            return None
        return int(x) if x.is_integer() and abs(x) < 1e15 else float(f"{x:.4g}")
    return x


def g3(x) -> str:
    """A number for ``why``: 3 significant digits, "n/a" where unknown."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return "0" if abs(x) < 1e-9 else f"{x:.3g}"  # a fit's rounding noise reads as 0


def iv(interval) -> str:
    """An interval for ``why``."""
    return "unknown" if interval is None else f"[{g3(interval[0])}, {g3(interval[1])}]"


# --- one verdict ---------------------------------------------------------------------------------------------------


def in_band(interval, lo: float = -math.inf, hi: float = math.inf) -> str:
    """The verdict of an interval against a claim's band [lo, hi]: confirmed
    if it lies wholly inside, refuted if wholly outside, inconclusive if it
    straddles an edge or is unknown (None)."""
    if interval is None or any(v is None or not math.isfinite(v) for v in interval):
        return INCONCLUSIVE
    a, b = float(min(interval)), float(max(interval))
    if lo <= a and b <= hi:
        return CONFIRMED
    if b < lo or a > hi:
        return REFUTED
    return INCONCLUSIVE


def slope_verdict(slope: float, target: float, tol: float, fail: float) -> str:
    """A deterministic (work-count) slope: confirmed within ``target ± tol``,
    refuted beyond ``target ± fail``, inconclusive between (or NaN)."""
    if not math.isfinite(slope):
        return INCONCLUSIVE
    d = abs(slope - target)
    return CONFIRMED if d <= tol else REFUTED if d > fail else INCONCLUSIVE


def contains(value: float, lo: float, hi: float):
    """An interval judge: confirmed if the interval contains ``value``,
    refuted if it lies wholly outside [lo, hi]."""
    def judge(ci) -> str:
        if ci is None:
            return INCONCLUSIVE
        a, b = ci
        if a <= value <= b:
            return CONFIRMED
        return REFUTED if b < lo or a > hi else INCONCLUSIVE
    return judge


def time_corroboration(x, samples, band: tuple[float, float], work_verdict: str, judge=None) -> dict:
    """The time's log-log slope against ``x`` with its bootstrap interval
    (``bench.timing.slope_ci``), judged by ``judge`` (default: ``in_band`` of
    ``band``); ``time_disagrees`` where the work counts confirm and the time
    refutes or the other way round."""
    from bench.timing import slope_ci

    ci = slope_ci(x, samples) if all(samples) else None
    if ci is None:
        return {"time_slope": None, "time_slope_ci": None, "time_verdict": INCONCLUSIVE, "time_note": TIME_UNKNOWN,
                "time_disagrees": False}
    tv = judge(ci[1:]) if judge else in_band(ci[1:], *band)
    disagrees = {work_verdict, tv} == {CONFIRMED, REFUTED}
    return {"time_slope": ci[0], "time_slope_ci": [ci[1], ci[2]], "time_verdict": tv,
            "time_note": f"time slope {g3(ci[0])}, 95% interval {iv(ci[1:])}: {tv}"
                    + (" (disagrees with the work counts)" if disagrees else ""),
            "time_disagrees": disagrees}


# --- groups into one verdict ---------------------------------------------------------------------------------------


def group(label: str, verdict: str, because: str, **numbers) -> dict:
    """One group's entry: its label, numbers (``clean``), verdict and why."""
    return {"group": label, **clean(numbers), "verdict": verdict, "because": because}


def judge_groups(found: list[dict], noun: str) -> Judgement:
    """Confirmed if every group confirms, refuted if any refutes, else
    inconclusive; ``why`` names the deciding group and its numbers."""
    verdicts = [g["verdict"] for g in found]
    n = len(found)
    refuting = [g for g in found if g["verdict"] == REFUTED]
    if refuting:
        g = refuting[0]
        return Judgement(REFUTED, f"{len(refuting)}/{n} {noun} refute it, e.g. {g['group']}: {g['because']}.",
                         {"groups": found})
    if all(v == CONFIRMED for v in verdicts):
        shown = "; ".join(f"{g['group']}: {g['because']}" for g in found[:3]) + ("; ..." if n > 3 else "")
        return Judgement(CONFIRMED, f"{n}/{n} {noun} confirm it ({shown}).", {"groups": found})
    g = next(g for g in found if g["verdict"] != CONFIRMED)
    return Judgement(INCONCLUSIVE, f"{verdicts.count(CONFIRMED)}/{n} {noun} confirm it and none refutes it; "
                                   f"{g['group']}: {g['because']}.", {"groups": found})


def judge_report_way(found: list[dict], noun: str, judge=None) -> Judgement:
    """The claims are the report's about its own method: the verdict comes
    from the groups run the report's way (entries flagged ``report_way``);
    the other settings (our pairing, scan-line points, ...) are measured
    beside it, each with its own verdict, and do not decide."""
    judge = judge or judge_groups
    mine = [g for g in found if g.pop("report_way", False)]
    others = [g for g in found if g not in mine]
    if not mine:
        return not_measured(f"no {noun} with the report's own setting ({', '.join(f'{k}={v}' for k, v in PSM_DEFAULTS.items())})",
                            other_settings=others)
    judged = judge(mine, noun)
    if others:
        judged.numbers["other_settings"] = others
        tally = {v: sum(g["verdict"] == v for g in others) for v in VERDICTS}
        judged.why += " Other settings (not the report's method, not deciding): " + ", ".join(
            f"{n} {v}" for v, n in tally.items() if n) + "."
    return judged


def note_disagreements(judged: Judgement) -> Judgement:
    """Add to ``why`` where a deciding group's time interval disagrees with
    its work counts."""
    groups_ = judged.numbers.get("groups", [])
    bad = [g for g in groups_ if g.get("time_disagrees")]
    if bad:
        judged.why += (f" The time disagrees with the work counts in {len(bad)}/{len(groups_)} group(s), e.g. "
                       f"{bad[0]['group']}: {bad[0]['time_note']}; the verdict is the work counts'.")
        judged.numbers["time_disagrees"] = True
    elif groups_ and all(g.get("time_slope_ci") is None for g in groups_):
        judged.why += " Time: " + TIME_UNKNOWN + "."
    return judged
