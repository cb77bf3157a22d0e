"""What the commands share: the error a command raises for bad input
(``CliError``, exit 2) and for output that must not be stored
(``MethodFailure``, exit 1), the checks of output folders and files made
before any work, ``--set`` and scene-file arguments, and the one line a
rendered result prints."""

from __future__ import annotations

import os
import secrets
from pathlib import Path

from infra.paths import REPO_ROOT

DEFAULT_SCENES = REPO_ROOT / "scenes"
MAX_SEED = 2 ** 32 - 1  # Mitsuba's sampler seed is a UInt32: larger seeds would repeat smaller ones


class CliError(Exception):
    """Bad input to a command: one line, exit 2."""


def _probe_folder(folder: Path, option: str, shown: Path) -> None:
    """Create and remove a probe file in ``folder``: the only test of
    writability that also holds for root (who ignores mode bits but not
    read-only mounts or immutable folders)."""
    probe = folder / f".penumbra-probe-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        fd = os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except OSError as exc:
        where = "" if folder == shown else f" in {folder}"
        raise CliError(f"{option} {shown}: not writable ({exc.strerror or exc}{where})") from None
    os.close(fd)
    os.unlink(probe)


def _nearest_existing(path: Path) -> Path:
    existing = path
    while not (existing.exists() or existing.is_symlink()) and existing != existing.parent:
        existing = existing.parent
    return existing


def writable_folder(path: str | Path, option: str = "--out") -> Path:
    """``path`` as an output folder, checked before any work starts: it is a
    folder we can write in, or can be created (its nearest existing ancestor
    is a writable folder). Nothing is created. Raises ``CliError``."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise CliError(f"{option} {out}: is a file, not a folder")
    _probe_folder(_existing_folder(out, option, out), option, out)
    return out


def _existing_folder(path: Path, option: str, shown: Path) -> Path:
    existing = _nearest_existing(path)
    if existing.is_symlink() and not existing.exists():
        raise CliError(f"{option} {shown}: cannot be created: {existing} is a dangling symbolic link")
    if not existing.is_dir():
        raise CliError(f"{option} {shown}: cannot be created: {existing} is a file, not a folder")
    return existing


def writable_file(path: str | Path, option: str = "--out") -> Path:
    """``path`` as an output file (written atomically: a temporary file in its
    folder, then renamed), checked before any work. Raises ``CliError``."""
    out = Path(path)
    if out.is_dir():
        raise CliError(f"{option} {out}: is a folder, not a file")
    _probe_folder(_existing_folder(out.parent, option, out), option, out)
    return out


def result_folder(path: str) -> Path:
    results = Path(path)
    if not results.is_dir():
        raise CliError(f"{results}: not a result folder ({'a file' if results.exists() else 'no such folder'})")
    return results


def parse_sets(items: list[str] | None) -> dict:
    params = {}
    for item in items or []:
        if "=" not in item:
            raise CliError(f"--set expects key=value, got {item!r}")
        key, value = item.split("=", 1)
        params[key.strip()] = value  # not stripped: a number with spaces is refused, not read
    return params


def scene_files(paths: list[str]) -> list[Path]:
    files: list[Path] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            files.extend(sorted(path.glob("*.toml")))
        elif path.is_file():
            files.append(path)
        else:
            from methods.scene_file import not_a_regular_file

            raise CliError(f"{p}: {not_a_regular_file(path) or 'no such scene file or folder'}")
    if not files:
        raise CliError(f"no scene files (*.toml) in {', '.join(paths)}")
    return files


class MethodFailure(Exception):
    """A method produced output that must not be stored (exit code 1)."""


def refuse_nonfinite(result, scene) -> None:
    from bench.tasks import nonfinite_counts

    bad = nonfinite_counts(result.images or {})
    if bad:
        raise MethodFailure(f"{scene.source}: {result.method} produced non-finite values ("
                            + ", ".join(f"{k} in {n} pixel(s)" for k, n in bad.items()) + "); nothing written")


def print_result(record: dict, out: Path) -> None:
    if record["reason"]:
        print(f"{record['scene']}: {record['method']} does not apply: {record['reason']}")
        return
    stages = ", ".join(f"{s['name']} {s['seconds']:.3f}s" for s in record["stages"])
    print(f"{record['scene']}: {record['method']} {stages} ({record['triangles']} triangles) -> {out}")
    if isinstance(record.get("work"), dict):
        from methods.work import describe

        print(f"  work: {describe(record['work'])}")
    for w in record["warnings"]:
        print(f"  warning: {w}")




def allow_outside_meshes(p) -> None:
    """The ``--allow-outside-meshes`` option of the commands that read scene files."""
    p.add_argument("--allow-outside-meshes", action="store_true",
                   help="accept mesh paths outside the scene file's folder (absolute, or out by .. or a link)")
