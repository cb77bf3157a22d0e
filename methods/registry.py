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
