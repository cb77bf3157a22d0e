"""Projected wall time of a larger matrix on W Dask workers, from the task
durations a finished run stored.

    python -m bench.benchmarks.cluster_projection out/paper [--scale 10] [--workers 8 64] [--cache DIR]

Task durations: a build group's task is its build stages (one cold run and
``repeats`` warm ones) plus each of its cells' render stages (likewise),
read from the records; a truth task is the render time in the truth cache's
manifest (``PENUMBRA_CACHE`` or ``--cache``); exact tasks are small and
ignored. Assumptions, printed with the result: the larger matrix is the
same mix repeated ``scale`` times (more scenes, not longer tasks); workers
are equal and idle; a scene's cells start when its truth is done; list
scheduling, longest task first, with no transfer or scheduling cost (Dask's
is about a millisecond per task). The bound is max(total work / W, the
longest chain: a truth plus its longest cell task)."""

from __future__ import annotations

import argparse
import heapq
import json
import os
from collections import defaultdict
from pathlib import Path

from results.store import read_store


def task_durations(results: Path, default_repeats: int = 3) -> dict:
    """Seconds of each build group's task, listed per truth key, from a store."""
    records = read_store(results).records
    groups: dict = defaultdict(float)
    owner = {}
    built = set()
    for r in records:
        g = (r["scene_hash"], tuple(r["image_size"]), r["method"], json.dumps(r["build_params"], sort_keys=True))
        repeats = int(r.get("timing_repeats", default_repeats))
        for s in r["stages"]:
            cost = s["cold"] + repeats * s["warm_median"]
            if s.get("kind") == "build":
                if g in built:
                    continue
            groups[g] += cost
        if any(s.get("kind") == "build" for s in r["stages"]):
            built.add(g)
        owner[g] = r.get("truth_key")
    per_truth: dict = defaultdict(list)
    for g, seconds in groups.items():
        per_truth[owner[g]].append(seconds)
    return per_truth


def truth_seconds(cache: Path, keys) -> dict:
    try:
        manifest = json.loads((cache / "manifest.json").read_text())
    except (OSError, ValueError):
        return {}
    return {k: manifest[k]["seconds"] for k in keys if k and k in manifest}


def schedule(per_truth: dict, truths: dict, scale: int, workers: int) -> float:
    """List scheduling of the scaled task set on ``workers`` equal workers."""
    tasks = []  # (ready time, duration)
    for copy in range(scale):
        for key, cells in per_truth.items():
            t = truths.get(key, 0.0)
            ready = 0.0
            if t:
                tasks.append((0.0, t))
                ready = t  # cells wait for their truth (its worker is busy meanwhile)
            tasks.extend((ready, c) for c in cells)
    tasks.sort(key=lambda x: (x[0], -x[1]))
    free = [0.0] * workers
    heapq.heapify(free)
    end = 0.0
    for ready, duration in tasks:
        start = max(heapq.heappop(free), ready)
        heapq.heappush(free, start + duration)
        end = max(end, start + duration)
    return end


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results")
    ap.add_argument("--scale", type=int, default=10)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2, 8, 64])
    ap.add_argument("--cache", default=os.environ.get("PENUMBRA_CACHE") or "cache/reference")
    ap.add_argument("--repeats", type=int, default=3, help="warm repeats, for records that do not say")
    args = ap.parse_args(argv)
    per_truth = task_durations(Path(args.results), args.repeats)
    truths = truth_seconds(Path(args.cache), per_truth)
    cells = [c for cs in per_truth.values() for c in cs]
    work = sum(cells) + sum(truths.values())
    print(f"{len(cells)} cell tasks ({sum(cells):.0f} s), {len(truths)} truth renders ({sum(truths.values()):.0f} s), "
          f"longest cell task {max(cells):.1f} s, longest truth {max(truths.values(), default=0):.1f} s")
    for w in args.workers:
        print(f"x{args.scale} matrix on {w:3d} workers: {schedule(per_truth, truths, args.scale, w):8.1f} s "
              f"(work / W = {args.scale * work / w:.1f} s)")
    print("assumptions: the same task mix repeated; equal idle workers, one timed task each; cells wait for their "
          "scene's truth; no transfer or scheduling cost")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
