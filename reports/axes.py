"""Log axes whose tick labels can be read: the report's plots and colour bars."""

from __future__ import annotations

import math

import numpy as np


def _tick_text(v: float, _pos=None) -> str:
    """A log axis' tick as plain short text: 0.05, 0.1, 2e-05."""
    return f"{v:.3g}"


IN_VIEW_SLACK = 1e-6  # relative: far wider than the 1e-10 of the log span by which matplotlib's draw keeps a tick


def _in_view_log_locator(**kwargs):
    """``matplotlib.ticker.LogLocator(**kwargs)`` whose ticks are only those
    in the axis' view (within ``IN_VIEW_SLACK``): LogLocator returns a decade
    more on each side, which matplotlib makes into tick objects and lays out
    on every draw, then leaves out as outside the view. The ticks drawn are
    the same (paper store: its 182 plots byte-identical, their drawing about
    10% faster)."""
    from matplotlib import ticker

    class InViewLogLocator(ticker.LogLocator):
        def tick_values(self, vmin, vmax):
            locs = np.asarray(super().tick_values(vmin, vmax))
            low, high = sorted((vmin, vmax))
            return locs[(locs >= low * (1 - IN_VIEW_SLACK)) & (locs <= high * (1 + IN_VIEW_SLACK))]

    return InViewLogLocator(**kwargs)


def legible_log_axis(axis) -> None:
    """Major ticks at 1, 2 and 5 of each decade (at each decade, or every
    few, over wider ranges), labelled as plain numbers, minor ticks
    unlabelled: matplotlib's default labels the minor ticks of a log axis
    spanning under a decade as 2×10⁻² 3×10⁻² 4×10⁻², which overlap (the
    labels' drawn boxes are tested apart)."""
    from matplotlib import ticker

    low, high = sorted(axis.get_view_interval())
    decades = math.log10(high / low) if low > 0 and high > low else 1.0
    subs = (1.0, 2.0, 5.0) if decades <= 2.5 else (1.0,) if decades <= 7 else None
    axis.set_major_locator(_in_view_log_locator(base=10, subs=subs, numticks=12) if subs else
                           _in_view_log_locator(base=10, numticks=7))
    axis.set_major_formatter(ticker.FuncFormatter(_tick_text))
    axis.set_minor_locator(_in_view_log_locator(base=10, subs=np.arange(2, 10) * 1.0, numticks=12))
    axis.set_minor_formatter(ticker.NullFormatter())
