"""The dashboard in a real browser: Debian's Chromium via Playwright, the app served in-process.

Checks what a person does: open the page, drag λ, switch the rule, load a preset, share a link,
download the tuning. Server-side values are read from the session's own dashboard and compared
with imccore; browser-side values from BokehJS's document.
"""

from __future__ import annotations

import csv
import json
import time
from typing import Any
from urllib.parse import parse_qs, urlparse

import numpy as np
import pytest
from ui_helpers import (  # tests/ui is on sys.path (pytest's rootdir-relative import)
    browser_y,
    deep_text,
    open_app,
    page_href,
    set_lam_in_browser,
    wait_for_prototype_patch,
    wait_until,
)

import imccore as ic
from app import engine, share_link
from app.browser import (
    FONT_SIZE_MARKER,
    HISTORY_MARKER,
    LEGEND_MARKER,
    OFFSCREEN_MARKER,
    PATCH_MARKER,
    STYLE_READS_MARKER,
)
from app.compat.bokehjs_style_reads import VISUAL_NAMES
from app.numbers import fmt
from imccore.paper import EXAMPLES

pytestmark = pytest.mark.ui


def expected_setpoint(dash: Any) -> np.ndarray:
    s = dash.state
    tuning = ic.tune(dash.snapshot.model, rule=s.rule, lam=s.lam, order=s.order)
    analysis = ic.analyze(tuning, plant=dash.snapshot.plant, gd_tau=s.gd_tau, n_points=engine.N_POINTS,
                          imc_order=s.order)
    return analysis.feedback["setpoint"].y


def test_page_loads_offline_without_console_errors(page, page_log, ui_served):
    dash = open_app(page, ui_served)
    time.sleep(1.0)
    assert page_log.errors == []
    assert page_log.external == [], "the page must load without internet"
    for css in ("imc-view-setpoint", "imc-view-disturbance", "imc-view-bode", "imc-view-nyquist",
                "imc-view-tradeoff", "imc-tuning-card", "imc-view-presets", "imc-lam", "imc-rule"):
        assert page.locator(f".{css}").first.is_visible(), css
    assert "λ" in deep_text(page, ".imc-lam")
    np.testing.assert_allclose(browser_y(page), dash.plots.setpoint.pid.data["y"])
    assert "closed loop stable" in deep_text(page, ".imc-tuning-card")


def test_dragging_lambda_changes_the_plot(page, page_log, ui_served):
    dash = open_app(page, ui_served)
    lam0, y0 = dash.state.lam, browser_y(page)
    handle = page.locator(".imc-lam .noUi-handle").first
    box = handle.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for step in range(1, 16):
        page.mouse.move(x + 6 * step, y)
        time.sleep(0.03)
    page.mouse.up()
    wait_until(lambda: dash.state.lam > lam0 and dash.snapshot.tuning.lam == dash.state.lam, what="λ to grow")
    settled = []  # the slider's last value may still be on its way (the λ throttle): wait for 0.5 s of quiet

    def quiet() -> bool:
        settled.append((dash.state.lam, dash.snapshot.tuning.lam))
        recent = settled[-10:]
        return len(recent) == 10 and len(set(recent)) == 1 and recent[0][0] == recent[0][1]

    wait_until(quiet, what="λ to settle")
    wait_until(lambda: not np.array_equal(browser_y(page), y0) and
               len(browser_y(page)) == len(dash.plots.setpoint.pid.data["y"]) and
               np.allclose(browser_y(page), dash.plots.setpoint.pid.data["y"]), what="the browser's plot")
    np.testing.assert_allclose(dash.plots.setpoint.pid.data["y"], expected_setpoint(dash))
    assert page_log.errors == []


def test_switching_the_rule(page, page_log, ui_served):
    dash = open_app(page, ui_served)
    title = ic.RULES["imc-a"].title
    page.locator(".imc-rule select").first.select_option(label=title)
    wait_until(lambda: dash.snapshot.tuning.rule.key == "imc-a", what="rule imc-a on the server")
    wait_until(lambda: title in deep_text(page, ".imc-tuning-card"), what="the tuning card to show the rule")
    wait_until(lambda: np.allclose(browser_y(page), expected_setpoint(dash)) if len(browser_y(page)) == len(
        expected_setpoint(dash)) else False, what="the browser's plot for row A")
    assert fmt(dash.snapshot.tuning.pid.kc) in deep_text(page, ".imc-tuning-card")  # issue 11: one number format
    assert page_log.errors == []


