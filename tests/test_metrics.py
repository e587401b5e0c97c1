"""Tests of imccore.metrics against closed-form values of analytic responses."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from imccore.metrics import Metrics, finite_metrics, response_metrics, settling_time

T = np.linspace(0.0, 40.0, 40001)


def first_order(tau: float = 2.0) -> np.ndarray:
    return 1.0 - np.exp(-T / tau)


def test_first_order_integrals_and_times() -> None:
    tau = 2.0
    m = response_metrics(T, first_order(tau), np.ones_like(T), setpoint=1.0, kind="setpoint")
    # e = exp(-t/tau): IAE = tau, ISE = tau/2, ITAE = tau^2 (tails beyond t = 40 are negligible).
    assert m.iae == pytest.approx(tau, rel=1e-6)
    assert m.ise == pytest.approx(tau / 2, rel=1e-6)
    assert m.itae == pytest.approx(tau**2, rel=1e-6)
    assert m.rise_time == pytest.approx(tau * math.log(9.0), rel=1e-5)
    assert m.settling_time == pytest.approx(tau * math.log(50.0), rel=1e-5)
    assert m.overshoot == pytest.approx(0.0, abs=1e-12)
    assert m.peak_y == pytest.approx(1.0 - math.exp(-20.0))
    assert m.t_final == 40.0
    assert m.stable


def test_underdamped_overshoot_matches_formula() -> None:
    zeta, wn = 0.3, 1.5
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * T) * np.sin(wd * T + phi) / math.sqrt(1 - zeta**2)
    m = response_metrics(T, y, np.zeros_like(T), setpoint=1.0, kind="setpoint")
    assert m.overshoot == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-4)
    assert m.peak_y == pytest.approx(1 + math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-6)
    # The 2 % band is left for the last time near a peak of the envelope-bounded oscillation.
    assert m.settling_time is not None
    env = np.exp(-zeta * wn * T) / math.sqrt(1 - zeta**2)
    assert m.settling_time <= T[np.flatnonzero(env > 0.02)[-1]] + 1e-9


def test_disturbance_response() -> None:
    y = T * np.exp(-T)  # peak 1/e at t = 1
    u = -(1 - np.exp(-T))
    m = response_metrics(T, y, u, setpoint=0.0, kind="load")
    assert m.overshoot is None and m.rise_time is None
    assert m.peak_y == pytest.approx(math.exp(-1.0), rel=1e-8)
    assert m.iae == pytest.approx(1.0, rel=1e-6)  # int t e^-t = 1
    assert m.ise == pytest.approx(0.25, rel=1e-6)  # int t^2 e^-2t = 1/4
    assert m.itae == pytest.approx(2.0, rel=1e-6)  # int t^2 e^-t = 2
    band = 0.02 * math.exp(-1.0)
    settle = m.settling_time
    assert settle is not None and settle > 1.0
    assert settle * math.exp(-settle) == pytest.approx(band, rel=1e-4)
    assert m.peak_u == pytest.approx(1.0 - math.exp(-40.0))
    assert m.tv_u == pytest.approx(1.0 - math.exp(-40.0), rel=1e-9)


def test_total_variation_and_peak_u() -> None:
    t = np.linspace(0, 2 * np.pi, 2001)
    u = np.sin(t)
    m = response_metrics(t, np.ones_like(t), u, setpoint=1.0, kind="setpoint")
    assert m.tv_u == pytest.approx(4.0, rel=1e-5)
    assert m.peak_u == pytest.approx(1.0, rel=1e-6)
    assert m.iae == 0.0 and m.settling_time == 0.0


def test_never_settles_and_never_rises() -> None:
    y = 0.5 * first_order()  # offset: never within 2 % of the setpoint
    m = response_metrics(T, y, y, setpoint=1.0, kind="setpoint")
    assert m.settling_time is None
    assert m.rise_time == pytest.approx(2.0 * math.log(9.0), rel=1e-4)  # relative to its own final value
    flat = response_metrics(T, np.zeros_like(T), np.zeros_like(T), setpoint=1.0, kind="setpoint")
    assert flat.rise_time is None and flat.overshoot is None and flat.settling_time is None


def test_settling_time_helper() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert settling_time(t, [1.0, 0.5, 0.0, 0.0], 0.25) == pytest.approx(1.5)
    assert settling_time(t, [0.0, 0.0, 0.0, 0.0], 0.1) == 0.0
    assert settling_time(t, [0.0, 0.0, 0.0, 1.0], 0.1) is None
    assert settling_time([], [], 0.1) is None


@pytest.mark.parametrize("kind", ["setpoint", "load", "output"])
def test_unstable_and_garbage_never_raise(kind: str) -> None:
    t = np.linspace(0, 10, 101)
    y = np.exp(t)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = response_metrics(t, y, -y, setpoint=1.0 if kind == "setpoint" else 0.0, kind=kind, stable=False)
        assert not m.stable and m.iae == math.inf and m.settling_time is None and m.rise_time is None
        bad = y.copy()
        bad[50] = np.nan
        m2 = response_metrics(t, bad, bad, setpoint=0.0, kind=kind)
        assert not m2.stable and m2.iae == math.inf
        m3 = response_metrics([], [], [], setpoint=0.0, kind=kind)
        assert not m3.stable


def test_as_dict_is_json_ready() -> None:
    m = response_metrics(T, first_order(), np.ones_like(T), setpoint=1.0, kind="setpoint")
    d = m.as_dict()
    assert set(d) == {"iae", "ise", "itae", "overshoot", "rise_time", "settling_time", "peak_u", "tv_u", "peak_y",
                      "t_final", "stable"}
    json.dumps(d, allow_nan=False)
    unstable = Metrics(iae=math.inf, ise=math.nan, itae=1.0, overshoot=None, rise_time=None, settling_time=None,
                       peak_u=math.inf, tv_u=1.0, peak_y=2.0, t_final=3.0, stable=False)
    d2 = unstable.as_dict()
    assert d2["iae"] is None and d2["ise"] is None and d2["peak_u"] is None and d2["stable"] is False
    json.dumps(d2, allow_nan=False)


def test_nonuniform_grid_trapezoid() -> None:
    t = np.sort(np.concatenate([[0.0, 40.0], np.random.default_rng(1).uniform(0, 40, 20000)]))
    y = 1 - np.exp(-t)
    m = response_metrics(t, y, y, setpoint=1.0, kind="setpoint")
    assert m.iae == pytest.approx(1.0, rel=1e-4)


@pytest.mark.parametrize("kind", ["setpoint", "load", "output"])
def test_uniform_grid_sums_match_the_trapezoid_weights(kind: str) -> None:
    t = 0.013 * np.arange(1500)
    y = (1.0 if kind == "setpoint" else 0.0) + np.exp(-t / 3.0) * np.sin(t)
    u = np.cos(t) * np.exp(-t / 5.0)
    setpoint = 1.0 if kind == "setpoint" else 0.0
    general = response_metrics(t, y, u, setpoint=setpoint, kind=kind)
    uniform = finite_metrics(t, y, u, setpoint, kind, step=0.013)
    for key, value in general.as_dict().items():
        other = uniform.as_dict()[key]
        assert other == (None if value is None else pytest.approx(value, rel=1e-12, abs=1e-15)), key
