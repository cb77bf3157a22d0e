"""``penumbra metrics``: every record's metrics recomputed from the stored arrays
(``results.rescore``)."""

from __future__ import annotations

import sys

from ..common import result_folder

NAME = "metrics"


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="recompute every record's metrics from the stored arrays (no method runs)",
                       description="Recompute the metrics of every record of RESULTS from its stored arrays and its "
                                   "scene's reference images, rewriting each record atomically (same key, new "
                                   "metric fields and checksum), then metrics.json and results.csv: a new metric "
                                   "needs no `run --force`. Records that are not valid are named and left for "
                                   "`run` to recompute (exit 1).")
    p.add_argument("results", help="result folder written by `penumbra run`")
    p.set_defaults(func=run)


def run(args) -> int:
    from results.rescore import rescore_store

    results = result_folder(args.results)
    summary = rescore_store(results)
    for problem in summary.problems:
        print(f"penumbra: {problem}", file=sys.stderr)
    failed = f" ({summary.failed} now FAILED: a non-finite metric)" if summary.failed else ""
    print(f"metrics: {summary.rescored} record(s) re-scored from their stored arrays{failed}, {summary.unchanged} "
          f"with nothing to score, {len(summary.problems)} not valid or not re-scored -> {results / 'results.csv'}")
    return 1 if summary.problems or summary.failed else 0
