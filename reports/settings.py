"""How the report names and orders a cell's setting.

Each method declares its quality parameter (``Method.quality_param``); the
report never imports method code, so it reads the declarations from
``methods.json``, which ``penumbra run`` writes into the store. A store
without that file (written before it existed), or a method missing from it,
gets the quality parameter derived from the store: the numeric parameter
with the most distinct values among the method's cells (none when no
numeric parameter varies).

A setting's label names the quality parameter first, then every other
parameter that varies among the cells of its (scene, size, method), so a
one-setting method still shows what it ran with (``sectors=36``, not
``default``); a method with neither shows all its parameters. Settings sort
by those values as numbers where they are numbers (``filter=1, 9, 33``)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import pandas as pd

from methods.limits import read_json

METHODS_FILE = "methods.json"


def read_method_registry(results: Path, say: Callable[[str], None]) -> dict[str, dict]:
    """``methods.json`` of a store, or {} (with a message) where it is
    missing or unreadable."""
    path = Path(results) / METHODS_FILE
    try:
        data = read_json(path)
    except (OSError, ValueError):
        say(f"{path}: missing or unreadable; each method's quality parameter is derived from the store")
        return {}
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        say(f"{path}: not an object of methods; each method's quality parameter is derived from the store")
        return {}
    return data


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _distinct(values) -> int:
    return len({json.dumps(v, sort_keys=True, default=str) for v in values})


def quality_params(df: pd.DataFrame, registry: dict[str, dict]) -> dict[str, str | None]:
    """Per method in ``df``: its declared quality parameter where the
    registry has the method, else the numeric parameter with the most
    distinct values in its cells (ties by name), else None."""
    out = {}
    for method, g in df.groupby("method", sort=True):
        if method in registry and "quality_param" in registry[method]:
            out[method] = registry[method]["quality_param"]
            continue
        params = list(g["params"])
        keys = sorted({k for p in params for k in p})
        numeric = [(k, _distinct(p.get(k) for p in params)) for k in keys
                   if all(_is_number(p.get(k)) for p in params)]
        numeric = [(k, n) for k, n in numeric if n > 1]
        out[method] = min(numeric, key=lambda kn: (-kn[1], kn[0]))[0] if numeric else None
    return out


def sort_value(v):
    """A parameter value as a sort key: numbers by value, before text."""
    if _is_number(v):
        return (0, float(v), "")
    return (1, 0.0, json.dumps(v, sort_keys=True, default=str))


def label_keys(params: list[dict], quality: str | None) -> list[str]:
    """The parameters a label shows, for a group of cells' ``params``: the
    quality parameter, then the others that vary; all of them if that is
    none."""
    keys = sorted({k for p in params for k in p})
    varying = [k for k in keys if k != quality and _distinct(p.get(k) for p in params) > 1]
    shown = ([quality] if quality in keys else []) + varying
    return shown or keys


def label(p: dict, keys: list[str]) -> str:
    """The cell's values of ``keys``; a parameter the cell does not have (a
    method leaves out what a setting does not read) is not shown."""
    return ", ".join(f"{k}={p[k]}" for k in keys if k in p) or "no parameters"


def setting_columns(df: pd.DataFrame, quality: dict[str, str | None]) -> pd.DataFrame:
    """``df`` with ``short`` (the label) and ``order`` (its sort key) per
    cell, from the parameters that vary within each (scene, size, method)."""
    short = pd.Series("", index=df.index, dtype=object)
    order = pd.Series(None, index=df.index, dtype=object)
    for (_, _, method), g in df.groupby(["scene", "size", "method"]):
        keys = label_keys(list(g["params"]), quality.get(method))
        for i, p in g["params"].items():
            short[i] = label(p, keys)
            order[i] = tuple(sort_value(p.get(k)) for k in keys)
    return df.assign(short=short, order=order)


def in_setting_order(df: pd.DataFrame, by: tuple[str, ...] = ()) -> pd.DataFrame:
    """Rows sorted by ``by`` then by the setting's values, numbers as numbers."""
    keys = {i: (tuple(df.at[i, c] for c in by), df.at[i, "order"]) for i in df.index}
    return df.loc[sorted(df.index, key=keys.__getitem__)]