def test_loading_a_preset(page, page_log, ui_served):
    dash = open_app(page, ui_served)
    example = next(e for e in EXAMPLES if e.key == "first-order")
    page.locator(".imc-preset-first-order button").first.click()
    wait_until(lambda: dash.snapshot.model.gain == 100.0 and dash.snapshot.tuning.lam == 20.0, what="the preset")
    assert dash.snapshot.tuning.pid.kc == pytest.approx(example.computed()["kc"], rel=1e-6)
    wait_until(lambda: len(browser_y(page)) == len(dash.plots.setpoint.pid.data["y"]) and
               np.allclose(browser_y(page), dash.plots.setpoint.pid.data["y"]), what="the browser's plot")
    assert "0.049" in deep_text(page, ".imc-view-presets")
    assert page_log.errors == []


def test_shared_link_restores_the_state(page, page_log, ui_served, browser):
    dash = open_app(page, ui_served, "?model=sopdt&K=1.5&tau=8&tau2=3&theta=1&rule=simc-pid&lam=1.5&form=series")
    assert (dash.state.model_type, dash.state.K, dash.state.tau2, dash.state.rule, dash.state.lam) == (
        "sopdt", 1.5, 3.0, "simc-pid", 1.5)
    entry = page.locator(".imc-lam input").first
    entry.fill("2.25")
    entry.press("Enter")
    wait_until(lambda: dash.state.lam == 2.25, what="λ typed")
    wait_until(lambda: parse_qs(urlparse(page_href(page)).query).get("lam") == ["2.25"], what="the URL to follow")
    shared = page_href(page)
    assert set(parse_qs(urlparse(shared).query)) >= {"model", "K", "tau", "tau2", "theta", "rule", "lam", "form"}
    other = browser.new_context(viewport={"width": 1280, "height": 720}).new_page()
    try:
        restored = open_app(other, ui_served, "?" + urlparse(shared).query)
        assert restored is not dash
        assert restored.state.values() == dash.state.values()
        np.testing.assert_allclose(restored.plots.setpoint.pid.data["y"], dash.plots.setpoint.pid.data["y"])
        assert other.locator(".imc-lam input").first.input_value().startswith("2.25")
    finally:
        other.context.close()
    assert page_log.errors == []


@pytest.mark.parametrize("kind", ["json", "csv", "responses"])
def test_downloads(page, page_log, ui_served, kind, tmp_path):
    dash = open_app(page, ui_served)
    with page.expect_download(timeout=30_000) as info:
        page.locator(f".imc-download-{kind} button, .imc-download-{kind} a").first.click()
    path = tmp_path / info.value.suggested_filename
    info.value.save_as(path)
    text = path.read_text()
    snap = dash.snapshot
    if kind == "json":
        record = json.loads(text)
        assert record["tuning"]["kc"] == pytest.approx(snap.tuning.pid.kc)
        assert record["dashboard_state"] == json.loads(json.dumps(dash.state.values()))
    elif kind == "csv":
        rows = {r[0]: r[1] for r in csv.reader(text.splitlines())}  # quantity, value, unit (issue 11)
        assert float(rows["kc"]) == pytest.approx(snap.tuning.pid.kc)
        assert float(rows["ti"]) == pytest.approx(snap.tuning.pid.ti)
    else:
        rows = [r for r in csv.DictReader(text.splitlines()) if r["kind"] == "load" and r["loop"] == "imc"]
        np.testing.assert_allclose([float(r["y [unit of y]"]) for r in rows], snap.analysis.imc["load"].y, rtol=1e-8)
    assert page_log.errors == []


UNCHANGED_CSS_WRITES = """() => {
  const {InlineStyleSheet} = Bokeh.require("core/dom");
  const sheet = new InlineStyleSheet(":host { left: 1px; }");
  document.head.append(sheet.el);
  const records = [];
  const observer = new MutationObserver((m) => records.push(...m));
  observer.observe(sheet.el, {childList: true, characterData: true, subtree: true});
  sheet.replace(":host { left: 1px; }");
  const same = observer.takeRecords().length;
  sheet.replace(":host { left: 2px; }");
  const changed = observer.takeRecords().length;
  observer.disconnect();
  sheet.el.remove();
  return [same, changed, sheet.css];
}"""


def test_bokeh_skips_unchanged_stylesheet_writes(page, page_log, ui_served):
    """The browser fix of app/browser.py is live: rewriting a stylesheet with its own text touches no DOM."""
    open_app(page, ui_served)
    wait_for_prototype_patch(page, "core/dom", "InlineStyleSheet", PATCH_MARKER)
    same, changed, css = page.evaluate(UNCHANGED_CSS_WRITES)
    assert (same, changed, css) == (0, 1, ":host { left: 2px; }")
    assert page_log.errors == []


