"""The page paints its first screen first, then the views below it (issue 11, the first-plot floor).

The first document holds what a 1280×720 screen shows (the controls at the top of the sidebar, the
headline strip, the setpoint plots, the controller card); the boxes below hold a line saying what is
being drawn, at their final height, until the server adds their views once the browser has shown the
first screen (BokehJS's ``document_ready``). Checked in Chromium: what the first painted frame holds,
and that the views added later show the server's data.
"""

from __future__ import annotations

import numpy as np
import pytest
from ui_helpers import READ_Y, deep_text, open_app  # tests/ui is on sys.path

pytestmark = pytest.mark.ui

#: At the first frame in which the setpoint plot holds its data: which held-back sources already
#: exist in the browser's document, and how many placeholder lines the page shows.
FIRST_FRAME = """(() => {
  const names = ['load-pid', 'output-pid', 'bode', 'nyquist', 'tradeoff', 'rule-comparison'];
  const count = (root) => {
    let n = 0;
    for (const el of root.querySelectorAll('*')) {
      if (el.shadowRoot) n += count(el.shadowRoot);
      if (el.classList.contains('imc-drawing')) n += 1;
    }
    return n;
  };
  const poll = () => {
    const doc = window.Bokeh && Bokeh.documents[0];
    const sp = doc && doc.get_model_by_name('setpoint-pid');
    const data = sp && (sp.data instanceof Map ? Object.fromEntries(sp.data) : sp.data);
    if (data && data.y && data.y.length > 0) {
      requestAnimationFrame(() => {
        window.__imc_first = {present: names.filter((n) => doc.get_model_by_name(n) !== null),
                              placeholders: count(document)};
      });
    } else {
      setTimeout(poll, 2);
    }
  };
  poll();
})()"""


def test_the_first_frame_holds_the_first_screen_and_the_rest_follows(page, page_log, ui_served):
    page.add_init_script(FIRST_FRAME)
    dash = open_app(page, ui_served)  # waits until the whole page is in
    first = page.evaluate("() => window.__imc_first")
    assert first["present"] == []  # no figure below the first screen was in the first document
    assert first["placeholders"] >= 6  # disturbance, Bode, trade-off, Nyquist, comparison, examples, ...
    assert "Drawing" not in deep_text(page, ".imc-view-bode")
    for name, source in (("load-pid", dash.plots.load.pid), ("nyquist", dash.plots.nyquist.source)):
        column = "y" if name == "load-pid" else "re"
        browser = page.evaluate(READ_Y.replace("data.y", f"data.{column}"), name)
        np.testing.assert_allclose(browser, source.data[column])
    assert page.locator(".imc-view-bode canvas").count() > 0
    assert page_log.errors == []
