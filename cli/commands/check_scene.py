"""``penumbra check-scene``: scene files validated, and what they contain printed."""

from __future__ import annotations

from ..common import allow_outside_meshes, scene_files

NAME = "check-scene"


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="validate scene files and print what they contain")
    p.add_argument("scenes", nargs="+", help="scene files or folders")
    allow_outside_meshes(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from methods.in_plane import light_in_plane_warning
    from methods.scene_file import load_scene

    for f in scene_files(args.scenes):
        s = load_scene(f)
        curved = " curved" if s.has_curved_surfaces else ""
        print(f"{f}: ok: {s.name}, {s.triangle_count} triangles{curved}, "
              f"{s.camera.width}x{s.camera.height}, hash {s.content_hash()[:12]}")
        caveat = light_in_plane_warning(s)
        if caveat:
            print(f"{f}: note: {caveat}")
    return 0