def test_auto_ranges_are_not_echoed_to_the_server(page, page_log, ui_served):
    """After a λ change the browser sends the server its new λ, not the auto-ranges it recomputed."""
    dash = open_app(page, ui_served)
    sent = []
    cdp = page.context.new_cdp_session(page)
    cdp.send("Network.enable")
    cdp.on("Network.webSocketFrameSent", lambda e: sent.append(e["response"]["payloadData"]))
    y0 = browser_y(page)
    set_lam_in_browser(page, dash, round(dash.state.lam * 1.5, 3))
    wait_until(lambda: not np.array_equal(browser_y(page), y0), what="the re-rendered plot")
    time.sleep(1.0)
    changes = [json.loads(f) for f in sent if f.startswith('{"events"')]
    attrs = {e.get("attr") for c in changes for e in c["events"]}
    assert "value" in attrs
    assert not attrs & {"start", "end"}, f"range echoes sent: {changes}"
    assert page_log.errors == []


def test_lambda_changes_replace_the_history_entry(page, page_log, ui_served):
    """The URL follows every λ change in one history entry: Back leaves the dashboard (app/browser.py)."""
    page.goto("about:blank")
    dash = open_app(page, ui_served)
    page.wait_for_function(f"() => window.history.{HISTORY_MARKER} === true", timeout=10_000)
    wait_until(lambda: "lam=" in page_href(page), what="the initial URL write")
    entries = page.evaluate("() => window.history.length")
    url_lam = lambda: float(parse_qs(urlparse(page_href(page)).query).get("lam", ["nan"])[0])  # noqa: E731
    lam0 = dash.snapshot.tuning.lam
    for factor in (1.2, 1.4, 1.6, 1.8, 2.0):
        lam = round(lam0 * factor, 3)
        set_lam_in_browser(page, dash, lam)
        wait_until(lambda lam=lam: abs(url_lam() - lam) < 1e-9, what=f"the URL to show λ = {lam}")
    assert page.evaluate("() => window.history.length") == entries
    page.go_back()
    wait_until(lambda: page.url == "about:blank", what="Back to leave the dashboard")
    assert page_log.errors == []


def test_a_burst_of_changes_writes_the_link_once(page, page_log, ui_served):
    """Five λ changes within the link's delay give one write of the address (app/share_link.py), the last λ.

    Each write makes the browser send its new address back; writing at every update (Panel's
    ``Location.sync``) cost the server and the page one more message per λ update of a drag.
    """
    dash = open_app(page, ui_served)
    wait_until(lambda: "lam=" in page_href(page), what="the initial URL write")
    time.sleep(share_link.LINK_DELAY_MS / 1000 + 0.3)
    sent = []
    cdp = page.context.new_cdp_session(page)
    cdp.send("Network.enable")
    cdp.on("Network.webSocketFrameSent", lambda e: sent.append(e["response"]["payloadData"]))
    lam0 = dash.snapshot.tuning.lam
    lams = [round(lam0 * (1 + 0.1 * k), 3) for k in range(1, 6)]
    for lam in lams:
        set_lam_in_browser(page, dash, lam)
        time.sleep(0.04)
    url_lam = lambda: float(parse_qs(urlparse(page_href(page)).query).get("lam", ["nan"])[0])  # noqa: E731
    wait_until(lambda: abs(url_lam() - lams[-1]) < 1e-9, what=f"the URL to show λ = {lams[-1]}")
    time.sleep(share_link.LINK_DELAY_MS / 1000 + 0.3)
    events = [e for f in sent if f.startswith('{"events"') for e in json.loads(f)["events"]]
    addresses = [e for e in events if e.get("attr") == "href"]
    assert len([e for e in events if e.get("attr") == "value"]) >= 2  # the burst reached the server
    assert len(addresses) <= 2, addresses
    assert abs(url_lam() - lams[-1]) < 1e-9
    assert page_log.errors == []


LEGEND_ENTRIES = """([id, keep]) => {
  const view = Bokeh.index.find_one(Bokeh.documents[0].get_model_by_id(id));
  if (keep) {
    window.__imc_first_entry = view.entries[0].el;
  }
  return [view.entries.map((e) => e.label_el.textContent), view.entries[0].el === window.__imc_first_entry];
}"""


