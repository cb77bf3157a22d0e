"""The claims' registry: ``@claim(id, words, source, rule)`` registers a
judge beside its thresholds and rule text; ``evaluate`` judges every
registered claim, in id order.

A judge is ``judge(df, s)`` (``df``: the table ``records.prepare`` made,
``s``: the ``ClaimSetup``) returning a ``verdicts.Judgement``; a judge that
also takes ``paired`` is handed the store's interleaved timings. ``rule``
and ``reading`` are text, or a function of the setup that returns it (a
rule that names the setup's methods and scenes)."""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Callable, Union

import pandas as pd

from .records import prepare
from .setup import SETUP, ClaimSetup
from .verdicts import Judgement, clean

Text = Union[str, Callable[[ClaimSetup], str]]


@dataclass(frozen=True)
class Claim:
    id: int
    claim: str  # the report's words
    source: str
    rule: str
    judge: Callable[..., Judgement]
    reading: str = ""  # how the seed's words are read: what is measured and why that is what they say


@dataclass(frozen=True)
class Registered:
    """A claim as registered: its texts still functions of the setup."""

    id: int
    words: str
    source: str
    rule: Text
    reading: Text
    judge: Callable[..., Judgement]
    columns: tuple[str, ...] = ()  # numeric columns the judge reads (NaN where a table lacks them)

    def for_setup(self, s: ClaimSetup) -> Claim:
        def text(t: Text) -> str:
            return t(s) if callable(t) else t
        return Claim(self.id, self.words, self.source, text(self.rule), self.judge, text(self.reading))

    @property
    def takes_paired(self) -> bool:
        return "paired" in inspect.signature(self.judge).parameters

    @property
    def takes_minimax(self) -> bool:
        return "minimax" in inspect.signature(self.judge).parameters


REGISTRY: dict[int, Registered] = {}


def claim(id: int, words: str, source: str, rule: Text, reading: Text = "", columns: tuple[str, ...] = ()):
    """Register the decorated judge as claim ``id``: the seed's ``words``
    (quoted), where they stand (``source``), the ``rule`` that gives the
    verdict with its thresholds, how the words are read (``reading``) and
    the numeric ``columns`` the judge reads beyond ``records.NUMERIC_COLUMNS``."""
    if not isinstance(id, int) or isinstance(id, bool) or id < 1:
        raise ValueError(f"claim id {id!r}: expected a positive integer")
    for name, value in (("words", words), ("source", source), ("rule", rule)):
        if not (callable(value) or (isinstance(value, str) and value.strip())):
            raise ValueError(f"claim {id}: {name} is empty")

    def register(judge: Callable[..., Judgement]) -> Callable[..., Judgement]:
        if id in REGISTRY:
            raise ValueError(f"claim {id}: registered twice ({REGISTRY[id].judge.__module__}."
                             f"{REGISTRY[id].judge.__name__} and {judge.__module__}.{judge.__name__})")
        REGISTRY[id] = Registered(id, words, source, rule, reading, judge, tuple(columns))
        return judge
    return register


def claims(s: ClaimSetup = SETUP) -> tuple[Claim, ...]:
    """Every registered claim in id order: the seed's words (``claim``,
    quoted), how they are read (``reading``) and the rule, stated for the
    setup's names."""
    return tuple(REGISTRY[i].for_setup(s) for i in sorted(REGISTRY))


def claim_ids() -> list[int]:
    return sorted(REGISTRY)


def evaluate(cells: pd.DataFrame, setup: ClaimSetup = SETUP, paired: list[dict] | None = None,
             minimax: dict | None = None) -> list[dict]:
    """One entry per claim (see the package's docstring), measured on the
    methods and scenes ``setup`` names; ``paired``: the store's interleaved
    timings (``bench.claim_inputs.read_paired``), which claim 5 prefers;
    ``minimax``: the store's min-max ratios (``bench.claim_inputs.read_minimax``), claim 14's input."""
    registered = [REGISTRY[i] for i in sorted(REGISTRY)]
    df = prepare(cells, setup, columns=tuple(dict.fromkeys(c for r in registered for c in r.columns)))
    out = []
    for r in registered:
        c = r.for_setup(setup)
        extra = {**({"paired": paired} if r.takes_paired else {}), **({"minimax": minimax} if r.takes_minimax else {})}
        j = c.judge(df, setup, **extra)
        out.append({"id": c.id, "claim": c.claim, "source": c.source, "reading": c.reading, "numbers": clean(j.numbers),
                    "rule": c.rule, "verdict": j.verdict, "why": j.why})
    return out
