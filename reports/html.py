"""``index.html``: the report's sections (``reports.section``) as one
self-contained page.

No network: the CSS and the script are inline, the images are PNG files
beside the page, referenced by relative paths, so the page reads from
``file://`` without a server. The sections come in the order of the list
(``reports.sections.SECTIONS``), the table of contents from its top level;
a scene's section adds its images block (``images_block``): its images at
full resolution (shown pixelated at >= 256 CSS px), a slider and a toggle
that flip between a method and the truth, zoomed crops of the penumbra,
error maps on one log scale with a colour bar, and FLIP maps.

The script (small, no library) sorts a table by a clicked header (cells
with ``data-sort`` numerically, the others as text), flips a section's
images to the truth, and drives the comparison slider."""

from __future__ import annotations

import html
import math
import re
from pathlib import Path

from results.image_metrics import FLIP_PPD
from infra.atomic import write_bytes
from reports.section import Section, unique_ids
from reports.table import fmt

FLIP_PPD_TEXT = f"{FLIP_PPD:.2f} pixels per degree"

MIN_DISPLAY_PX = 256  # the smallest an image is shown on the page, in CSS pixels
VERDICT_CLASS = {"confirmed": "v-confirmed", "refuted": "v-refuted", "inconclusive": "v-inconclusive",
                 "not measured": "v-not-measured"}

CSS = """
:root { --fg: #1d1d1f; --muted: #5f6368; --line: #d9dce1; --bg-alt: #f5f6f8; --accent: #1a56a8; }
* { box-sizing: border-box; }
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; color: var(--fg);
       margin: 0; padding: 0 1.5rem 4rem; max-width: 1500px; }
h1 { font-size: 1.6rem; margin: 1.2rem 0 0.4rem; }
h2 { font-size: 1.3rem; margin: 2.2rem 0 0.6rem; padding-top: 0.6rem; border-top: 2px solid var(--line); }
h3 { font-size: 1.05rem; margin: 1.4rem 0 0.4rem; }
p, li { max-width: 110ch; }
.muted { color: var(--muted); }
nav.toc { font-size: 0.9rem; columns: 4 14rem; background: var(--bg-alt); padding: 0.6rem 1rem; border-radius: 6px; }
nav.toc a { display: block; text-decoration: none; color: var(--accent); }
code { font: 0.9em ui-monospace, "DejaVu Sans Mono", monospace; background: var(--bg-alt); padding: 0 0.2em; }
.table-wrap { overflow-x: auto; margin: 0.4rem 0 1rem; }
table.sortable { border-collapse: collapse; font-size: 12.5px; }
table.sortable caption { text-align: left; font-weight: 600; padding: 0.2rem 0; }
table.sortable th, table.sortable td { border: 1px solid var(--line); padding: 2px 6px; vertical-align: top; }
table.sortable th { background: var(--bg-alt); cursor: pointer; user-select: none; position: sticky; top: 0;
                    white-space: nowrap; }
table.sortable th.sorted-asc::after { content: " \\25B2"; font-size: 0.7em; }
table.sortable th.sorted-desc::after { content: " \\25BC"; font-size: 0.7em; }
table.sortable td[data-sort] { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
table.sortable tbody tr:nth-child(even) { background: #fafbfc; }
.verdict { display: inline-block; padding: 0 0.45em; border-radius: 4px; font-weight: 600; white-space: nowrap; }
.v-confirmed { background: #d7f0dc; color: #125a25; }
.v-refuted { background: #fadbd8; color: #8a1c12; }
.v-inconclusive { background: #fdf0c9; color: #6b4e00; }
.v-not-measured { background: #e8e8e8; color: #444; }
details > summary { cursor: pointer; color: var(--accent); }
pre.numbers { max-height: 22rem; overflow: auto; background: var(--bg-alt); padding: 0.5rem; font-size: 11.5px;
              white-space: pre-wrap; }
.tiles { display: flex; flex-wrap: wrap; gap: 12px; align-items: flex-start; }
figure { margin: 0; }
figure figcaption { font-size: 12px; max-width: 100%; overflow-wrap: anywhere; }
figure.tile figcaption { width: var(--w); }
img.px { image-rendering: pixelated; image-rendering: crisp-edges; display: block; background: #000; }
.crop { position: relative; overflow: hidden; border: 1px solid var(--line); }
.crop img { position: absolute; max-width: none; }
.compare { position: relative; display: inline-block; }
.compare img.over { position: absolute; left: 0; top: 0; }
.compare-controls { display: flex; gap: 1rem; align-items: center; margin: 0.3rem 0; flex-wrap: wrap; }
.compare-controls input[type=range] { width: 20rem; }
.compare-controls select { max-width: 44rem; }
.flip-label { font-weight: 600; }
img.plot { max-width: 100%; height: auto; display: block; }
.plots { display: flex; flex-wrap: wrap; gap: 10px; }
.flip-slot { border: 1px dashed var(--line); padding: 0.4rem 0.6rem; color: var(--muted); }
"""

