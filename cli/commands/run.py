"""``penumbra run``: a benchmark matrix into a result store, resumable (``bench.runner``)."""

from __future__ import annotations

import time
from pathlib import Path

from ..common import CliError, allow_outside_meshes, writable_folder

NAME = "run"
MITSUBA = True  # the Mitsuba variant is checked before any work (exit 3)


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="run a benchmark matrix (resumable) into a result store",
                       description="Run every cell of MATRIX (a file, or a name in bench/matrices/): truth from the "
                                   "cache or rendered, cold and warm timings, metrics; one record per cell under "
                                   "DIR/records/, arrays under DIR/arrays/, the table DIR/results.csv. Cells already "
                                   "recorded are skipped unless --force.")
    p.add_argument("matrix", help="matrix TOML file or name (smoke, paper)")
    p.add_argument("--out", help="result folder (default: out/<matrix name>)")
    p.add_argument("--force", action="store_true", help="redo cells that already have a record")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="run the tasks on a local Dask cluster of N worker processes (one thread each)")
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run the tasks on an existing Dask cluster (workers started with "
                            "`dask worker ADDRESS --nthreads 1 --resources timing=1`)")
    allow_outside_meshes(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from bench.claim_inputs import after_run
    from bench.executors import make_executor
    from bench.limits import check_run
    from bench.matrix import load_matrix
    from bench.runner import run_matrix
    from methods.limits import check_workers
    from methods.scene_file import safe_name

    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers {args.workers}: must be at least 1")
    check_workers(args.workers)
    matrix = load_matrix(args.matrix)
    check_run(matrix, args.workers, args.scheduler)  # memory, before any work
    out = writable_folder(args.out or Path("out") / safe_name(matrix.name, Path(matrix.source).stem))
    start = time.perf_counter()
    executor = make_executor(args.workers, args.scheduler)
    try:
        summary = run_matrix(matrix, out, force=args.force, executor=executor)
    finally:
        executor.close()
    after_run(matrix, out, force=args.force)  # the claims' paired timings and hole masks (in this process)
    failed = f", {summary['failed']} FAILED (see the lines above and the records)" if summary["failed"] else ""
    print(f"{matrix.name}: {summary['cells']} cells ({summary['skipped']} already done{failed}) in "
          f"{time.perf_counter() - start:.1f} s on {summary['executor']} -> {summary['table']}")
    print(f"{matrix.name}: {time_went(summary)}")
    return 1 if summary["failed"] else 0


def time_went(summary: dict) -> str:
    """Where a run's time went: its truths, then the cells' builds, renders (each cold, warm-up and timed
    samples: ``bench.timing``) and scoring, summed over the cells (on Dask, the workers' seconds, which can
    exceed the wall), and the run's wall time."""
    p = summary.get("phases") or {}
    return (f"{p.get('truths', 0)} truth(s) rendered in {p.get('truth', 0.0):.1f} s; cells: builds "
            f"{p.get('build', 0.0):.1f} s, renders {p.get('render', 0.0):.1f} s, scoring {p.get('score', 0.0):.1f} s "
            f"(summed over the cells); run {summary.get('wall_seconds', 0.0):.1f} s wall")