def test_legends_keep_their_items_across_data_changes(page, page_log, ui_served):
    """A λ change repaints the legend without rebuilding its items; a changed label still shows (app/browser.py)."""
    dash = open_app(page, ui_served)
    wait_for_prototype_patch(page, "models/annotations/legend", "LegendView", LEGEND_MARKER)
    legend_id = dash.plots.setpoint.legend.id
    lam0 = dash.state.lam
    for factor in (1.25, 1.5):  # the first change after the patch still rebuilds (nothing known)
        labels, _ = page.evaluate(LEGEND_ENTRIES, [legend_id, True])
        y0 = browser_y(page)
        set_lam_in_browser(page, dash, round(lam0 * factor, 3))
        wait_until(lambda y0=y0: not np.array_equal(browser_y(page), y0), what="the re-rendered plot")
    # issue 11 item 5: the ideal IMC trace states its filter order (row B: n = 1)
    assert labels[:2] == ["IMC-PID loop", "ideal IMC, n = 1 (exact dead time)"]
    assert page.evaluate(LEGEND_ENTRIES, [legend_id, False]) == [labels, True]
    page.evaluate("(id) => { Bokeh.documents[0].get_model_by_id(id).items[0].label = {value: 'renamed'}; }",
                  legend_id)
    wait_until(lambda: page.evaluate(LEGEND_ENTRIES, [legend_id, False])[0][0] == "renamed",
               what="the renamed legend item")
    assert page_log.errors == []


COUNT_PAINTS = """(ids) => {
  for (const id of ids) {
    const view = Bokeh.index.find_one(Bokeh.documents[0].get_model_by_id(id));
    if (view.__imc_test_paints === undefined) {
      const paint = view._actual_paint;
      view._actual_paint = function () { this.__imc_test_paints += 1; return paint.call(this); };
    }
    view.__imc_test_paints = 0;
  }
}"""

READ_GAIN = """() => {
  const data = Bokeh.documents[0].get_model_by_name("bode").data;
  return Array.from(data instanceof Map ? data.get("db") : data.db);
}"""

TAKEN_IN = """(id) => {
  // [the y the figure's first line renderer draws, the y its data source holds]
  const view = Bokeh.index.find_one(Bokeh.documents[0].get_model_by_id(id));
  const line = [...view.renderer_views.values()].find((r) => r.glyph !== undefined && r.glyph.y !== undefined);
  return [Array.from(line.glyph.y), Array.from(line.model.data_source.get_column(line.model.glyph.y.field))];
}"""

VIEW_STATE = """(id) => {
  const view = Bokeh.index.find_one(Bokeh.documents[0].get_model_by_id(id));
  const box = view.el.getBoundingClientRect();
  return {paints: view.__imc_test_paints, below: box.top - window.innerHeight};
}"""


def test_offscreen_plots_repaint_when_scrolled_into_view(page, page_log, ui_served):
    """A λ change repaints the plots in view; one below the fold takes in its data and repaints in view.

    app/compat/bokehjs_offscreen.py: until then the figure's line renderers keep their old data (the
    page's data source has the new one); once in view they show the source's data.
    """
    dash = open_app(page, ui_served)
    wait_for_prototype_patch(page, "models/plots/plot_canvas", "PlotView", OFFSCREEN_MARKER)
    shown, hidden, gain = dash.plots.setpoint.y.id, dash.plots.bode.phase.id, dash.plots.bode.mag.id
    page.evaluate("() => window.scrollTo(0, 0)")
    assert page.evaluate(VIEW_STATE, hidden)["below"] > 200, "the Bode phase plot should start below the fold"
    assert page.evaluate(VIEW_STATE, gain)["below"] > 200, "the Bode magnitude plot should start below the fold"
    page.evaluate(COUNT_PAINTS, [shown, hidden, gain])
    y0, gain0 = browser_y(page), page.evaluate(READ_GAIN)
    set_lam_in_browser(page, dash, round(dash.state.lam * 1.5, 3))
    wait_until(lambda: not np.array_equal(browser_y(page), y0), what="the re-rendered setpoint plot")
    wait_until(lambda: page.evaluate(VIEW_STATE, shown)["paints"] >= 1, what="the setpoint plot's repaint")
    time.sleep(0.5)
    assert page.evaluate(READ_GAIN) != gain0  # the off-screen plot's source has its new data ...
    assert page.evaluate(VIEW_STATE, hidden)["paints"] == 0  # ... the plot has not painted it yet ...
    drawn, held = page.evaluate(TAKEN_IN, gain)  # (a PI's phase does not change with kc; its gain does)
    assert not np.allclose(drawn, held)  # ... nor taken it in
    page.evaluate("(id) => Bokeh.index.find_one(Bokeh.documents[0].get_model_by_id(id)).el.scrollIntoView()", gain)
    wait_until(lambda: page.evaluate(VIEW_STATE, gain)["paints"] >= 1, what="the Bode magnitude plot's repaint in view")
    wait_until(lambda: page.evaluate(VIEW_STATE, hidden)["paints"] >= 1, what="the Bode phase plot's repaint in view")
    drawn, held = page.evaluate(TAKEN_IN, gain)
    np.testing.assert_array_equal(drawn, held)
    assert page_log.errors == []


