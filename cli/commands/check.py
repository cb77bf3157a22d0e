"""``penumbra check``: fails when errors rose against a baseline; times only warn
(``bench.regression``)."""

from __future__ import annotations

from pathlib import Path

NAME = "check"


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="fail when errors rose against a baseline (times only warn)")
    p.add_argument("results", help="result folder")
    p.add_argument("--baseline", required=True, help="baseline JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from bench.regression import check

    failures, warnings = check(Path(args.results), Path(args.baseline))
    for w in warnings:
        print(f"warning (time, not failed): {w}")
    for f in failures:
        print(f"FAIL: {f}")
    print(f"check: {len(failures)} failure(s), {len(warnings)} time warning(s)")
    return 1 if failures else 0
