"""Methods by name. Each module in ``methods/algorithms/`` registers its
class with ``@register``; the package is scanned, so adding a method needs
no list kept by hand."""

from __future__ import annotations

import importlib
import pkgutil

from .interface import Method, ParameterError

_REGISTRY: dict[str, type[Method]] = {}
_SCANNED = False


def register(cls: type[Method]) -> type[Method]:
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise RuntimeError(f"method name {cls.name!r} registered twice")
    names = [p.name for p in cls.params]
    if len(set(names)) != len(names):
        raise RuntimeError(f"method {cls.name!r} declares a parameter twice")
    quality = cls.param_map().get(cls.quality_param) if cls.quality_param is not None else None
    if cls.quality_param is not None and (quality is None or quality.type not in (int, float)):
        raise RuntimeError(f"method {cls.name!r}: quality_param {cls.quality_param!r} is not one of its numeric "
                           f"parameters ({', '.join(names) or 'none'})")
    from .scene import LIGHT_KINDS

    unknown = sorted(set(cls.light_kinds) - set(LIGHT_KINDS)) or sorted(set(cls.reference_for) - set(cls.light_kinds))
    if unknown or not cls.light_kinds:
        raise RuntimeError(f"method {cls.name!r}: light_kinds {list(cls.light_kinds)} / reference_for "
                           f"{list(cls.reference_for)}: {unknown or 'none'} not among {list(LIGHT_KINDS)} or not shaded")
    for other in _REGISTRY.values():
        if other.name != cls.name and set(other.reference_for) & set(cls.reference_for):
            raise RuntimeError(f"methods {other.name!r} and {cls.name!r} are both the reference for "
                               f"{sorted(set(other.reference_for) & set(cls.reference_for))}")
    _REGISTRY[cls.name] = cls
    return cls


def _scan() -> None:
    global _SCANNED
    if _SCANNED:
        return
    from . import algorithms

    for info in pkgutil.iter_modules(algorithms.__path__):
        importlib.import_module(f"{algorithms.__name__}.{info.name}")
    _SCANNED = True


def available(light_kind: str | None = None) -> dict[str, type[Method]]:
    """Every method by name; with ``light_kind``, only those that shade that kind of light."""
    _scan()
    return {name: cls for name, cls in sorted(_REGISTRY.items())
            if light_kind is None or light_kind in cls.light_kinds}


def get_method(name: str) -> type[Method]:
    methods = available()
    if name not in methods:
        raise ParameterError(f"unknown method {name!r} (available: {', '.join(methods)})")
    return methods[name]


def reference_method(light_kind: str) -> str:
    """The analytic reference of a light kind: the method every error is also taken against."""
    for name, cls in available().items():
        if light_kind in cls.reference_for:
            return name
    raise ParameterError(f"no analytic reference method for {light_kind!r} lights (none declares "
                         f"reference_for = ({light_kind!r},))")


def light_problem(cls: type[Method], scene) -> str | None:
    """Why ``cls`` cannot shade ``scene``'s light, or None."""
    if scene.light_kind in cls.light_kinds:
        return None
    return (f"method {cls.name!r} shades {' and '.join(cls.light_kinds)} lights; scene {scene.name!r} has a "
            f"{scene.light_kind} light")


def describe() -> dict[str, dict]:
    """The registry as data, for readers that must not import method code
    (``methods.json`` in every result store, read by ``reports``): per method
    its title, citation, stages, quality parameter and parameters."""
    return {name: {"title": cls.title, "citation": cls.citation, "quality_param": cls.quality_param,
                   "analytic": cls.analytic,
                   "light_kinds": list(cls.light_kinds), "build_stages": list(cls.build_stages),
                   "render_stages": list(cls.render_stages),
                   "params": {p.name: {"default": p.default, "kind": p.kind, "type": p.type.__name__, "doc": p.doc}
                              for p in cls.params}}
            for name, cls in available().items()}
