"""The result store: one JSON record per cell (``records/<key>.json``,
written atomically, last, so its presence means the cell is done), the
cell's per-pixel arrays apart (``arrays/<key>.npz``), and ``results.csv``,
a pandas table rebuilt from the records. Reports read only this."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from methods.atomic import write_bytes

JSON_COLUMNS = ("params", "given_params", "build_params", "render_params", "stages", "warnings", "info",
                "image_size")


def record_path(out: Path, key: str) -> Path:
    return Path(out) / "records" / f"{key}.json"


def array_path(out: Path, key: str) -> Path:
    return Path(out) / "arrays" / f"{key}.npz"


def has_record(out: Path, key: str) -> bool:
    p = record_path(out, key)
    if not p.is_file():
        return False
    try:
        json.loads(p.read_text())
        return True
    except (OSError, json.JSONDecodeError):
        return False


def load_records(out: Path) -> list[dict]:
    records = []
    for p in sorted((Path(out) / "records").glob("*.json")):
        try:
            records.append(json.loads(p.read_text()))
        except (OSError, json.JSONDecodeError):
            continue  # a record is written atomically; an unreadable one was never finished
    return records


def load_table(out: Path) -> pd.DataFrame:
    """The records as a table; JSON-valued fields stay JSON strings in the
    CSV and are decoded here."""
    out = Path(out)
    records = load_records(out)
    if not records:
        csv = out / "results.csv"
        if csv.is_file():
            df = pd.read_csv(csv)
            for c in JSON_COLUMNS:
                if c in df:
                    df[c] = df[c].map(lambda s: json.loads(s) if isinstance(s, str) else s)
            return df
        raise FileNotFoundError(2, "no records/ and no results.csv: not a result folder", str(out))
    return pd.DataFrame(records)


def write_table(out: Path) -> Path:
    records = load_records(out)
    df = pd.DataFrame(records)
    for c in JSON_COLUMNS:
        if c in df:
            df[c] = df[c].map(lambda v: json.dumps(v, sort_keys=True))
    path = Path(out) / "results.csv"
    write_bytes(path, df.to_csv(index=False).encode())
    return path
