"""The report's section "The report's claims in our numbers": one Markdown
table of the entries ``evaluate`` returns."""

from __future__ import annotations

from .records import RMSE_VISIBILITY_EXACT
from .verdicts import VERDICTS

TEXT_ITEMS = 6  # groups shown per claim in the markdown table; claims.json has them all


def numbers_text(value) -> str:
    """A claim's numbers as compact cell text: a group's name in italics,
    floats to 3 digits, lists of groups cut after ``TEXT_ITEMS``."""
    if isinstance(value, dict):
        head = f"*{value['group']}*: " if "group" in value else ""
        body = ", ".join(f"{k} {numbers_text(v)}" for k, v in value.items() if k not in ("group", "because"))
        return head + body
    if isinstance(value, list):
        if all(not isinstance(v, (dict, list)) for v in value):
            return "[" + ", ".join(numbers_text(v) for v in value) + "]"
        shown = "; ".join(numbers_text(v) for v in value[:TEXT_ITEMS])
        return shown + (f"; ... ({len(value) - TEXT_ITEMS} more in claims.json)" if len(value) > TEXT_ITEMS else "")
    if isinstance(value, float):
        return f"{value:.3g}"
    return "n/a" if value is None else str(value)


def _cell(text: str) -> str:
    from reports.table import md_escape

    return md_escape(text)


def claims_markdown(entries: list[dict]) -> str:
    """The section "The report's claims in our numbers": one table."""
    counts = ", ".join(f"{sum(e['verdict'] == v for e in entries)} {v}" for v in VERDICTS)
    rows = ["| # | claim | numbers | rule | verdict |", "|---|---|---|---|---|"]
    for e in entries:
        rows.append("| " + " | ".join(_cell(x) for x in (
            str(e["id"]), f"\"{e['claim']}\" ({e['source']})" + (f" Read as: {e['reading']}" if e.get("reading") else ""),
            numbers_text(e["numbers"]) or "none", e["rule"], f"**{e['verdict']}**: {e['why']}")) + " |")
    return ("## The report's claims in our numbers\n\nEach claim of the report, measured in this store and judged "
            f"by the rule beside it ({counts}); the same in [claims.json](claims.json). Errors are "
            f"`{RMSE_VISIBILITY_EXACT}` (noise-free); times are medians of calibrated samples with bootstrap 95% "
            "intervals (bench.timing); the scaling claims (1-4) are decided on the work counts, the time beside "
            "them.\n\n" + "\n".join(rows) + "\n")