SCRIPT = """
(function () {
  'use strict';
  function sortValue(td) {
    if (!td) return null;
    if (td.hasAttribute('data-sort')) return parseFloat(td.getAttribute('data-sort'));
    return td.textContent.trim();
  }
  function compare(a, b) {
    var ea = a === null || a === '', eb = b === null || b === '';
    if (ea || eb) return ea === eb ? 0 : (ea ? 1 : -1);   // empty cells last either way
    if (typeof a === 'number' && typeof b === 'number') return a - b;
    return String(a).localeCompare(String(b), undefined, {numeric: true});
  }
  document.querySelectorAll('table.sortable').forEach(function (table) {
    var heads = table.tHead ? table.tHead.rows[0].cells : [];
    Array.prototype.forEach.call(heads, function (th, col) {
      th.addEventListener('click', function () {
        var body = table.tBodies[0];
        var rows = Array.prototype.slice.call(body.rows);
        var desc = th.classList.contains('sorted-asc');
        Array.prototype.forEach.call(heads, function (h) { h.classList.remove('sorted-asc', 'sorted-desc'); });
        th.classList.add(desc ? 'sorted-desc' : 'sorted-asc');
        rows = rows.map(function (r, i) { return [sortValue(r.cells[col]), i, r]; });
        rows.sort(function (x, y) {
          var c = compare(x[0], y[0]);
          if (x[0] === null || x[0] === '' || y[0] === null || y[0] === '') return c || x[1] - y[1];
          return (desc ? -c : c) || x[1] - y[1];
        });
        rows.forEach(function (r) { body.appendChild(r[2]); });
      });
    });
  });
  // a section's toggle: every method image (tiles and crops) shows the truth while it is checked
  document.querySelectorAll('input.flip').forEach(function (box) {
    box.addEventListener('change', function () {
      var section = box.closest('section');
      section.querySelectorAll('img[data-truth]').forEach(function (img) {
        img.src = box.checked ? img.getAttribute('data-truth') : img.getAttribute('data-own');
      });
      section.querySelectorAll('.flip-state').forEach(function (s) {
        s.textContent = box.checked ? 'showing the truth' : 'showing each method';
      });
    });
  });
  // the comparison: the truth over the chosen method, revealed left of the slider
  document.querySelectorAll('.compare-block').forEach(function (block) {
    var over = block.querySelector('img.over'), under = block.querySelector('img.under');
    var range = block.querySelector('input[type=range]'), pick = block.querySelector('select');
    function clip() { over.style.clipPath = 'inset(0 ' + (100 - range.value) + '% 0 0)'; }
    range.addEventListener('input', clip);
    pick.addEventListener('change', function () { under.src = pick.value; });
    clip();
  });
})();
"""


def esc(x) -> str:
    return html.escape(str(x), quote=True)


def _scale(width: int, height: int) -> int:
    """The integer zoom at which an image is at least MIN_DISPLAY_PX wide and high."""
    return max(1, math.ceil(MIN_DISPLAY_PX / max(1, min(width, height))))


def verdict_badge(v: str) -> str:
    """A claim's verdict as a coloured label."""
    return f'<span class="verdict {VERDICT_CLASS.get(v, "v-not-measured")}">{esc(v)}</span>'


def _tile_img(src: str, truth: str | None, width: int, height: int, scale: int, alt: str, extra: str = "") -> str:
    flip = f' data-own="{esc(src)}" data-truth="{esc(truth)}"' if truth and truth != src else ""
    return (f'<img class="px" src="{esc(src)}" width="{width * scale}" height="{height * scale}" alt="{esc(alt)}"'
            f"{flip}{extra}>")


