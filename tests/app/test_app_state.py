"""Fast tests of the dashboard's state, engine, cards and downloads, without a server.

Expected values come from imccore called directly with the same inputs, or from the paper.
"""

from __future__ import annotations

import csv
import io
import json
import math
from urllib.parse import urlencode

import numpy as np
import panel as pn
import param
import pytest
from bokeh.document import Document
from panel.io.state import set_curdoc
from panel.util import parse_query

import imccore as ic
from app import engine, share_link
from app.dashboard import Dashboard, create_dashboard
from app.downloads import responses_csv, tuning_csv, tuning_json
from app.numbers import fmt
from app.presets import preset_values
from app.state import URL_NAMES, DashboardState, check_value
from imccore.paper import EXAMPLES


@pytest.fixture(scope="module")
def dash() -> Dashboard:
    return Dashboard(sync_url=False, defer=False)


def reference(model: ic.ProcessModel, rule: str, lam: float | None, order: int = 1, plant=None,
              gd_tau: float = 30.0) -> ic.Analysis:
    """imccore's analysis for the same inputs, computed independently of the app."""
    tuning = ic.tune(model, rule=rule, lam=lam, order=order)
    return ic.analyze(tuning, plant=plant, gd_tau=gd_tau, n_points=engine.N_POINTS, imc_order=order)


def assert_plots_match(d: Dashboard, expected: ic.Analysis) -> None:
    src = d.plots.sources()
    for kind in ("setpoint", "load", "output"):
        pid, imc = (src["setpoint-pid"], src["setpoint-imc"]) if kind == "setpoint" else (
            getattr(d.plots, kind).pid, getattr(d.plots, kind).imc)
        np.testing.assert_allclose(pid.data["t"], expected.feedback[kind].t)
        np.testing.assert_allclose(pid.data["y"], expected.feedback[kind].y)
        if kind == "setpoint":
            np.testing.assert_allclose(pid.data["u"], expected.feedback[kind].u)
            np.testing.assert_allclose(imc.data["u"], expected.imc[kind].u)
        np.testing.assert_allclose(imc.data["y"], expected.imc[kind].y)
    np.testing.assert_allclose(src["bode"].data["db"], expected.frequency.magnitude_db)
    np.testing.assert_allclose(src["bode"].data["phase"], expected.frequency.phase_deg)
    circle = src["ms-circle"].data  # centre -1, radius 1/Ms
    assert (circle["x"], circle["y"]) == ([-1.0], [0.0])
    assert circle["d"][0] == pytest.approx(2 / expected.margins.ms)


# --- state -------------------------------------------------------------------------------------------

def test_every_state_parameter_is_synced_to_the_url():
    names = set(DashboardState.param) - {"name"}
    assert names == set(URL_NAMES)
    assert len(set(URL_NAMES.values())) == len(URL_NAMES)


def test_a_written_link_reads_back_as_the_same_state():
    """The query string the app writes, parsed by Panel's own parser as a browser's request is, gives the state back."""
    written = DashboardState(model_type="sopdt", K=1.5, tau=8.0, tau2=3.0, theta=1.0, rule="simc-pid", lam=1.5,
                             form="series", time_unit="min", compare=["amigo-pid", "imc-b"], gd_tau=12.0)
    query = parse_query("?" + urlencode(share_link.link_query(written)))
    read, errors = DashboardState(), {}
    share_link.apply_link_values(read, share_link.link_values(read, query), errors.__setitem__)
    assert errors == {}
    assert read.values() == written.values()


def test_a_link_value_the_state_cannot_take_is_reported_and_the_others_applied():
    read, errors = DashboardState(), {}
    values = share_link.link_values(read, parse_query("?lam=abc&K=2.0&tau=7.5&bogus=1"))
    assert values == {"lam": "abc", "tau": 7.5}  # K = 2 is the state's already; unknown names are not read
    share_link.apply_link_values(read, values, errors.__setitem__)
    assert read.tau == 7.5 and read.lam == DashboardState().lam
    assert list(errors) == ["lam"] and errors["lam"].startswith("from the link:")


