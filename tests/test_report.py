"""The report's page (``index.html``) and its parts: setting labels and
order, quality parameters, crops, the error maps' scale, the tone map,
legible plot ticks; the page built from a small store; and the page opened
in headless Chromium (every image loaded, no console errors, the script
works, a screenshot saved)."""

import re
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest

from results.tonemap import auto_exposure, srgb, tonemap
from conftest import REPO
from reports import images as I
from reports.axes import legible_log_axis
from reports.plots import quality_series
from reports.scene_images import crop_geometry
from reports.settings import label_keys, quality_params, setting_columns, in_setting_order

SMALL = """
name = "report-test"
[truth]
spp = 64
[timing]
repeats = 1
[[group]]
scenes = ["fig15"]
image_sizes = [32]
[group.methods.exact]
[group.methods.light_buffer]
sectors = [36]
[group.methods.pcf]
resolution = [64]
filter_size = [0.5, 10.0, 2.0]
[group.methods.polygonal_shadow_map]
resolution = [48, 96]
[group.methods.path_traced]
spp = [1, 4]
[[group]]
scenes = ["fig21"]
image_sizes = [24]
truth_spp = 0
[group.methods.exact]
[group.methods.point_sampling]
points = [2, 8]
"""
SCREENSHOTS = REPO / "out" / "browser-test"


# --- settings -----------------------------------------------------------------------------------------------------


def cells(method, params_list, scene="s", size="8x8"):
    return pd.DataFrame([{"scene": scene, "size": size, "method": method, "params": p, "pixels_total": 64}
                         for p in params_list])


def test_settings_sort_as_numbers_and_every_label_shows_its_parameters():
    df = pd.concat([cells("pcf", [{"filter": f, "resolution": 128} for f in (1, 33, 9)]),
                    cells("light_buffer", [{"sectors": 36, "sphere_cull": True}]),
                    cells("exact", [{"chunk_pairs": 4096}])], ignore_index=True)
    quality = {"pcf": "filter", "light_buffer": "sectors", "exact": None}
    labelled = in_setting_order(setting_columns(df, quality), ("method",))
    assert list(labelled["short"]) == ["chunk_pairs=4096", "sectors=36", "filter=1", "filter=9", "filter=33"]
    # the quality parameter first, then what varies; a string parameter sorts after numbers
    assert label_keys([{"points": 4, "placement": "a"}, {"points": 8, "placement": "b"}], "points") == \
        ["points", "placement"]


def test_quality_parameter_from_the_registry_else_derived_from_the_store():
    df = pd.concat([cells("psm_like", [{"resolution": r, "bias": b} for r in (100, 200, 300) for b in (1.0, 2.0)]),
                    cells("fixed", [{"points": 4}])], ignore_index=True)
    assert quality_params(df, {"psm_like": {"quality_param": "bias"}}) == {"psm_like": "bias", "fixed": None}
    # derived: the numeric parameter with the most distinct values
    assert quality_params(df, {}) == {"psm_like": "resolution", "fixed": None}


def test_a_methods_points_are_joined_in_the_order_of_its_quality_parameter():
    """Cells from two matrix groups, interleaved: each line holds one setting
    of the other parameters, ordered by the quality parameter."""
    rows = [{"params": {"resolution": r, "pairing": p}, "x": i} for i, (r, p) in
            enumerate([(300, "report"), (100, "primitive"), (1000, "report"), (100, "report"), (200, "primitive")])]
    lines = quality_series(pd.DataFrame(rows), "resolution")
    assert [(name, [p["resolution"] for p in g["params"]]) for name, g in lines] == \
        [("pairing=primitive", [100, 200]), ("pairing=report", [100, 300, 1000])]


# --- images -------------------------------------------------------------------------------------------------------


def brute_force_window_sums(score, size):
    h, w = score.shape
    return np.array([[score[y:y + size, x:x + size].sum() for x in range(w - size + 1)] for y in range(h - size + 1)])


