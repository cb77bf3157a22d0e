"""The report's claims, each measured in the stored results and given a
verdict by a stated rule.

``evaluate(cells, setup, paired)`` takes the table ``reports.build`` reads
from a store (one row per recorded cell; ``store_inputs`` adds the hole
errors and returns the interleaved timings ``paired``) and returns one entry
per claim::

    {"id", "claim", "source", "reading", "numbers", "rule", "verdict", "why"}

``claim`` is the seed's own words, quoted; ``reading`` how they are read
(what is measured and why that is what they say); ``numbers`` what the rule
looked at; ``verdict`` one of ``VERDICTS`` and ``why`` what in the numbers
gave it. Verdicts are computed from work counts, times, bytes, errors and the
counts methods record in ``info`` and in their stages' ``detail``, never
from a method's warning text. A claim whose data the store lacks is "not
measured", and ``why`` names what is missing.

Verdicts from intervals: a time is a median of calibrated samples
(``bench.timing``) with a bootstrap 95% interval, and so are ratios and
slopes of times. Confirmed: the whole interval lies inside the claim's band;
refuted: wholly outside; inconclusive otherwise, the interval printed. A
record without samples (a store written before them) has an unknown
interval: inconclusive, never a crash. The scaling claims (1-4) are decided
on the deterministic work counts (``methods.work``; no interval needed) with
the time's interval beside as corroboration; where the two disagree, ``why``
says so and the verdict stays the work counts'. Errors are
``rmse_visibility_exact`` (``RMSE_VISIBILITY_EXACT``: against exact
clipping, noise-free), FLIP against exact for claim 6 (above FLIP's score
for one just-noticeable colour difference), the 99th percentile of the
visibility error for claim 10 (which a one-pixel line at a light-parallel
shadow edge does not move), the error on the hole pixels for claim 11.
Where a claim is tested on several groups (scenes, image sizes, settings)
it is confirmed when every group confirms it and refuted when any group
refutes it; otherwise it is inconclusive. Claim 5 is the exception: the
seed gives one number for its Table 2, so Table 2's sizes are pooled into
one ratio with one interval. Claim 12 says only that artifacts *may*
appear, so there one rising step confirms it.

The package, by idea:

- ``setup``: the methods and scenes measured on (``ClaimSetup``) and the
  report's own setting of its method (``PSM_DEFAULTS``);
- ``records``: record accessors (the table, stages, info, samples, work
  counts, what a store holds beyond its table), shared with the report;
- ``fits``: slopes, rank correlation, ratios and their intervals;
- ``verdicts``: an interval against a band, and groups into one verdict;
- ``registry``: ``@claim(id, words, source, rule)`` and ``evaluate``;
- the judges by subject, each registered beside its thresholds and rule:
  ``scaling`` (1-4), ``speed`` (5, 13), ``resolution`` (6, 7, 12),
  ``limits`` (8, 9), ``hard_cases`` (10, 11);
- ``markdown``: the report's section.

Adding a claim is one decorated judge in one of those files (or a new one
imported below). This package reads the table (and, in ``store_inputs``,
the store's arrays): no method code is imported, nothing is run."""

from . import chebyshev, hard_cases, highlights, limits, resolution, scaling, speed  # noqa: F401 - importing registers the claims
from .fits import TIME_UNKNOWN, loglog_slope, rank_correlation, ratio_of, safe_ratio
from .hard_cases import CROSSED_COLUMN, HOLE_FACTOR
from .markdown import claims_markdown
from .records import (HOLE_COLUMN, MIN_SWEEP, NUMERIC_COLUMNS, RMSE_VISIBILITY_EXACT, SAMPLE_COLUMNS, WORK_COUNTS,
                      fallback_share, prepare, stage_named, stage_work, store_inputs, time_interval, unmatched_share,
                      visibility_ci, visibility_seconds)
from .registry import REGISTRY, Claim, claim, claim_ids, claims, evaluate
from .resolution import FLIP_COLUMN, JND_DELTA_E, OBVIOUS_FLIP
from .setup import (LIGHT_BUFFER, PSM, PSM_DEFAULTS, SETUP, TANAKA_TAKAHASHI, VIEW_INTERPOLATION, ClaimSetup)
from .speed import PSM_LB_RATIO, TABLE2_RATIOS
from .verdicts import (CONFIRMED, INCONCLUSIVE, NOT_MEASURED, REFUTED, VERDICTS, Judgement, in_band,
                       not_measured)

__all__ = ["CONFIRMED", "CROSSED_COLUMN", "Claim", "ClaimSetup", "FLIP_COLUMN", "HOLE_COLUMN", "HOLE_FACTOR",
           "INCONCLUSIVE", "JND_DELTA_E", "Judgement", "LIGHT_BUFFER", "MIN_SWEEP", "NOT_MEASURED", "NUMERIC_COLUMNS",
           "OBVIOUS_FLIP", "PSM", "PSM_DEFAULTS", "PSM_LB_RATIO", "REFUTED", "REGISTRY", "RMSE_VISIBILITY_EXACT",
           "SAMPLE_COLUMNS", "SETUP", "TABLE2_RATIOS", "TANAKA_TAKAHASHI", "TIME_UNKNOWN", "VERDICTS",
           "VIEW_INTERPOLATION", "WORK_COUNTS", "claim", "claim_ids", "claims", "claims_markdown", "evaluate",
           "fallback_share", "in_band", "loglog_slope", "not_measured", "prepare", "rank_correlation", "ratio_of",
           "safe_ratio", "stage_named", "stage_work", "store_inputs", "time_interval", "unmatched_share",
           "visibility_ci", "visibility_seconds"]
