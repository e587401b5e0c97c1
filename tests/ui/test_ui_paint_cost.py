"""What keeps a λ change cheap for the browser (issue 11, the λ-change floor), checked in Chromium.

* No widget part asks for a composited layer of its own (``will-change``, ``backface-visibility:
  hidden``): Chromium would assign the page's layers again at every frame a plot repaints in. The one
  element that does is the comparison table's box (``theme.box(own_layer=True)``): its table's many
  paint chunks then go into one layer without each being tested for overlap with the figures' canvases.
* The boxes below the first screen let the browser skip them while out of view
  (``content-visibility: auto``), those in view do not.
* The comparison table, below the first screen, follows a λ change after the plots (its current row
  shows the new λ once the change has settled).
"""

from __future__ import annotations

import pytest
from ui_helpers import open_app, set_lam_in_browser, wait_until  # tests/ui is on sys.path

pytestmark = pytest.mark.ui

#: Every element, shadow trees included, whose computed style promotes it to a layer of its own.
LAYER_HINTS = """() => {
  const found = [];
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.shadowRoot) walk(el.shadowRoot);
      const cs = getComputedStyle(el);
      if (cs.willChange !== 'auto' || cs.backfaceVisibility === 'hidden') found.push(String(el.className));
    }
  };
  walk(document);
  return found;
}"""

#: ``content-visibility`` of each box, by its view class.
BOX_VISIBILITY = """() => {
  const out = {};
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.shadowRoot) walk(el.shadowRoot);
      if (el.classList.contains('imc-box')) {
        const view = [...el.classList].find((c) => c.startsWith('imc-view-') || c === 'imc-tuning-card');
        if (view) out[view] = getComputedStyle(el).contentVisibility;
      }
    }
  };
  walk(document);
  return out;
}"""


TABLE_LAM = """() => {
  const data = Bokeh.documents[0].get_model_by_name('rule-comparison').data;
  return Array.from(data instanceof Map ? data.get('lam') : data.lam);
}"""


def test_no_widget_part_is_a_layer_of_its_own(page, page_log, ui_served):
    open_app(page, ui_served)
    assert page.locator(".noUi-handle").count() > 5  # the sliders are there, shadow DOM or not
    (own,) = page.evaluate(LAYER_HINTS)  # only the comparison table's box
    assert "imc-view-comparison" in own.split()
    assert page_log.errors == []


def test_boxes_below_the_first_screen_are_skipped_while_out_of_view(page, page_log, ui_served):
    open_app(page, ui_served)
    shown = page.evaluate(BOX_VISIBILITY)
    assert shown["imc-view-setpoint"] == "visible" and shown["imc-tuning-card"] == "visible"
    for view in ("imc-view-disturbance", "imc-view-bode", "imc-view-tradeoff", "imc-view-nyquist",
                 "imc-view-comparison", "imc-view-presets"):
        assert shown[view] == "auto", view
    # scrolled into view, a skipped box is drawn: its figure's canvas gets its size
    page.locator(".imc-view-nyquist").first.scroll_into_view_if_needed()
    wait_until(lambda: page.locator(".imc-view-nyquist canvas").first.bounding_box()["height"] > 100,
               what="the Nyquist plot drawn once in view")
    assert page_log.errors == []


def test_the_comparison_table_follows_a_lam_change(page, page_log, ui_served):
    dash = open_app(page, ui_served)
    wait_until(lambda: len(dash.compared) > 5, what="the comparison")
    page.locator(".imc-view-comparison").first.scroll_into_view_if_needed()
    expected_before = list(dash.comparison.source.data["lam"])
    set_lam_in_browser(page, dash, 3.0)
    wait_until(lambda: dash.snapshot.tuning.lam == 3.0, what="λ = 3 on the server")
    current = dash.snapshot.tuning.rule.key
    wait_until(lambda: [r.tuning.lam for r in dash.compared if r.key == current] == [3.0],
               what="the server's table row")
    row = dash.comparison.source.data["key"].index(current)
    expected = list(dash.comparison.source.data["lam"])
    assert expected[row] != expected_before[row]
    wait_until(lambda: page.evaluate(TABLE_LAM) == expected, what="the table's λ column in the page")
    assert page_log.errors == []
