"""The dashboard for one session: state → imccore → plots and cards, updated in place.

:func:`create_dashboard` builds everything inside the call (no module-level mutable state), so
every browser session and every notebook cell gets its own state, figures and callbacks.

:class:`Dashboard` builds the session's panes and wires the state to them; it routes each change
of the state to the work it needs (:meth:`Dashboard._apply`). The rest of a session's behaviour is
in one module per concern, mixed into the class (they share the session's state and panes):

- :mod:`app.refresh`: evaluation, the stale display, the update cadence, the secondary views;
- :mod:`app.rule_controls`: the rule menu, λ and n controls that follow the model;
- :mod:`app.data_section`: the Data section (fit a model, "Use this model");
- :mod:`app.share_link`: the state in the address bar (functions, no state of their own).
"""

from __future__ import annotations

import sys
import time
import weakref
from typing import Any

import panel as pn
from panel.io.state import set_curdoc

import imccore as ic

from . import compare, engine, panes, share_link, theme
from .cards import TuningCard
from .controls import error_target, fit_range, make_controls
from .data_section import DataSection
from .discrete import SampledPanel
from .downloads import download_buttons
from .fitted import describe_link
from .guard import install_log_filter
from .implementation import ImplementationPanel, ImplementationSettings, YourPIDEntry
from .layout import Panes, build_layout
from .plots import Plots
from .presets import examples_menu, preset_panel
from .refresh import ViewRefresh, log
from .rule_controls import RuleControls
from .state import MANUAL, URL_NAMES, DashboardState

#: Parameters whose change only re-formats the tuning card.
DISPLAY_ONLY = {"form", "time_unit"}
#: Parameters that the trade-off sweep and the rule overlays do not depend on.
NOT_SECONDARY = {"lam", "form", "time_unit"}
#: The one-line hint a first-time user sees at the top of the page.
INTRO = ("Pick a process model and a tuning rule on the left, then drag λ: every plot and the controller card follow. "
         "Or load a worked example, or fit your data below.")


