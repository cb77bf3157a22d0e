"""A dependency-free progress display on stderr: done/total, elapsed time,
ETA and the current item (the cell, scene or case in progress).

- On a terminal: one line redrawn in place (a bar), at most 10 times a
  second, cut to the terminal's width.
- Elsewhere (a CI log, a file): plain lines, never a carriage return: one
  per new item, and, for progress without items (a truth render), one per
  tenth of the total. Items marked ``transient`` (what is running now) are
  shown on a terminal only, so a log holds one line per finished step.

The ETA is the time left at the rate of the work measured so far:
``elapsed * (total - done) / (done - free)``, where ``free`` is progress
that cost nothing in this run (cells recorded before, skipped): counting
those would make the rate look far higher than it is. No tqdm or rich:
this is all the suite needs, and it must behave the same in a Dask client
and in a plain process."""

from __future__ import annotations

import shutil
import sys
import time

BAR_WIDTH = 20
REDRAW_S = 0.1


def eta_seconds(done: float, total: float, elapsed: float, free: float = 0.0) -> float | None:
    """Seconds left at the rate so far; None until some measured work is done."""
    if done >= total:
        return 0.0
    worked = done - free
    if worked <= 0 or elapsed <= 0:
        return None
    return max(0.0, total - done) * elapsed / worked


def format_duration(seconds: float | None) -> str:
    """``"42s"``, ``"3m05s"``, ``"2h07m"``; ``"?"`` when unknown."""
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(round(seconds))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


class Progress:
    """``total`` steps (cells, scenes) counted as ``"3/13 cells"`` when
    ``unit`` is given, else shown as a percentage (a fraction of a render)."""

    def __init__(self, total: float, label: str = "", stream=None, enabled: bool | None = None, unit: str | None = None,
                 clock=time.perf_counter):
        self.total = max(float(total), 1e-12)
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        self.terminal = _isatty(self.stream) if enabled is None else enabled
        self.clock = clock
        self.start = clock()
        self.done = 0.0
        self.free = 0.0
        self.item = ""
        self._last_draw = float("-inf")
        self._last_item = None
        self._last_tenth = 0

    def update(self, done: float | None = None, item: str | None = None, advance: float = 0.0, free: bool = False,
               transient: bool = False) -> None:
        """Set (``done``) or advance the count; ``free``: the step cost
        nothing in this run (kept out of the ETA's rate); ``item``: what is
        being worked on now (``transient``: on a terminal only)."""
        before = self.done
        self.done = self.done + advance if done is None else float(done)
        if free:
            self.free += self.done - before
        if item is not None:
            self.item = item
        now = self.clock()
        if self.terminal:
            if now - self._last_draw >= REDRAW_S or self.done >= self.total:
                self._last_draw = now
                self.stream.write("\r" + self._fit(self.line(now)))
                self.stream.flush()
            return
        tenth = int(10 * min(1.0, self.done / self.total))
        new_item = item is not None and not transient and item != self._last_item
        if new_item or (self.unit is None and tenth > self._last_tenth):
            if new_item:
                self._last_item = item
            self._last_tenth = tenth
            self.stream.write(self.line(now, item if new_item else "") + "\n")
            self.stream.flush()

    def line(self, now: float | None = None, item: str | None = None) -> str:
        """One status line: label, bar (terminal only), count, elapsed, ETA, item."""
        now = self.clock() if now is None else now
        elapsed = now - self.start
        frac = min(1.0, self.done / self.total)
        count = f"{self.done:g}/{self.total:g} {self.unit}" if self.unit else f"{frac * 100:.0f}%"
        bar = f" [{'#' * int(frac * BAR_WIDTH):<{BAR_WIDTH}}]" if self.terminal else ""
        eta = eta_seconds(self.done, self.total, elapsed, self.free)
        item = self.item if item is None else item
        return (f"{self.label}{bar} {count}, {format_duration(elapsed)} elapsed, ETA {format_duration(eta)}"
                + (f": {item}" if item else ""))

    def _fit(self, text: str) -> str:
        width = max(20, shutil.get_terminal_size((100, 24)).columns - 1)
        return text[:width].ljust(width)

    def close(self, message: str = "") -> None:
        now = self.clock()
        if self.terminal:
            self.stream.write("\r" + self._fit(self.line(now)) + "\n")
        else:
            count = f" {self.done:g}/{self.total:g} {self.unit}" if self.unit else ""
            self.stream.write(f"{self.label}: finished{count} in {format_duration(now - self.start)}\n")
        if message:
            self.stream.write(message + "\n")
        self.stream.flush()


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # a closed or file-like stream without a terminal
        return False