def test_best_windows_are_the_largest_sums_and_do_not_overlap(rng):
    score = rng.random((23, 31)) * (rng.random((23, 31)) < 0.3)
    size = 6
    found = I.best_windows(score, size, 3)
    sums = brute_force_window_sums(score, size)
    x, y, total = found[0]
    assert total == pytest.approx(sums.max()) and sums[y, x] == pytest.approx(sums.max())
    for (x0, y0, _), (x1, y1, _) in [(found[0], found[1]), (found[0], found[2]), (found[1], found[2])]:
        assert abs(x0 - x1) >= size or abs(y0 - y1) >= size
    # the second is the best among the windows that do not overlap the first
    allowed = np.ones_like(sums, dtype=bool)
    allowed[max(0, y - size + 1):y + size, max(0, x - size + 1):x + size] = False
    assert found[1][2] == pytest.approx(sums[allowed].max())
    assert I.best_windows(np.zeros((10, 10)), 4, 2) == []


def test_crops_pick_the_penumbra_edge_and_the_largest_error():
    h = w = 64
    yy, xx = np.mgrid[0:h, 0:w]
    visibility = np.clip((xx - 40) / 4.0, 0, 1).astype(np.float32)  # a sharp penumbra at x = 40..44
    valid = np.ones((h, w), bool)
    error = np.zeros((h, w))
    error[2:8, 2:8] = 1.0  # a method wrong far from the penumbra
    size, _ = crop_geometry(w, h)
    first, second = I.crop_windows(visibility, valid, {"m": error}, size)
    assert first["x"] <= 40 and first["x"] + size >= 44 and first["penumbra_pixels"] > 0
    assert second["x"] <= 2 and second["y"] <= 2 and second["x"] + size >= 8 and second["y"] + size >= 8


def test_error_maps_share_a_log_scale_from_the_truths_noise():
    valid = np.ones((4, 4), bool)
    valid[0, 0] = False
    small, large = np.full((4, 4), 1e-4), np.full((4, 4), 1e-2)
    variance = np.full((4, 4), 1e-6)  # noise RMSE 1e-3
    scale = I.error_scale([small, large], valid, variance, "truth")
    assert scale.low == pytest.approx(1e-3) and scale.high == pytest.approx(1e-2) and scale.low_is_noise
    import matplotlib

    cmap = matplotlib.colormaps[I.ERROR_CMAP]
    rgb = I.error_rgb(np.array([[1e-5, 1e-3, np.sqrt(1e-3 * 1e-2), 1.0]]), np.ones((1, 4), bool), scale)
    # below the noise: the lowest colour; the geometric middle: the middle colour; above the top: the top
    assert np.allclose(rgb[0, 0], cmap(0.0)[:3]) and np.allclose(rgb[0, 1], cmap(0.0)[:3])
    assert np.allclose(rgb[0, 2], cmap(0.5)[:3], atol=1 / 255) and np.allclose(rgb[0, 3], cmap(1.0)[:3])
    assert np.allclose(I.error_rgb(large, valid, scale)[0, 0], I.NO_SURFACE_GREY)
    no_truth = I.error_scale([large], valid, None, "exact")
    assert no_truth.low == pytest.approx(1e-5) and not no_truth.low_is_noise


