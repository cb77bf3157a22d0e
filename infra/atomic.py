"""Files written whole or not at all, and locks on shared folders.

Used by ``reference/`` (the truth cache) and ``bench/`` (result stores)
alike; it lives here because both import ``methods`` while ``reference``
must not import ``bench``.

A write goes to a temp file in the same folder (``.<name>.<random>.tmp``),
is flushed and fsynced, given the mode an ordinary ``open()`` would give
(0666 less the umask: ``mkstemp`` alone makes 0600), and renamed over the
target, so an interrupted run never leaves a half-written file under the
real name. A process killed mid-write leaves only its temp file, which
``remove_stale_temps`` clears."""

from __future__ import annotations

import errno
import fcntl
import hashlib
import io
import json
import os
import tempfile
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

TEMP_SUFFIX = ".tmp"


class LockedError(OSError):
    """Another process holds the lock of a folder."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _replace_from_temp(path: Path, write) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX, dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_bytes(path: Path, data: bytes) -> None:
    _replace_from_temp(path, lambda fh: fh.write(data))


def json_bytes(obj) -> bytes:
    """The one serialization of JSON files (sorted keys, so a checksum of
    the bytes is a checksum of the content)."""
    return (json.dumps(obj, indent=2, sort_keys=True, default=_json_default, allow_nan=True) + "\n").encode()


def write_json(path: Path, obj) -> None:
    write_bytes(path, json_bytes(obj))


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """A compressed ``.npz`` (``np.load`` reads it) whose bytes depend only
    on the arrays: ``np.savez_compressed`` stamps each member with the
    time, so equal content would get different checksums."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, array in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> str:
    """Write ``arrays``; returns the SHA-256 of the bytes written."""
    data = npz_bytes(arrays)
    write_bytes(path, data)
    return sha256(data)


def write_png(path: Path, rgb: np.ndarray) -> None:
    """``rgb`` in [0, 1], [H, W, 3] or [H, W]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    img = np.clip(np.nan_to_num(np.asarray(rgb, dtype=np.float64)), 0.0, 1.0)
    _replace_from_temp(path, lambda fh: mpimg.imsave(fh, img, format="png", cmap="gray" if img.ndim == 2 else None,
                                                      vmin=0.0, vmax=1.0))


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def remove_stale_temps(folder: Path, older_than_s: float = 0.0) -> list[Path]:
    """Delete temp files left in ``folder`` (recursively) by killed writers.
    Call it with 0 only while holding the folder's lock; without the lock,
    pass an age no live write takes."""
    removed = []
    now = time.time()
    for p in Path(folder).rglob(f".*{TEMP_SUFFIX}"):
        try:
            if now - p.stat().st_mtime >= older_than_s:
                p.unlink()
                removed.append(p)
        except OSError:
            pass  # gone already, or not ours to remove
    return removed


@contextmanager
def file_lock(path: Path, wait: bool, what: str):
    """An exclusive ``fcntl`` lock on the file ``path`` (created if
    missing), released when the block ends or the process dies, however it
    dies. ``wait=False`` raises ``LockedError`` at once when another process
    holds it, naming ``what`` and the holder's pid."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            holder = ""
            try:
                holder = os.pread(fd, 200, 0).decode(errors="replace").strip()
            except OSError:
                pass
            raise LockedError(errno.EAGAIN, f"{what} is in use by another process"
                                            f"{' (' + holder + ')' if holder else ''}; wait for it to finish",
                              str(path)) from None
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"pid {os.getpid()} since {time.strftime('%Y-%m-%dT%H:%M:%S')}\n".encode(), 0)
        except OSError:
            pass  # the lock excludes others even where the note cannot be written
        yield
    finally:
        os.close(fd)


def _json_default(obj):
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")
