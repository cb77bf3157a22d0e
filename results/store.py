"""The result store: what ``penumbra run`` writes and everything else reads.

    store.json                 format, and the cells each matrix run into it planned
    records/<identity>.json    one record per cell, written last (its presence means done)
    arrays/<identity>.npz      the cell's per-pixel arrays (radiance, visibility, valid)
    arrays/reference-<k>.npz   exact clipping and truth images, shared by a scene's cells
    runs/run-<id>.json         provenance of each run (unique names: runs may overlap in time)
    metrics.json               the metric registry (description, direction, mask per metric) as run
    methods.json               the method registry (title, parameters, stages, quality parameter)
    results.csv                the valid records as one table

A cell's *identity* is what the matrix asks for (scene file, image size,
method, every parameter); its *key* adds what the answer depends on (scene
content, the code's hash, the truth's key). One record per identity: a new
generation overwrites the old, so tables and checks never mix them, and a
record whose key differs from the one wanted now is stale and recomputed.

A record that ran carries ``work``: the machine-independent work counts of
its build + render (``methods.work``), and each of its stages its own.
Every record carries ``ran_code``, the hash of the code that produced it (a
Dask worker's own), and ``method_source``, the code hash its key holds; a
record where they differ is not valid (stale): ``run`` recomputes it,
``check`` fails on it.

Every record carries ``format`` (``RECORD_FORMAT``), the SHA-256 of its own
content (``checksum``) and of each array file it names. A record that is
unreadable, of another format, fails a checksum, or names a missing or
corrupt array file is *not valid*: readers skip it and say so, ``run``
recomputes it."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from methods import limits
from infra.atomic import json_bytes, sha256, write_bytes, write_json
from methods.work import Work

# 3: every record carries ``work``, the machine-independent work counts of
# its build + render (``methods.work``), and each stage its own; format-2
# records have none, so they are refused and recomputed, not migrated.
# 4: every record carries ``ran_code``, the hash of the code that ran it
# (the worker's own, ``bench.tasks.require_code``); format-3 records have
# none, so they go and are recomputed likewise
# 5: work counts include ``texel_reads`` (issue 22); format-4 records lack it
RECORD_FORMAT = 5
STORE_FORMAT = 2
JSON_COLUMNS = ("params", "given_params", "build_params", "render_params", "stages", "warnings", "info",
                "image_size", "arrays", "reference_arrays", "code_files", "work", "metric_fields")


class StoreError(ValueError):
    """A result folder that cannot be read as a store, or data that must not
    be stored or compared (a failed cell in a baseline, a non-finite error)."""


def identity(scene_path: str, image_size, method: str, params: dict, truth: dict | None = None) -> str:
    """What a matrix asks for: scene file, size, method, every parameter and
    the truth's settings (spp, seed, estimator; None without truth)."""
    ident = {"scene": str(scene_path), "size": image_size, "method": method, "params": params, "truth": truth}
    return hashlib.sha256(json.dumps(ident, sort_keys=True, default=str).encode()).hexdigest()[:24]


def record_path(out: Path, ident: str) -> Path:
    return Path(out) / "records" / f"{ident}.json"


def array_path(out: Path, ident: str) -> Path:
    return Path(out) / "arrays" / f"{ident}.npz"


def reference_path(out: Path, reference_key: str) -> Path:
    return Path(out) / "arrays" / f"reference-{reference_key}.npz"


def _body_checksum(record: dict) -> str:
    return sha256(json_bytes({k: v for k, v in record.items() if k != "checksum"}))


def seal(record: dict) -> dict:
    """The record with its format and checksum set."""
    record = dict(record, format=RECORD_FORMAT)
    record["checksum"] = _body_checksum(record)
    return record


def write_record(out: Path, record: dict) -> None:
    write_json(record_path(out, record["identity"]), seal(record))


