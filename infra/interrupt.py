"""Ctrl-C that arrives while Dr.Jit traces a symbolic loop or conditional
reaches Python as a ``RuntimeError`` ("dr.while_loop(): encountered an
exception") whose cause is the ``KeyboardInterrupt``: left alone, an
interrupted run would end as a crash (exit 1 and a traceback) instead of
keeping its finished cells and exiting 130."""

from __future__ import annotations


def interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was caused by, a ``KeyboardInterrupt`` (its
    ``__cause__`` / ``__context__`` chain, as Dr.Jit chains it)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False
