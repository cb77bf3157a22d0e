"""``penumbra study NAME``: one registered study (``bench.studies``), its
table to stdout and, optionally, to CSV and JSON."""

from __future__ import annotations

from bench.studies.command import add_parser, run  # noqa: F401  (the command's two entry points)

NAME = "study"
