"""Writes that either happen whole or not at all (temp file + rename in the
same folder), so an interrupted run never leaves a half-written result."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np


def _replace_from_temp(path: Path, write) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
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


def write_json(path: Path, obj) -> None:
    write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n").encode())


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    _replace_from_temp(path, lambda fh: np.savez_compressed(fh, **arrays))


def write_png(path: Path, rgb: np.ndarray) -> None:
    """``rgb`` in [0, 1], [H, W, 3] or [H, W]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    img = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0)
    _replace_from_temp(path, lambda fh: mpimg.imsave(fh, img, format="png", cmap="gray" if img.ndim == 2 else None,
                                                      vmin=0.0, vmax=1.0))


def _json_default(obj):
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")