class _FileChecks:
    """SHA-256 of array files, each read once per reader."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.seen: dict[str, str | None] = {}

    def problem(self, ref: dict | None) -> str | None:
        if not ref:
            return None
        name = ref.get("file")
        if name not in self.seen:
            try:
                self.seen[name] = sha256((self.out / name).read_bytes())
            except OSError as exc:
                self.seen[name] = None
                if not (self.out / name).exists():
                    return f"its array file {name} is missing"
                return f"its array file {name} cannot be read ({exc.strerror or exc})"
        got = self.seen[name]
        if got is None:
            return f"its array file {name} is missing or unreadable"
        if got != ref.get("sha256"):
            return f"its array file {name} fails its checksum (corrupt or changed)"
        return None


MAX_RECORD_BYTES = 16 << 20  # a record is a few kB; anything this large is not one
# what every reader relies on, with its type
REQUIRED = {"identity": str, "key": str, "scene": str, "method": str, "params": dict, "image_size": list,
            "stages": list, "warnings": list, "info": dict, "scene_hash": str, "method_source": str, "ran_code": str}


def check_record(out: Path, path: Path, files: _FileChecks | None = None) -> tuple[dict | None, str | None]:
    """``(record, None)`` for a valid record file, else ``(None, why)``."""
    files = files or _FileChecks(out)
    try:
        if not path.is_file():
            return None, "not a regular file"
        if path.stat().st_size > MAX_RECORD_BYTES:
            return None, f"larger than {MAX_RECORD_BYTES >> 20} MiB: not a record"
        record = limits.loads_json(path.read_bytes(), str(path))
    except limits.NestingError:
        return None, f"nested deeper than {limits.MAX_NESTING} levels: not a record"
    except UnicodeDecodeError as exc:
        return None, f"not valid UTF-8 (byte {exc.object[exc.start]:#04x} at offset {exc.start})"
    except json.JSONDecodeError as exc:
        return None, f"not valid JSON ({exc.msg} at line {exc.lineno}), e.g. a partial write"
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror or exc})"
    if not isinstance(record, dict):
        return None, f"holds a JSON {type(record).__name__}, not a record"
    fmt = record.get("format", 1)
    if fmt != RECORD_FORMAT:
        return None, f"written in record format {fmt} (this penumbra reads {RECORD_FORMAT}): rerun `penumbra run`"
    if record.get("checksum") != _body_checksum(record):
        return None, "fails its checksum (edited or corrupt)"
    for field, kind in REQUIRED.items():
        if not isinstance(record.get(field), kind):
            return None, f"field {field!r} missing or not a {kind.__name__}"
    if not record.get("reason"):  # a cell that ran (scored or failed) has its work counts
        why = _work_problem(record.get("work"))
        if why:
            return None, f"field 'work': {why}"
    if record["ran_code"] != record["method_source"]:  # the key names the code the client asked for
        return None, (f"ran code {record['ran_code']}, not its key's code {record['method_source']} (a worker on "
                      "other code): stale")
    if record.get("identity") != path.stem:
        return None, f"names identity {record.get('identity')!r}, not its file name"
    if not record.get("reason") and not record.get("failure") and not isinstance(record.get("arrays"), dict):
        return None, "a scored record without its arrays"
    why = files.problem(record.get("arrays"))
    if why:
        return None, why
    return record, None


def _work_problem(work) -> str | None:
    """Why a record's ``work`` is not the five work counts, or None."""
    try:
        Work.from_dict(work)
    except ValueError as exc:
        return str(exc)
    return None


def file_problem(out: Path, ref: dict) -> str | None:
    """Why the array file a record names (``{"file", "sha256"}``) cannot be
    used, or None. The shared reference images are checked apart from the
    records: a damaged figure input does not invalidate a cell's numbers."""
    return _FileChecks(out).problem(ref)


def valid_record(out: Path, ident: str, key: str) -> tuple[dict | None, str | None]:
    """The record of ``ident`` if valid and of key ``key``; else why not
    (``None`` when there is simply none yet)."""
    path = record_path(out, ident)
    if not path.is_file():
        return None, None
    record, why = check_record(out, path)
    if record is None:
        return None, why
    if record.get("key") != key:
        return None, "stale"
    return record, None


@dataclass
class StoreView:
    """What a reader sees: the valid records, what was skipped and why, and
    how complete the store is against each matrix run into it."""

    out: Path
    records: list[dict]
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (file, why)
    matrices: dict[str, dict] = field(default_factory=dict)  # name -> {"planned": n, "present": n, "failed": n}

    def problems(self) -> list[str]:
        return [f"{f}: {why}; skipped" for f, why in self.skipped]

    def completeness(self) -> list[str]:
        return [f"matrix {name}: {m['present']} of {m['planned']} cells recorded"
                + (f" ({m['failed']} failed)" if m["failed"] else "")
                + ("" if m["present"] == m["planned"] else " — the store is incomplete")
                for name, m in sorted(self.matrices.items())]

    @property
    def complete(self) -> bool:
        return all(m["present"] == m["planned"] for m in self.matrices.values())

    def table(self) -> pd.DataFrame:
        return pd.DataFrame(self.records)


