"""``penumbra metrics DIR``: every record's metrics recomputed from the
stored arrays, without running a method, so a new or changed metric needs
no ``run --force``.

A record's metrics come from its own arrays (``arrays/<identity>.npz``:
radiance, visibility, valid) and its scene's reference images
(``arrays/reference-<k>.npz``: exact clipping, and the truth's mean,
variance and valid mask), through ``results.metrics.compute``, the function
the runner calls: the values are the ones a fresh run computes, bit for
bit. Only the metric fields change (those the record lists in
``metric_fields``), with ``metrics_code`` (the hash of the metric code,
``results.metrics.metrics_code``) and the checksum; every other field, the
key included, stays. Each record is rewritten atomically, so an
interrupted rescore leaves every record valid, some already rescored.

One loop (``rescore``) serves both callers: ``rescore_store`` (the
``metrics`` command, every valid record) and ``bench.runner`` (``run``'s
kept records whose key is current but whose ``metrics_code`` is not)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from infra.atomic import file_lock, write_json
from infra.progress import Progress

from . import metrics as metric_registry
from . import store

# what a reference file holds for the metrics, beside exact clipping's images
TRUTH_ARRAYS = ("truth_radiance", "truth_visibility", "truth_radiance_var", "truth_visibility_var", "truth_valid")
COUNT_FIELDS = ("pixels", "penumbra_pixels")
NONFINITE_METRIC = "non-finite metric"  # how a failure by a metric starts (as ``bench.tasks`` words it)


class RescoreError(ValueError):
    """A record whose metrics cannot be recomputed from what is stored."""


def _load(out: Path, ref: dict, what: str) -> dict[str, np.ndarray]:
    why = store.file_problem(out, ref)
    if why:
        raise RescoreError(f"{what}: {why}")
    try:
        with np.load(Path(out) / ref["file"], allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:  # intact by checksum, so only a file npz cannot read
        raise RescoreError(f"{what}: {ref['file']} cannot be read as arrays ({exc})") from None


def images(out: Path, record: dict) -> tuple[dict, dict, dict | None]:
    """``(test, exact, truth)`` of a scored record, as ``compute`` takes them."""
    where = f"record {record.get('identity')}"
    if not isinstance(record.get("arrays"), dict):
        raise RescoreError(f"{where}: has no arrays to score")
    if not isinstance(record.get("reference_arrays"), dict):
        raise RescoreError(f"{where}: names no reference images (reference_arrays)")
    test = _load(out, record["arrays"], where)
    ref = _load(out, record["reference_arrays"], where)
    missing = [k for k in ("radiance", "visibility", "valid") if k not in test]
    missing_ref = [k for k in ("exact_radiance", "exact_visibility", "valid") if k not in ref]
    if record.get("truth_key"):
        missing_ref += [k for k in TRUTH_ARRAYS if k not in ref]
    if missing or missing_ref:
        names = [f"{record['arrays']['file']}: {', '.join(missing)}"] if missing else []
        names += [f"{record['reference_arrays']['file']}: {', '.join(missing_ref)}"] if missing_ref else []
        raise RescoreError(f"{where}: the stored arrays lack {'; '.join(names)} (written by an older penumbra): "
                           "rerun `penumbra run` to recompute the cell")
    exact = {"radiance": ref["exact_radiance"], "visibility": ref["exact_visibility"], "valid": ref["valid"]}
    truth = None
    if record.get("truth_key"):
        truth = {"mean": {"radiance": ref["truth_radiance"], "visibility": ref["truth_visibility"]},
                 "var": {"radiance": ref["truth_radiance_var"], "visibility": ref["truth_visibility_var"]},
                 "valid": ref["truth_valid"]}
    return test, exact, truth


def rescored(out: Path, record: dict, code: str) -> dict:
    """``record`` with its metrics recomputed and ``metrics_code = code``
    (a new dict; not written). A non-finite metric makes the cell failed,
    as in a run. Raises ``RescoreError``."""
    scores = metric_registry.compute(*images(out, record))
    old = record.get("metric_fields")
    if not isinstance(old, list):  # a record from before metric_fields: every column the registry knows
        old = [*metric_registry.registry(), *COUNT_FIELDS]
    new = {k: v for k, v in record.items() if k not in set(old)}
    if str(new.get("failure") or "").startswith(NONFINITE_METRIC):
        new["failure"] = None  # failed by an earlier rescore: this one decides again
    bad = sorted(k for k, v in scores.items() if not np.isfinite(v))
    if bad:
        new.update(failure=f"{NONFINITE_METRIC}(s): {', '.join(bad[:4])}", metric_fields=[], metrics_code=code)
        return new
    new.update(scores)
    new.update(metric_fields=sorted(scores), metrics_code=code)
    return new


@dataclass
class Summary:
    rescored: int = 0
    unchanged: int = 0  # records with nothing to score: not applicable, or failed without arrays
    failed: int = 0  # a metric came out non-finite: the cell is now failed
    problems: list[str] = field(default_factory=list)  # records that are not valid or cannot be rescored
    failures: list[str] = field(default_factory=list)  # "label: FAILED: why", one per record now failed


def rescore(out: Path, records: list[dict], code: str, progress: Progress | None = None) -> Summary:
    """The one re-score loop, for ``penumbra metrics`` (``rescore_store``)
    and for ``run`` (its kept records whose metric code is not current):
    each record's metrics recomputed (``rescored``) and the record rewritten
    atomically. A record that cannot be rescored is named in ``problems``
    and left as it is. The caller holds the store's lock."""
    summary = Summary()
    for i, record in enumerate(records):
        if progress is not None:
            progress.update(i, item=record.get("label") or record.get("identity"))
        try:
            new = rescored(out, record, code)
        except RescoreError as exc:
            summary.problems.append(f"{store.record_path(out, record.get('identity'))}: {exc}")
            continue
        store.write_record(out, new)
        summary.rescored += 1
        if new.get("failure"):
            summary.failed += 1
            summary.failures.append(f"{new.get('label')}: FAILED: {new['failure']}")
    if progress is not None:
        progress.update(len(records))
    return summary


def rescore_store(out: Path) -> Summary:
    """Recompute the metrics of every valid record of the store ``out``
    (under its lock: not while a run writes it), then rewrite
    ``metrics.json`` and ``results.csv``. Records that are not valid, or
    whose arrays cannot be read, are named in ``problems`` and left as
    they are."""
    out = Path(out)
    if not (out / "records").is_dir():
        store.read_store(out)  # raises the store's own error: not a folder, no records/
    code = metric_registry.metrics_code()[0]
    with file_lock(out / ".lock", wait=False, what=f"result store {out}"):
        todo, unchanged, problems = [], 0, []
        for path in sorted((out / "records").glob("*.json")):
            record, why = store.check_record(out, path)
            if record is None:
                problems.append(f"{path}: {why}; not rescored (rerun `penumbra run` to recompute it)")
            elif record.get("reason") or not isinstance(record.get("arrays"), dict):
                unchanged += 1
            else:
                todo.append(record)
        progress = Progress(len(todo), label=f"metrics {out}", unit="records")
        summary = rescore(out, todo, code, progress)
        progress.close()
        summary.unchanged, summary.problems = unchanged, problems + summary.problems
        write_json(out / "metrics.json", metric_registry.registry())
        store.write_table(out)
    return summary
