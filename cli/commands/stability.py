"""``penumbra stability``: every method on the stiff and extreme cases
(``bench.stability``)."""

from __future__ import annotations

from ..common import writable_folder

NAME = "stability"
MITSUBA = True  # the Mitsuba variant is checked before any work (exit 3)
INTERRUPTED = "nothing written: stability stores its tables once every case has run"  # what Ctrl-C leaves


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="run every method on the stiff and extreme cases; print and store the table",
                       description="Cases in scenes/stress/ (and transformed copies of fig15), each with its "
                                   "correct result stated. Failures are reported, not raised: the exit code is 0 "
                                   "unless the suite itself breaks.")
    p.add_argument("--methods", help="comma-separated method names (default: all)")
    p.add_argument("--out", default="out/stability", help="folder for stability.json and stability.md")
    p.set_defaults(func=run)


def run(args) -> int:
    from bench.stability import run_stability, table_markdown

    methods = args.methods.split(",") if args.methods else None
    out = writable_folder(args.out)
    rows = run_stability(methods, out)
    print(table_markdown(rows))
    failed = sum(r["status"] == "failed" for r in rows)
    print(f"stability: {len(rows)} results, {failed} failed, stored in {args.out}")
    return 0
