"""``penumbra baseline``: a run's errors stored as an accuracy baseline
(``bench.regression``)."""

from __future__ import annotations

import math

from ..common import CliError, result_folder, writable_file

NAME = "baseline"


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="store a run's errors (not times) as an accuracy baseline")
    p.add_argument("results", help="result folder")
    p.add_argument("--out", required=True, help="baseline JSON, e.g. bench/baselines/smoke.json")
    p.add_argument("--rel-tol", type=float, default=0.05, help="allowed relative rise of each error (default 0.05)")
    p.set_defaults(func=run)


def run(args) -> int:
    from bench.regression import make_baseline

    if not (math.isfinite(args.rel_tol) and args.rel_tol >= 0):
        raise CliError(f"--rel-tol {args.rel_tol}: must be a finite number >= 0")
    results = result_folder(args.results)
    out = writable_file(args.out)
    base = make_baseline(results, out, args.rel_tol)
    print(f"baseline of {len(base['cells'])} cells -> {args.out}")
    return 0
