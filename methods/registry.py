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


def available() -> dict[str, type[Method]]:
    _scan()
    return dict(sorted(_REGISTRY.items()))


def get_method(name: str) -> type[Method]:
    methods = available()
    if name not in methods:
        raise ParameterError(f"unknown method {name!r} (available: {', '.join(methods)})")
    return methods[name]


def describe() -> dict[str, dict]:
    """The registry as data, for readers that must not import method code
    (``methods.json`` in every result store, read by ``reports``): per method
    its title, citation, stages, quality parameter and parameters."""
    return {name: {"title": cls.title, "citation": cls.citation, "quality_param": cls.quality_param,
                   "analytic": cls.analytic, "build_stages": list(cls.build_stages),
                   "render_stages": list(cls.render_stages),
                   "params": {p.name: {"default": p.default, "kind": p.kind, "type": p.type.__name__, "doc": p.doc}
                              for p in cls.params}}
            for name, cls in available().items()}