def test_a_burst_of_changes_writes_the_link_once_with_the_latest_state():
    doc = Document()
    scheduled = []
    doc.add_timeout_callback = lambda callback, ms: scheduled.append((callback, ms))  # type: ignore[method-assign]
    state = DashboardState()
    writer = share_link.LinkWriter(state, doc)
    state.param.watch(writer.changed, list(URL_NAMES))
    for lam in (1.5, 2.5, 3.5):
        state.lam = lam
    assert [ms for _, ms in scheduled] == [share_link.LINK_DELAY_MS]
    scheduled[0][0]()  # the delay is over
    with set_curdoc(doc):
        assert pn.state.location.query_params["lam"] == 3.5
    state.lam = 4.0
    assert len(scheduled) == 2  # a later change schedules the next write


@pytest.mark.parametrize("name, value", [
    ("lam", float("nan")), ("lam", float("inf")), ("lam", -1.0), ("lam", 0.0), ("lam", 1e308), ("lam", "2"),
    ("tau", 0.0), ("theta", -0.1), ("K", 1e9), ("K", None), ("gd_tau", float("-inf")), ("plant_gain", 0.5),
    ("order", 7), ("order", 1.5), ("rule", "no-such-rule"), ("model_type", "pid"), ("form", 3),
    ("lags", "1," * 500), ("integrator", "yes"), ("compare", ["bogus"]),
])
def test_check_value_rejects_bad_input_with_a_one_line_message(name, value):
    state = DashboardState()
    with pytest.raises(ic.ParameterError) as info:
        check_value(state, name, value)
    assert "\n" not in str(info.value)
    assert "is not allowed" in str(info.value)


@pytest.mark.parametrize("name, value", [("lam", 0.3), ("K", -2.0), ("theta", 0.0), ("order", 3),
                                         ("rule", "zn-pi"), ("lags", "3, 2, 1"), ("compare", ["simc-pi"])])
def test_check_value_accepts_valid_input(name, value):
    check_value(DashboardState(), name, value)


def test_state_rejects_nan_directly():
    with pytest.raises(ValueError):
        DashboardState(lam=float("nan"))


# --- engine ------------------------------------------------------------------------------------------

def test_evaluate_is_imccore_for_the_same_inputs():
    state = DashboardState(model_type="sopdt", K=1.5, tau=8.0, tau2=3.0, theta=1.0, rule="simc-pid", lam=1.5,
                           plant_gain=120.0, gd_tau=20.0)
    snap = engine.evaluate(state)
    model = ic.SOPDT(K=1.5, tau1=8.0, tau2=3.0, theta=1.0)
    expected = reference(model, "simc-pid", 1.5, plant=model.with_mismatch(gain=1.2), gd_tau=20.0)
    assert snap.tuning.pid == expected.tuning.pid
    np.testing.assert_allclose(snap.analysis.feedback["load"].y, expected.feedback["load"].y)


def test_higher_order_model_is_reduced_by_the_half_rule_and_simulated_unreduced():
    state = DashboardState(model_type="higher", K=2.0, lags="2, 1, 1", theta=0.0, rule="imc-b", lam=1.0)
    snap = engine.evaluate(state)
    process = ic.GeneralModel(K=2.0, lags=(2.0, 1.0, 1.0), theta=0.0)
    assert snap.model == ic.half_rule(process, 1).model
    assert snap.plant == process
    expected = reference(snap.model, "imc-b", 1.0, plant=process)
    np.testing.assert_allclose(snap.analysis.feedback["setpoint"].y, expected.feedback["setpoint"].y)


def test_parse_times_rejects_text():
    assert engine.parse_times("lags", "3, 2 1;0.5") == (3.0, 2.0, 1.0, 0.5)
    with pytest.raises(ic.ParameterError):
        engine.parse_times("lags", "3, two")


def test_lam_window_starts_above_the_hard_minimum():
    model = ic.GainDelay(K=1.0, theta=2.0)
    low, high = engine.lam_window("imc-h", model)
    assert low > ic.RULES["imc-h"].lam_hard_min(model)
    assert high > engine.default_lam("imc-h", model) > low


