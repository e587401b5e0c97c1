"""What a session builds at page load: collapsed cards wait for their first opening, no layout warnings,
the views below the first screen follow once the browser has shown it.

Expected values: the link's settings as typed in the test; Bokeh's own integrity check (``check_integrity``,
the validation the server runs on every document) for the warnings.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from bokeh.core.validation.check import check_integrity
from bokeh.document import Document
from bokeh.models import Plot, TextInput
from panel.io.state import set_curdoc
from support.serving import ServedApp, serve
from support.sessions import LambdaSession

import imccore as ic
from app import engine
from app.dashboard import Dashboard
from app.layout import build_layout
from app.state import DashboardState


def page_models(d: Dashboard) -> list:
    """The Bokeh models of the session's page (as the server builds them for the browser).

    Built with the new document as Panel's current document, as a server session does: Panel keys its
    shared stylesheets by the current document, so a document an earlier test left current would
    otherwise own them. The document is cleared afterwards, so the next call may lay the page out again.
    """
    doc = Document()
    with set_curdoc(doc):
        doc.add_root(build_layout(d._panes(), template=False).root.get_root(doc))
    models = list(doc.models)
    doc.clear()
    return models


def count(models: list, kind: type) -> int:
    return sum(isinstance(m, kind) for m in models)


def test_collapsed_cards_build_their_contents_when_first_opened() -> None:
    d = Dashboard(state=DashboardState(impl="u_max=1.6;b=0.5"), sync_url=False, defer=False)
    # the link applies at once: the settings object exists from the start, its widgets do not
    assert d.impl_settings.u_max == 1.6 and d.impl_settings.b == 0.5
    assert d.sampled.card.collapsed and d.implementation.card.collapsed
    assert d.implementation.body.objects == [] and d.sampled.content.objects == []
    before = page_models(d)
    d.implementation.card.collapsed = False
    d.sampled.card.collapsed = False
    assert d.implementation.entries["u_max"].widget.value == "1.6"  # the link's value, shown once built
    assert d.implementation.entries["b"].widget.value == "0.5"
    after = page_models(d)
    # the page load carried no figure and no text field of these cards: they appear only once opened
    assert count(after, Plot) - count(before, Plot) == 4 + 4 + 1  # y, u of setpoint and load, twice; Ts sweep
    assert count(after, TextInput) - count(before, TextInput) == 12 + 1  # the 12 implementation fields, Ts


def test_the_page_has_no_fixed_sizing_warnings() -> None:
    d = Dashboard(sync_url=False, defer=False)
    d.implementation.card.collapsed = False
    d.sampled.card.collapsed = False
    warnings = check_integrity(page_models(d)).warning
    assert [w for w in warnings if w.name == "FIXED_SIZING_MODE"] == []


# --- the progressive page: the first document holds the first screen, the rest follows the browser's
# --- document_ready (browser-like protocol sessions, which see every patch)

HELD_BACK_SOURCES = ("load-pid", "output-pid", "bode", "nyquist", "tradeoff")


@pytest.fixture(scope="module")
def progressive_served() -> Iterator[ServedApp]:
    app = serve()  # the production setting: progressive in a server session
    yield app
    app.stop()


def _names(doc: Any) -> set[str]:
    return {m.name for m in doc.models if getattr(m, "name", None)}


def _run(coro: Any) -> Any:
    return asyncio.run(asyncio.wait_for(coro, 60))


def _texts(doc: Any) -> str:
    return " ".join(str(getattr(m, "text", "")) for m in doc.models)


def test_the_first_document_holds_the_first_screen_and_the_rest_follows_document_ready(progressive_served):
    async def scenario() -> tuple[set[str], str, int, set[str], str, int]:
        s = await LambdaSession(progressive_served.url, document_ready=False).open()
        try:
            first = (_names(s.doc), _texts(s.doc), len(s.doc.models))
            await s.send_document_ready(settle=1.0)
            return (*first, _names(s.doc), _texts(s.doc), len(s.doc.models))
        finally:
            await s.close()

    names0, text0, n0, names1, text1, n1 = _run(scenario())
    assert "setpoint-pid" in names0  # the first screen's plot, with its data
    assert not set(HELD_BACK_SOURCES) & names0
    assert "Drawing the Bode plot" in text0 and "Drawing the disturbance responses" in text0
    assert set(HELD_BACK_SOURCES) <= names1
    assert "Drawing" not in text1
    assert n0 < 0.5 * n1, f"the first document has {n0} of the page's {n1} models"
    dash = progressive_served.latest()
    assert dash.page.complete


def test_a_change_before_the_rest_arrives_shows_in_the_views_added_later(progressive_served):
    """The held-back figures are made when added: they show the state in force then, not the first one."""
    async def scenario() -> list[float]:
        before = len(progressive_served.sessions)
        s = await LambdaSession(progressive_served.url, document_ready=False).open()
        try:
            dash = progressive_served.latest(after=before)
            changed: list[bool] = []

            def change() -> None:  # on the server's loop, with the document lock, as a widget event runs
                dash.state.lam = 3.7
                dash.flush()
                changed.append(True)

            dash.document.add_next_tick_callback(change)
            while not changed:
                await asyncio.sleep(0.02)
            await s.send_document_ready(settle=1.0)
            bode = next(m for m in s.doc.models if getattr(m, "name", None) == "bode")
            return list(bode.data["db"])
        finally:
            await s.close()

    db = _run(scenario())
    dash = progressive_served.latest()
    assert dash.state.lam == pytest.approx(3.7)
    model = ic.FOPDT(K=2.0, tau=10.0, theta=2.0)

    def bode_db(lam: float) -> np.ndarray:  # imccore called directly on the same inputs
        return ic.analyze(ic.tune(model, rule="imc-b", lam=lam), n_points=engine.N_POINTS).frequency.magnitude_db

    np.testing.assert_allclose(db, bode_db(3.7))
    assert len(db) != len(bode_db(2.0)) or not np.allclose(db, bode_db(2.0))


def test_the_page_loads_no_mathjax(progressive_served):
    """The formulas are KaTeX; no text pane holds TeX for MathJax, so the page does not load its bundle."""
    status, body = progressive_served.get()
    assert status == 200
    assert "bokeh.min.js" in body and "katex" in body  # the page's own scripts are there
    assert "bokeh-mathjax" not in body


def test_a_text_pane_with_tex_still_gets_mathjax():
    """The patch only narrows Panel's test: a Markdown pane holding TeX still brings the bundle."""
    import panel as pn
    from panel.io import resources

    from app.transport import install

    install()
    doc = Document()
    with set_curdoc(doc):
        plain = pn.pane.Markdown("no math here").get_root(doc)
        tex = pn.pane.Markdown("$$x^2$$").get_root(doc)
        disabled = pn.pane.HTML("$$x^2$$", disable_math=True).get_root(doc)
    assert not resources._panel_use_mathjax([plain])
    assert not resources._panel_use_mathjax([disabled])
    assert resources._panel_use_mathjax([tex])
