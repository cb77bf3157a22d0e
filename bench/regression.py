"""Accuracy regression tracking: ``baseline`` stores a run's errors (never
times); ``check`` fails when a cell's error rose beyond its tolerance or a
cell is missing, and only warns about times (ratios; these machines are
noisy).

A baseline never holds a failed cell or a non-finite error (``make_baseline``
refuses: a NaN there would make every later check pass vacuously); ``check``
fails on a failed cell, a non-finite error, a record that is not valid, and
a baseline value that is not finite.

A cell is identified by scene name, image size, method and the parameters
the matrix file sets (defaults left out), not by the record key: the key
holds the method's source hash, and a baseline must survive code changes,
new parameters included; a changed default shows as a changed error. The tolerance of each error is relative
(``rel_tol``) with a floor at the truth's noise: a rise smaller than
``noise_sigmas`` standard errors of the truth cannot fail.

Which errors a baseline holds, and which way each is a regression, come
from the metric registry (``results.metrics``: ``gated`` and ``worse``); no
list of metrics lives here."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from methods import limits
from infra.atomic import write_json

from results.metrics import gated_metrics, registry as metric_registry
from results.store import StoreError, read_store

DEFAULT_REL_TOL = 0.05
NOISE_SIGMAS = 3.0
TIME_WARN_RATIO = 1.5


def cell_id(r) -> str:
    size = r["image_size"]
    given = r.get("given_params")
    params = given if isinstance(given, dict) else r["params"]
    spp = r.get("truth_spp") or 0
    truth = f" truth={r.get('truth_estimator') or 'independent'}:{int(spp)}" if spp else ""
    return f"{r['scene']}@{size[0]}x{size[1]} {r['method']} {json.dumps(params, sort_keys=True)}{truth}"


def _host(r) -> str | None:
    ran_on = r.get("ran_on")
    return ran_on.get("host") if isinstance(ran_on, dict) else None


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def make_baseline(results: Path, out: Path, rel_tol: float = DEFAULT_REL_TOL) -> dict:
    view = read_store(results)
    if view.skipped:
        raise StoreError(f"{results}: {len(view.skipped)} record(s) are not valid (first: {view.problems()[0]}); "
                         "rerun `penumbra run` before taking a baseline")
    if not view.records:
        raise StoreError(f"{results}: no records to take a baseline of")
    if not view.complete:
        raise StoreError(f"{results}: {'; '.join(view.completeness())}: finish the run before taking a baseline")
    cells = {}
    gated = gated_metrics()  # the registry says which errors a baseline holds
    for r in view.records:
        cid = cell_id(r)
        if r.get("failure"):
            raise StoreError(f"{results}: {cid} failed ({r['failure']}): a baseline of a failed cell would "
                             "check nothing; fix the method or leave the cell out of the matrix")
        entry = {"scene_hash": r["scene_hash"], "reason": r.get("reason") if isinstance(r.get("reason"), str) else None,
                 "errors": {}, "times": {}}
        if entry["reason"] is None:
            for m in gated:
                if m not in r:
                    continue  # e.g. no truth in this group
                if not _finite(r[m]):
                    raise StoreError(f"{results}: {cid}: {m} is {r[m]!r}, not a finite number: refusing to store it")
                entry["errors"][m] = float(r[m])
        noise = r.get("truth_noise_mse_radiance")
        entry["truth_noise_rmse_radiance"] = float(np.sqrt(noise)) if _finite(noise) else 0.0
        for t in ("build_seconds", "render_seconds"):
            if _finite(r.get(t)):
                entry["times"][t] = float(r[t])
        entry["host"] = _host(r)
        if cid in cells:
            raise StoreError(f"{results}: two records of one baseline cell {cid}")
        cells[cid] = entry
    baseline = {"rel_tol": rel_tol, "noise_sigmas": NOISE_SIGMAS, "checked": gated, "cells": cells}
    write_json(out, baseline)
    return baseline


def _read_baseline(path: Path) -> dict:
    try:
        baseline = limits.read_json(path)
    except OSError as exc:
        raise StoreError(f"{path}: cannot read the baseline ({exc.strerror or exc})") from None
    except limits.LimitError as exc:
        raise StoreError(f"{exc}: not a baseline file") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise StoreError(f"{path}: not a baseline file ({exc})") from None
    if not isinstance(baseline, dict) or not isinstance(baseline.get("cells"), dict):
        raise StoreError(f"{path}: cells: missing (not a baseline written by `penumbra baseline`)")
    for field in ("rel_tol", "noise_sigmas"):
        if field in baseline and not (_finite(baseline[field]) and baseline[field] >= 0):
            raise StoreError(f"{path}: {field}: {baseline[field]!r} is not a finite number >= 0")
    for cid, cell in baseline["cells"].items():
        where = f"{path}: cells.{cid}"
        if not isinstance(cell, dict):
            raise StoreError(f"{where}: expected an object, got {type(cell).__name__}")
        for field in ("errors", "times"):
            if not isinstance(cell.get(field, {}), dict):
                raise StoreError(f"{where}.{field}: expected an object")
        noise = cell.get("truth_noise_rmse_radiance", 0.0)
        if not (_finite(noise) and noise >= 0):
            raise StoreError(f"{where}.truth_noise_rmse_radiance: {noise!r} is not a finite number >= 0")
    return baseline


def check(results: Path, baseline_file: Path) -> tuple[list[str], list[str]]:
    """Returns (failures, warnings)."""
    baseline = _read_baseline(baseline_file)
    view = read_store(results)
    run = {}
    for r in view.records:
        run[cell_id(r)] = r
    rel = baseline.get("rel_tol", DEFAULT_REL_TOL)
    sig = baseline.get("noise_sigmas", NOISE_SIGMAS)
    known = metric_registry()  # which way each error is a regression, and what it is measured against
    gated = set(gated_metrics())  # what the registry gates now, whatever the baseline holds
    failures = [f"not a valid record: {p}" for p in view.problems()]
    warnings = []
    other_hosts = set()
    ungated, unbased = set(), set()
    for cid, base in baseline["cells"].items():
        r = run.get(cid)
        if r is None:
            failures.append(f"missing from the run: {cid}")
            continue
        if r["scene_hash"] != base.get("scene_hash"):
            failures.append(f"scene changed since the baseline (hash differs): {cid}")
            continue
        if r.get("failure"):
            failures.append(f"{cid}: the cell failed: {r['failure']}")
            continue
        for m, old in base.get("errors", {}).items():
            if not _finite(old):
                failures.append(f"{cid}: the baseline's {m} is {old!r}, not a finite number (remake the baseline)")
                continue
            if m not in known:
                failures.append(f"{cid}: the baseline's {m} is not a metric of this penumbra's registry "
                                "(results/metrics.py; remake the baseline)")
                continue
            if m not in gated:  # the registry no longer gates it: not checked, and said once
                ungated.add(m)
                continue
            new = r.get(m)
            if not _finite(new):
                failures.append(f"{cid}: {m} is {new!r}, not a finite number (baseline {old:.4g})")
                continue
            # the truth's noise bounds how much a truth-based error can move by chance
            noise = base.get("truth_noise_rmse_radiance", 0.0) if known[m]["reference"] == "truth" else 0.0
            if known[m]["worse"] == "higher":
                allowed = old * (1 + rel) + sig * noise + 1e-12
                if new > allowed:
                    failures.append(f"{cid}: {m} rose from {old:.4g} to {new:.4g} (allowed {allowed:.4g})")
            else:
                allowed = old * (1 - rel) - sig * noise - 1e-12
                if new < allowed:
                    failures.append(f"{cid}: {m} fell from {old:.4g} to {new:.4g} (allowed {allowed:.4g})")
        unbased |= {m for m in gated if m not in base.get("errors", {}) and _finite(r.get(m))}
        if base.get("host") and _host(r) and base["host"] != _host(r):
            other_hosts.add((base["host"], _host(r)))
        for t, old in base.get("times", {}).items():
            new = r.get(t)
            if _finite(new) and _finite(old) and old > 0 and new / old > TIME_WARN_RATIO:
                warnings.append(f"{cid}: {t} {new:.3g} s is {new / old:.2f}x the baseline's {old:.3g} s")
    for m in sorted(ungated):
        warnings.append(f"the baseline holds {m}, which the registry no longer gates (results/metrics.py): not "
                        "checked; remake the baseline")
    for m in sorted(unbased):
        warnings.append(f"the registry gates {m}, but the baseline has no value of it for some cells: not "
                        "checked there; remake the baseline (`penumbra baseline`)")
    for old_host, new_host in sorted(other_hosts):
        warnings.insert(0, f"times compared across hosts: the baseline's from {old_host}, this run's from {new_host} "
                           "(errors are compared as usual; time ratios across machines mean little)")
    return failures, warnings
