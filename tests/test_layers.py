"""The packages form straight layers, each importing only those below it:

    infra <- methods <- reference <- results <- bench <- reports <- cli

(``infra``: general infrastructure; ``methods``: the scene model and the
method plugins; ``reference``: the Mitsuba truth; ``results``: the results
format, store and metrics; ``bench``: the runner; ``reports``: tables and
figures; ``cli``: the commands). Every ``import`` statement counts, at any
depth of a file (imports inside functions too), read with ``ast``: nothing
is imported to check it."""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import REPO
from infra.code_hash import PACKAGES

LAYERS = ("infra", "methods", "reference", "results", "bench", "reports", "cli")
# The one import that runs up a layer, and why: the method ``path_traced`` is the truth's own estimator at
# low spp, run as a method (README, "The other methods"), so that plugin renders through ``reference``.
# The base of ``methods`` (what ``reference`` imports) never imports it: the registry finds plugins by a
# package scan, not by an import statement.
ALLOWED = {("methods/algorithms/path_traced.py", "reference.convert"),
           ("methods/algorithms/path_traced.py", "reference.truth"),
           ("methods/algorithms/path_traced.py", "reference.polygon_truth")}  # its polygon-light estimator


def imports_of(path: Path, module: str) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in the file of ``module``."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = parts[: len(parts) - (node.level - 1)]
                found.append((node.lineno, ".".join(base + ([node.module] if node.module else []))))
            else:
                found.append((node.lineno, node.module or ""))
    return found


def upward_imports(root: Path, layers=LAYERS) -> list[tuple[str, int, str]]:
    """(file, line, imported module) of each import, in a layer's file, of a
    module of a layer above it."""
    rank = {name: i for i, name in enumerate(layers)}
    bad = []
    for layer in layers:
        for path in sorted((root / layer).rglob("*.py")):
            rel = path.relative_to(root)
            module = ".".join(rel.with_suffix("").parts).removesuffix(".__init__")
            for line, target in imports_of(path, module):
                top = target.split(".")[0]
                if top in rank and rank[top] > rank[layer]:
                    bad.append((rel.as_posix(), line, target))
    return bad


def test_no_package_imports_one_above_it():
    assert [f"{f}:{line}: imports {target}, a layer above" for f, line, target in upward_imports(REPO)
            if (f, target) not in ALLOWED] == []


def test_the_allowed_upward_imports_are_still_there():
    """An exception that is no longer needed goes from ``ALLOWED``."""
    assert {(f, target) for f, _, target in upward_imports(REPO)} == ALLOWED


def test_every_package_has_its_layer():
    """A new top-level package takes its place in ``LAYERS`` (and in the code
    hash's ``PACKAGES``, which follows imports through exactly these)."""
    assert {p.parent.name for p in REPO.glob("*/__init__.py")} == set(LAYERS) == set(PACKAGES)


def test_an_upward_import_is_found_at_any_depth_and_relative(tmp_path):
    """The check itself: a function-local import, a relative one and a
    ``from X import module`` one, each running up a layer, are all named."""
    for package in ("results", "bench"):
        (tmp_path / package).mkdir()
        (tmp_path / package / "__init__.py").write_text("")
    (tmp_path / "bench" / "runner.py").write_text("from results import store\n")  # downward: fine
    (tmp_path / "results" / "store.py").write_text(
        "import json\n\n\ndef f():\n    from bench.runner import run\n    return run\n")
    (tmp_path / "results" / "deep.py").write_text("def g():\n    if True:\n        import bench.runner\n")
    (tmp_path / "results" / "sub").mkdir()
    (tmp_path / "results" / "sub" / "__init__.py").write_text("from ...bench import runner\n")
    assert upward_imports(tmp_path, ("results", "bench")) == [
        ("results/deep.py", 3, "bench.runner"), ("results/store.py", 5, "bench.runner"),
        ("results/sub/__init__.py", 1, "bench")]
