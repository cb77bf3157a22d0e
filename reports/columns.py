"""What every part of the report reads from a record the same way: the
headline error and its fallback, the truth's noise, and a name as part of a
file name in the report folder."""

from __future__ import annotations

import numpy as np
import pandas as pd

HEADLINE_ERROR = "rmse_radiance_truth"  # the report's headline error; falls back to exact where there is no truth
EXACT_ERROR = "rmse_radiance_exact"  # ... that fallback: radiance RMSE against exact clipping
ERROR_VIS = "rmse_visibility_exact"  # beside it in every table (noise-free; the error the claims judge on)
FLOOR = 1e-12  # errors of exact methods against exact clipping are 0: drawn at this floor on log axes
SPEEDUP_ERROR = "rmse_radiance_exact"  # noise-free: the path tracer's error against exact is its true error
SPEEDUP_BASE = "path_traced"  # the truth's own estimator at low spp: the curve every method must beat
RESOLVE_FACTOR = 3.0  # an error within this factor of the truth's noise RMSE is marked: the truth cannot resolve it
UNRESOLVED = "†"


def file_part(name: str) -> str:
    """A scene name as part of a file name in the report folder: never a
    path, never too long (``infra.paths.safe_name``: a long name is
    shortened with a hash)."""
    from infra.paths import safe_name

    return safe_name(name)


def error_column(df: pd.DataFrame) -> str:
    """The report's headline error: ``HEADLINE_ERROR`` where any cell has it,
    else radiance RMSE against exact clipping (a store run without a truth)."""
    return HEADLINE_ERROR if HEADLINE_ERROR in df and df[HEADLINE_ERROR].notna().any() else EXACT_ERROR


def scene_error(g: pd.DataFrame, err: str) -> str:
    """The error a scene's plots and images use: the headline error, or,
    for a scene run without a truth, radiance RMSE against exact clipping."""
    return err if err in g and g[err].notna().any() else EXACT_ERROR


def noise_rmse(r) -> float | None:
    """The truth's noise RMSE (radiance) of a record's scene; None where it has no truth."""
    noise = r.get("truth_noise_mse_radiance")
    return float(np.sqrt(noise)) if isinstance(noise, (int, float)) and np.isfinite(noise) and noise >= 0 else None
