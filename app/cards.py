"""The tuning card: controller parameters, the rule's formula, margins, metrics and the stability badge.

The panes are created once per session; :meth:`TuningCard.show` only replaces their text.
"""

from __future__ import annotations

import html
import math

import panel as pn

import imccore as ic

from . import panes, theme
from .engine import Snapshot

#: Display names and units of :meth:`imccore.PID.in_form` keys; ``{t}`` is the time unit.
PARAM_ROWS = {
    "kc": ("k<sub>c</sub>", "controller gain", "1/K"),
    "kp": ("k<sub>p</sub>", "proportional gain", "1/K"),
    "ki": ("k<sub>i</sub>", "integral gain", "1/(K·{t})"),
    "kd": ("k<sub>d</sub>", "derivative gain", "{t}/K"),
    "ti": ("τ<sub>I</sub>", "integral time", "{t}"),
    "td": ("τ<sub>D</sub>", "derivative time", "{t}"),
    "tf": ("τ<sub>F</sub>", "filter / series lag", "{t}"),
    "n": ("N", "derivative filter divisor", ""),
}


def fmt(x: float | None, digits: int = 4) -> str:
    """A number for display: ``—`` for ``None``, ``∞`` for infinity."""
    if x is None:
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if isinstance(x, float) and math.isnan(x):
        return "n/a"
    return f"{x:.{digits}g}"


def parameter_table(tuning: ic.Tuning, form: str, time_unit: str) -> str:
    """HTML table of the PID parameters in ``form`` and ``time_unit`` (from :meth:`imccore.PID.in_form`)."""
    try:
        values = tuning.pid.in_form(form, time_unit)
    except ic.ParameterError as err:
        return f'<p class="imc-error">No {html.escape(form)} form: {html.escape(str(err))}</p>'
    rows = []
    for key, number in values.items():
        symbol, meaning, unit = PARAM_ROWS[key]
        unit = unit.format(t=time_unit)
        rows.append(f'<tr><td>{symbol}</td><td>{meaning}</td><td class="num imc-param-{key}">{fmt(number)}</td>'
                    f"<td>{unit}</td></tr>")
    return f'<table class="imc-param-table" data-form="{form}">{"".join(rows)}</table>'


def formulas_latex(tuning: ic.Tuning) -> str:
    """The rule's formulas with the numbers substituted, or the controller transfer function."""
    lines = list(tuning.formulas_latex().values())
    if not lines:
        return rf"$$C(s) = {tuning.pid.latex()}$$"
    aligned = r" \\ ".join(line.replace(" = ", " &= ", 1) for line in lines)
    return rf"$$\begin{{aligned}} {aligned} \end{{aligned}}$$"


def margins_table(snapshot: Snapshot, time_unit: str = "s") -> str:
    """HTML table of gain / phase / delay margins and peak sensitivities."""
    m = snapshot.analysis.margins
    rows = [
        ("Gain margin", f"{fmt(m.gm, 3)} ({fmt(m.gm_db, 3)} dB)", "gm"),
        ("Phase margin", f"{fmt(m.pm_deg, 3)}°", "pm"),
        ("Delay margin", f"{fmt(m.delay_margin, 3)} {time_unit}", "dm"),
        ("Ms (max |S|)", fmt(m.ms, 3), "ms"),
        ("Mt (max |T|)", fmt(m.mt, 3), "mt"),
    ]
    body = "".join(f'<tr><td>{a}</td><td class="num imc-margin-{k}">{b}</td></tr>' for a, b, k in rows)
    return f"<table>{body}</table>"


def metrics_table(snapshot: Snapshot, time_unit: str = "s") -> str:
    """HTML table of the PID loop's setpoint and load metrics beside the ideal IMC loop's."""
    fb, imc = snapshot.analysis.feedback, snapshot.analysis.imc
    rows = [("IAE (setpoint)", "setpoint", "iae", ""), ("Overshoot", "setpoint", "overshoot", "%"),
            ("Settling time", "setpoint", "settling_time", time_unit), ("TV of u (setpoint)", "setpoint", "tv_u", ""),
            ("IAE (load)", "load", "iae", ""), ("IAE (output, Gd)", "output", "iae", "")]
    body = []
    for label, kind, attr, unit in rows:
        cells = []
        for responses in (fb, imc):
            resp = responses.get(kind)
            value = getattr(resp.metrics, attr) if resp is not None else None
            cells.append(f"{value:.2f}" if attr == "overshoot" and value is not None else fmt(value, 3))
        body.append(f'<tr><td>{label}</td><td class="num imc-metric-{kind}-{attr}">{cells[0]}</td>'
                    f'<td class="num">{cells[1]}</td><td>{unit}</td></tr>')
    head = "<tr><th></th><th>PID</th><th>IMC</th><th></th></tr>"
    return f"<table>{head}{''.join(body)}</table>"


def badge_html(snapshot: Snapshot) -> str:
    """The stability badge."""
    if snapshot.stable:
        return '<span class="imc-badge ok">closed loop stable</span>'
    return '<span class="imc-badge bad imc-unstable">⚠ CLOSED LOOP UNSTABLE</span>'


def model_latex(snapshot: Snapshot) -> str:
    """The model (and the process it was reduced from) in LaTeX."""
    if snapshot.reduction is None:
        return rf"$$G(s) = {snapshot.model.latex()}$$"
    return (rf"$$G_0(s) = {snapshot.process.latex()} \;\xrightarrow{{\text{{half rule}}}}\; "
            rf"G(s) = {snapshot.model.latex()}$$")


