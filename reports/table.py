"""A table the report writes twice: as Markdown (``index.md``, for diffs)
and as a sortable HTML table (``index.html``). Numbers keep their value
for sorting; what is shown is formatted once, here."""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field

import numpy as np


def fmt(x, digits: int = 3) -> str:
    """A number as table text: integers whole, others to ``digits``
    significant digits; None and non-finite as empty."""
    if x is None or (isinstance(x, (float, np.floating)) and not math.isfinite(float(x))):
        return ""
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return f"{x:.{digits}g}" if abs(x) < 1e4 else f"{x:.3e}"
    return str(x)


def md_escape(text) -> str:
    """Text copied into ``index.md`` (a name, a label, a reason): ``&``, ``<``
    and ``>`` as entities, so that no name is inline HTML in a Markdown
    renderer, ``|`` (and ``\\``, which would cancel its escape) escaped, so
    that no name splits a table cell, and line breaks as spaces. Markdown
    emphasis and links of the report's own text are left alone."""
    text = html.escape(str(text), quote=False).replace("\\", "\\\\").replace("|", "\\|")
    return text.replace("\r", " ").replace("\n", " ")


@dataclass(frozen=True)
class Cell:
    """Text shown, the value it sorts by (a number, or text), and optional
    HTML markup shown on the page instead of the text (built by the caller
    from escaped parts)."""

    text: str
    sort: float | str | None = None
    markup: str | None = None


def cell(x) -> Cell:
    if isinstance(x, Cell):
        return x
    if isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_)):
        value = float(x)
        return Cell(fmt(x), value if math.isfinite(value) else None)
    return Cell("" if x is None else str(x))


@dataclass
class Table:
    header: list[str]
    rows: list[list] = field(default_factory=list)

    def markdown(self) -> str:
        out = ["| " + " | ".join(md_escape(h) for h in self.header) + " |", "|" + "---|" * len(self.header)]
        out += ["| " + " | ".join(md_escape(cell(c).text) for c in r) + " |" for r in self.rows]
        return "\n".join(out) + "\n"

    def html(self, caption: str = "") -> str:
        """A ``<table class="sortable">``: the page's script sorts it by a
        clicked column, numerically where a cell has ``data-sort``."""
        head = "".join(f'<th scope="col" title="sort by {html.escape(h)}">{html.escape(h)}</th>'
                       for h in self.header)
        body = []
        for r in self.rows:
            tds = []
            for c in map(cell, r):
                attr = f' data-sort="{c.sort!r}"' if isinstance(c.sort, float) else ""
                tds.append(f"<td{attr}>{c.markup if c.markup is not None else html.escape(c.text)}</td>")
            body.append("<tr>" + "".join(tds) + "</tr>")
        cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
        return (f'<div class="table-wrap"><table class="sortable">{cap}<thead><tr>{head}</tr></thead>'
                f"<tbody>{''.join(body)}</tbody></table></div>")
