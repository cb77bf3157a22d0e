"""Resource bounds, checked before any work, and readers of JSON and TOML
that survive hostile input (README, "Limits").

Every bound is one constant here, so that the README's table and the code
cannot drift apart:

- ``MAX_PIXELS``: pixels of one image (a scene's camera resolution, a
  matrix's image sizes, a benchmark script's ``--size``), 4096 x 4096;
- ``BYTES_PER_PIXEL``: what one pixel costs in a render (G-buffer, shading,
  images), measured; with each method's own ``estimated_bytes`` (its maps)
  the estimate of a render, refused when above the free memory
  (``free_memory``);
- ``MAX_SCENE_BYTES``, ``MAX_MATRIX_BYTES``, ``MAX_MESH_BYTES``,
  ``MAX_JSON_BYTES``: file sizes, checked with ``stat`` before a file is read;
- ``MAX_NESTING``: nesting depth of any JSON or TOML document read;
- ``MAX_WORKERS_PER_CORE``: ``--workers`` at most this many per core;
- ``MAX_MATRIX_CELLS``: cells of one matrix, counted before it is expanded.

Bounds that belong to one module stay there: ``chunk_pairs`` at most
``methods.interface.MAX_CHUNK_PAIRS`` (a ``Param`` maximum), each method's
``estimated_bytes`` with its own measured constants (methods that hash into
a result's key must not import this module, or every bound changed here
would recompute every store).

The errors are ``ValueError`` subclasses whose message is the whole line
(file or option, field, limit); the CLI prints it and exits 2.
"""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path

MAX_PIXELS = 4096 * 4096  # 16.8 Mpx: 4096^2; a side may be longer if the other is shorter
# Peak memory of a render per pixel of the image, apart from a method's own data structures: the G-buffer
# (float64 position, normal, view; int64 pixel and triangle), the shared shading and the stored images.
# Measured (peak RSS, point_sampling, fig15): 316 B per pixel between 1024^2 and 2048^2 at 83 % coverage;
# 400 covers a fully covered image.
BYTES_PER_PIXEL = 400
MAX_SCENE_BYTES = 4 << 20  # a scene file is a few kB; geometry beyond a few objects belongs in a mesh
MAX_MATRIX_BYTES = 4 << 20
# ~1.8 M triangles of OBJ text. Measured: an OBJ of 1 M triangles (36 MiB) loads at 550 MB peak RSS.
MAX_MESH_BYTES = 64 << 20
MAX_JSON_BYTES = 64 << 20  # baselines, metrics.json, store.json, methods.json, result.json (records: 16 MiB)
MAX_NESTING = 64  # the project's own files nest at most 6 deep (a matrix: group.methods.NAME.param = [..])
MAX_WORKERS_PER_CORE = 2
MAX_MATRIX_CELLS = 10_000  # the paper matrix has a few hundred; one record per cell, one task per build
MEMORY_ENV = "PENUMBRA_MEMORY_LIMIT"  # bytes: overrides the free memory the estimates are checked against


class LimitError(ValueError):
    """An input beyond one of the bounds above; the message is the whole line."""


class NestingError(LimitError):
    """A JSON or TOML document nested deeper than ``MAX_NESTING``."""


def gib(n: float) -> str:
    """Bytes in GiB (MiB below one GiB)."""
    return f"{n / (1 << 30):.1f} GiB" if n >= 1 << 30 else f"{n / (1 << 20):.1f} MiB"


# --- file sizes -------------------------------------------------------------------------------------------

def file_size_problem(path: str | Path, limit: int) -> str | None:
    """Why ``path`` is too large to read (by ``stat``, before reading), or
    None. A file that cannot be stat'ed is left to the reader's own error."""
    try:
        size = os.stat(path).st_size
    except OSError:
        return None
    if size > limit:
        return f"{gib(size)} ({size} bytes), larger than the limit of {gib(limit)}"
    return None


# --- nesting ------------------------------------------------------------------------------------------------