# --- dashboard (no server) ---------------------------------------------------------------------------

def test_initial_plots_are_imccore_values(dash):
    d = Dashboard(sync_url=False, defer=False)
    assert_plots_match(d, reference(ic.FOPDT(K=2.0, tau=10.0, theta=2.0), "imc-b", d.state.lam))


def test_lambda_change_updates_plots_in_place(dash):
    source = dash.plots.setpoint.pid
    figure_before = dash.plots.setpoint.y
    dash.state.param.update(model_type="fopdt", K=2.0, tau=10.0, theta=2.0, rule="imc-b", lam=2.0)
    y_before = np.array(source.data["y"])
    dash.state.lam = 3.3
    assert dash.plots.setpoint.pid is source and dash.plots.setpoint.y is figure_before
    y_after = np.asarray(source.data["y"])
    assert y_after.shape != y_before.shape or not np.allclose(y_after, y_before)
    assert_plots_match(dash, reference(ic.FOPDT(K=2.0, tau=10.0, theta=2.0), "imc-b", 3.3))


def test_invalid_model_value_shows_message_and_keeps_last_plots(dash):
    dash.state.param.update(model_type="fopdt", K=2.0, tau=10.0, theta=2.0, rule="imc-b", lam=2.0)
    y_before = np.array(dash.plots.setpoint.pid.data["y"])
    dash.state.K = 0.0  # inside the slider's type, rejected by imccore (gain must be non-zero)
    assert "K" in dash.errors and "not allowed" in dash.errors["K"]
    assert dash.controls["K"].message.visible
    np.testing.assert_array_equal(dash.plots.setpoint.pid.data["y"], y_before)
    dash.state.K = 2.5
    assert "K" not in dash.errors and not dash.controls["K"].message.visible


def test_model_type_switch_offers_only_applicable_rules(dash):
    dash.state.model_type = "ipdt"
    options = set(dash.controls["rule"].widget.options.values())
    # "Your PID" (manual) is offered for every model (issue 14 wiring), besides the rules that apply
    assert "manual" in options
    options.discard("manual")
    assert options == {r.key for r in ic.rules_for(ic.IPDT(K=dash.state.K, theta=dash.state.theta))}
    assert dash.state.rule in options
    assert dash.snapshot.model.kind == "ipdt"
    dash.state.model_type = "gain-delay"
    assert dash.state.rule in {"imc-g", "imc-h", "imc-maclaurin"}
    dash.state.model_type = "fopdt"


def test_lambda_below_recommended_minimum_warns(dash):
    dash.state.param.update(model_type="fopdt", rule="imc-b", theta=2.0, lam=0.5)
    assert dash.lam_warning.visible
    assert "below the recommended minimum" in dash.lam_warning.object
    dash.state.lam = 3.0
    assert not dash.lam_warning.visible


def test_fixed_rule_disables_lambda(dash):
    dash.state.param.update(model_type="fopdt", rule="amigo-pid")
    assert dash.controls["lam"].widget.disabled
    assert dash.snapshot.tuning.lam is None
    dash.state.rule = "imc-b"
    assert not dash.controls["lam"].widget.disabled


def test_unstable_loop_shows_badge(dash):
    dash.state.param.update(model_type="fopdt", K=2.0, tau=10.0, theta=2.0, rule="imc-b", lam=2.0,
                            plant_delay=400.0)
    assert not dash.snapshot.stable
    assert "UNSTABLE" in dash.card.badge.object
    dash.state.plant_delay = 100.0
    assert "stable" in dash.card.badge.object and "UNSTABLE" not in dash.card.badge.object


def test_form_and_unit_change_only_the_table(dash):
    dash.state.param.update(model_type="fopdt", K=2.0, tau=10.0, theta=2.0, rule="imc-b", lam=2.0)
    updates = dash.updates
    dash.state.param.update(form="parallel", time_unit="min")
    assert dash.updates == updates
    expected = dash.snapshot.tuning.pid.in_form("parallel", "min")
    assert fmt(expected["ki"]) in dash.card.params.object  # issue 11: one number format
    dash.state.param.update(form="ideal", time_unit="s")


