"""Hashes of the code that produced a number, for cache keys.

A result is stale when any project module that could have run to produce
it changed. The modules are found statically: the ``import`` statements of
a module (at any depth of the file, so imports inside functions count) are
followed transitively through the project's packages (``PACKAGES``), and
each package's ``__init__.py`` counts too, since importing a module runs it. Modules outside the project
(numpy, Mitsuba) are covered by the version numbers stored beside a key.

Static, not ``sys.modules``: what a run happened to import before the hash
is taken is not what the code can run; a dynamic import by name (the method
registry's package scan) is not followed, which is right there: the scan
registers every method, but a result depends only on the one it runs.
"""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

from infra.paths import REPO_ROOT

PACKAGES = ("infra", "methods", "reference", "results", "bench", "reports", "cli")


def _module_file(name: str) -> Path | None:
    parts = name.split(".")
    if parts[0] not in PACKAGES:
        return _outside.get(name)
    base = REPO_ROOT.joinpath(*parts)
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


_outside: dict[str, Path] = {}  # entry modules outside the packages, for one module_closure call


def _outside_file(name: str) -> Path | None:
    """An entry module outside the packages (a method registered by a test
    module): its own file is hashed, and the project modules it imports."""
    import sys

    path = Path(getattr(sys.modules.get(name), "__file__", "") or "")
    return path if path.suffix == ".py" and path.is_file() else None


def _package_of(name: str, path: Path) -> str:
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


_PARSED: dict[tuple, tuple[str, ...]] = {}  # (module, file state) -> its imports: a file is parsed again when it changes


def _state(path: Path) -> tuple:
    st = path.stat()
    return st.st_mtime_ns, st.st_size, st.st_ino


def _imports(name: str) -> tuple[str, ...]:
    """Project modules that module ``name`` imports (names, unresolved
    ``from X import y`` giving both ``X`` and ``X.y``). Parsed once per
    state of its file (modification time, size, inode): an edit between two
    calls is seen, an unchanged file is not parsed again."""
    path = _module_file(name)
    key = (name, str(path), _state(path))
    if key not in _PARSED:
        _PARSED[key] = _parse_imports(name, path)
    return _PARSED[key]


def _parse_imports(name: str, path: Path) -> tuple[str, ...]:
    tree = ast.parse(path.read_bytes(), filename=str(path))
    package = _package_of(name, path)
    found: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            found.append(base)
            found.extend(f"{base}.{a.name}" for a in node.names)
    return tuple(sorted({m for m in found if m.split(".")[0] in PACKAGES and _module_file(m) is not None}))


def module_closure(entry: list[str] | tuple[str, ...]) -> list[Path]:
    """Files of the modules ``entry`` and of every project module they
    import, transitively, with the ``__init__.py`` of each package on the way."""
    seen: set[str] = set()
    _outside.clear()
    for name in entry:
        if name.split(".")[0] not in PACKAGES and _outside_file(name):
            _outside[name] = _outside_file(name)
    todo = list(entry)  # followed afresh each call (a test, or a long session, may edit files between calls)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        if _module_file(name) is None:
            raise ValueError(f"{name!r} is not a module of this project")
        seen.add(name)
        parts = name.split(".")
        if parts[0] in PACKAGES:
            todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))  # parent packages run first
        todo.extend(_imports(name))
    return sorted({_module_file(m) for m in seen})


def code_hash(entry: list[str] | tuple[str, ...], also: tuple[str, ...] = ()) -> tuple[str, list[str]]:
    """SHA-256 (16 hex digits) over the relative paths and bytes of
    ``module_closure(entry)`` and of the modules ``also`` (their own files,
    not what they import); returns it with the relative paths."""
    files = sorted(set(module_closure(entry)) | {_module_file(m) for m in also if _module_file(m) is not None})
    h = hashlib.sha256()
    rel = []
    for f in files:
        r = f.resolve().relative_to(REPO_ROOT).as_posix() if f.resolve().is_relative_to(REPO_ROOT) else f.name
        rel.append(r)
        h.update(r.encode() + b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16], rel
