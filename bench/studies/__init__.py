"""Studies: small experiments that run methods (or read two stores) and
print one table, run as ``penumbra study NAME`` (``bench/studies/command.py``).
A study is one module here whose function is registered with ``@study``:

    @study("work-counts", "every method's work counts at its default setting",
           arguments=_arguments, tiny=("--size", "16"))
    def work_counts(args) -> StudyOutput: ...

``arguments(parser)`` adds the study's own options (``--size``, ``--scenes``,
...); ``tiny`` are the arguments of a run small enough for the test suite
(``{store}`` there stands for a small result store the test provides). The
command adds ``--csv FILE`` and ``--json FILE`` to every study. A study
imports Mitsuba and the methods inside its function, so that listing the
studies (``penumbra study --help``) stays cheap. Adding a study is one new
module: every module of this package but ``command`` is imported by
``studies()``."""

from __future__ import annotations

import argparse
import importlib
import inspect
import math
import pkgutil
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd


class StudyError(Exception):
    """Bad input to a study (a scene that does not exist, an empty
    selection): the command prints it as ``penumbra: error: ...`` (exit 2)."""


@dataclass
class StudyOutput:
    """``tables``: (id, table) pairs, the study's table first; ``head``:
    lines printed before them (what was run, on what), ``foot``: after;
    ``exit_code``: 1 where the study found what it looks for (a parity
    check that differs), else 0."""

    tables: list[tuple[str, pd.DataFrame]]
    head: list[str] = field(default_factory=list)
    foot: list[str] = field(default_factory=list)
    exit_code: int = 0

    @property
    def table(self) -> pd.DataFrame:
        return self.tables[0][1]


@dataclass(frozen=True)
class Study:
    name: str
    help: str
    run: Callable[[argparse.Namespace], StudyOutput]
    arguments: Callable[[argparse.ArgumentParser], None]
    tiny: tuple[str, ...]
    description: str


STUDIES: dict[str, Study] = {}


def study(name: str, help: str, *, arguments: Callable[[argparse.ArgumentParser], None] | None = None,
          tiny: tuple[str, ...] | list[str] = ()):
    """Register the decorated ``fn(args) -> StudyOutput`` as study ``name``;
    its module's docstring is the study's ``--help`` description."""
    def register(fn):
        if name in STUDIES and STUDIES[name].run is not fn:
            raise ValueError(f"study {name!r} registered twice ({STUDIES[name].run.__module__}, {fn.__module__})")
        doc = inspect.getdoc(sys.modules[fn.__module__]) or help
        STUDIES[name] = Study(name, help, fn, arguments or (lambda parser: None), tuple(tiny), doc)
        return fn
    return register


def studies() -> dict[str, Study]:
    """Every study, by name (importing this package's modules registers them)."""
    for info in pkgutil.iter_modules([str(Path(__file__).parent)]):
        if info.name != "command" and not info.name.startswith("_"):
            importlib.import_module(f"{__name__}.{info.name}")
    return dict(sorted(STUDIES.items()))


def scene_path(name: str, option: str = "--scenes") -> Path:
    """A scene given by file or by name in ``scenes/`` (``fig15``)."""
    from infra.paths import REPO_ROOT

    path = Path(name)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise StudyError(f"{option} {name}: no such scene file")
        return path
    named = REPO_ROOT / "scenes" / f"{name}.toml"
    if not named.is_file():
        raise StudyError(f"{option} {name}: no scene file {named} (give a scene name in scenes/ or a path)")
    return named


def parse_method(spec: str) -> tuple[str, dict]:
    """``NAME[:k=v,k=v]`` as (name, parameters as text; the method reads their types)."""
    name, _, rest = spec.partition(":")
    params = {}
    for kv in (x for x in rest.split(",") if x):
        if "=" not in kv:
            raise StudyError(f"--method {spec}: expected NAME[:key=value,...], got {kv!r}")
        k, v = kv.split("=", 1)
        params[k.strip()] = v
    return name.strip(), params


def cell_text(x) -> str:
    """A table value as text: integers whole, other numbers to 4
    significant digits, nothing (None, NaN) as ``-``."""
    if x is None or x is pd.NA or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return f"{float(x):.4g}"
    return str(x).replace("|", "\\|").replace("\n", " ")


def markdown(table: pd.DataFrame) -> str:
    out = ["| " + " | ".join(cell_text(str(c)) for c in table.columns) + " |", "|" + "---|" * len(table.columns)]
    for row in table.itertuples(index=False):
        out.append("| " + " | ".join(cell_text(v) for v in row) + " |")
    return "\n".join(out) + "\n"
