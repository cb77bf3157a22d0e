"""Accuracy regression tracking: ``baseline`` stores a run's errors (never
times); ``check`` fails when a cell's error rose beyond its tolerance or a
cell is missing, and only warns about times (ratios; these machines are
noisy).

A cell is identified by scene name, image size, method and the parameters
the matrix file sets (defaults left out), not by the record key: the key
holds the method's source hash, and a baseline must survive code changes,
new parameters included; a changed default shows as a changed error. The tolerance of each error is relative
(``rel_tol``) with a floor at the truth's noise: a rise smaller than
``noise_sigmas`` standard errors of the truth cannot fail."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from methods.atomic import write_json
from .store import load_table

CHECKED = ("rmse_radiance_truth", "rmse_visibility_exact", "rmse_radiance_exact", "mae_visibility_exact")
DEFAULT_REL_TOL = 0.05
NOISE_SIGMAS = 3.0
TIME_WARN_RATIO = 1.5


def cell_id(r) -> str:
    size = r["image_size"]
    given = r.get("given_params")
    params = given if isinstance(given, dict) else r["params"]
    return f"{r['scene']}@{size[0]}x{size[1]} {r['method']} {json.dumps(params, sort_keys=True)}"


def make_baseline(results: Path, out: Path, rel_tol: float = DEFAULT_REL_TOL) -> dict:
    df = load_table(results)
    cells = {}
    for _, r in df.iterrows():
        entry = {"scene_hash": r["scene_hash"], "reason": r.get("reason") if isinstance(r.get("reason"), str) else None,
                 "errors": {}, "times": {}}
        for m in CHECKED:
            v = r.get(m)
            if v is not None and v == v:
                entry["errors"][m] = float(v)
        noise = r.get("truth_noise_mse_radiance")
        entry["truth_noise_rmse_radiance"] = float(np.sqrt(noise)) if noise is not None and noise == noise else 0.0
        for t in ("build_seconds", "render_seconds"):
            v = r.get(t)
            if v is not None and v == v:
                entry["times"][t] = float(v)
        cells[cell_id(r)] = entry
    baseline = {"rel_tol": rel_tol, "noise_sigmas": NOISE_SIGMAS, "checked": list(CHECKED), "cells": cells}
    write_json(out, baseline)
    return baseline


def check(results: Path, baseline_file: Path) -> tuple[list[str], list[str]]:
    """Returns (failures, warnings)."""
    baseline = json.loads(Path(baseline_file).read_text())
    df = load_table(results)
    run = {cell_id(r): r for _, r in df.iterrows()}
    rel = baseline.get("rel_tol", DEFAULT_REL_TOL)
    sig = baseline.get("noise_sigmas", NOISE_SIGMAS)
    failures, warnings = [], []
    for cid, base in baseline["cells"].items():
        r = run.get(cid)
        if r is None:
            failures.append(f"missing from the run: {cid}")
            continue
        if r["scene_hash"] != base["scene_hash"]:
            failures.append(f"scene changed since the baseline (hash differs): {cid}")
            continue
        for m, old in base["errors"].items():
            new = r.get(m)
            if new is None or new != new:
                failures.append(f"{cid}: {m} missing (baseline {old:.4g})")
                continue
            # the truth's noise bounds how much a truth-based error can move by chance
            noise = base.get("truth_noise_rmse_radiance", 0.0) if m.endswith("_truth") else 0.0
            allowed = old * (1 + rel) + sig * noise + 1e-12
            if new > allowed:
                failures.append(f"{cid}: {m} rose from {old:.4g} to {new:.4g} (allowed {allowed:.4g})")
        for t, old in base["times"].items():
            new = r.get(t)
            if new is not None and old > 0 and new / old > TIME_WARN_RATIO:
                warnings.append(f"{cid}: {t} {new:.3g} s is {new / old:.2f}x the baseline's {old:.3g} s")
    return failures, warnings