KPI_CSS = """
:host { width: 100%; }
.kpis { display: flex; flex-wrap: wrap; gap: 8px; align-items: stretch; }
.kpi { flex: 1 1 70px; background: #f4f8fb; border: 1px solid #dbe6ef; border-radius: 6px; padding: 4px 10px;
       min-width: 84px; }
.kpi .v { font-size: 1.35em; font-weight: 600; color: #0b3c66; font-variant-numeric: tabular-nums; }
.kpi .k { font-size: 0.78em; color: #555; }
.kpi.bad { background: #fde7e1; border-color: #D55E00; }
.kpi.bad .v { color: #8c2a00; }
.kpi.status { background: #e3f2ec; border-color: #009E73; }
.kpi.status .v { color: #00573f; }
.kpi.status.bad { background: #fde7e1; border-color: #D55E00; }
.kpi.status.bad .v { color: #8c2a00; }
"""


def kpi_html(snapshot: Snapshot, form: str, time_unit: str) -> str:
    """The headline numbers: controller parameters in the display form, Ms, margins, IAE, stability."""
    t, m = snapshot.tuning, snapshot.analysis.margins
    try:
        params = t.pid.in_form(form, time_unit)
    except ic.ParameterError:
        params = t.pid.in_form("ideal", time_unit)
    boxes = []
    for key in ("kc", "kp", "ki", "kd", "ti", "td", "tf"):
        if params.get(key) is not None:
            symbol, _, unit = PARAM_ROWS[key]
            unit = unit.format(t=time_unit)
            boxes.append((f"p-{key}", fmt(params[key]), f"{symbol}{f' [{unit}]' if unit else ''}"))
    boxes += [("ms", fmt(m.ms, 3), "Ms"), ("pm", f"{fmt(m.pm_deg, 3)}°", "phase margin"),
              ("gm", f"{fmt(m.gm_db, 3)} dB", "gain margin"),
              ("iae", fmt(snapshot.analysis.feedback["setpoint"].metrics.iae, 3), "IAE, setpoint")]
    stable = snapshot.stable
    boxes.append(("status", "stable" if stable else "UNSTABLE", "closed loop"))
    cells = "".join(
        f'<div class="kpi {name}{" bad" if name == "status" and not stable else ""}" data-kpi="{name}">'
        f'<div class="v">{value}</div><div class="k">{label}</div></div>' for name, value, label in boxes)
    return f'<div class="kpis">{cells}</div>'


class TuningCard:
    """Controller parameters, formulas, margins and metrics of the current tuning."""

    def __init__(self) -> None:
        self.kpis = panes.HTML("", stylesheets=[KPI_CSS], sizing_mode="stretch_width", margin=(4, 5),
                                css_classes=["imc-kpis"])
        self.title = panes.Markdown("", margin=(0, 5), css_classes=["imc-card-title"])
        self.badge = panes.HTML("", stylesheets=[theme.BADGE_CSS], margin=(0, 5), css_classes=["imc-badge-pane"])
        self.model = panes.LaTeX("", margin=(0, 5), styles={"overflow-x": "auto"}, sizing_mode="stretch_width")
        self.params = theme.table_pane(css=("imc-params",))
        self.formulas = panes.LaTeX("", margin=(0, 5), styles={"overflow-x": "auto", "font-size": "0.9em"},
                                    sizing_mode="stretch_width", css_classes=["imc-formulas"])
        self.source = theme.message_pane("hint", margin=(0, 5))
        self.margins = theme.table_pane(css=("imc-margins",))
        self.metrics = theme.table_pane(css=("imc-metrics",))

    def show(self, snapshot: Snapshot, form: str, time_unit: str) -> None:
        """Display the snapshot in the chosen PID form and time unit (all but the headline strip)."""
        tuning = snapshot.tuning
        lam = "" if tuning.lam is None else f" · {'τc' if tuning.rule.parameter == 'tau_c' else 'λ'} = {tuning.lam:.4g}"
        self.title.object = f"**{html.escape(tuning.rule.title)}** · {tuning.pid.structure}{lam}"
        self.badge.object = badge_html(snapshot)
        self.model.object = model_latex(snapshot)
        self.params.object = parameter_table(tuning, form, time_unit)
        self.formulas.object = formulas_latex(tuning)
        self.source.object = f"Source: {html.escape(tuning.rule.source)}"
        self.margins.object = margins_table(snapshot)
        self.metrics.object = metrics_table(snapshot)

    def show_kpis(self, snapshot: Snapshot, form: str, time_unit: str) -> None:
        """Only the headline numbers (cheap: one pane)."""
        self.kpis.object = kpi_html(snapshot, form, time_unit)

    def show_form(self, snapshot: Snapshot, form: str, time_unit: str) -> None:
        """Only the parameter table and the headline numbers change with the display form / unit."""
        self.params.object = parameter_table(snapshot.tuning, form, time_unit)
        self.kpis.object = kpi_html(snapshot, form, time_unit)

    def tuning_panel(self) -> pn.Column:
        """The parameters part."""
        return pn.Column(self.title, self.badge, self.model, self.params, self.formulas, self.source,
                         sizing_mode="stretch_width")

    def robustness_panel(self) -> pn.FlexBox:
        """Margins and metrics side by side."""
        return pn.FlexBox(pn.Column("**Stability margins**", self.margins, styles={"flex": "1 1 170px"}),
                          pn.Column("**Performance**", self.metrics, styles={"flex": "1 1 210px"}),
                          flex_wrap="wrap", sizing_mode="stretch_width")
