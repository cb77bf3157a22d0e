"""``penumbra render-scenes``: every scene of a folder with one method, one result
folder each; a scene whose result is current is skipped."""

from __future__ import annotations

import json
from pathlib import Path

from ..common import DEFAULT_SCENES, CliError, allow_outside_meshes, parse_sets, print_result, refuse_nonfinite, scene_files, writable_folder

NAME = "render-scenes"
MITSUBA = True  # the Mitsuba variant is checked before any work (exit 3)


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="render every scene of a folder with one method",
                       description="Render each scene file with METHOD into DIR/<scene name>/. A scene whose "
                                   "result is already there (same scene hash, method and parameters) is "
                                   "skipped unless --force.")
    p.add_argument("scenes", nargs="*", help=f"scene files or folders (default: {DEFAULT_SCENES})")
    p.add_argument("--method", default="exact", help="method name (default: exact)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="method parameter (repeatable)")
    p.add_argument("--out", default="out/render", help="output folder (default: out/render)")
    p.add_argument("--force", action="store_true", help="re-render scenes that already have a result")
    allow_outside_meshes(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from methods.limits import check_render_memory
    from methods.registry import get_method
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene, safe_name

    from bench.output import render_code, write_result
    from infra.progress import Progress

    files = scene_files(args.scenes or [str(DEFAULT_SCENES)])
    params = parse_sets(args.set)
    build, render = get_method(args.method).resolve_params(params)  # fail before any work
    resolved = json.loads(json.dumps({**build, **render}, sort_keys=True))  # as result.json stores them
    out = writable_folder(args.out)
    scenes = [load_scene(f) for f in files]  # every file validated up front
    for f, scene in zip(files, scenes):
        check_render_memory(scene, args.method, params, str(f))
    # a scene's name becomes one folder under --out, never a path out of it
    folders, owner = [], {}
    for f, scene in zip(files, scenes):
        folder = safe_name(scene.name, f.stem)
        other = owner.setdefault(folder.casefold(), (f, scene.name))
        if other[0] != f:
            raise CliError(f"{other[0]} (name {other[1]!r}) and {f} (name {scene.name!r}) would both write "
                           f"{out / folder}: give the scenes different names")
        folders.append(folder)
    progress = Progress(len(scenes), label=f"render {args.method}", unit="scenes")
    rows = []
    for i, (scene, folder) in enumerate(zip(scenes, folders)):
        target = out / folder
        progress.update(i, item=scene.name)
        old = _previous_result(target / "result.json")
        if old is not None and not args.force:
            if old.get("scene_hash") == scene.content_hash() and old.get("method") == args.method \
                    and old.get("code") == render_code(args.method) \
                    and old.get("params") == resolved \
                    and (old.get("reason") or (target / "radiance.exr").is_file()):  # results before EXR: redo
                rows.append((old, target))
                continue
        prepared = prepare(scene)
        result = run_method(args.method, prepared, params)
        refuse_nonfinite(result, scene)
        rows.append((write_result(target, result, scene, prepared.seconds), target))
    progress.update(len(scenes))
    progress.close()
    for record, target in rows:
        print_result(record, target)
    return 0


def _previous_result(path: Path) -> dict | None:
    """A finished result.json, or None (missing, unreadable, too deep or not ours: render again)."""
    from methods.limits import read_json

    try:
        old = read_json(path)
    except (OSError, ValueError):
        return None
    return old if isinstance(old, dict) else None
