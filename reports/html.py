"""``index.html``: the report as one self-contained page.

No network: the CSS and the script are inline, the images are PNG files
beside the page, referenced by relative paths, so the page reads from
``file://`` without a server. Order: the claims with their verdicts, then
Tables 1 and 2 (and the other tables), then one section per scene with
its images at full resolution (shown pixelated at >= 256 CSS px), a slider
and a toggle that flip between a method and the truth, zoomed crops of
the penumbra, error maps on one log scale with a colour bar, and the plots.

The script (small, no library) sorts a table by a clicked header (cells
with ``data-sort`` numerically, the others as text), flips a section's
images to the truth, and drives the comparison slider."""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

from results.image_metrics import FLIP_PPD
from infra.atomic import write_bytes
from reports.table import Cell, Table, fmt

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


def _verdict(v: str) -> str:
    return f'<span class="verdict {VERDICT_CLASS.get(v, "v-not-measured")}">{esc(v)}</span>'


def claims_section(entries: list[dict]) -> str:
    counts = ", ".join(f"{sum(e['verdict'] == v for e in entries)} {v}" for v in VERDICT_CLASS)
    table = Table(["#", "the report says", "verdict", "why", "rule and numbers"])
    for e in entries:
        reading = f"<p><b>Read as:</b> {esc(e['reading'])}</p>" if e.get("reading") else ""
        detail = (f"<details><summary>rule, numbers</summary>{reading}<p>{esc(e['rule'])}</p>"
                  f"<pre class=\"numbers\">{esc(json.dumps(e['numbers'], indent=1, ensure_ascii=False))}</pre>"
                  "</details>")
        table.rows.append([e["id"], Cell(f"\"{e['claim']}\" ({e['source']})",
                                         markup=f"&ldquo;{esc(e['claim'])}&rdquo; <span class=\"muted\">"
                                                f"({esc(e['source'])})</span>"),
                           Cell(e["verdict"], markup=_verdict(e["verdict"])), e["why"], Cell("", markup=detail)])
    return (f'<h2 id="claims">The report\'s claims in our numbers</h2><p>Each claim of the report, measured in this '
            f"store and judged by a stated rule ({esc(counts)}); the same in <a href=\"claims.json\">claims.json</a>. "
            "Errors are <code>rmse_visibility_exact</code> (noise-free); times are medians of calibrated samples with "
            "bootstrap 95% intervals (bench.timing); the scaling claims (1-4) are decided on the work counts, the "
            "time beside them.</p>" + table.html())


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


def scene_section(s: dict) -> str:
    out = [f'<section id="scene-{esc(s["scene"])}"><h2>{esc(s["scene"])} <span class="muted">({esc(s["size"])})'
           f"</span></h2><p>{esc(s['truth'])}"]
    if s["other_sizes"]:
        out.append(f" Also run at {esc(', '.join(s['other_sizes']))}: see Table 2.")
    out.append("</p>")
    for line in s["not_applicable"]:
        out.append(f'<p class="muted">not applicable: {esc(line)}</p>')
    if s["images"] is not None:
        out.append(images_block(s["images"]))
    else:
        out.append('<p class="muted">No stored reference images for this scene: images left out.</p>')
    if s["plots"]:
        out.append('<h3>Error against time</h3><div class="plots">' + "".join(
            f'<img class="plot" src="{esc(f)}" alt="{esc(s["scene"])}: error against {esc(what)}">'
            for what, f in s["plots"]) + "</div>")
    if s["convergence"]:
        out.append("<details><summary>convergence plots (error against each method's quality parameter)"
                   '</summary><div class="plots">' + "".join(
                       f'<img class="plot" src="{esc(f)}" alt="{esc(s["scene"])}: convergence of {esc(m)}">'
                       for m, f in s["convergence"]) + "</div></details>")
    if s["cells"] is not None:
        out.append("<h3>Cells</h3>" + s["cells"].html())
    return "".join(out) + "</section>"


