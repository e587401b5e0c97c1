"""Bokeh figures, created once per session and updated in place through their ColumnDataSources.

Each ``show_*`` method assigns complete ``data`` dicts (one document event per source); the caller
batches them with :func:`panel.io.hold`. The data plotted is exactly imccore's arrays.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import numpy as np
from bokeh.core.properties import value
from bokeh.models import ColumnDataSource, CustomJSTransform, DataRange1d, HoverTool, Range1d
from bokeh.models.annotations import Legend, LegendItem, Span, Title
from bokeh.plotting import figure
from bokeh.transform import transform

import imccore as ic

from . import theme
from .engine import MAX_SWEEP_MS, Overlay, Snapshot, Sweep
from .numbers import fmt, fmt_deg

TOOLS = "pan,wheel_zoom,box_zoom,reset,save"
#: Loop responses beyond this magnitude are left out of the Nyquist plot (they would only flatten it).
NYQUIST_CLIP = 50.0
#: The Bode and Nyquist views end this factor above the highest crossover / |S| peak frequency.
VIEW_FACTOR = 5.0
MAX_OVERLAYS = len(theme.COMPARE_COLORS)
#: Phase-axis choices of the Bode plot: label -> mode (the default, first, is what a lecture shows).
PHASE_AXIS_LABELS = {
    "unwrapped, ω ≤ 5 ωc": "band",
    "wrapped (−180°, 180°]": "wrapped",
    "unwrapped, all ω": "all",
}


def new_figure(title: str, x_label: str, y_label: str, *, height: int = theme.PLOT_HEIGHT, title_size: str = "11pt",
               **kw: Any) -> figure:
    """A figure of the dashboard's style (also the Implementation and sampled cards'): toolbar, no logo, light grid.

    ``kw`` goes to :func:`bokeh.plotting.figure` (``x_range``, ``x_axis_type``...).

    Examples
    --------
    >>> new_figure("Setpoint step", "time [s]", "y(t)", height=170).height
    170
    """
    fig = figure(title=title, height=height, sizing_mode="stretch_width",
                 tools=TOOLS, toolbar_location="right", x_axis_label=x_label, y_axis_label=y_label,
                 min_border_left=50, **kw)
    fig.toolbar.logo = None
    for axis_range in (fig.x_range, fig.y_range):
        if isinstance(axis_range, DataRange1d):
            # The browser computes auto-ranges; echoing each to the server is a message per axis per update.
            axis_range.syncable = False
    if isinstance(fig.title, Title):
        fig.title.text_font_size = title_size
    fig.xaxis.axis_label_text_font_style = fig.yaxis.axis_label_text_font_style = "normal"
    fig.grid.grid_line_alpha = 0.4
    return fig


_figure = new_figure  # this module's short name for it


def _legend(fig: figure, items: list[tuple[str, Any]]) -> Legend:
    options: dict[str, Any] = {"click_policy": "hide", "location": "bottom_right", "background_fill_alpha": 0.75,
                               "label_text_font_size": "9pt", "spacing": 0, "padding": 4, "margin": 4}
    legend = Legend(items=[LegendItem(label=label, renderers=[r]) for label, r in items], **options)
    fig.add_layout(legend)
    return legend


def wire(**columns: Any) -> dict[str, np.ndarray]:
    """ColumnDataSource data in float32: half the bytes per update, and 7 digits are beyond any screen.

    The downloads use the full-precision snapshot, never these columns.
    """
    return {name: np.asarray(values, dtype=np.float32) for name, values in columns.items()}


def _empty(*names: str) -> dict[str, list[float]]:
    return {n: [] for n in names}


class ResponsePlots:
    """y(t) and u(t) of one response kind for the PID loop and the ideal IMC loop."""

    def __init__(self, kind: str, title: str, y_label: str, time_unit: str, with_u: bool, reference: float,
                 x_range: Any = None) -> None:
        self.kind = kind
        columns = ("t", "y", "u") if with_u else ("t", "y")
        self.pid = ColumnDataSource(_empty(*columns), name=f"{kind}-pid")
        self.imc = ColumnDataSource(_empty(*columns), name=f"{kind}-imc")
        t_label = f"time [{time_unit}]"
        kw = {"x_range": x_range} if x_range is not None else {}
        self.y = _figure(title, t_label, y_label, **kw)
        self.y.add_layout(Span(location=reference, dimension="width", line_color=theme.REFERENCE_COLOR,
                               line_dash="dotted", line_width=1))
        r_pid = self.y.line("t", "y", source=self.pid, line_color=theme.PID_COLOR, line_width=2.2)
        r_imc = self.y.line("t", "y", source=self.imc, line_color=theme.IMC_COLOR, line_width=2, line_dash="dashed")
        # With plant mismatch: the same PID on the plant without mismatch, thin (hidden until used).
        self.nominal = ColumnDataSource(_empty(*columns), name=f"{kind}-nominal")
        self.nominal_renderers = [self.y.line("t", "y", source=self.nominal, line_color=theme.PID_COLOR,
                                              line_width=1.1, line_alpha=0.7, visible=False)]
        self.legend_items = [("IMC-PID loop", r_pid), (imc_label(None), r_imc)]
        self.legend = _legend(self.y, self.legend_items)
        self.nominal_item = LegendItem(label=NOMINAL_LABEL, renderers=[cast(Any, self.nominal_renderers[0])],
                                       visible=False)
        cast(list[Any], self.legend.items).append(self.nominal_item)
        self._imc_order: int | None = None
        self.overlay_sources: list[ColumnDataSource] = []
        self.overlay_renderers: list[tuple[Any, Any, LegendItem]] = []
        self.y.add_tools(HoverTool(renderers=[r_pid], tooltips=[("t", "@t{0.00}"), ("y", "@y{0.000}")],
                                   mode="vline"))
        self.u = None
        if with_u:
            self.u = _figure("", t_label, "controller output u(t)", x_range=self.y.x_range,
                             height=int(theme.PLOT_HEIGHT * 0.75))
            self.u.line("t", "u", source=self.pid, line_color=theme.PID_COLOR, line_width=2)
            self.u.line("t", "u", source=self.imc, line_color=theme.IMC_COLOR, line_width=1.8, line_dash="dashed")
            self.nominal_renderers.append(self.u.line("t", "u", source=self.nominal, line_color=theme.PID_COLOR,
                                                      line_width=1.1, line_alpha=0.7, visible=False))

    def show(self, snapshot: Snapshot) -> None:
        """Plot the snapshot's responses of this kind; the ideal IMC entry names its filter order."""
        order = snapshot.analysis.imc_design.order
        if order != self._imc_order:
            self._imc_order = order
            cast(LegendItem, self.legend.items[1]).label = value(imc_label(order))
        nominal = snapshot.nominal or {}
        shown = self.kind in nominal
        sources = [(self.pid, snapshot.analysis.feedback), (self.imc, snapshot.analysis.imc)]
        if shown:
            sources.append((self.nominal, nominal))
        elif self.nominal_item.visible:
            self.nominal.data = _empty(*self.nominal.data)
        for source, responses in sources:
            resp = responses[self.kind]
            source.data = wire(t=resp.t, y=resp.y, u=resp.u) if self.u is not None else wire(t=resp.t, y=resp.y)
        if self.nominal_item.visible != shown:
            self.nominal_item.visible = shown
            cast(LegendItem, self.legend.items[0]).label = value(MISMATCH_LABEL if shown else "IMC-PID loop")
            for renderer in self.nominal_renderers:
                renderer.visible = shown

    def _add_overlays(self) -> None:
        """Line glyphs for other rules' responses, on y and, if drawn, u: made when first asked for.

        Most sessions never overlay a rule; these 20 hidden renderers and their sources were a fifth of
        the models a page load sends and a browser builds.
        """
        columns = ("t", "y", "u") if self.u is not None else ("t", "y")
        prefix = "overlay" if self.kind == "setpoint" else f"overlay-{self.kind}"
        self.overlay_sources = [ColumnDataSource(_empty(*columns), name=f"{prefix}-{i}") for i in range(MAX_OVERLAYS)]
        self.overlay_renderers = []
        for source, color in zip(self.overlay_sources, theme.COMPARE_COLORS, strict=True):
            r = self.y.line("t", "y", source=source, line_color=color, line_width=1.6, line_dash="dotdash",
                            visible=False)
            ru = None
            if self.u is not None:
                ru = self.u.line("t", "u", source=source, line_color=color, line_width=1.4, line_dash="dotdash",
                                 visible=False)
            item = LegendItem(label="", renderers=[cast(Any, r)], visible=False)
            cast(list[Any], self.legend.items).append(item)
            self.overlay_renderers.append((r, ru, item))

    def show_overlays(self, overlays: list[Overlay]) -> None:
        """Plot other rules' responses of this kind (at most :data:`MAX_OVERLAYS`), labelled by rule name."""
        if not self.overlay_sources:
            if not any(self.kind in ov.responses for ov in overlays):
                return
            self._add_overlays()
        for i, (source, (renderer, u_renderer, item)) in enumerate(zip(self.overlay_sources, self.overlay_renderers,
                                                                        strict=True)):
            shown = i < len(overlays) and self.kind in overlays[i].responses
            if shown:
                ov = overlays[i]
                resp = ov.responses[self.kind]
                source.data = wire(t=resp.t, y=resp.y, u=resp.u) if self.u is not None else wire(t=resp.t, y=resp.y)
                lam = f", {'τc' if ic.RULES[ov.rule].parameter == 'tau_c' else 'λ'} = {fmt(ov.lam)}" \
                    if ov.lam is not None else ""
                item.label = value(f"{ov.title}{lam}")
            elif renderer.visible:
                source.data = _empty(*source.data)
            if renderer.visible != shown:
                renderer.visible = item.visible = shown
                if u_renderer is not None:
                    u_renderer.visible = shown