def test_tradeoff_sweep_and_overlays(dash):
    dash.state.param.update(model_type="fopdt", K=2.0, tau=10.0, theta=2.0, rule="imc-b", lam=2.0,
                            compare=["zn-pid", "simc-pi"])
    dash.flush()
    assert [o.rule for o in dash.overlays] == ["zn-pid", "simc-pi"]
    zn = ic.analyze(ic.tune(dash.snapshot.model, rule="zn-pid"), n_points=engine.OVERLAY_POINTS,
                    kinds=("setpoint",))
    np.testing.assert_allclose(dash.plots.setpoint.overlay_sources[0].data["y"], zn.feedback["setpoint"].y)
    sweep = dash.sweep
    assert len(sweep.lam) >= 10 and np.all(np.diff(sweep.lam) > 0)
    i = len(sweep.lam) // 2
    check = ic.analyze(ic.tune(dash.snapshot.model, rule="imc-b", lam=float(sweep.lam[i])),
                       n_points=engine.SWEEP_POINTS, kinds=("load",))
    assert sweep.ms[i] == pytest.approx(check.margins.ms)
    assert sweep.iae[i] == pytest.approx(check.feedback["load"].metrics.iae)
    current = dash.plots.tradeoff.current.data
    assert current["ms"][0] == pytest.approx(dash.snapshot.analysis.margins.ms)
    dash.state.compare = []


def test_url_rule_that_does_not_apply_is_replaced_with_a_message():
    d = Dashboard(sync_url=False, defer=False)
    d.state.param.update(rule="imc-e")  # an integrator rule on the FOPDT model
    assert d.state.rule == "imc-b"
    assert "does not apply" in d.errors.get("rule", "")


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda e: e.key)
def test_presets_load_the_papers_examples(example):
    d = Dashboard(sync_url=False, defer=False)
    d.load_preset(example)
    values = preset_values(example)
    for name, value in values.items():
        assert getattr(d.state, name) == value, name
    assert not d.errors
    assert d.snapshot.tuning.rule.key == example.rule
    computed = example.computed()
    if example.key in ("ideal", "first-order"):  # the paper's own recipe is the preset's rule
        assert d.snapshot.tuning.pid.kc == pytest.approx(computed["kc"], rel=1e-6)
        assert d.snapshot.tuning.pid.ti == pytest.approx(computed["ti"], rel=1e-6)


# --- downloads ---------------------------------------------------------------------------------------

def test_downloads_hold_the_current_tuning(dash):
    dash.state.param.update(model_type="fopdt", K=2.0, tau=10.0, theta=2.0, rule="imc-a", lam=1.7)
    snap = dash.snapshot
    record = json.loads(tuning_json(snap, dash.state.values(), "series", "min"))
    assert record["tuning"]["kc"] == pytest.approx(snap.tuning.pid.kc)
    assert record["tuning"]["rule"] == "imc-a"
    assert record["dashboard_state"]["lam"] == 1.7
    assert record["display"]["parameters"] == pytest.approx(snap.tuning.pid.in_form("series", "min"))
    # issue 11: a unit column (quantity, value, unit), no LaTeX
    rows = {r[0]: r[1] for r in csv.reader(io.StringIO(tuning_csv(snap, "ideal", "s")))}
    units = {r[0]: r[2] for r in csv.reader(io.StringIO(tuning_csv(snap, "ideal", "s")))}
    assert float(rows["kc"]) == pytest.approx(snap.tuning.pid.kc)
    assert float(rows["margin_ms"]) == pytest.approx(snap.analysis.margins.ms)
    assert (units["ti"], units["margin_pm_deg"], units["kc"]) == ("s", "deg", "1/[K]")
    assert "\\" not in rows["model"] and rows["model"].startswith("G(s) = ")
    table = list(csv.DictReader(io.StringIO(responses_csv(snap))))
    setpoint = [r for r in table if r["kind"] == "setpoint" and r["loop"] == "pid"]
    np.testing.assert_allclose([float(r["y [unit of y]"]) for r in setpoint], snap.analysis.feedback["setpoint"].y,
                               rtol=1e-8)
    assert len(table) == sum(len(r.t) for r in (*snap.analysis.feedback.values(), *snap.analysis.imc.values()))