def _crop(src: str, truth: str | None, images, window: dict, alt: str) -> str:
    z, s = images.zoom, window["size"]
    style = f'style="left:{-window["x"] * z}px;top:{-window["y"] * z}px"'
    img = _tile_img(src, truth, images.width, images.height, z, alt, " " + style)
    return f'<div class="crop" style="width:{s * z}px;height:{s * z}px">{img}</div>'


def _tile_caption(tile: dict, against: str) -> str:
    text = f"<b>{esc(tile['title'])}</b><br>{esc(tile['label'])}"
    if tile.get("error") is not None:
        text += f"<br>rmse vs {esc(against)}: {esc(fmt(tile['error']))}"
    return text


def images_block(images) -> str:
    """Tiles, the comparison slider, penumbra crops, error maps and colour bar."""
    w, h = images.width, images.height
    scale = _scale(w, h)
    anchor = f"{images.scene}-{images.size}"
    reference = "the truth" if images.against == "truth" else "exact clipping (no truth)"
    methods = [t for t in images.tiles if t["key"] != images.against]
    methods = [t for t in methods if t["key"] != "exact"] + [t for t in methods if t["key"] == "exact"]
    out = [f'<h3>Images at full resolution <span class="muted">({w}x{h}, shown at {scale}x, pixelated)</span></h3>',
           '<p class="compare-controls"><label class="flip-label"><input type="checkbox" class="flip"> flip every '
           f'method image to {esc(reference)}</label> <span class="flip-state muted">showing each method'
           "</span></p>",
           '<div class="tiles">']
    for t in images.tiles:
        out.append(f'<figure class="tile" style="--w:{w * scale}px">'
                   + _tile_img(t["image"], images.truth if t["key"] != images.against else None, w, h, scale,
                               f"{images.scene}: {t['title']} {t['label']}")
                   + f"<figcaption>{_tile_caption(t, images.against)}</figcaption></figure>")
    out.append("</div>")
    if methods:
        cscale = scale * 2 if w * scale * 2 <= 1024 else scale
        options = "".join(f'<option value="{esc(t["image"])}">{esc(t["title"])}: {esc(t["label"])}</option>'
                          for t in methods)
        first = methods[0]["image"]
        out.append(f'<h3>Method against {esc(reference)}</h3><div class="compare-block">'
                   f'<div class="compare-controls"><label>method <select aria-label="method">{options}</select></label>'
                   f'<label>{esc(images.against)} on the left &harr; method on the right '
                   f'<input type="range" min="0" max="100" value="50" aria-label="split"></label></div>'
                   f'<div class="compare">'
                   f'<img class="px under" src="{esc(first)}" width="{w * cscale}" height="{h * cscale}" '
                   f'alt="{esc(images.scene)}: the chosen method">'
                   f'<img class="px over" src="{esc(images.truth)}" width="{w * cscale}" height="{h * cscale}" '
                   f'alt="{esc(images.scene)}: {esc(images.against)}"></div></div>')
    if images.windows:
        out.append(f'<div id="crops-{esc(anchor)}">')
        out.append(f"<h3>Crops <span class=\"muted\">(x{images.zoom}, {images.windows[0]['size']}x"
                   f"{images.windows[0]['size']} pixels each; the toggle above flips them too)</span></h3>")
        for win in images.windows:
            out.append(f'<p class="muted">{esc(win["why"])}: x={win["x"]}, y={win["y"]} from the top left, '
                       f'{win["penumbra_pixels"]} penumbra pixels (0 &lt; exact visibility &lt; 1)</p>'
                       '<div class="tiles">')
            for t in images.tiles:
                truth = images.truth if t["key"] != images.against else None
                crop = _crop(t["image"], truth, images, win, f"{images.scene} crop: {t['title']}")
                out.append(f"<figure>{crop}<figcaption><b>{esc(t['title'])}</b></figcaption></figure>")
            out.append("</div>")
        out.append("</div>")
    maps = [t for t in images.tiles if t.get("error_map")]
    if maps:
        sc = images.scale
        floor = "the truth's noise RMSE (errors below it are not resolved)" if sc.low_is_noise else \
            "1/1000 of the top"
        out.append(f"<h3>Error maps <span class=\"muted\">(|radiance &minus; {esc(images.against)}|, mean over RGB, "
                   f"one log scale for every method of the scene: {esc(fmt(sc.low))} to {esc(fmt(sc.high))}; the "
                   f"bottom is {esc(floor)}, the top the largest 99.9th percentile; grey: no surface)</span></h3>"
                   f'<img class="plot" src="{esc(images.colour_bar)}" alt="colour bar of the error maps" '
                   'width="512">'
                   '<div class="tiles">')
        for t in maps:
            out.append(f'<figure class="tile" style="--w:{w * scale}px">'
                       + _tile_img(t["error_map"], None, w, h, scale, f"{images.scene}: error map of {t['title']}")
                       + f"<figcaption><b>{esc(t['title'])}</b><br>{esc(t['label'])}</figcaption></figure>")
        out.append("</div>")
    if images.flip:
        out.append(f'<h3>FLIP error maps <span class="muted">(LDR-FLIP of the tone-mapped images against '
                   f'{esc(images.against)}, at its exposure, {FLIP_PPD_TEXT}; magma from 0, black, to 1; the mean '
                   'over the surface beside each; grey: no surface)</span></h3><div class="tiles">' + "".join(
            f'<figure class="tile" style="--w:{w * scale}px">'
            + _tile_img(f["image"], None, w, h, scale, f"{images.scene}: FLIP map of {f['key']}")
            + f"<figcaption><b>{esc(f['key'])}</b><br>{esc(f.get('label', ''))}<br>mean FLIP "
            f"{esc(fmt(f.get('mean')))}</figcaption></figure>"
            for f in images.flip) + "</div>")
    return f'<div id="images-{esc(anchor)}">' + "".join(out) + "</div>"


