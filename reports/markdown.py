"""``index.md``: the report's sections (``reports.section``) as Markdown,
for diffs and scripts. Names copied into the report are escaped
(``md_escape``); the report's own small Markdown (code, bold, links) is
kept as written."""

from __future__ import annotations

from reports.section import Section, unique_ids
from reports.table import md_escape


def text_markdown(text: str) -> str:
    """A section's text with each line escaped (its line breaks kept: paragraphs and list items)."""
    return "\n".join(md_escape(line) for line in text.split("\n"))


def section_markdown(s: Section, level: int = 2) -> str:
    """One section and its children: a heading of ``level``, its text, its
    Markdown block, its tables (each after its caption), its figures as
    images."""
    out = [f"\n{'#' * level} {md_escape(s.title)}\n"]
    if s.text:
        out.append("\n" + text_markdown(s.text) + "\n")
    if s.markdown:
        out.append("\n" + s.markdown + "\n")
    for caption, table in s.tables:
        out.append((f"\n{md_escape(caption)}\n" if caption else "") + "\n" + table.markdown())
    for f in s.figures:
        out.append(f"\n![{md_escape(f.caption or f.file)}]({f.file})\n")
    out += [section_markdown(c, min(level + 1, 6)) for c in s.children]
    return "".join(out)


def report_markdown(title: str, intro: str, sections: list[Section]) -> str:
    """The whole ``index.md``: the title, the intro paragraphs, every section."""
    unique_ids(sections)
    return f"# {md_escape(title)}\n" + (f"\n{text_markdown(intro)}\n" if intro else "") + \
        "".join(section_markdown(s) for s in sections)