def test_json_has_no_nan():
    d = Dashboard(sync_url=False, defer=False)
    d.state.param.update(model_type="gain-delay", rule="imc-g", theta=2.0, lam=1.0)
    text = tuning_json(d.snapshot, d.state.values(), "ideal", "s")
    assert "NaN" not in text and "Infinity" not in text
    assert not any(isinstance(v, float) and math.isnan(v) for v in json.loads(text)["margins"].values() if v)


def test_create_dashboard_returns_a_viewable_per_call():
    a, b = create_dashboard(sync_url=False), create_dashboard(sync_url=False)
    assert a is not b and a.dashboard.state is not b.dashboard.state
    assert a.dashboard.plots.setpoint.pid is not b.dashboard.plots.setpoint.pid
    assert isinstance(a.dashboard.state, param.Parameterized)


def test_plain_layout_for_notebooks():
    layout = create_dashboard(sync_url=False, template=False)
    assert isinstance(layout, pn.Row)
    assert layout.dashboard.snapshot is not None


# --- issue 11: the display always matches the controls ------------------------------------------

def test_choosing_a_model_or_rule_gives_the_rules_defaults():
    """IPDT then Maclaurin (needs n >= 2), then gain + dead time: always a state imccore accepts."""
    d = Dashboard(sync_url=False, defer=False)
    d.state.model_type = "ipdt"
    assert d.state.rule == "imc-e" and d.state.order == 2  # row E fixes n = 2 (Taylor, seed Table 1)
    assert d.state.lam == pytest.approx(ic.default_lam(ic.RULES["imc-e"], ic.IPDT(K=2.0, theta=2.0)))
    d.state.rule = "imc-maclaurin"
    assert not d.errors and not d.is_stale and d.snapshot.tuning.rule.key == "imc-maclaurin"
    assert d.state.order >= 2
    d.state.model_type = "gain-delay"
    assert not d.errors and not d.is_stale
    assert d.snapshot.model == ic.GainDelay(K=2.0, theta=2.0)
    assert d.snapshot.tuning.pid == ic.tune(d.snapshot.model, rule="imc-maclaurin", lam=d.state.lam,
                                            order=d.state.order).pid


def test_rules_without_a_valid_default_are_not_offered():
    """AMIGO and Ziegler-Nichols need θ > 0 (Åström & Hägglund 2004; Ziegler & Nichols 1942)."""
    keys = {r.key for r in engine.applicable_rules(ic.FOPDT(K=1.0, tau=5.0, theta=0.0))}
    assert not keys & {"amigo-pi", "amigo-pid", "zn-pi", "zn-pid"}
    assert {"imc-b", "imc-c", "simc-pi"} <= keys


def test_a_rejected_state_is_marked_stale_and_names_what_is_shown():
    d = Dashboard(sync_url=False, defer=False)
    d.state.param.update(model_type="gain-delay", K=1.0, theta=2.0, rule="imc-h", lam=2.0)
    assert not d.is_stale
    d.state.lam = 0.4  # row H needs λ > θ/√12 = 0.577 (seed eq. 53, corrected)
    assert d.is_stale and d.stale.visible
    assert "IMC row H" in d.stale.object and "λ = 2.00" in d.stale.object and "0.4" in d.stale.object
    assert all(v.styles.get("opacity") == "0.45" for v in d._views)
    d.state.lam = 1.0
    assert not d.is_stale and not d.stale.visible
    assert all(v.styles.get("opacity") == "1" for v in d._views)