def test_the_one_tone_map_is_exposure_then_the_srgb_curve():
    # IEC 61966-2-1: linear toe, continuous at the joint, 1 maps to 1
    assert srgb(np.array(0.0031308)) == pytest.approx(12.92 * 0.0031308)
    assert srgb(np.array(0.0031308 + 1e-9)) == pytest.approx(12.92 * 0.0031308, rel=1e-5)
    assert srgb(np.array(0.5)) == pytest.approx(1.055 * 0.5 ** (1 / 2.4) - 0.055)
    assert srgb(np.array([2.0, -1.0])) == pytest.approx([1.0, 0.0])  # clipped to [0, 1] first
    radiance = np.zeros((10, 10, 3))
    radiance[..., 0] = np.linspace(0, 2, 100).reshape(10, 10)
    valid = np.ones((10, 10), bool)
    exposure = auto_exposure(radiance, valid)
    assert np.percentile(radiance[..., 0] * exposure, 99) == pytest.approx(0.9)
    assert np.array_equal(tonemap(radiance, exposure), srgb(radiance * exposure))
    # the report shows every image of a scene at the reference's exposure, so brightness compares
    assert np.array_equal(I.display_images({"a": radiance / 2}, valid, radiance)["a"], tonemap(radiance / 2, exposure))


# --- plots --------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("low, high", [(0.02, 0.05), (0.03, 1.2), (1e-5, 1e-2), (1e-12, 1.0)])
def test_log_axis_tick_labels_do_not_overlap(low, high):
    """The issue's case: 2x10^-2 3x10^-2 4x10^-2 overlapped on a log axis
    spanning under a decade. The labels' boxes, as drawn, must not touch."""
    from reports.plots import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot([low, high], [low, high])
    ax.set_xscale("log")
    ax.set_yscale("log")
    legible_log_axis(ax.xaxis)
    legible_log_axis(ax.yaxis)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for axis, along in ((ax.xaxis, 0), (ax.yaxis, 1)):
        boxes = sorted((t.get_window_extent(renderer) for t in axis.get_ticklabels() if t.get_visible() and
                        t.get_text() and low <= t.get_position()[along] * (1 + 1e-9) and
                        t.get_position()[along] <= high * (1 + 1e-9)), key=lambda b: b.x0 if along == 0 else b.y0)
        assert len(boxes) >= 2, (low, high, [t.get_text() for t in axis.get_ticklabels()])
        for a, b in zip(boxes, boxes[1:]):
            assert (a.x1 < b.x0) if along == 0 else (a.y1 < b.y0), [t.get_text() for t in axis.get_ticklabels()]
    plt.close(fig)


@pytest.mark.parametrize("low, high", [(0.02, 0.05), (0.03, 1.2), (1e-5, 1e2), (1e-12, 1.0), (3.1e-4, 2.2e-3)])
def test_log_axes_draw_the_ticks_of_matplotlibs_log_locator(low, high):
    """``legible_log_axis`` drops the ticks that LogLocator gives outside
    the view (matplotlib would make and lay them out, then not draw them):
    the figure must draw to the very pixels it draws with LogLocator's own
    ticks, major and minor, grid lines included."""
    from matplotlib import ticker

    from reports.plots import pyplot

    plt = pyplot()
    drawn = []
    for plain in (False, True):
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        ax.plot([low, high], [high, low], "o-")
        ax.set_xscale("log")
        ax.set_yscale("log")
        legible_log_axis(ax.xaxis)
        legible_log_axis(ax.yaxis)
        ax.grid(True, which="both", lw=0.3)
        for axis in (ax.xaxis, ax.yaxis):
            for locator in (axis.get_major_locator(), axis.get_minor_locator()):
                assert isinstance(locator, ticker.LogLocator)
                lo, hi = sorted(axis.get_view_interval())  # the data's range and matplotlib's margins
                assert plain or all(lo * (1 - 1e-6) <= v <= hi * (1 + 1e-6) for v in locator())
                if plain:
                    locator.__class__ = ticker.LogLocator  # the same parameters, every tick it gives
        fig.canvas.draw()
        drawn.append(np.asarray(fig.canvas.buffer_rgba()).copy())
        plt.close(fig)
    assert np.array_equal(drawn[0], drawn[1])


