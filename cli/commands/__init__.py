"""One module per ``penumbra`` command (asv's ``commands/``), each with its
options beside its body:

- ``NAME``: the command as typed;
- ``add_parser(sub)``: its sub-parser and options, ending in
  ``p.set_defaults(func=run)``;
- ``run(args) -> int``: the command, returning the exit code;
- optionally ``MITSUBA = True`` (the Mitsuba variant is checked before any
  work) and ``INTERRUPTED`` (what Ctrl-C leaves, when not "finished results
  are kept").

A new command is a new module here and its name in ``COMMANDS`` (the order
``penumbra --help`` lists them in). Heavy imports stay inside ``run``, so
that ``--help`` and the light commands start fast."""

from __future__ import annotations

import importlib

COMMANDS = ("render", "render_scenes", "reference", "run", "metrics", "report", "baseline", "check", "stability",
            "methods", "check_scene", "study")


def modules() -> dict:
    """The command modules by the command's name, in ``COMMANDS`` order."""
    found = [importlib.import_module(f"{__name__}.{name}") for name in COMMANDS]
    return {m.NAME: m for m in found}