@pytest.mark.parametrize("rule, fixed", [("imc-a", 1), ("imc-b", 1), ("imc-c", 1), ("imc-d", 1)])
def test_a_table1_row_fixes_the_filter_order(rule, fixed):
    """Seed Table 1: rows A-D are derived with a first-order filter; the control shows n fixed."""
    d = Dashboard(sync_url=False, defer=False)
    d.state.order = 3
    d.state.rule = rule
    widget = d.controls["order"].widget
    assert d.state.order == fixed and widget.disabled and "fixed" in widget.label
    assert f"row {ic.RULES[rule].table1_row}" in d.order_hint.object
    assert f"n = {fixed}" in d.plots.setpoint.legend.items[1].label["value"]


def test_the_filter_order_changes_the_maclaurin_pid():
    """Maclaurin's PID depends on n (Lee et al. 1998); the ideal IMC trace states the n it uses."""
    d = Dashboard(sync_url=False, defer=False)
    d.state.param.update(model_type="sopdt", rule="imc-maclaurin")
    assert not d.controls["order"].widget.disabled
    first = d.snapshot.tuning.pid
    d.state.order = 2
    assert not d.is_stale, d.errors
    assert d.snapshot.tuning.pid != first
    assert d.snapshot.tuning.pid == ic.tune(d.snapshot.model, rule="imc-maclaurin", lam=d.state.lam, order=2).pid
    assert d.plots.setpoint.legend.items[1].label["value"] == "ideal IMC, n = 2 (exact dead time)"


def test_substituted_formulas_are_in_the_rules_own_form():
    """SIMC PID is a series PID (Skogestad 2003, eq. for SOPDT): kc' = τ1/(K(τc+θ)), τI' = min(τ1, 4(τc+θ)),
    τD' = τ2; here 10/(2·2) = 2.5, min(10, 8) = 8, 5. Ideal form: kc = kc'(1+τD'/τI') = 4.0625,
    τI = τI'+τD' = 13, τD = τI'τD'/(τI'+τD') = 40/13 = 3.077 (by hand)."""
    d = Dashboard(sync_url=False, defer=False)
    d.state.param.update(model_type="sopdt", K=2.0, tau=10.0, tau2=5.0, theta=1.0, rule="simc-pid", lam=1.0,
                         form="ideal")
    rule_block = d.card.formulas.object
    assert r"\min(10.0, 4(1.00 + 1.00)) = 8.00" in rule_block
    assert "= 2.50" in rule_block and "4.06" not in rule_block and "13.0" not in rule_block
    conversion = d.card.conversion.object
    assert d.card.conversion.visible and "series (interacting)" in d.card.conversion_caption.object
    for text in ("2.50\\left(1 + 5.00/8.00\\right) = 4.06", "8.00 + 5.00 = 13.0", "= 3.08"):
        assert text in conversion
    d.state.form = "series"
    assert not d.card.conversion.visible


def test_unstable_loop_margins_are_not_shown():
    d = Dashboard(sync_url=False, defer=False)
    d.state.plant_delay = 400.0
    assert not d.snapshot.stable
    m = d.snapshot.analysis.margins
    assert "do not apply" in d.card.margins.object
    assert fmt(m.ms) not in d.card.margins.object and '<div class="v">—</div>' in d.card.kpis.object
    record = json.loads(tuning_json(d.snapshot, d.state.values(), "ideal", "s"))
    assert record["stable"] is False and "unstable" in record["margins_meaning"]


