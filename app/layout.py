"""Page layout: a sidebar of controls and a responsive grid of cards (BootstrapTemplate, no CDN at run time)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import panel as pn
from bokeh.document import Document
from bokeh.io import curdoc

from . import theme
from .browser import install_fixes
from .cards import TuningCard
from .controls import phase_axis_control
from .plots import Plots

TITLE = "IMC-PID tuning with the exact dead time"
PRESETS_TITLE = "The paper's worked examples (its Table 2): load one; printed and recomputed values side by side"


@dataclass
class Panes:
    """Everything the page lays out, made by the dashboard (the layout creates only boxes and sections).

    Attributes
    ----------
    controls : dict of str to panel
        Each state parameter's control (widget and its message pane) by parameter name.
    messages : dict of str to pane
        ``general_error``, ``lam_hint``, ``lam_warning``, ``order_hint``, ``reduced``, ``reduction_steps``,
        ``stale`` (the banner saying the display is not of the current controls), ``intro`` (the
        first-time hint).
    plots : Plots
    card : TuningCard
    downloads : list
        The download buttons.
    presets : panel
        The worked examples.
    comparison : panel or None
        The comparison of every applicable rule.
    examples_menu : panel or None
        The worked-example menu shown at the top of the page.
    implementation : panel or None
        The loop as it really runs (:class:`app.implementation.ImplementationPanel`), below the response plots.
    data : panel or None
        The Data section (fit a model to a step test), at the top of the main column.
    sampled : panel or None
        The sampled implementation and code export (:class:`app.discrete.SampledPanel`), last in the main column.
    """

    controls: dict[str, Any]
    messages: dict[str, Any]
    plots: Plots
    card: TuningCard
    downloads: list[Any]
    presets: Any
    comparison: Any = None
    examples_menu: Any = None
    sampled: Any = None
    implementation: Any = None
    data: Any = None


#: A view held back from a progressive page's first document: its box, a function making the box's
#: views, the box's own styles (the placeholder's height is added to them until the views are in).
Held = tuple[Any, Callable[[], list[Any]], dict[str, Any]]

#: The views below the first screen at 1280×720 (css classes of their boxes), in the order they are
#: added to a progressive page, one group per message: what a user scrolls to first comes first.
HELD_BACK = (
    ("imc-view-disturbance", "imc-view-tradeoff", "imc-section-display", "imc-section-share", "imc-yourpid-section"),
    ("imc-view-bode", "imc-view-nyquist"),
    ("imc-view-comparison", "imc-view-presets"),
)


@dataclass
class Page:
    """The laid-out page, the views that are greyed while they show a stale state, the views still to add.

    A progressive page (:func:`build_layout` with ``progressive=True``) first holds the first screen
    only; the boxes below it hold a line saying what is being drawn, at their final height, and
    :meth:`fill` puts their views in, a group at a time, once the browser has shown the first screen.
    """

    root: Any
    views: list[Any] = field(default_factory=list)
    rest: list[list[Held]] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """Whether every view is in its box."""
        return not self.rest

    def fill(self) -> bool:
        """Put the next group of held-back views into their boxes; return whether more groups remain."""
        if self.rest:
            for box, views, styles in self.rest.pop(0):
                box.param.update(objects=[*box.objects[:-1], *views()], styles=styles)  # the placeholder is last
        return bool(self.rest)


class Boxes:
    """Makes the page's boxes; on a progressive page the views of :data:`HELD_BACK` boxes wait.

    A held-back box holds a line saying what is being drawn, at the box's height, until
    :meth:`Page.fill`; its views are made only then (the figures of :class:`app.plots.Plots` are made
    when first used).
    """

    def __init__(self, progressive: bool) -> None:
        self.progressive = progressive
        self.held: dict[str, Held] = {}

    def holds(self, css: str) -> bool:
        """Whether the views of the box with css class ``css`` are held back."""
        return self.progressive and any(css in group for group in HELD_BACK)

    def make(self, make_box: Callable[..., Any], views: Callable[[], list[Any]], css: str, what: str,
             height: int) -> Any:
        """``make_box(*views)``, or on a progressive page ``make_box()`` with the views held back."""
        return self.hold(make_box(), views, css, what, height) if self.holds(css) else make_box(*views())

    def hold(self, box: Any, views: Callable[[], list[Any]], css: str, what: str, height: int) -> Any:
        """Add the placeholder to ``box`` (at ``height`` px) and hold back ``views`` for :meth:`Page.fill`."""
        own = dict(box.styles)
        box.param.update(objects=[*box.objects, theme.message_pane("hint", f"Drawing {what} …",
                                                                   css=("imc-drawing",))],
                         styles={**own, "min-height": f"{height}px"})
        self.held[css] = (box, views, own)
        return box

    def groups(self) -> list[list[Held]]:
        """The held-back views in the order :meth:`Page.fill` adds them."""
        return [[self.held[css] for css in group if css in self.held] for group in HELD_BACK]


COMPARISON_KEY = ("DM: delay margin · IAE sp / load: integrated absolute error after a unit setpoint step / "
                  "a unit load step at the plant input · OS: overshoot · TV(u): total variation of the controller "
                  "output after the setpoint step · with limits or noise in the Implementation section, its "
                  "settings give t sat sp / load: time at an actuator limit, σ(u) load: the noise in u "
                  "(load response) · —: not defined, or the loop is unstable (margins and IAE do "
                  "not apply). Download it under Share & download.")

SECTION_CSS = """
.card-header { padding: 0 6px; background-color: #eef3f8; }
.card-title { font-size: 0.98em; margin: 3px 0; color: #0b3c66; }
"""


def _section(title: str, *objects: Any, collapsed: bool = False, css: str = "") -> pn.Card:
    return pn.Card(*objects, title=title, collapsed=collapsed, sizing_mode="stretch_width", margin=(3, 0),
                   css_classes=[css] if css else [], stylesheets=[SECTION_CSS])


def _held_section(boxes: Boxes, title: str, views: Callable[[], list[Any]], css: str, height: int) -> pn.Card:
    return boxes.make(lambda *objects: _section(title, *objects, css=css), views, css, f"the {title.lower()} controls",
                      height)


def sidebar(p: Panes, boxes: Boxes | None = None) -> list[Any]:
    """The controls, grouped (the sections below the first screen held back by ``boxes``)."""
    c, m = p.controls, p.messages
    boxes = boxes or Boxes(progressive=False)
    model = _section("Process model", c["model_type"], c["K"], c["tau"], c["tau2"], c["theta"], c["lags"], c["leads"],
                     c["integrator"], c["reduce_order"], m["reduced"], m["reduction_steps"], css="imc-section-model")
    tuning = _section("Tuning", c["rule"], c["your_pid"], c["lam"], m["lam_hint"], m["lam_warning"], c["order"],
                      m["order_hint"], css="imc-section-tuning")
    # not held back: an editable slider that never had a view keeps Panel's jscallback registry entry, and
    # with it the session, for ever (app/compat/panel_callback_registry.py frees it with the last view)
    plant = _section("Plant mismatch & disturbance", c["plant_gain"], c["plant_time"], c["plant_delay"], c["gd_tau"],
                     css="imc-section-plant")
    display = _held_section(boxes, "Display", lambda: [c["form"], c["time_unit"], c["compare"], c["sweep_kind"]],
                            css="imc-section-display", height=300)
    share = _held_section(boxes, "Share & download", lambda: [
        theme.message_pane("hint", "The address bar holds the whole state: copy it to share this tuning."),
        pn.FlexBox(*p.downloads, flex_wrap="wrap"),
        theme.message_pane("hint", "Plots: the save tool in each plot's toolbar writes a PNG.")],
        css="imc-section-share", height=150)
    your_pid = c["your_pid"]
    if not your_pid.visible and boxes.holds("imc-yourpid-section"):  # shown only when Your PID is chosen
        fields = list(your_pid.objects)
        your_pid.objects = []
        boxes.hold(your_pid, lambda: fields, "imc-yourpid-section", "the fields of your PID", 0)
    if "fit_note" in m:
        model.insert(0, m["fit_note"])
    return [m["general_error"], model, tuning, plant, display, share]


def main_area(p: Panes, boxes: Boxes | None = None) -> tuple[list[Any], list[Any]]:
    """The views (responses left, controller and robustness right; they stack on narrow screens).

    Returns the main area's objects and the views that are greyed while the display is stale. The
    views below the first screen are made through ``boxes`` (held back on a progressive page).
    """
    pl = p.plots
    boxes = boxes or Boxes(progressive=False)

    def box(title: str, views: Callable[[], list[Any]], css: str, what: str, height: int,
            own_layer: bool = False) -> Any:
        # the heights stand in for the boxes until first shown (theme.box) and for their views until
        # they are in (Boxes.make)
        return boxes.make(lambda *objects: theme.box(title, *objects, css=css, skip_offscreen=height,
                                                     own_layer=own_layer), views, css, what, height)

    h = theme.PLOT_HEIGHT
    setpoint = theme.box("", pl.setpoint.y, pl.setpoint.u, css="imc-view-setpoint")
    disturbance = box("", lambda: [pl.load.y, pl.output.y], "imc-view-disturbance", "the disturbance responses",
                      2 * h)
    bode = box("", lambda: [pl.bode.mag, phase_axis_control(pl.bode), pl.bode.phase], "imc-view-bode",
               "the Bode plot", 2 * h + 40)
    controller = theme.box("Controller", p.card.tuning_panel(), p.card.robustness_panel(), css="imc-tuning-card")
    tradeoff = box("", lambda: [pl.tradeoff.fig], "imc-view-tradeoff", "the trade-off curve", int(1.75 * h) + 10)
    nyquist = box("", lambda: [pl.nyquist.fig], "imc-view-nyquist", "the Nyquist plot", int(1.75 * h) + 50)
    left = pn.Column(setpoint, disturbance, bode, sizing_mode="stretch_width", styles={"flex": "3 1 470px"},
                     margin=0)
    right = pn.Column(controller, tradeoff, nyquist, sizing_mode="stretch_width", styles={"flex": "2 1 350px"},
                      margin=0)
    # The comparison's DataTable stays outside the FlexBox: SlickGrid cannot find its stylesheet when
    # Panel's FlexBox renders it (Bokeh 3.9, Panel 1.9: "SlickGrid Cannot find stylesheet").
    extra = []
    if p.comparison is not None:
        extra.append(box("Every rule that applies to this model (each at its defaults; the current rule "
                         "as tuned now): click a row to select that rule, click a header to sort",
                         lambda: [p.comparison, theme.message_pane("hint", COMPARISON_KEY, margin=(0, 8))],
                         "imc-view-comparison", "the comparison of every rule", 420, own_layer=True))
    presets = box(PRESETS_TITLE, lambda: [p.presets], "imc-view-presets", "the worked examples", 600)
    grid = pn.FlexBox(left, right, flex_wrap="wrap", align_content="flex-start",
                      align_items="flex-start", sizing_mode="stretch_width")
    top = [p.messages["intro"]] if p.examples_menu is None else [
        pn.Row(p.messages["intro"], p.examples_menu, sizing_mode="stretch_width", margin=0)]
    views = [p.card.kpis, setpoint, disturbance, bode, controller, tradeoff, nyquist, *extra]
    last = [] if p.sampled is None else [p.sampled]
    below = [] if p.implementation is None else [p.implementation]
    return [*top, p.messages["stale"], p.card.kpis, grid, *below, *extra, presets, *last], views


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


def build_layout(p: Panes, template: bool = True, progressive: bool = False) -> Page:
    """The page for one session: the template, or (``template=False``, for notebooks) a plain row.

    ``progressive``: the views below the first screen are held back (:meth:`Page.fill` adds them),
    so that the first document, which the browser must receive and build before it paints
    anything, holds only what a 1280×720 screen shows.
    """
    boxes = Boxes(progressive)
    main, views = main_area(p, boxes)
    if p.data is not None:  # below the first-time hint, above everything else: a new user sees it first
        main.insert(1, p.data)
    root: Any
    if not template:
        side = pn.Column(*sidebar(p, boxes), width=theme.SIDEBAR_WIDTH, margin=(0, 10, 0, 0))
        root = pn.Row(side, pn.Column(*main, sizing_mode="stretch_width"), sizing_mode="stretch_width")
    else:
        root = DashboardTemplate(
            title=TITLE, sidebar=sidebar(p, boxes), main=main, header_background=theme.ACCENT,
            sidebar_width=theme.SIDEBAR_WIDTH, busy_indicator=None,
        )
    return Page(root, views, boxes.groups())
