"""The seed paper's worked examples as one-click presets, with the printed values beside the recomputed ones."""

from __future__ import annotations

import html
from collections.abc import Callable
from typing import Any

import panel as pn

import imccore as ic
from imccore.paper import EXAMPLES, PaperExample

from . import theme
from .cards import fmt


def _times(values: tuple[float, ...]) -> str:
    return ", ".join(f"{v:g}" for v in values)


def _reduce_order(ex: PaperExample) -> int:
    """The half-rule order to load: the paper's, unless the preset's rule needs the other one."""
    first = ex.reduce or 1
    for order in (first, 3 - first):
        if ic.RULES[ex.rule].applies_to(ic.half_rule(ex.model, order).model):
            return order
    return first


def preset_values(ex: PaperExample) -> dict[str, Any]:
    """The :class:`~app.state.DashboardState` values that load the example.

    A process that the paper reduces by the half rule loads as a higher-order model with its lags.
    """
    m = ex.model
    values: dict[str, Any] = {"K": m.gain, "theta": m.dead_time, "plant_gain": 100.0, "plant_time": 100.0,
                              "plant_delay": 100.0, "gd_tau": 30.0, "order": ex.order, "rule": ex.rule,
                              "compare": []}
    if ex.reduce is not None or m.kind == "general":
        values.update(model_type="higher", lags=_times(m.lags), leads=_times(m.leads), integrator=m.integrating,
                      reduce_order=_reduce_order(ex))
    elif m.kind == "sopdt":
        values.update(model_type="sopdt", tau=m.lags[0], tau2=m.lags[1])
    elif m.kind == "fopdt":
        values.update(model_type="fopdt", tau=m.lags[0])
    else:
        values.update(model_type=m.kind)
    rule = ic.RULES[ex.rule]
    if rule.parameter is not None:
        lam = ex.tau_c if rule.parameter == "tau_c" else ex.lam
        tuned = ic.half_rule(m, values["reduce_order"]).model if values["model_type"] == "higher" else m
        values["lam"] = lam if lam is not None else ic.default_lam(rule, tuned)
    return values


def _show(value: Any) -> str:
    """A number with four significant digits; anything else (a printed Q(s)) as its text."""
    return fmt(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)


def comparison_table(ex: PaperExample) -> str:
    """HTML table: quantity, value printed in the paper, value recomputed, agreement."""
    rows = []
    for c in ex.comparisons:
        ok = "✓" if c.matches else "✗"
        pub, rec = _show(c.published), _show(c.recomputed)
        note = f'<br><span class="imc-note">{html.escape(c.note)}</span>' if c.note and not c.matches else ""
        rows.append(f"<tr><td>{html.escape(c.quantity)}</td><td class='num'>{html.escape(str(pub))}</td>"
                    f"<td class='num'>{html.escape(str(rec))}{note}</td><td>{ok}</td></tr>")
    head = "<tr><th>quantity</th><th>paper</th><th>recomputed</th><th></th></tr>"
    return f"<table class='imc-preset-table' data-preset='{html.escape(ex.key)}'>{head}{''.join(rows)}</table>"


def preset_panel(load: Callable[[PaperExample], None]) -> pn.FlexBox:
    """One card per worked example: title, a load button and the comparison table."""
    cards = []
    for ex in EXAMPLES:
        button = pn.widgets.Button(label="Load this example", color="primary", css_classes=[f"imc-preset-{ex.key}"],
                                   width=170)
        button.on_click(lambda _event, ex=ex: load(ex))
        info = rule_line(ex)
        cards.append(theme.box(ex.title,
                               theme.message_pane("hint", info, margin=(0, 5)),
                               button,
                               theme.table_pane(comparison_table(ex), css=("imc-presets",)),
                               css="imc-preset-card", flex="1 1 45%", min_width=330))
    return pn.FlexBox(*cards, flex_wrap="wrap", sizing_mode="stretch_width", gap="10px")


def rule_line(ex: PaperExample) -> str:
    """One line saying what the preset loads."""
    rule = ic.RULES[ex.rule]
    parts = [f"Loads **{rule.title}**"]
    if ex.reduce:
        parts.append(f"after the half rule (order {_reduce_order(ex)})")
    lam = preset_values(ex).get("lam")
    if lam is not None:
        parts.append(f"with {'τc' if rule.parameter == 'tau_c' else 'λ'} = {lam:.4g}")
    return " ".join(parts) + "."
