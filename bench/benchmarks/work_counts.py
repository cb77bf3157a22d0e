"""The machine-independent work counts (``methods.work``) of every
registered method at its default setting on one scene, as Markdown: the
numbers that compare across machines where times do not.

    python -m bench.benchmarks.work_counts [scenes/fig18b.toml] [--size 256] [--method NAME ...]
"""

from __future__ import annotations

import argparse

from methods.registry import available
from methods.limits import image_side
from methods.run import prepare, run_method
from methods.scene_file import load_scene
from methods.work import COUNTS

from infra.paths import REPO_ROOT as REPO


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", nargs="?", default=str(REPO / "scenes" / "fig18b.toml"))
    ap.add_argument("--size", type=image_side, default=256, help="square image size")
    ap.add_argument("--method", action="append", help="methods to count (default: every registered one)")
    args = ap.parse_args(argv)
    scene = load_scene(args.scene).with_resolution(args.size, args.size)
    prepared = prepare(scene)
    print(f"{scene.name} at {args.size}x{args.size}: {prepared.gbuffer.count} shaded points, "
          f"{scene.triangle_count} triangles; each method at its default setting, one build + one render\n")
    print("| method | " + " | ".join(c.replace("_", " ") for c in COUNTS) + " |")
    print("|---|" + "---:|" * len(COUNTS))
    for name in args.method or sorted(available()):
        result = run_method(name, prepared)
        if result.work is None:
            print(f"| {name} | not applicable: {result.reason} |" + " |" * (len(COUNTS) - 1))
            continue
        work = result.work.as_dict()
        print(f"| {name} | " + " | ".join("not counted" if work[c] is None else f"{work[c]:,}" for c in COUNTS)
              + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