@pytest.mark.parametrize("low, high, legend", [(0.02, 0.05, True), (1e-5, 1e2, True), (1e-12, 1.0, False)])
def test_save_tight_draws_the_pixels_of_matplotlibs_tight_save(low, high, legend, tmp_path):
    """``reports.plots.save_tight`` measures the tight box once instead of
    matplotlib's three layouts; the PNG it writes must decode to the very
    pixels of ``savefig(bbox_inches="tight")``: same size, same values (a
    box one pixel off changes the size; a layout that differs moves text)."""
    import matplotlib.image as mpimg

    from reports.plots import pyplot, save_tight

    plt = pyplot()
    paths = []
    for how in ("matplotlib", "save_tight"):
        fig, ax = plt.subplots(figsize=(7.4, 4.4))
        for i in range(3):
            ax.plot([low, np.sqrt(low * high), high], [high, low * (i + 2), low], "o-", label=f"method {i} (by spp)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        legible_log_axis(ax.xaxis)
        legible_log_axis(ax.yaxis)
        ax.set_xlabel("seconds, build + render")
        ax.set_title(f"scene {low:g}..{high:g}")
        if legend:  # outside the axes, as the report's: the tight box must take it in
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        paths.append(tmp_path / f"{how}.png")
        if how == "matplotlib":
            fig.savefig(paths[-1], dpi=110, bbox_inches="tight")
        else:
            save_tight(fig, paths[-1], 110)
        plt.close(fig)
    want, got = (mpimg.imread(p) for p in paths)
    assert got.shape == want.shape
    assert np.array_equal(got, want)


# --- the page from a small store ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    from bench.matrix import load_matrix
    from bench.runner import run_matrix
    from reports.build import build_report

    root = tmp_path_factory.mktemp("report")
    (root / "small.toml").write_text(SMALL)
    mp = pytest.MonkeyPatch()
    try:
        mp.setenv("PENUMBRA_CACHE", str(root / "cache"))
        run_matrix(load_matrix(root / "small.toml"), root / "store")
    finally:
        mp.undo()
    return build_report(root / "store", say=lambda m: None).parent


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs, self.hrefs, self.ids, self.order = [], [], [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("src"):
            self.srcs.append(a["src"])
        for key in ("data-truth", "data-own"):
            if a.get(key):
                self.srcs.append(a[key])
        if tag == "option" and a.get("value"):
            self.srcs.append(a["value"])
        if a.get("href"):
            self.hrefs.append(a["href"])
        if a.get("id"):
            self.ids.append(a["id"])


def test_the_page_is_self_contained_and_in_the_asked_order(small_report):
    text = (small_report / "index.html").read_text()
    page = _Page()
    page.feed(text)
    # no network: nothing fetched from a host, every image a file beside the page
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", text)
    assert page.srcs and all((small_report / s).is_file() for s in page.srcs), \
        [s for s in page.srcs if not (small_report / s).is_file()]
    assert all(h.startswith("#") or (small_report / h).is_file() for h in page.hrefs if not h.startswith("data:"))
    # the claims first, then Tables 1 and 2, then the scene
    positions = [page.ids.index(i) for i in ("claims", "table1", "table2", "scene-fig15")]
    assert positions == sorted(positions)
    # full resolution, pixelated, at >= 256 CSS px: 32x32 shown at 8x
    tile = re.search(r'<img class="px" src="img/fig15_32x32/truth.png" width="(\d+)" height="(\d+)"', text)
    assert tile and int(tile.group(1)) >= 256 and int(tile.group(2)) >= 256
    assert "image-rendering: pixelated" in text
    # settings in numeric order, labelled with their parameters (a one-setting method too)
    cells_table = text[text.index("<h3>Cells</h3>"):]
    pcf = re.findall(r"<td>pcf</td><td>(filter_size=[\d.]+)", cells_table)
    assert pcf == ["filter_size=0.5", "filter_size=2.0", "filter_size=10.0"], pcf
    table1 = text[text.index('id="table1"'):text.index('id="table2"')]
    pcf = re.findall(r"<td>(filter_size=[\d.]+)</td>", table1[table1.index("<b>pcf ("):])
    assert pcf == ["filter_size=0.5", "filter_size=2.0", "filter_size=10.0"], pcf
    assert "<td>light_buffer</td><td>sectors=36</td>" in text and ">default<" not in text
    # FLIP maps, one per method tile, from the stored arrays: their means are
    # the stored FLIP metric of the tile's cell, computed by the same code from
    # the same arrays (so to float rounding)
    fig15 = text[text.index('id="scene-fig15"'):text.index('id="scene-fig21"')]
    assert "FLIP error maps" in fig15
    flip_means = [float(m) for m in re.findall(r"mean FLIP ([0-9.e-]+)</figcaption>", fig15)]
    store = pd.read_csv(small_report.parent / "results.csv")
    best = store[(store["scene"] == "fig15") & store["flip_radiance_truth"].notna()]
    stored = set(np.round(best["flip_radiance_truth"], 3))
    assert flip_means and all(0.0 <= m <= 1.0 for m in flip_means)
    assert all(round(m, 3) in stored for m in flip_means), (flip_means, sorted(stored))
    # index.md and the CSVs are kept
    for name in ("index.md", "table1_stages.csv", "table2_sizes.csv", "claims.json"):
        assert (small_report / name).is_file()
    t1 = pd.read_csv(small_report / "table1_stages.csv")
    assert list(t1[t1["method"] == "pcf"]["setting"]) == ["filter_size=0.5", "filter_size=2.0", "filter_size=10.0"]


def test_error_maps_and_crops_come_from_the_stored_arrays(small_report):
    import matplotlib.image as mpimg

    folder = small_report / "img" / "fig15_32x32"
    maps = sorted(folder.glob("error_m_*.png"))
    assert {p.name for p in maps} >= {"error_m_pcf.png", "error_m_polygonal_shadow_map.png"}
    # light_buffer equals exact clipping bit for bit here: shown once, as exact, and said so
    text = (small_report / "index.html").read_text()
    assert "bit-identical: " in text and "light_buffer (sectors=36)" in text
    for p in maps:
        assert mpimg.imread(p).shape[:2] == (32, 32)
    assert (folder / "error_scale.png").is_file()
    assert text.count('<div class="crop"') >= 2
    # a scene run without a truth: images, error maps and plots against exact clipping
    assert (small_report / "img" / "fig21_24x24" / "error_m_point_sampling.png").is_file()
    assert (small_report / "error_vs_total_fig21_24x24.png").is_file()
    section = text[text.index('id="scene-fig21"'):]
    assert "No Mitsuba truth" in section and "rmse vs exact" in section and "|radiance &minus; exact|" in section


# --- in a real browser --------------------------------------------------------------------------------------------


FLIP_JS = """(function () {
  var box = document.querySelector('#scene-fig15 input.flip');
  var imgs = Array.from(document.querySelectorAll('#scene-fig15 img[data-truth]'));
  var others = Array.from(document.querySelectorAll('#scene-fig21 img[data-truth]'));
  box.click();
  var flipped = imgs.every(function (i) { return i.getAttribute('src') === i.getAttribute('data-truth'); });
  box.click();
  var back = imgs.every(function (i) { return i.getAttribute('src') === i.getAttribute('data-own'); });
  box.click();
  var apart = others.length > 0 && others.every(function (i) { return i.getAttribute('src') === i.getAttribute('data-own'); });
  box.click();
  return {images: imgs.length, flipped: flipped, back: back, other_sections_untouched: apart};
})()"""
SORT_JS = """(function () {
  var table = document.querySelector('#scene-fig15 table.sortable');
  var heads = Array.from(table.tHead.rows[0].cells);
  var col = heads.findIndex(function (h) { return h.textContent === 'total (s)'; });
  heads[col].click();
  var up = Array.from(table.tBodies[0].rows).map(function (r) { return parseFloat(r.cells[col].dataset.sort); });
  heads[col].click();
  var down = Array.from(table.tBodies[0].rows).map(function (r) { return parseFloat(r.cells[col].dataset.sort); });
  return {up: up, down: down};
})()"""
SLIDER_JS = """(function () {
  var block = document.querySelector('.compare-block');
  var range = block.querySelector('input[type=range]'), pick = block.querySelector('select');
  range.value = 20; range.dispatchEvent(new Event('input'));
  pick.selectedIndex = pick.options.length - 1; pick.dispatchEvent(new Event('change'));
  return {clip: block.querySelector('img.over').style.clipPath,
          under: block.querySelector('img.under').getAttribute('src'), chosen: pick.value};
})()"""


def test_the_page_in_headless_chromium(small_report):
    """Chromium (Debian's package; tools/setup.sh installs it) opens the page
    from file://: every image loads, the console stays clean, the script's
    toggle, sorting and slider work, and screenshots are saved (under
    out/browser-test/, to look at). No Chromium is a failure, never a skip:
    the page is only known to work where it was opened."""
    from reports.browser import BrowserError, check_page, find_chromium

    try:
        find_chromium()
    except BrowserError as exc:
        pytest.fail(str(exc))
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    check = check_page(small_report / "index.html", screenshot=SCREENSHOTS / "top.png",
                       elements={"#scene-fig15": SCREENSHOTS / "scene-fig15.png",
                                 "#crops-fig15-32x32": SCREENSHOTS / "crops-fig15.png"},
                       evaluate={"flip": FLIP_JS, "sort": SORT_JS, "slider": SLIDER_JS}, timeout=120)
    assert len(check.images) >= 20 and not check.broken_images, check.broken_images
    assert check.console_errors == [], check.console_errors
    flip = check.evaluations["flip"]
    assert flip["images"] > 0 and flip["flipped"] and flip["back"] and flip["other_sections_untouched"], flip
    up, down = check.evaluations["sort"]["up"], check.evaluations["sort"]["down"]
    assert up == sorted(up) and down == sorted(down, reverse=True) and len(up) >= 8
    slider = check.evaluations["slider"]
    assert slider["clip"].replace(" ", "") == "inset(0px80%0px0px)" and slider["under"] == slider["chosen"], slider
    for name, path in check.screenshots.items():
        import matplotlib.image as mpimg

        shot = mpimg.imread(path)
        assert shot.shape[0] > 100 and shot.shape[1] > 100 and shot[..., :3].std() > 0.01, name  # not blank
    print(f"browser test screenshots: {', '.join(check.screenshots.values())}")


def test_a_page_with_a_missing_image_or_a_script_error_fails_the_browser_check(tmp_path):
    """The check itself can fail: a broken image and a thrown error are seen."""
    from reports.browser import check_page

    (tmp_path / "bad.html").write_text('<!DOCTYPE html><html><head><link rel="icon" href="data:,"></head><body>'
                                       '<img src="missing.png"><script>console.error("boom"); '
                                       "undefinedFunction();</script></body></html>")
    check = check_page(tmp_path / "bad.html", timeout=60)
    assert [i["src"] for i in check.broken_images] == ["missing.png"]
    assert any("boom" in e for e in check.console_errors)
    assert any("undefinedFunction" in e for e in check.console_errors)
    assert any("missing.png" in e for e in check.console_errors)



def test_table2_gives_render_and_visibility_time():
    # Table 2 states both timings (issue 14): the whole render (the report's
    # measure) and the rendering stage alone where the shared shading is timed
    # apart; a method without a shading stage has no visibility time
    import json

    from reports.tables import size_tables

    rows = []
    for px, side in ((100 * 100, "100x100"), (200 * 200, "200x200")):
        for method, stages in (("psm", [("rendering", 0.1 * px / 1e4), ("shading", 0.05 * px / 1e4)]),
                               ("other", [("rendering", 0.3 * px / 1e4)])):
            rows.append({"scene": "s", "reason": None, "method": method, "params": {"resolution": 300},
                         "params_json": json.dumps({"resolution": 300}), "size": side, "pixels_total": px,
                         "render_seconds": sum(t for _, t in stages),
                         "stages": [{"name": n, "kind": "render", "warm_median": t} for n, t in stages]})
    tables, csv = size_tables(pd.DataFrame(rows), {"psm": "resolution", "other": "resolution"})
    (scene, table), = tables
    assert table.header == ["image", "other (resolution=300) render", "other (resolution=300) visibility",
                            "psm (resolution=300) render", "psm (resolution=300) visibility"]
    psm = csv[csv["method"] == "psm"].sort_values("size")
    assert list(psm["render (s)"]) == pytest.approx([0.15, 0.6])
    assert list(psm["visibility (s)"]) == pytest.approx([0.1, 0.4])
    assert csv[csv["method"] == "other"]["visibility (s)"].isna().all()


def test_the_throughput_table_divides_stored_counts_by_stored_times(small_report):
    """rates.csv against the records: every rate is its stage's count over
    its warm median, and the ratio is over the path tracer's rays/s at its
    largest spp on the same scene and size, recomputed here from the store."""
    import pandas as pd

    from results.store import read_store

    rows = pd.read_csv(small_report / "rates.csv")
    assert not rows.empty
    np.testing.assert_allclose(rows["per_s"], rows["work"] / rows["seconds"], rtol=1e-12)
    records = read_store(small_report.parent).records
    pt = [r for r in records if r["method"] == "path_traced" and r.get("stages")]
    if pt:
        best = max(pt, key=lambda r: r["params"]["spp"])
        render = [s for s in best["stages"] if s["kind"] == "render"]
        base = sum(s["work"]["rays"] for s in render) / sum(s["warm_median"] for s in render)
        mine = rows[rows["scene"] == best["scene"]]
        np.testing.assert_allclose(mine["path_tracer_rays_per_s"].dropna(), base, rtol=1e-12)
        np.testing.assert_allclose(mine["ratio"].dropna(), (mine["per_s"] / base).dropna(), rtol=1e-12)


# --- the sections as data: index.md and index.html render one list --------------------------------------------


def _md_headings(md: str) -> list[str]:
    import html as H

    return [H.unescape(t).replace("\\|", "|").replace("\\\\", "\\")
            for t in re.findall(r"(?m)^#{2,6} (.*)$", md)]


def _page_titles(page: str) -> list[str]:
    import html as H

    found = re.findall(r'<section id="[^"]+">(?:<h([2-6])>(.*?)</h\1>|<details><summary><b>(.*?)</b></summary>)', page)
    return [H.unescape(heading or folded) for _, heading, folded in found]


def test_index_md_and_the_page_render_the_same_sections_and_tables(small_report):
    """One list of sections: the same titles in the same order (Markdown
    headings against the page's section titles), and the same tables in the
    same order (header and row count), in both files."""
    import html as H

    md = (small_report / "index.md").read_text()
    page = (small_report / "index.html").read_text()
    titles = _md_headings(md)
    assert titles == _page_titles(page) and len(titles) > 10
    assert {"The report's claims in our numbers", "Table 1: time and memory per stage", "Cold start: JIT compilation",
            "fig15 (32x32)", "fig21 (24x24)"} <= set(titles)
    md_tables = [t.splitlines() for t in re.findall(r"(?m)((?:^\|.*\|\n)+)", md)]
    md_shapes = [([H.unescape(c.strip()) for c in re.split(r"(?<!\\)\|", rows[0])[1:-1]], len(rows) - 2)
                 for rows in md_tables]
    page_tables = re.findall(r'<table class="sortable">.*?</table>', page, flags=re.S)
    page_shapes = [([H.unescape(h) for h in re.findall(r'<th scope="col"[^>]*>(.*?)</th>', t)], t.count("<tr>") - 1)
                   for t in page_tables]
    assert md_shapes == page_shapes and len(md_shapes) >= 8
    # the work-count note is written once, and shown once in each
    from reports.sections import WORK_NOTE

    assert md.count("machine-independent work counts") == 1 and page.count("machine-independent work counts") == 1
    assert WORK_NOTE.split(":")[0] in md
    # the table of contents is the list's top level
    toc = re.search(r'<nav class="toc">(.*?)</nav>', page).group(1)
    top = re.findall(r"(?m)^## (.*)$", md)
    assert [H.unescape(t) for t in re.findall(r">([^<]+)</a>", toc)] == [H.unescape(t) for t in top]


def test_the_cold_start_section_is_the_records_jit_seconds(small_report):
    """The section added as one builder: in index.md and on the page, with
    each method's cell count, median cold run and largest JIT time as the
    records hold them (recomputed here from the records)."""
    from results.store import read_store
    from reports.table import fmt

    md = (small_report / "index.md").read_text()
    page = (small_report / "index.html").read_text()
    assert '<section id="cold-start"><h2>Cold start: JIT compilation</h2>' in page
    section = md[md.index("\n## Cold start: JIT compilation\n"):]
    section = section[:section.index("\n## ", 1)]
    rows = {r.split(" | ")[0].strip("| "): r.strip("|").split(" | ") for r in section.splitlines()
            if r.startswith("| ") and not r.startswith("| method")}
    records = [r for r in read_store(small_report.parent).records if not r.get("reason") and not r.get("failure")]
    methods = sorted({r["method"] for r in records})
    assert sorted(rows) == methods
    for m in methods:
        mine = [r for r in records if r["method"] == m]
        cells, cold, jit_max = int(rows[m][1]), rows[m][2].strip(), rows[m][4].strip()
        assert cells == len(mine)
        assert cold == fmt(float(np.median([r["cold_seconds"] for r in mine])))
        assert jit_max == fmt(max(r["jit_seconds"] for r in mine))
        # the JIT time is part of the cold run: every record's is at most its cold time
        assert all(0 <= r["jit_seconds"] <= r["cold_seconds"] for r in mine)


def test_section_text_is_escaped_on_the_page_and_only_relative_links_link():
    from reports.html import text_html
    from reports.markdown import text_markdown
    from reports.section import Section, unique_ids

    page = text_html("a <b>|</b> & `x<y` **bold** *it* [f](table1_stages.csv) [bad](javascript:alert(1))\n\n- one\n- two")
    assert page == ('<p>a &lt;b&gt;|&lt;/b&gt; &amp; <code>x&lt;y</code> <b>bold</b> <i>it</i> '
                    '<a href="table1_stages.csv">f</a> [bad](javascript:alert(1))</p><ul><li>one</li><li>two</li></ul>')
    assert text_markdown("a|b <i>\n\n- c") == "a\\|b &lt;i&gt;\n\n- c"  # escaped line by line, breaks kept
    with pytest.raises(ValueError, match="letters, digits"):
        Section("a b", "t")
    with pytest.raises(ValueError, match="share the id 'x'"):
        unique_ids([Section("x", "one"), Section("y", "two", children=[Section("x", "three")])])


def test_every_registered_method_has_a_colour_of_its_own():
    """The report's plots tell methods apart by colour: every method the registry has (both light kinds)
    gets a distinct one, the path tracer black."""
    import matplotlib.colors

    from methods.registry import available
    from reports.plots import method_colours

    methods = sorted(set(available("line")) | set(available("polygon")))
    colours = method_colours(methods)
    rgb = [matplotlib.colors.to_hex(colours[m]) for m in methods]
    assert len(set(rgb)) == len(methods), dict(zip(methods, rgb))
    assert colours["path_traced"] == "black"
