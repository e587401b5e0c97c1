"""Page layout: a sidebar of controls and a responsive grid of cards (BootstrapTemplate, no CDN at run time)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import panel as pn
from bokeh.document import Document
from bokeh.io import curdoc

from . import theme
from .browser import install_fixes
from .downloads import download_buttons
from .presets import preset_panel

if TYPE_CHECKING:
    from .dashboard import Dashboard

TITLE = "IMC-PID tuning with the exact dead time"
PRESETS_TITLE = "The paper's worked examples (its Table 2): load one; printed and recomputed values side by side"


SECTION_CSS = """
.card-header { padding: 0 6px; background-color: #eef3f8; }
.card-title { font-size: 0.98em; margin: 3px 0; color: #0b3c66; }
"""


def _section(title: str, *objects: Any, collapsed: bool = False, css: str = "") -> pn.Card:
    return pn.Card(*objects, title=title, collapsed=collapsed, sizing_mode="stretch_width", margin=(3, 0),
                   css_classes=[css] if css else [], stylesheets=[SECTION_CSS])


def sidebar(d: Dashboard) -> list[Any]:
    """The controls, grouped."""
    c = {name: ctl.panel for name, ctl in d.controls.items()}
    model = _section("Process model", c["model_type"], c["K"], c["tau"], c["tau2"], c["theta"], c["lags"], c["leads"],
                     c["integrator"], c["reduce_order"], d.reduced, d.reduction_steps, css="imc-section-model")
    tuning = _section("Tuning", c["rule"], c["lam"], d.lam_hint, d.lam_warning, c["order"], css="imc-section-tuning")
    plant = _section("Plant mismatch & disturbance", c["plant_gain"], c["plant_time"], c["plant_delay"], c["gd_tau"],
                     css="imc-section-plant")
    display = _section("Display", c["form"], c["time_unit"], c["compare"], c["sweep_kind"], css="imc-section-display")
    share = _section("Share & download",
                     theme.message_pane("hint", "The address bar holds the whole state: copy it to share this tuning."),
                     pn.FlexBox(*download_buttons(d.current), flex_wrap="wrap"),
                     theme.message_pane("hint", "Plots: the save tool in each plot's toolbar writes a PNG."),
                     css="imc-section-share")
    return [d.general_error, model, tuning, plant, display, share]


def main_area(d: Dashboard) -> list[Any]:
    """The views: two columns (responses left, controller and robustness right) that stack on narrow screens."""
    p = d.plots
    setpoint = theme.box("", p.setpoint.y, p.setpoint.u, css="imc-view-setpoint")
    disturbance = theme.box("", p.load.y, p.output.y, css="imc-view-disturbance")
    bode = theme.box("", p.bode.mag, p.bode.phase, css="imc-view-bode")
    controller = theme.box("Controller", d.card.tuning_panel(), d.card.robustness_panel(), css="imc-tuning-card")
    tradeoff = theme.box("", p.tradeoff.fig, css="imc-view-tradeoff")
    nyquist = theme.box("", p.nyquist.fig, css="imc-view-nyquist")
    left = pn.Column(setpoint, disturbance, bode, sizing_mode="stretch_width", styles={"flex": "3 1 470px"},
                     margin=0)
    right = pn.Column(controller, tradeoff, nyquist, sizing_mode="stretch_width", styles={"flex": "2 1 350px"},
                      margin=0)
    presets = theme.box(PRESETS_TITLE, preset_panel(d.load_preset), css="imc-view-presets", flex="1 1 100%")
    grid = pn.FlexBox(left, right, presets, flex_wrap="wrap", align_content="flex-start", align_items="flex-start",
                      sizing_mode="stretch_width")
    return [d.card.kpis, grid]


class DashboardTemplate(pn.template.BootstrapTemplate):
    """BootstrapTemplate (served from Panel's own static files) that builds its document in one pass.

    Bokeh recomputes a document's model graph whenever a root or a JS callback is added; freezing
    the document while the page's models are added does it once (a session starts about twice as fast).

    The page has no busy indicator: Panel's is process-wide (``pn.state.busy``), so every session's
    spinner would turn on while *any* session computes, and each change would patch every open
    session's document, a cost that grows with the number of sessions.
    """

    def server_doc(self, doc: Document | None = None, title: str | None = None, location: bool | Any = True
                   ) -> Document:
        """Add the page to ``doc`` (default: the current document), with model bookkeeping batched."""
        doc = doc or pn.state.curdoc or curdoc()
        with doc.models.freeze():
            install_fixes(doc)
            return super().server_doc(doc, title=title, location=location)


def build_layout(d: Dashboard, template: bool = True) -> Any:
    """The page for one session: the template, or (``template=False``, for notebooks) a plain row."""
    if not template:
        side = pn.Column(*sidebar(d), width=theme.SIDEBAR_WIDTH, margin=(0, 10, 0, 0))
        return pn.Row(side, pn.Column(*main_area(d), sizing_mode="stretch_width"), sizing_mode="stretch_width")
    return DashboardTemplate(
        title=TITLE, sidebar=sidebar(d), main=main_area(d), header_background=theme.ACCENT,
        sidebar_width=theme.SIDEBAR_WIDTH, busy_indicator=None,
    )
