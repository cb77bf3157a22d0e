"""One section of the report as data: ``index.md`` and ``index.html`` both
render the same list of these, so a section's title and text are typed once,
and a new section is one builder that returns a ``Section`` (or ``None``
where the store holds nothing for it)."""

from __future__ import annotations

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
    a report; ``text``: Markdown paragraphs (the report's own words, not
    escaped again); ``tables``: (caption, table) pairs, shown in order;
    ``figures``: shown after the tables."""

    id: str
    title: str
    text: str = ""
    tables: list[tuple[str, Table]] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)

    def __post_init__(self):
        if not self.id or not all(c.isalnum() or c in "-_" for c in self.id):
            raise ValueError(f"section id {self.id!r}: letters, digits, '-' and '_' only (it is an HTML anchor)")
        if not self.title.strip():
            raise ValueError(f"section {self.id!r} has no title")
