"""Two result stores of the same matrix (say, before and after a port)
compared cell by cell. For every cell in both: the largest absolute change
of its stored error metrics (every numeric ``rmse_``, ``mae_``, ``max_``,
``p99_``, ``mse_``, ``relmse_`` and ``flip_`` field), of its output arrays
(``visibility``, ``radiance``, ``irradiance``), and whether its work counts
are equal. One row per method (its largest change); exit 1 when a change
exceeds ``--tolerance`` (default 1e-6) or a work count differs. No method
is run.

    penumbra study store-parity out/smoke_before out/smoke [--tolerance 1e-6]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from . import StudyError, StudyOutput, study

METRIC_PREFIXES = ("rmse_", "mae_", "max_", "p99_", "mse_", "relmse_", "flip_")
ARRAYS = ("visibility", "radiance", "irradiance")


def _records(store: Path, option: str) -> dict[str, dict]:
    folder = store / "records"
    if not folder.is_dir():
        raise StudyError(f"{option} {store}: not a result folder (no records/ in it)")
    out = {}
    for p in sorted(folder.glob("*.json")):
        try:
            out[p.stem] = json.loads(p.read_text())
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            raise StudyError(f"{p}: not a readable record ({exc})") from None
    return out


def _arrays(store: Path, record: dict) -> dict[str, np.ndarray]:
    ref = record.get("arrays") or {}
    if not ref.get("file"):
        return {}
    with np.load(store / ref["file"]) as data:
        return {k: data[k] for k in ARRAYS if k in data.files}


def compare(before: Path, after: Path) -> tuple[dict[str, dict], list[str]]:
    """Per method: ``{"cells", "metric", "metric_field", "array", "work_equal"}``;
    and the cells present in only one store."""
    a, b = _records(before, "BEFORE"), _records(after, "AFTER")
    lonely = sorted(set(a) ^ set(b))
    out: dict[str, dict] = {}
    for ident in sorted(set(a) & set(b)):
        ra, rb = a[ident], b[ident]
        row = out.setdefault(ra["method"], {"cells": 0, "metric": 0.0, "metric_field": "", "array": 0.0,
                                            "work_equal": True})
        row["cells"] += 1
        for field in ra:
            if field.startswith(METRIC_PREFIXES) and isinstance(ra[field], (int, float)) \
                    and isinstance(rb.get(field), (int, float)):
                delta = abs(float(ra[field]) - float(rb[field]))
                if not np.isfinite(delta):
                    delta = 0.0 if ra[field] == rb[field] or (np.isnan(ra[field]) and np.isnan(rb[field])) \
                        else float("inf")
                if delta > row["metric"]:
                    row["metric"], row["metric_field"] = delta, field
        xa, xb = _arrays(before, ra), _arrays(after, rb)
        for name in set(xa) & set(xb):
            row["array"] = max(row["array"], float(np.nanmax(np.abs(xa[name].astype(np.float64)
                                                                    - xb[name].astype(np.float64)), initial=0.0)))
        row["work_equal"] &= ra.get("work") == rb.get("work")
    return out, lonely


def _arguments(p):
    p.add_argument("before", type=Path, help="a result store")
    p.add_argument("after", type=Path, help="a result store of the same matrix")
    p.add_argument("--tolerance", type=float, default=1e-6, help="largest change allowed (default 1e-6)")


@study("store-parity", "two stores of the same matrix compared cell by cell (metrics, arrays, work counts)",
       arguments=_arguments, tiny=("{store}", "{store}"))
def store_parity(args) -> StudyOutput:
    rows, lonely = compare(args.before, args.after)
    table = pd.DataFrame([{"method": m, "cells": r["cells"], "largest error-metric change": r["metric"],
                           "(field)": r["metric_field"] or None, "largest array change": r["array"],
                           "work counts": "equal" if r["work_equal"] else "DIFFER"} for m, r in sorted(rows.items())],
                         columns=["method", "cells", "largest error-metric change", "(field)", "largest array change",
                                  "work counts"])
    bad = any(r["metric"] > args.tolerance or r["array"] > args.tolerance or not r["work_equal"]
              for r in rows.values())
    foot = [f"{len(lonely)} cell(s) in only one store: {', '.join(lonely)}"] if lonely else []
    foot.append(f"{'FAIL' if bad else 'ok'}: tolerance {args.tolerance:g}")
    return StudyOutput([("store_parity", table)], foot=foot, exit_code=1 if bad else 0)