def read_meta(out: Path) -> dict:
    path = Path(out) / "store.json"
    if not path.exists():
        return {"format": STORE_FORMAT, "matrices": {}}
    try:
        meta = limits.read_json(path)
        if not isinstance(meta, dict) or not isinstance(meta.get("matrices"), dict):
            raise ValueError("not a store description")
        if meta.get("format", STORE_FORMAT) != STORE_FORMAT:
            raise ValueError(f"store format {meta.get('format')!r}; this penumbra reads {STORE_FORMAT}")
        for name, m in meta["matrices"].items():
            if not isinstance(m, dict) or not isinstance(m.get("cells"), list) \
                    or not all(isinstance(c, str) for c in m["cells"]):
                raise ValueError(f"matrices.{name}.cells: expected a list of identities")
    except limits.LimitError as exc:
        raise StoreError(f"{exc}; move it away and rerun `penumbra run` to rebuild it") from None
    except (OSError, ValueError) as exc:
        raise StoreError(f"{path}: unreadable ({exc}); move it away and rerun `penumbra run` to rebuild it") \
            from None
    return meta


def plan(out: Path, matrix_name: str, matrix_file: str, identities: list[str]) -> int:
    """Note in ``store.json`` the cells a matrix run asks for (the caller
    holds the store's lock). Cells the matrix asked for before and no longer
    does (its file changed), and that no other matrix asks for, are removed
    with their arrays, so tables never mix a matrix's old and new cells.
    Returns how many were removed."""
    out = Path(out)
    meta = read_meta(out)
    meta["format"] = STORE_FORMAT
    before = set(meta["matrices"].get(matrix_name, {}).get("cells", []))
    meta["matrices"][matrix_name] = {"file": matrix_file, "cells": sorted(identities)}
    wanted = {c for m in meta["matrices"].values() for c in m["cells"]}
    write_json(out / "store.json", meta)
    removed = 0
    for ident in sorted(before - wanted):
        for path in (record_path(out, ident), array_path(out, ident)):
            if path.is_file():
                path.unlink()
                removed += path.suffix == ".json"
    return removed


def read_store(out: Path) -> StoreView:
    """Every valid record of the store, and what was skipped (never raises
    for a bad record; raises ``StoreError`` when ``out`` is no store)."""
    out = Path(out)
    records_dir = out / "records"
    if not out.is_dir():
        raise StoreError(f"{out}: no such folder: not a result folder")
    if not records_dir.is_dir():
        raise StoreError(f"{out}: not a result folder (no records/; `penumbra run` makes one)")
    meta = read_meta(out)
    view = StoreView(out, [])
    files = _FileChecks(out)
    for p in sorted(records_dir.glob("*.json")):
        record, why = check_record(out, p, files)
        if record is None:
            view.skipped.append((str(p), why))
        else:
            view.records.append(record)
    by_id = {r["identity"]: r for r in view.records}
    for name, m in meta["matrices"].items():
        cells = m.get("cells", [])
        present = [by_id[i] for i in cells if i in by_id]
        view.matrices[name] = {"planned": len(cells), "present": len(present),
                               "failed": sum(1 for r in present if r.get("failure"))}
    return view


def write_table(out: Path, records: list[dict] | None = None) -> Path:
    """``results.csv``: the valid records, JSON-valued fields as JSON text."""
    records = read_store(out).records if records is None else records
    df = pd.DataFrame(records)
    for c in JSON_COLUMNS:
        if c in df:
            df[c] = df[c].map(lambda v: json.dumps(v, sort_keys=True))
    path = Path(out) / "results.csv"
    write_bytes(path, df.to_csv(index=False).encode())
    return path


def load_table(out: Path) -> pd.DataFrame:
    """The valid records as a table (for code that needs no skip list)."""
    view = read_store(out)
    if not view.records:
        raise StoreError(f"{out}: no valid records" + (f" ({len(view.skipped)} skipped)" if view.skipped else ""))
    return view.table()