class Dashboard(ViewRefresh, RuleControls, DataSection):
    """State, widgets, figures and callbacks of one session.

    Parameters
    ----------
    state : DashboardState, optional
        Initial state (default: FOPDT 2e^{-2s}/(10s+1), IMC row B).
    sync_url : bool
        Mirror the state in the URL query string (server sessions only).
    defer : bool
        Run the trade-off sweep and the rule overlays shortly after a change instead of at once
        (server sessions only; without a server session they always run at once).
    template : bool, optional
        Page template with a sidebar (default outside notebooks) or a plain row (default in a
        Jupyter kernel, where a full-page template does not fit a cell).
    progressive : bool, optional
        Send the first screen first and the views below it once the browser has shown it (default:
        in a server session with ``defer``). A client that never reports the page as shown (Panel's
        ``onload``, BokehJS's ``document_ready`` event) gets only the first screen; ``False`` sends the
        whole page in the first document.

    Attributes
    ----------
    document : bokeh.document.Document or None
        The session's document (``None`` outside a server or notebook context).
    snapshot : Snapshot or None
        The last valid evaluation; the plots show it.
    errors : dict of str to str
        Messages currently shown beside controls (``"general"`` for the page-level alert).
    page : app.layout.Page
        The laid-out page (``page.complete`` once the views held back from the first document are in).
    """

    def __init__(self, state: DashboardState | None = None, sync_url: bool = True, defer: bool = True,
                 template: bool | None = None, progressive: bool | None = None) -> None:
        install_log_filter()
        self.document = pn.state.curdoc
        self.state = state if state is not None else DashboardState()
        self.defer = defer
        self.snapshot: engine.Snapshot | None = None
        self.sweep: engine.Sweep | None = None
        self.overlays: list[engine.Overlay] = []
        self.compared: list[compare.Compared] = []
        self._compared_for: Any = None
        self.comparison = compare.ComparisonTable(self._select_rule)
        self.errors: dict[str, str] = {}
        self._error_cycle: dict[str, int] = {}
        self._cycle = 0
        self._lam_pending = False
        self._last_update = 0.0
        self._card_pending = False
        self._last_card = 0.0
        self.updates = 0
        self._secondary_generation = 0
        self._table_generation = 0
        self._laid_out = False
        self._text_pending = None
        self._adjusting = False
        self.plots = Plots()
        self.card = TuningCard()
        self.impl_settings = ImplementationSettings()  # one place for the limits, anti-windup, b, c of both cards
        self.sampled = SampledPanel(defer=defer, implementation=self.impl_settings)
        self.implementation = ImplementationPanel(self.impl_settings, collapsed=True, defer=defer)
        self._rule_tuning: ic.Tuning | None = None  # the last tuning of a rule (Your PID's copy button)
        self.your_pid = YourPIDEntry(self.impl_settings, current_tuning=lambda: self._rule_tuning)
        self.your_pid_panel = pn.Column(
            theme.message_pane("hint", "Your PID: the settings of an existing controller (λ and n are not used; "
                                       "b, c also set the implementation's setpoint weights)."),
            self.your_pid.panel(), visible=False, css_classes=["imc-yourpid-section"], sizing_mode="stretch_width",
            margin=(0, 0, 0, 4))
        self.general_error = panes.Alert("", alert_type="danger", visible=False, css_classes=["imc-error-general"],
                                          sizing_mode="stretch_width", margin=(0, 5))
        self.lam_hint = theme.message_pane("hint", css=("imc-lam-hint",))
        self.lam_warning = theme.message_pane("warning", css=("imc-lam-warning",), visible=False)
        self.reduced = panes.LaTeX("", css_classes=["imc-reduced"], visible=False, margin=(0, 10),
                                    styles={"overflow-x": "auto"}, sizing_mode="stretch_width")
        self.reduction_steps = theme.message_pane("hint", visible=False)
        self.order_hint = theme.message_pane("hint", css=("imc-order-hint",))
        self.stale = panes.HTML("", visible=False, css_classes=["imc-stale"], sizing_mode="stretch_width",
                                stylesheets=[theme.STALE_CSS], margin=(2, 5))
        self.intro = theme.message_pane("hint", INTRO, css=("imc-intro",), margin=(2, 10))
        self._make_data_section()
        self._views: list[Any] = []
        self._stale_shown = False
        self.controls = make_controls(self.state, self._report_rejection)
        before = self.state.values()
        if sync_url:  # a shared link's values are in the state before the first evaluation
            share_link.sync(self.state, self._show_error)
        share_link.restore_your_pid(self.state, self.your_pid, self._show_error)
        self._restore_implementation()
        if self.state.fit:
            self._show_fit_note(describe_link(self.state.fit))
        self._initial_model({k for k, v in self.state.values().items() if v != before[k]})
        self.state.param.watch(self._on_change, list(URL_NAMES))
        self.your_pid.param.watch(self._on_your_pid, "version")
        self.impl_settings.param.watch(self._on_implementation, list(share_link.IMPLEMENTATION_NAMES))
        self.refresh()
        progressive = self._deferring() is not None and progressive is not False
        self.page = build_layout(self._panes(), template=not _in_notebook() if template is None else template,
                                 progressive=progressive)
        self.layout = self.page.root
        self._views = self.page.views
        self._laid_out = True
        if progressive:  # the rest of the page, and then the sweep and overlays, once the first screen is shown
            pn.state.onload(_call_weakly(self._fill_page))
        else:
            self._schedule_secondary()

    def _panes(self) -> Panes:
        """What the page lays out."""
        messages = {"fit_note": self.fit_note,
                    "general_error": self.general_error, "lam_hint": self.lam_hint, "lam_warning": self.lam_warning,
                    "order_hint": self.order_hint, "reduced": self.reduced, "reduction_steps": self.reduction_steps,
                    "stale": self.stale, "intro": self.intro}
        controls = {name: ctl.panel for name, ctl in self.controls.items()}
        controls["your_pid"] = self.your_pid_panel
        return Panes(controls=controls, messages=messages,
                     plots=self.plots, card=self.card,
                     downloads=download_buttons(self.current, self.comparison_csv, lambda: self.overlays),
                     comparison=pn.pane.Bokeh(self.comparison.table, sizing_mode="stretch_width"),
                     presets=preset_panel(self.load_preset), examples_menu=examples_menu(self.load_preset),
                     sampled=self.sampled.panel(), implementation=self.implementation.panel(), data=self.data_card)

    def _fill_page(self) -> None:
        """Add the next group of views held back from the first document; the next group follows on the
        next tick (a change the user makes meanwhile runs in between), the secondary views after the last."""
        doc = self.document
        with set_curdoc(doc), pn.io.hold(doc), doc.models.freeze():  # the model graph recomputed once per group
            more = self.page.fill()
        if more:
            doc.add_next_tick_callback(self._fill_page)
        else:
            self._schedule_secondary()

    def _on_your_pid(self, *_events: Any) -> None:
        """Your PID changed: its settings go into the state (and the link); the views follow if it is in force."""
        text = self.your_pid.link_text()
        if text != self.state.your_pid:
            self.state.your_pid = text  # _on_change runs the update
        elif self.state.rule == MANUAL:
            self._update({"your_pid"})


    def _on_implementation(self, *_events: Any) -> None:
        """An Implementation setting changed: the link's ``impl`` value follows (its cards update themselves)."""
        if self.snapshot is not None:  # the comparison table's real-loop columns follow the settings
            self._schedule_secondary()
        text = share_link.implementation_text(self.impl_settings)
        if text != self.state.impl:
            self._adjusting = True
            try:
                self.state.impl = text
            finally:
                self._adjusting = False

    def _restore_implementation(self) -> None:
        """The Implementation section from the link's ``impl`` value; the link then shows what is in force."""
        share_link.restore_implementation(self.state.impl, self.impl_settings, self._show_error)
        self._on_implementation()

    def _report_rejection(self, name: str, err: Exception) -> None:
        self._show_error(name, str(err))

    def _on_change(self, *events: Any) -> None:
        if self._adjusting:
            return
        names = {e.name for e in events}
        if self.state.fit and names & set(DashboardState.MODEL_PARAMS):
            self._forget_fit()
        if names == {"lam"} and self._throttle_lam():
            return
        self._update(names)

    def _update(self, names: set[str]) -> None:
        """One update cycle for the changed parameters; errors become messages, never exceptions."""
        self._cycle += 1
        self._last_update = time.monotonic()
        try:
            self._apply(names)
        except ic.ParameterError as err:
            self._show_parameter_error(err)
            self._mark_stale(str(err))
        except Exception as err:  # noqa: BLE001 - the session must survive anything imccore raises
            log.warning("update failed for %s: %s: %s", sorted(names), type(err).__name__, str(err).splitlines()[:1])
            self._show_error("general", f"Could not compute this loop: {type(err).__name__}: {err}")
            self._mark_stale(f"{type(err).__name__}: {err}")

    def _apply(self, names: set[str]) -> None:
        for name in names:
            if name in self.controls:
                fit_range(self.controls[name].widget, getattr(self.state, name))
        if "impl" in names:  # a new link value (the browser's address changed): the Implementation section follows
            self._restore_implementation()
            if names == {"impl"}:
                return
        if self.snapshot is not None and names <= DISPLAY_ONLY:
            self.card.show_form(self.snapshot, self.state.form, self.state.time_unit)
            self._show_comparison()
            return
        if names <= {"your_pid"} and self.state.rule != MANUAL:
            self._schedule_secondary()  # the comparison table's Your PID row
            return
        if names <= {"compare", "sweep_kind"}:
            if self.snapshot is not None and "sweep_kind" in names:
                self.plots.tradeoff.show_current(self.snapshot, self.state.sweep_kind)
            self._schedule_secondary()
            return
        if names & (set(DashboardState.MODEL_PARAMS) | {"rule", "order"}):
            model, _, _ = engine.build_model(self.state)
            self._adjust_to_model(model, names)
        self.refresh()
        if names - NOT_SECONDARY:
            self._schedule_secondary()

    # --- messages -----------------------------------------------------------------------------------

    def _show_parameter_error(self, err: ic.ParameterError) -> None:
        self._show_error(error_target(err.name) or "general", str(err))

    def _show_error(self, name: str, text: str) -> None:
        self.errors[name] = text
        self._error_cycle[name] = self._cycle
        if name in self.controls:
            self.controls[name].show_error(text)
        else:
            self.general_error.object = text
            self.general_error.visible = True

    def _clear_errors(self) -> None:
        """Hide the messages of earlier updates (a message raised during this update stays)."""
        for name in [n for n, cycle in self._error_cycle.items() if cycle < self._cycle]:
            del self.errors[name], self._error_cycle[name]
            if name in self.controls:
                self.controls[name].clear()
            else:
                self.general_error.visible = False

    # --- public -------------------------------------------------------------------------------------

    def current(self) -> tuple[engine.Snapshot | None, dict[str, Any], str, str]:
        """``(snapshot, state values, form, time unit)`` for the downloads."""
        return self.snapshot, self.state.values(), self.state.form, self.state.time_unit

    def load_preset(self, example: Any) -> None:
        """Load one of :data:`imccore.paper.EXAMPLES` in one step."""
        from .presets import preset_values

        self.state.param.update(**preset_values(example))

    def servable(self, title: str = "IMC-PID tuning") -> Any:
        """Mark the layout servable (``panel serve``)."""
        return self.layout.servable(title=title)


def _call_weakly(method: Any) -> Any:
    """A function calling the bound ``method`` while its object lives, without keeping it alive.

    Panel keeps ``onload`` callbacks in a dictionary keyed weakly by the document; a callback that
    held the dashboard (and so the document) would keep a session whose page never reported itself
    shown (a tab closed while loading) alive for ever.
    """
    ref = weakref.WeakMethod(method)

    def call() -> None:
        bound = ref()
        if bound is not None:
            bound()

    return call


def _in_notebook() -> bool:
    """Whether this runs in a Jupyter kernel (and not in a Bokeh server session)."""
    doc = pn.state.curdoc
    return "ipykernel" in sys.modules and not (doc is not None and doc.session_context)


def create_dashboard(**kwargs: Any) -> Any:
    """Build a new dashboard and return its Panel layout (servable, or displayable in a notebook).

    Parameters
    ----------
    **kwargs
        Passed to :class:`Dashboard`.

    Returns
    -------
    panel.viewable.Viewable
        The page; its ``dashboard`` attribute is the :class:`Dashboard`.
    """
    pn.extension("katex", notifications=False)
    dashboard = Dashboard(**kwargs)
    dashboard.layout.dashboard = dashboard
    return dashboard.layout