COUNT_STYLE_READS = """() => {
  // every computed-style lookup from BokehJS's own bundle (not its table widget's, SlickGrid)
  const read = window.getComputedStyle;
  window.__imc_style_reads = 0;
  window.getComputedStyle = function (...args) {
    const stack = new Error().stack || "";
    if (/bokeh(\\.min)?\\.js/.test(stack)) {
      window.__imc_style_reads += 1;
    }
    return read.apply(this, args);
  };
}"""


FIGURES = """() => {
  const {Plot} = Bokeh.require("models/plots/plot");
  return [...Bokeh.documents[0].all_models].filter((model) => model instanceof Plot).length;
}"""


def test_figures_read_no_computed_style_while_painting(page, page_log, ui_served):
    """A λ change repaints the figures without asking for computed styles (app/compat/bokehjs_style_reads.py).

    Without the patch BokehJS looks up each visual's CSS custom properties and each figure's font size
    at every paint: over a thousand lookups for one λ change, each forcing a style recalculation.
    With it a figure reads its font size once per layout, so a few lookups at most remain.
    """
    dash = open_app(page, ui_served)
    wait_for_prototype_patch(page, "core/visuals/visual", "VisualProperties", STYLE_READS_MARKER)
    wait_for_prototype_patch(page, "models/plots/plot_canvas", "PlotView", FONT_SIZE_MARKER)
    shown = dash.plots.setpoint.y.id
    page.evaluate(COUNT_PAINTS, [shown])
    page.evaluate(COUNT_STYLE_READS)
    y0 = browser_y(page)
    set_lam_in_browser(page, dash, round(dash.state.lam * 1.5, 3))
    wait_until(lambda: not np.array_equal(browser_y(page), y0), what="the re-rendered setpoint plot")
    wait_until(lambda: page.evaluate(VIEW_STATE, shown)["paints"] >= 1, what="the setpoint plot's repaint")
    time.sleep(0.5)
    reads = page.evaluate("() => window.__imc_style_reads")
    figures = page.evaluate(FIGURES)
    assert figures >= 8
    assert reads <= figures, f"{reads} computed-style lookups by BokehJS for one λ change"
    assert page_log.errors == []


VISUAL_PROPERTIES_SET = """(names) => {
  // every stylesheet of the page (documents, shadow roots, adopted sheets) and every style attribute
  const pattern = new RegExp(`--bk-[a-z-]*(${names.join("|")})\\s*:`);
  let sheets = 0;
  const found = [];
  const scan = (sheet) => {
    sheets += 1;
    for (const rule of sheet.cssRules) {
      if (pattern.test(rule.cssText)) found.push(rule.cssText.slice(0, 200));
    }
  };
  const walk = (root) => {
    for (const sheet of [...root.styleSheets, ...(root.adoptedStyleSheets || [])]) scan(sheet);
    for (const el of root.querySelectorAll("*")) {
      const inline = el.getAttribute("style");
      if (inline && pattern.test(inline)) found.push(inline.slice(0, 200));
      if (el.shadowRoot) walk(el.shadowRoot);
    }
  };
  walk(document);
  return {sheets, found};
}"""


def test_no_stylesheet_sets_bokeh_visual_properties(page, page_log, ui_served):
    """The premise of app/compat/bokehjs_style_reads.py: no stylesheet of the page sets a ``--bk-*`` visual property.

    The patch answers BokehJS's lookups of those custom properties as "not set" without asking the
    browser, which is exact only while nothing in the page sets one (Bokeh, Panel, this app's CSS).
    """
    open_app(page, ui_served)
    page.evaluate("() => window.scrollTo(0, document.body.scrollHeight)")
    scanned = page.evaluate(VISUAL_PROPERTIES_SET, list(VISUAL_NAMES))
    assert scanned["sheets"] > 100, scanned["sheets"]  # the whole page was scanned, shadow roots included
    assert scanned["found"] == []
    assert page_log.errors == []