def write_page(path: Path, *, title: str, store_state: list[str], lede: str, claims: list[dict],
               failures: Table | None, resolve: Table | None, resolve_text: str, table1: list[dict],
               table2: list[tuple[str, Table]], speed: Table | None, speed_text: str, matching: Table | None,
               matching_text: str, sections: list[dict], summary: str | None, quality: dict,
               quality_source: str, rates: Table | None = None, rates_text: str = "") -> None:
    def md_text(text: str) -> str:
        """Backquoted names of the Markdown texts as <code> on the page."""
        parts = esc(text).split("`")
        return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))

    toc = ['<a href="#claims">The report\'s claims</a>', '<a href="#table1">Table 1: stages</a>',
           '<a href="#table2">Table 2: image size</a>', '<a href="#more-tables">Other tables</a>']
    toc += [f'<a href="#scene-{esc(s["scene"])}">{esc(s["scene"])} ({esc(s["size"])})</a>' for s in sections]
    body = [f"<h1>{esc(title)}</h1>"] + [f"<p><b>{esc(line)}</b></p>" for line in store_state] + \
        [f"<p>{md_text(lede)}</p>",
         "<p class=\"muted\">Each method's quality parameter (" + esc(quality_source) + "): " +
         esc(", ".join(f"{m} {q or '(none)'}" for m, q in sorted(quality.items()))) +
         ". Settings are listed in its numeric order; click a column header to sort a table by it. Also: "
         '<a href="index.md">index.md</a>, <a href="table1_stages.csv">table1_stages.csv</a>, '
         '<a href="table2_sizes.csv">table2_sizes.csv</a>, <a href="rates.csv">rates.csv</a>, '
         '<a href="claims.json">claims.json</a>.</p>',
         '<nav class="toc">' + "".join(toc) + "</nav>"]
    if failures is not None:
        body.append("<h2 id=\"failed\">Failed cells (not scored)</h2>" + failures.html())
    body.append(claims_section(claims))
    body.append('<h2 id="table1">Table 1: time and memory per stage</h2><p>Per method, every scene and setting: '
                "only the stages the method has. Times are warm medians (s); bytes are what the build keeps. "
                "Beside them, machine-independent work counts of each cell's build + render: Mitsuba rays, pair "
                "tests, critical-line crossings, texels written, shading evaluations (a count that is 0 in every "
                "setting of a method is left out; <i>not counted</i> marks one the method cannot give).</p>")
    for entry in table1:
        body.append(f"<details{' open' if len(table1) <= 2 else ''}><summary><b>{esc(entry['method'])}</b> "
                    f"({entry['cells']} cells)</summary>")
        if entry["table"] is not None:
            body.append(entry["table"].html())
        for w in entry["warnings"][:5]:
            body.append(f'<p class="muted">warning: {esc(w)}</p>')
        for line in entry["not_applicable"]:
            body.append(f'<p class="muted">not applicable: {esc(line)}</p>')
        body.append("</details>")
    body.append('<h2 id="table2">Table 2: rendering time against image size</h2>')
    if table2:
        for scene, table in table2:
            body.append(table.html(caption=f"{scene}: rendering time (s, warm median; the report's measure, "
                                           "shading included) and visibility time (the rendering stage alone, "
                                           "the shared shading timed apart) against image size"))
    else:
        body.append('<p class="muted">No setting of any scene ran at more than one image size.</p>')
    body.append('<h2 id="more-tables">Other tables</h2>')
    if resolve is not None:
        body.append(f"<h3>What the truth can resolve</h3><p>{md_text(resolve_text)}</p>" + resolve.html())
    if speed is not None:
        body.append(f"<h3>Faster than path tracing at equal error?</h3><p>{md_text(speed_text)}</p>" + speed.html())
    if rates is not None:
        body.append(f"<h3>Throughput per unit of work, beside the path tracer</h3><p>{md_text(rates_text)}</p>"
                    + rates.html())
    if matching is not None:
        body.append(f"<h3>Unmatched critical points and fallback points</h3><p>{md_text(matching_text)}</p>"
                    + matching.html())
    if summary:
        body.append(f'<h3>Best error per scene and method</h3><img class="plot" src="{esc(summary)}" '
                    'alt="best error per scene and method">')
    body += [scene_section(s) for s in sections]
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><link rel=\"icon\" href=\"data:,\"><style>{CSS}</style></head><body>"
            + "\n".join(body) + f"<script>{SCRIPT}</script></body></html>\n")
    write_bytes(path, page.encode("utf-8"))
