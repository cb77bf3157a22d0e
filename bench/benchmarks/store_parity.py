"""Stand-alone check: two result stores of the same matrix (say, before and
after a port) agree cell by cell. For every cell in both: the largest
absolute change of its stored error metrics (every numeric ``rmse_``,
``mae_``, ``max_``, ``p99_``, ``mse_``, ``relmse_`` and ``flip_`` field),
of its output arrays (``visibility``, ``radiance``, ``irradiance``), and
whether its work counts are equal. Prints the largest change per method as
Markdown; exits 1 when a change exceeds ``--tolerance`` (default 1e-6) or a
work count differs.

    python -m bench.benchmarks.store_parity out/smoke_before out/smoke [--tolerance 1e-6]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

METRIC_PREFIXES = ("rmse_", "mae_", "max_", "p99_", "mse_", "relmse_", "flip_")
ARRAYS = ("visibility", "radiance", "irradiance")


def _records(store: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in sorted((store / "records").glob("*.json"))}


def _arrays(store: Path, record: dict) -> dict[str, np.ndarray]:
    ref = record.get("arrays") or {}
    if not ref.get("file"):
        return {}
    with np.load(store / ref["file"]) as data:
        return {k: data[k] for k in ARRAYS if k in data.files}


def compare(before: Path, after: Path) -> tuple[dict[str, dict], list[str]]:
    """Per method: ``{"cells", "metric", "metric_field", "array", "work_equal"}``;
    and the cells present in only one store."""
    a, b = _records(before), _records(after)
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--tolerance", type=float, default=1e-6)
    args = ap.parse_args(argv)
    rows, lonely = compare(args.before, args.after)
    print("| method | cells | largest error-metric change | (field) | largest array change | work counts |")
    print("|---|---:|---:|---|---:|---|")
    bad = False
    for method, row in sorted(rows.items()):
        print(f"| {method} | {row['cells']} | {row['metric']:.3g} | {row['metric_field'] or '-'} | {row['array']:.3g} "
              f"| {'equal' if row['work_equal'] else 'DIFFER'} |")
        bad |= row["metric"] > args.tolerance or row["array"] > args.tolerance or not row["work_equal"]
    if lonely:
        print(f"\n{len(lonely)} cell(s) in only one store: {', '.join(lonely)}")
    print(f"\n{'FAIL' if bad else 'ok'}: tolerance {args.tolerance:g}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
