"""The machine-independent work counts (``methods.work``) of every
registered method at its default setting on one scene: the numbers that
compare across machines where times do not. One build and one render per
method; a count a method cannot give (``path_traced``'s shading) is empty.

    penumbra study work-counts [--scene fig18b] [--size 256] [--method NAME ...]
"""

from __future__ import annotations

import pandas as pd

from methods.limits import image_side

from . import StudyOutput, scene_path, study


def _arguments(p):
    p.add_argument("--scene", default="fig18b", help="scene name in scenes/ or a scene file (default fig18b)")
    p.add_argument("--size", type=image_side, default=256, help="square image size (default 256)")
    p.add_argument("--method", action="append", help="a method to count (repeatable; default: every registered one)")


@study("work-counts", "every method's work counts at its default setting on one scene", arguments=_arguments,
       tiny=("--scene", "fig15", "--size", "16"))
def work_counts(args) -> StudyOutput:
    from methods.registry import available
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene
    from methods.work import COUNTS

    scene = load_scene(scene_path(args.scene, "--scene")).with_resolution(args.size, args.size)
    prepared = prepare(scene)
    rows = []
    for name in args.method or sorted(available(scene.light_kind)):
        result = run_method(name, prepared)
        work = result.work.as_dict() if result.work is not None else {}
        rows.append({"method": name, **{c: work.get(c) for c in COUNTS},
                     "not applicable": result.reason if result.work is None else None})
    table = pd.DataFrame(rows)
    for c in COUNTS:
        table[c] = table[c].astype("Int64")
    if table["not applicable"].isna().all():
        table = table.drop(columns="not applicable")
    return StudyOutput([("work_counts", table)],
                       head=[f"{scene.name} at {args.size}x{args.size}: {prepared.gbuffer.count} shaded points, "
                             f"{scene.triangle_count} triangles; each method at its default setting, one build "
                             "and one render; empty: a count the method cannot give"])