def _inline(text: str) -> str:
    """One paragraph of a section's small Markdown as HTML: escaped first,
    then `code`, [links](to relative files), **bold** and *italic*."""
    parts = esc(text).split("`")
    out = []
    for i, p in enumerate(parts):
        if i % 2:
            out.append(f"<code>{p}</code>")
            continue
        p = re.sub(r"\[([^\]]+)\]\(([A-Za-z0-9._/#-]+)\)", r'<a href="\2">\1</a>', p)
        p = re.sub(r"\*\*(\S(?:.*?\S)?)\*\*", r"<b>\1</b>", p)
        p = re.sub(r"(?<![*\w])\*(\S(?:.*?\S)?)\*(?![*\w])", r"<i>\1</i>", p)
        out.append(p)
    return "".join(out)


def text_html(text: str) -> str:
    """A section's text (``Section.text``): blank-line separated paragraphs,
    a block of ``- `` lines as a list."""
    out = []
    for block in re.split(r"\n\s*\n", text.strip()):
        lines = [line for line in block.split("\n") if line.strip()]
        if not lines:
            continue
        if all(line.startswith("- ") for line in lines):
            out.append("<ul>" + "".join(f"<li>{_inline(line[2:])}</li>" for line in lines) + "</ul>")
        else:
            out.append(f"<p>{_inline(' '.join(lines))}</p>")
    return "".join(out)


def section_html(s: Section, level: int = 2) -> str:
    """One section as ``<section id>``: its title (or, folded, a
    ``<details>`` summary), text, HTML block, tables, figures, children."""
    parts = [text_html(s.text) if s.text else "", s.html]
    parts += [table.html(caption=caption) for caption, table in s.tables]
    if s.figures:
        parts.append('<div class="plots">' + "".join(
            f'<img class="plot" src="{esc(f.file)}" alt="{esc(f.caption or f.file)}">' for f in s.figures) + "</div>")
    parts += [section_html(c, min(level + 1, 6)) for c in s.children]
    if s.fold:
        return (f'<section id="{esc(s.id)}"><details><summary><b>{esc(s.title)}</b></summary>' + "".join(parts)
                + "</details></section>")
    return f'<section id="{esc(s.id)}"><h{level}>{esc(s.title)}</h{level}>' + "".join(parts) + "</section>"


def write_page(path: Path, title: str, intro: str, sections: list[Section]) -> None:
    """``index.html``: the title, the intro (a section's small Markdown), a
    table of contents of the top-level sections, then every section."""
    unique_ids(sections)
    toc = "".join(f'<a href="#{esc(s.id)}">{esc(s.title)}</a>' for s in sections)
    body = [f"<h1>{esc(title)}</h1>", text_html(intro),
            '<p class="muted">Click a column header to sort a table by it.</p>',
            f'<nav class="toc">{toc}</nav>'] + [section_html(s) for s in sections]
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><link rel=\"icon\" href=\"data:,\"><style>{CSS}</style></head><body>"
            + "\n".join(body) + f"<script>{SCRIPT}</script></body></html>\n")
    write_bytes(path, page.encode("utf-8"))