def depth(value) -> int:
    """Nesting depth of lists and dicts (a scalar is 0, ``[]`` is 1),
    without recursion."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict):
            children = v.values()
        elif isinstance(v, list):
            children = v
        else:
            continue
        deepest = max(deepest, d)
        if d > MAX_NESTING:  # no need to walk further
            return d
        stack.extend((c, d + 1) for c in children)
    return deepest


def _nesting_message(source: str) -> str:
    return f"{source}: nested deeper than {MAX_NESTING} levels (the limit on nesting)"


def _checked(value, source: str):
    if depth(value) > MAX_NESTING:
        raise NestingError(_nesting_message(source))
    return value


def loads_json(data: bytes | str, source: str):
    """``json.loads`` of ``data`` (bytes are decoded as strict UTF-8,
    raising ``UnicodeDecodeError``), refusing nesting deeper than
    ``MAX_NESTING`` with ``NestingError``; other errors as ``json.loads``."""
    text = data.decode("utf-8") if isinstance(data, (bytes, bytearray)) else data
    try:
        value = json.loads(text)
    except RecursionError:
        raise NestingError(_nesting_message(source)) from None
    return _checked(value, source)


def loads_toml(text: str, source: str) -> dict:
    """``tomllib.loads``, refusing nesting deeper than ``MAX_NESTING``
    (inline arrays and tables, dotted keys, table headers) with
    ``NestingError``; other errors as ``tomllib.loads``."""
    try:
        value = tomllib.loads(text)
    except RecursionError:
        raise NestingError(_nesting_message(source)) from None
    return _checked(value, source)


def read_json(path: str | Path, limit: int = MAX_JSON_BYTES):
    """A JSON file, its size checked before reading: ``OSError`` when it
    cannot be read, ``LimitError`` when too large or too deep,
    ``UnicodeDecodeError`` / ``json.JSONDecodeError`` when not JSON (all
    but ``OSError`` are ``ValueError``)."""
    why = file_size_problem(path, limit)
    if why:
        raise LimitError(f"{path}: {why}")
    return loads_json(Path(path).read_bytes(), str(path))


# --- memory -------------------------------------------------------------------------------------------------

def free_memory() -> tuple[int, str]:
    """``(bytes, where from)``: the memory a render may take now. The
    ``PENUMBRA_MEMORY_LIMIT`` environment variable (bytes) when set, else
    the kernel's ``MemAvailable``, lowered to what a cgroup limit leaves."""
    env = os.environ.get(MEMORY_ENV)
    if env:
        try:
            return int(float(env)), MEMORY_ENV
        except ValueError:
            raise LimitError(f"{MEMORY_ENV}={env!r}: expected a number of bytes") from None
    free, where = None, "MemAvailable"
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    free = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if free is None:
        try:
            import psutil

            free = int(psutil.virtual_memory().available)
        except Exception:  # no way to know: do not refuse on a guess
            return 1 << 62, "unknown"
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        used = int(Path("/sys/fs/cgroup/memory.current").read_text().strip())
        if limit != "max" and int(limit) - used < free:
            free, where = int(limit) - used, "the cgroup's memory.max"
    except (OSError, ValueError):
        pass
    return max(free, 0), where


def render_bytes(scene, method: str, params: dict | None) -> tuple[int, int]:
    """``(pixel bytes, method bytes)``: the estimated peak memory of one
    render of ``scene`` with ``method`` (validated parameters), the shared
    per-pixel part and the method's own (``Method.estimated_bytes``)."""
    from .registry import get_method

    cls = get_method(method)
    build, render = cls.resolve_params(params)
    pixels = scene.camera.width * scene.camera.height
    return pixels * BYTES_PER_PIXEL, int(cls.estimated_bytes(scene, {**build, **render}))


def image_side(text: str) -> int:
    """An ``argparse`` type for a square image size (a script's ``--size``):
    an integer from 1 to 4096, so that the image has at most ``MAX_PIXELS``."""
    import argparse
    import math

    side = math.isqrt(MAX_PIXELS)
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 1 <= value <= side:
        raise argparse.ArgumentTypeError(f"{value}: must be in 1..{side} (at most {MAX_PIXELS} pixels, the limit "
                                         "on pixels)")
    return value


def memory_text(scene, method: str, params: dict | None) -> str:
    """What a render needs, in words: the method and its given parameters,
    the image, the estimate and its parts."""
    px, own = render_bytes(scene, method, params)
    given = ", ".join(f"{k}={v}" for k, v in sorted((params or {}).items()))
    return (f"method {method!r}{f' ({given})' if given else ''} at {scene.camera.width}x{scene.camera.height} "
            f"needs an estimated {gib(px + own)} ({gib(px)} for the pixels, {gib(own)} for the method's maps)")


def check_render_memory(scene, method: str, params: dict | None, where: str) -> int:
    """Refuse a render whose estimated memory is above the free memory;
    returns the estimate."""
    px, own = render_bytes(scene, method, params)
    avail, source = free_memory()
    if px + own > avail:
        raise LimitError(f"{where}: {memory_text(scene, method, params)}, more than the {gib(avail)} free ({source})")
    return px + own


def check_workers(workers: int | None) -> None:
    """``--workers`` at most ``MAX_WORKERS_PER_CORE`` per core of this machine."""
    if workers is None:
        return
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    most = MAX_WORKERS_PER_CORE * cores
    if workers > most:
        raise LimitError(f"--workers {workers}: more than {most} ({MAX_WORKERS_PER_CORE} per core, {cores} "
                         f"core(s)): the workers would share the cores and every timing with them; use "
                         "--scheduler for a larger cluster")


def out_of_memory(what: str) -> str:
    """The line for a ``MemoryError``, naming what ran out."""
    try:
        avail, source = free_memory()
    except LimitError:  # a malformed PENUMBRA_MEMORY_LIMIT: say what ran out all the same
        return f"{what}: out of memory (MemoryError)"
    return f"{what}: out of memory (MemoryError; {gib(avail)} free now, {source})"
