"""``penumbra methods``: the registered methods, their stages and parameters."""

from __future__ import annotations

NAME = "methods"


def add_parser(sub) -> None:
    p = sub.add_parser(NAME, help="list the registered methods, their stages and parameters")
    p.set_defaults(func=run)


def run(args) -> int:
    from methods.interface import SHADING_PARAMS
    from methods.registry import available

    for name, cls in available().items():
        stages = ", ".join([*cls.build_stages, *cls.render_stages])
        print(f"{name}: {cls.title} [{cls.citation}]\n  stages: {stages}\n  quality parameter: "
              f"{cls.quality_param or 'none'}")
        for p in cls.params:
            print(f"  --set {p.name}=<{p.type.__name__}> ({p.kind}, default {p.default!r}): {p.doc}")
    shading = [name for name, cls in available().items() if cls.segment_shading]
    print(f"shared shading parameters of the methods that shade visible segments ({', '.join(shading)}):")
    for p in SHADING_PARAMS:
        print(f"  --set {p.name}=<{p.type.__name__}> ({p.kind}, default {p.default!r}): {p.doc}")
    return 0
