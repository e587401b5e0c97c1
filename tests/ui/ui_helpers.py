"""Helpers of the real-browser tests: open the app, read BokehJS data and Panel's shadow-DOM text, wait."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

READ_Y = """(name) => {
  const doc = Bokeh.documents[0];
  const source = doc.get_model_by_name(name);
  if (!source) return null;
  const data = source.data instanceof Map ? Object.fromEntries(source.data) : source.data;
  return Array.from(data.y);
}"""


DEEP_TEXT = """(el) => {
  const walk = (n) => {
    if (n.nodeType === Node.TEXT_NODE) return n.textContent;
    let text = n.shadowRoot ? walk(n.shadowRoot) : "";
    for (const c of n.childNodes) text += walk(c);
    return text;
  };
  return walk(el);
}"""


def deep_text(page: Any, css: str) -> str:
    """Text of the first element matching ``css``, including its shadow trees (Panel renders into them)."""
    return page.locator(css).first.evaluate(DEEP_TEXT)


def open_app(page: Any, served: Any, query: str = "") -> Any:
    """Load the page, wait until BokehJS rendered the plots, return the session's server-side dashboard."""
    before = len(served.sessions)
    page.goto(served.url + query)
    page.wait_for_selector(".imc-view-setpoint canvas", timeout=30_000)
    page.wait_for_function("() => window.Bokeh && Bokeh.documents.length > 0 && "
                           "Bokeh.documents[0].get_model_by_name('setpoint-pid') !== null", timeout=30_000)
    dash = served.latest(after=before)
    page.wait_for_function(f"(n) => ({READ_Y})('setpoint-pid') !== null && ({READ_Y})('setpoint-pid').length == n",
                           arg=len(dash.plots.setpoint.pid.data["y"]), timeout=30_000)
    wait_for_whole_page(page, dash)
    return dash


def wait_for_whole_page(page: Any, dash: Any) -> None:
    """Wait until the views held back from the first document are in the page (app/layout.py, Boxes)."""
    wait_until(lambda: dash.page.complete, what="the server to add the rest of the page")
    page.wait_for_selector(".imc-drawing", state="detached", timeout=30_000)


def browser_y(page: Any, name: str = "setpoint-pid") -> np.ndarray:
    return np.asarray(page.evaluate(READ_Y, name), dtype=float)


def page_href(page: Any) -> str:
    """The page's address as the page sees it (``page.url`` misses ``history`` changes)."""
    return page.evaluate("() => window.location.href")


def set_lam_in_browser(page: Any, dash: Any, value: float) -> None:
    """Change the λ slider's BokehJS model in the page, as a drag does."""
    slider = dash.controls["lam"].widget._slider
    slider_id = next(iter(slider._models.values()))[0].id
    page.evaluate("([id, v]) => { Bokeh.documents[0].get_model_by_id(id).value = v; }", [slider_id, value])


def wait_for_prototype_patch(page: Any, module: str, view: str, marker: str) -> None:
    """Wait until an app/browser.py patch of ``Bokeh.require(module)[view].prototype`` is live in the page."""
    page.wait_for_function(f"() => Bokeh.require('{module}').{view}.prototype.{marker} === true", timeout=10_000)


def wait_until(predicate: Any, timeout: float = 20.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)
