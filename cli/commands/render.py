"""``penumbra render``: one scene with one method, written as one result folder (``bench.output``)."""

from __future__ import annotations

import math

from ..common import CliError, allow_outside_meshes, parse_sets, print_result, refuse_nonfinite, writable_folder

NAME = "render"
MITSUBA = True  # the Mitsuba variant is checked before any work (exit 3)


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="render one scene with one method",
                       description="Render SCENE with METHOD; writes DIR/result.npz (radiance, irradiance, "
                                   "visibility, position, normal, valid), DIR/result.json (parameters, stage "
                                   "times and bytes, scene hash, versions), DIR/radiance.png (tone-mapped) "
                                   "and DIR/radiance.exr (linear RGB, float32).")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--method", required=True, help="method name (see `penumbra methods`)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="method parameter (repeatable)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--exposure", type=float, default=None, help="tone-mapping scale for radiance.png "
                                                                "(default: automatic, stored in result.json)")
    allow_outside_meshes(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from bench.output import write_result
    from methods.limits import check_render_memory
    from methods.registry import get_method
    from methods.run import prepare, run_method
    from methods.scene_file import load_scene

    out = writable_folder(args.out)
    if args.exposure is not None and not (math.isfinite(args.exposure) and args.exposure > 0):
        raise CliError(f"--exposure {args.exposure}: must be a positive finite number")
    scene = load_scene(args.scene)
    params = parse_sets(args.set)
    get_method(args.method).resolve_params(params)  # fail before any work
    check_render_memory(scene, args.method, params, args.scene)
    prepared = prepare(scene)
    result = run_method(args.method, prepared, params)
    refuse_nonfinite(result, scene)
    record = write_result(out, result, scene, prepared.seconds, args.exposure)
    print_result(record, out)
    return 0