#: Legend entries with plant mismatch on: the loop on the mismatched plant, and on the plant without it.
MISMATCH_LABEL = "IMC-PID loop, plant with mismatch"
NOMINAL_LABEL = "IMC-PID loop, plant without mismatch (nominal)"


def imc_label(order: int | None) -> str:
    """Legend entry of the ideal IMC trace, with the filter order n it uses."""
    return "ideal IMC (exact dead time)" if order is None else f"ideal IMC, n = {order} (exact dead time)"


class SetpointPlots(ResponsePlots):
    """Setpoint response (y and u) with optional overlays of other rules."""

    def __init__(self, time_unit: str) -> None:
        super().__init__("setpoint", "Setpoint step: output y(t)", "output y(t)", time_unit, with_u=True,
                         reference=1.0)


class BodePlots:
    """Bode magnitude and phase of the loop L(jω), with the gain and phase margins marked."""

    def __init__(self, time_unit: str) -> None:
        w_label = f"frequency ω [rad/{time_unit}]"
        self.source = ColumnDataSource(_empty("w", "db", "phase"), name="bode")
        self.gm = ColumnDataSource(_empty("x", "y0", "y1", "tx", "ty", "text"), name="bode-gm")
        self.pm = ColumnDataSource(_empty("x", "y0", "y1", "tx", "ty", "text"), name="bode-pm")
        self.mag = _figure("Bode diagram of L(jω) = C(jω)G(jω)", w_label, "|L| [dB]", x_axis_type="log")
        self.phase = _figure("", w_label, "phase of L [°]", x_axis_type="log", x_range=self.mag.x_range)
        self.mag.add_layout(Span(location=0, dimension="width", line_color=theme.REFERENCE_COLOR, line_dash="dotted"))
        self.mag.line("w", "db", source=self.source, line_color=theme.PID_COLOR, line_width=2)
        self.phase_line = self.phase.line("w", "phase", source=self.source, line_color=theme.PID_COLOR, line_width=2)
        for fig, src, color in ((self.mag, self.gm, theme.IMC_COLOR), (self.phase, self.pm, theme.OKABE_ITO["green"])):
            fig.segment("x", "y0", "x", "y1", source=src, line_color=color, line_width=3)
            fig.scatter("x", "y0", source=src, color=color, size=7)
            fig.text("tx", "ty", text="text", source=src, text_color=color, text_font_size="9pt",
                     x_offset=6, text_baseline="middle")
        self.phase_ref = ColumnDataSource(_empty("w", "ref"), name="bode-phase-ref")
        self.phase.line("w", "ref", source=self.phase_ref, line_color=theme.REFERENCE_COLOR, line_dash="dotted")
        # The wrapped phase, with a gap at each wrap (filled only while shown; "bode" keeps the phase as computed).
        self.wrapped = ColumnDataSource(_empty("w", "phase"), name="bode-phase-wrapped")
        self.wrapped_line = self.phase.line("w", "phase", source=self.wrapped, line_color=theme.PID_COLOR,
                                            line_width=2, visible=False)
        self.mag.x_range = self.phase.x_range = Range1d(start=1e-3, end=1e2)
        self.phase.y_range = Range1d(start=-360.0, end=0.0)
        self.phase_mode = "band"
        self._snapshot: Snapshot | None = None

    def set_phase_mode(self, mode: str) -> None:
        """Show the phase unwrapped up to 5× the crossover (``band``), wrapped to (−180°, 180°] or over all ω."""
        if mode not in PHASE_AXIS_LABELS.values():
            raise ValueError(f"phase axis mode must be one of {sorted(PHASE_AXIS_LABELS.values())}, not {mode!r}")
        if mode != self.phase_mode:
            self.phase_mode = mode
            if self._snapshot is not None:
                self.show(self._snapshot)

    def show(self, snapshot: Snapshot) -> None:
        """Plot the snapshot's loop frequency response and margins."""
        self._snapshot = snapshot
        fr, mg = snapshot.analysis.frequency, snapshot.analysis.margins
        self.source.data = wire(w=fr.omega, db=fr.magnitude_db, phase=fr.phase_deg)
        mode = self.phase_mode
        low, high = view_window(snapshot) if mode != "all" else (float(fr.omega[0]), float(fr.omega[-1]))
        self.mag.x_range.update(start=low, end=high)
        wrapped = mode == "wrapped"
        if wrapped:
            w, phase_w = wrapped_phase(fr.omega, fr.phase_deg)
            self.wrapped.data = wire(w=w, phase=phase_w)
            self.phase.y_range.update(start=-190.0, end=190.0)
        else:
            if self.wrapped_line.visible:
                self.wrapped.data = _empty("w", "phase")
            inside = (fr.omega >= low) & (fr.omega <= high)
            phase = fr.phase_deg[inside] if inside.any() else fr.phase_deg
            pad = 0.05 * max(float(np.ptp(phase)), 90.0)
            self.phase.y_range.update(start=float(np.min(phase)) - pad, end=float(np.max(phase)) + pad)
        if self.wrapped_line.visible != wrapped:
            self.wrapped_line.visible = wrapped
            self.phase_line.visible = not wrapped
        stable = snapshot.stable  # an unstable loop's margins are not drawn (they do not apply)
        gm = _finite(mg.gm_db) if stable else None
        if gm is not None and mg.w180:
            self.gm.data = {"x": [mg.w180], "y0": [-gm], "y1": [0.0], "tx": [mg.w180], "ty": [-gm / 2],
                            "text": [f"GM {fmt(gm)} dB"]}
        else:
            self.gm.data = _empty("x", "y0", "y1", "tx", "ty", "text")
        pm = _finite(mg.pm_deg) if stable else None
        if pm is not None and mg.wc:
            phase_wc = float(np.interp(np.log(mg.wc), np.log(fr.omega), fr.phase_deg))
            if wrapped:
                phase_wc = float(wrap_degrees(np.array([phase_wc]))[0])
            ref = phase_wc - pm
            self.pm.data = {"x": [mg.wc], "y0": [phase_wc], "y1": [ref], "tx": [mg.wc], "ty": [(phase_wc + ref) / 2],
                            "text": [f"PM {fmt_deg(pm)}"]}
            self.phase_ref.data = {"w": [fr.omega[0], fr.omega[-1]], "ref": [ref, ref]}
        else:
            self.pm.data = _empty("x", "y0", "y1", "tx", "ty", "text")
            self.phase_ref.data = {"w": [fr.omega[0], fr.omega[-1]], "ref": [-180.0, -180.0]}


