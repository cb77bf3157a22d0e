"""A dependency-free progress bar on stderr with the current item and an ETA."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, total: float, label: str = "", stream=None, enabled: bool | None = None):
        self.total = max(float(total), 1e-12)
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.start = time.perf_counter()
        self.done = 0.0
        self.item = ""
        self._last = 0.0
        self._last_item = None

    def update(self, done: float | None = None, item: str | None = None, advance: float = 0.0) -> None:
        self.done = self.done + advance if done is None else done
        if item is not None:
            self.item = item
        now = time.perf_counter()
        if not self.enabled and item is not None and item != self._last_item:
            # Not a terminal (CI, a log file): one line per new item instead of redraws.
            self._last_item = item
            self.stream.write(f"{self.label} {self.done:g}/{self.total:g} {item}\n")
            self.stream.flush()
        if self.enabled and (now - self._last > 0.1 or self.done >= self.total):
            self._last = now
            self._draw(now)

    def _draw(self, now: float) -> None:
        frac = min(1.0, self.done / self.total)
        elapsed = now - self.start
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        bar = "#" * int(frac * 24)
        eta_s = f"{eta:5.0f}s" if eta == eta else "    ?s"
        self.stream.write(f"\r{self.label} [{bar:<24}] {frac * 100:5.1f}% eta {eta_s} {self.item[:48]:<48}")
        self.stream.flush()

    def close(self, message: str = "") -> None:
        if self.enabled:
            self._draw(time.perf_counter())
            self.stream.write("\n")
        if message:
            self.stream.write(message + "\n")
        self.stream.flush()
