"""``penumbra report``: tables and figures from a result store alone (``reports.build``)."""

from __future__ import annotations

from ..common import result_folder, writable_folder

NAME = "report"


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="tables and figures from a result folder (never re-runs a method)")
    p.add_argument("results", help="result folder written by `penumbra run`")
    p.add_argument("--out", help="report folder (default: RESULTS/report)")
    p.set_defaults(func=run)


def run(args) -> int:
    from reports.build import build_report

    results = result_folder(args.results)
    out = writable_folder(args.out or results / "report")
    index = build_report(results, out)
    print(f"report: {index.parent / 'index.html'} ({index.name} and the CSVs beside it)")
    return 0
