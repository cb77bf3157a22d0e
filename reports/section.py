"""One section of the report as data: ``index.md`` (``reports.markdown``)
and ``index.html`` (``reports.html``) both render the same list of these,
so a section's title and text are typed once, and a new section is one
builder that returns a ``Section`` (or ``None`` where the store holds
nothing for it): ``reports.sections``."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from reports.table import Table


@dataclass(frozen=True)
class Figure:
    """An image file written into the report folder, by its name there."""

    file: str
    caption: str = ""


@dataclass
class Section:
    """``id``: the HTML anchor (and the table of contents' link), unique in
    a report; ``text``: paragraphs (blank-line separated; a line starting
    ``- `` is a list item) in a small Markdown: `code`, **bold**, *italic*
    and [links](to-a-relative-file); raw, not escaped: each renderer escapes
    it (names copied in stay text); ``tables``: (caption, table) pairs,
    shown in order; ``figures``: shown after the tables; ``children``:
    sections within it, one heading level down, after its figures.

    Two fields are for one renderer each: ``html``, a richer block for the
    page (built from escaped parts, e.g. a scene's images with their slider
    and crops), and ``markdown``, what ``index.md`` shows in its place (e.g.
    the same images as one grid PNG); both come right after the text.
    ``fold``: the page shows the section folded (its title as the summary of
    a ``<details>``); ``index.md`` shows it as any other."""

    id: str
    title: str
    text: str = ""
    tables: list[tuple[str, Table]] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)
    children: list["Section"] = field(default_factory=list)
    html: str = ""
    markdown: str = ""
    fold: bool = False

    def __post_init__(self):
        if not self.id or not all(c.isalnum() or c in "-_" for c in self.id):
            raise ValueError(f"section id {self.id!r}: letters, digits, '-' and '_' only (it is an HTML anchor)")
        if not self.title.strip():
            raise ValueError(f"section {self.id!r} has no title")


def anchor(prefix: str, name: str) -> str:
    """An id for a section named after data (a scene, a method): ``prefix-``
    and the name with every character other than letters, digits, ``-`` and
    ``_`` as ``_``. Distinct names can meet in one anchor; ``unique_ids``
    refuses a report where they do."""
    return f"{prefix}-{re.sub(r'[^A-Za-z0-9_-]', '_', str(name))}"


def walk(sections: list[Section]):
    """Every section of the list and, depth first, its children."""
    for s in sections:
        yield s
        yield from walk(s.children)


def unique_ids(sections: list[Section]) -> None:
    """Raises ``ValueError`` naming an id two sections share (the page's links would go to one of them)."""
    seen: dict[str, str] = {}
    for s in walk(sections):
        if s.id in seen:
            raise ValueError(f"sections {seen[s.id]!r} and {s.title!r} share the id {s.id!r}")
        seen[s.id] = s.title