def test_the_rule_comparison_is_imccore_at_each_rules_defaults(dash):
    """Every applicable rule's row equals ic.tune at its defaults + ic.analyze on the same model and plant."""
    d = Dashboard(sync_url=False, defer=False)
    d.state.param.update(model_type="fopdt", K=2.0, tau=10.0, theta=2.0, rule="imc-b", lam=2.0)
    d.flush()
    model = ic.FOPDT(K=2.0, tau=10.0, theta=2.0)
    assert [c.key for c in d.compared] == [r.key for r in engine.applicable_rules(model)]
    data = d.comparison.source.data
    for i, key in enumerate(data["key"]):
        lam = 2.0 if key == "imc-b" else ic.default_lam(ic.RULES[key], model)
        if key == "imc-maclaurin":
            lam = engine.rule_defaults(key, model).lam
        tuning = ic.tune(model, rule=key, lam=lam, order=engine.rule_defaults(key, model).order)
        a = ic.analyze(tuning, n_points=engine.OVERLAY_POINTS)
        assert data["p1"][i] == pytest.approx(tuning.pid.kc), key
        assert data["ms"][i] == pytest.approx(a.margins.ms, rel=1e-6), key
        assert data["pm"][i] == pytest.approx(a.margins.pm_deg, rel=1e-6), key
        assert data["iae_load"][i] == pytest.approx(a.feedback["load"].metrics.iae, rel=1e-3), key
    rows = list(csv.reader(io.StringIO(d.comparison_csv())))
    assert rows[0][:5] == ["rule_key", "rule", "current", "lambda or tau_c [s]", "kc [1/[K]]"]
    assert all("\\" not in cell and "$" not in cell for row in rows for cell in row)  # no LaTeX
    d.comparison._clicked("indices", [], [data["key"].index("simc-pi")])
    assert d.state.rule == "simc-pi" and d.snapshot.tuning.rule.key == "simc-pi"
    d.comparison._clicked("indices", [], [99])  # out of range, as a client could send: ignored
    assert d.state.rule == "simc-pi"


def test_the_responses_csv_holds_the_overlays():
    d = Dashboard(sync_url=False, defer=False)
    d.state.compare = ["zn-pid"]
    d.flush()
    table = list(csv.DictReader(io.StringIO(responses_csv(d.snapshot, d.overlays))))
    zn = ic.analyze(ic.tune(d.snapshot.model, rule="zn-pid"), n_points=engine.OVERLAY_POINTS)
    rows = [r for r in table if r["loop"] == "overlay" and r["rule"] == "zn-pid" and r["kind"] == "load"]
    np.testing.assert_allclose([float(r["y [unit of y]"]) for r in rows], zn.feedback["load"].y, rtol=1e-8)
    np.testing.assert_allclose([float(r["t [s]"]) for r in rows], zn.feedback["load"].t, rtol=1e-8)


def test_the_implementation_settings_round_trip_through_the_link():
    """b, c and every other Implementation setting go into the link's ``impl`` value and come back from it."""
    d = Dashboard(sync_url=False, defer=False)
    assert d.state.impl == ""  # all at their defaults: nothing in the link
    chosen = {"sp_step": 2.0, "load_step": -0.5, "out_step": 0.25, "u0": 0.2, "u_min": -1.25, "u_max": 1.6,
              "rate_limit": 0.3, "antiwindup": "clamping", "tt": 3.5, "b": 0.4, "c": 0.0, "noise": 0.01,
              "noise_seed": 7, "meas_filter": 0.1, "meas_filter_order": 2}
    for name, value in chosen.items():  # as the Implementation section's fields set them
        d.impl_settings.set(name, value)
    assert d.state.impl.count("=") == len(chosen)
    # a new session from the link (the state's values are the query string's)
    e = Dashboard(state=DashboardState(**d.state.values()), sync_url=False, defer=False)
    assert {name: getattr(e.impl_settings, name) for name in chosen} == chosen
    assert e.sampled.implementation is e.impl_settings and e.errors == {}
    assert e.impl_settings.controller(e.snapshot.tuning.pid).b == 0.4  # the loop's weights are the link's
    # a setting back at its default leaves the link
    e.impl_settings.b = 1.0
    assert "b=" not in e.state.impl and "c=0.0" in e.state.impl


def test_a_bad_implementation_value_in_the_link_is_said_and_the_rest_applies():
    d = Dashboard(state=DashboardState(impl="u_max=1.6;b=2;wobble=1"), sync_url=False, defer=False)
    assert (d.impl_settings.u_max, d.impl_settings.b) == (1.6, 1.0)
    assert "b = 2.0 is not allowed: must be >= 0 and <= 1" in d.errors["general"]
    assert "impl = 'wobble=1' is not allowed" in d.errors["general"]
    assert d.state.impl == "u_max=1.6"  # the link now holds what is in force