def wrap_degrees(phase: np.ndarray) -> np.ndarray:
    """Phase in degrees wrapped to (−180°, 180°]."""
    return 180.0 - np.mod(180.0 - phase, 360.0)


def wrapped_phase(omega: np.ndarray, phase_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(ω, phase)`` wrapped to (−180°, 180°], with a NaN gap at each wrap (no line drawn across the axis)."""
    wrapped = wrap_degrees(phase_deg)
    jumps = np.flatnonzero(np.abs(np.diff(wrapped)) > 180.0) + 1
    return (np.insert(omega.astype(float), jumps, np.nan), np.insert(wrapped, jumps, np.nan))


class NyquistPlot:
    """Nyquist curve of L(jω) with the critical point −1 and the Ms circle (centre −1, radius 1/Ms)."""

    def __init__(self) -> None:
        self.source = ColumnDataSource(_empty("re", "im", "w"), name="nyquist")
        # The Ms circle is one ellipse glyph in data units (centre, diameter): three numbers per change, not a polygon.
        self.circle = ColumnDataSource(_empty("x", "y", "d"), name="ms-circle")
        self.label = ColumnDataSource(_empty("x", "y", "text"), name="ms-label")
        self.fig = _figure("Nyquist diagram of L(jω)", "Re L", "Im L", height=int(theme.PLOT_HEIGHT * 1.75),
                           x_range=Range1d(start=-2.6, end=1.2), y_range=Range1d(start=-2.2, end=1.2),
                           match_aspect=True)
        self.fig.add_layout(Span(location=0, dimension="width", line_color="#cccccc"))
        self.fig.add_layout(Span(location=0, dimension="height", line_color="#cccccc"))
        mirror = CustomJSTransform(v_func="return xs.map((v) => -v)")  # ω < 0: the complex conjugate
        self.fig.line("re", transform("im", mirror), source=self.source, line_color=theme.PID_COLOR, line_alpha=0.35,
                      line_dash="dashed")
        curve = self.fig.line("re", "im", source=self.source, line_color=theme.PID_COLOR, line_width=2)
        ms = self.fig.ellipse("x", "y", width="d", height="d", source=self.circle, fill_color=None,
                              line_color=theme.IMC_COLOR, line_width=1.6, line_dash="dashed")
        crit = self.fig.scatter([-1.0], [0.0], marker="x", size=12, line_width=3, color=theme.OKABE_ITO["black"])
        self.fig.text("x", "y", text="text", source=self.label, text_color=theme.IMC_COLOR, text_font_size="9pt")
        _legend(self.fig, [("L(jω), ω > 0", curve), ("Ms circle", ms), ("−1", crit)]).location = "bottom_left"
        self.fig.add_tools(HoverTool(renderers=[curve], tooltips=[("ω", "@w{0.000}"), ("L", "@re{0.00} + j@im{0.00}")]))

    def show(self, snapshot: Snapshot) -> None:
        """Plot the snapshot's loop response in the complex plane."""
        fr, mg = snapshot.analysis.frequency, snapshot.analysis.margins
        keep = (np.abs(fr.L) <= NYQUIST_CLIP) & (fr.omega <= view_window(snapshot)[1])
        re, im = np.where(keep, fr.L.real, np.nan), np.where(keep, fr.L.imag, np.nan)
        self.source.data = wire(re=re, im=im, w=fr.omega)
        ms = _finite(mg.ms)
        if ms is not None and ms > 0:
            r = 1.0 / ms
            self.circle.data = {"x": [-1.0], "y": [0.0], "d": [2.0 * r]}
            self.label.data = {"x": [-1.0 + r * 0.75], "y": [r * 0.75], "text": [f"Ms = {fmt(ms)}"]}
        else:
            self.circle.data = _empty("x", "y", "d")
            self.label.data = _empty("x", "y", "text")


class TradeoffPlot:
    """IAE against Ms as lambda sweeps its range; the current lambda is the large marker."""

    def __init__(self) -> None:
        self.source = ColumnDataSource(_empty("ms", "iae", "lam"), name="tradeoff")
        self.current = ColumnDataSource(_empty("ms", "iae", "lam"), name="tradeoff-current")
        self.fig = _figure("Trade-off: performance vs robustness as λ varies", "Ms (peak sensitivity)", "IAE",
                           height=int(theme.PLOT_HEIGHT * 1.75))
        line = self.fig.line("ms", "iae", source=self.source, line_color=theme.REFERENCE_COLOR, line_width=1.5)
        dots = self.fig.scatter("ms", "iae", source=self.source, size=6, color=theme.PID_COLOR)
        star = self.fig.scatter("ms", "iae", source=self.current, marker="star", size=18,
                                color=theme.OKABE_ITO["orange"], line_color="black")
        self.rules = ColumnDataSource(_empty("ms", "iae", "rule"), name="tradeoff-rules")
        others = self.fig.scatter("ms", "iae", source=self.rules, marker="diamond", size=11,
                                  color=theme.OKABE_ITO["green"], line_color="black")
        self.fig.add_tools(HoverTool(renderers=[others], tooltips=[("rule", "@rule"), ("Ms", "@ms{0.000}"),
                                                                   ("IAE", "@iae{0.000}")]))
        _legend(self.fig, [("λ sweep", dots), ("current λ", star), ("other rules at their defaults (hover)", others)]
                ).location = "top_right"
        self.fig.add_tools(HoverTool(renderers=[dots, star, line],
                                     tooltips=[("λ", "@lam{0.000}"), ("Ms", "@ms{0.000}"), ("IAE", "@iae{0.000}")]))

    def show_rules(self, compared: list[Any], current: str, kind: str) -> None:
        """Mark every other applicable rule at its defaults (stable loops with Ms <= the sweep's limit)."""
        data: dict[str, list[Any]] = {"ms": [], "iae": [], "rule": []}
        for c in compared:
            resp = c.analysis.feedback.get(kind)
            ms = _finite(c.analysis.margins.ms)
            if c.key == current or resp is None or ms is None or not c.analysis.margins.stable or ms > MAX_SWEEP_MS:
                continue
            data["ms"].append(ms)
            data["iae"].append(float(resp.metrics.iae))
            data["rule"].append(c.title)
        self.rules.data = data

    def show_sweep(self, sweep: Sweep) -> None:
        """Plot the sweep."""
        self.source.data = {"ms": sweep.ms, "iae": sweep.iae, "lam": sweep.lam}
        label = "IAE, load step at plant input" if sweep.kind == "load" else "IAE, setpoint step"
        self.fig.yaxis.axis_label = label

    def show_current(self, snapshot: Snapshot, kind: str) -> None:
        """Mark the snapshot's (Ms, IAE); nothing when the metric is not computed or the loop is unstable."""
        ms = _finite(snapshot.analysis.margins.ms)
        resp = snapshot.analysis.feedback.get(kind)
        iae = _finite(resp.metrics.iae) if resp is not None else None
        lam = snapshot.tuning.lam
        if ms is None or iae is None or not snapshot.stable:
            self.current.data = _empty("ms", "iae", "lam")
        else:
            self.current.data = {"ms": [ms], "iae": [iae], "lam": [lam if lam is not None else np.nan]}


def view_window(snapshot: Snapshot) -> tuple[float, float]:
    """Frequencies worth showing: imccore's grid, cut a little above the last crossover or the peak of |S|.

    With an exact dead time the phase falls without bound; beyond the crossovers it only hides the
    part that matters. The data sent is still the whole grid (the plot can be zoomed out).
    """
    fr, mg = snapshot.analysis.frequency, snapshot.analysis.margins
    marks = [w for w in (mg.wc, mg.w180, mg.w_ms, *mg.gain_crossovers)
             if w is not None and np.isfinite(w) and w > 0]
    low, high = float(fr.omega[0]), float(fr.omega[-1])
    if marks:
        high = min(high, VIEW_FACTOR * max(marks))
    return low, max(high, low * 10)


def _finite(x: float | None) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def _show_on(group: Any, snapshot: Snapshot, sweep_kind: str) -> None:
    """Show ``snapshot`` on one figure group (the trade-off plot marks the current λ on its sweep)."""
    if isinstance(group, TradeoffPlot):
        group.show_current(snapshot, sweep_kind)
    else:
        group.show(snapshot)


class Plots:
    """All the dashboard's figures for one session.

    The setpoint figures are made at once; the others when first used (a property), so that a
    session whose first document holds only the first screen (:class:`app.layout.Boxes`) does not
    build them before its first page is sent. A figure made later shows the last snapshot, sweep kind
    and overlays at once.
    """

    def __init__(self, time_unit: str = "s") -> None:
        self.time_unit = time_unit
        self.setpoint = SetpointPlots(time_unit)
        self._made: dict[str, Any] = {}  # the figure groups made so far, by name
        self._shown: tuple[Snapshot, str] | None = None
        self._overlays: list[Overlay] = []

    def _group(self, name: str, make: Callable[[], Any]) -> Any:
        """The figure group ``name``, made (and shown what the others show) on first use."""
        group = self._made.get(name)
        if group is None:
            group = self._made[name] = make()
            if self._shown is not None:
                _show_on(group, *self._shown)
            if isinstance(group, ResponsePlots) and self._overlays:
                group.show_overlays(self._overlays)
        return group

    @property
    def load(self) -> ResponsePlots:
        """The load-disturbance response."""
        return self._group("load", lambda: ResponsePlots(
            "load", "Load disturbance: unit step at the plant input", "output y(t)", self.time_unit,
            with_u=False, reference=0.0))

    @property
    def output(self) -> ResponsePlots:
        """The output-disturbance response."""
        return self._group("output", lambda: ResponsePlots(
            "output", "Output disturbance: unit step through Gd", "output y(t)", self.time_unit,
            with_u=False, reference=0.0))

    @property
    def bode(self) -> BodePlots:
        """The Bode plot of the loop."""
        return self._group("bode", lambda: BodePlots(self.time_unit))

    @property
    def nyquist(self) -> NyquistPlot:
        """The Nyquist plot of the loop."""
        return self._group("nyquist", NyquistPlot)

    @property
    def tradeoff(self) -> TradeoffPlot:
        """The robustness / performance trade-off."""
        return self._group("tradeoff", TradeoffPlot)

    def show(self, snapshot: Snapshot, sweep_kind: str) -> None:
        """Update every figure made so far that depends on the current tuning."""
        self._shown = (snapshot, sweep_kind)
        for group in (self.setpoint, *self._made.values()):
            _show_on(group, snapshot, sweep_kind)

    def show_overlays(self, overlays: list[Overlay]) -> None:
        """Other rules' responses on every response plot made so far."""
        self._overlays = list(overlays)
        for group in (self.setpoint, *self._made.values()):
            if isinstance(group, ResponsePlots):
                group.show_overlays(overlays)

    def sources(self) -> dict[str, ColumnDataSource]:
        """Every data source by name (tests and downloads read them)."""
        out: dict[str, ColumnDataSource] = {}
        for obj in (self.setpoint, self.load, self.output, self.bode, self.nyquist, self.tradeoff):
            for attr in vars(obj).values():
                if isinstance(attr, ColumnDataSource):
                    out[str(attr.name)] = attr
        for plots in (self.setpoint, self.load, self.output):
            for src in plots.overlay_sources:
                out[str(src.name)] = src
        return out
