"""Time-response metrics: IAE, ISE, ITAE, overshoot, rise and settling time, control effort.

All integrals use the trapezoidal rule on the response's own time grid. The functions never raise
on an unstable or truncated response: undefined quantities are ``None`` and unbounded ones ``inf``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Response kinds that are disturbance responses (no rise time / overshoot).
DISTURBANCE_KINDS = ("load", "output")
#: Width of the settling band (fraction of the setpoint, or of the peak for disturbances).
SETTLING_BAND = 0.02


@dataclass(frozen=True)
class Metrics:
    """Performance figures of one closed-loop time response.

    Attributes
    ----------
    iae, ise, itae : float
        Integrals of ``|e|``, ``e**2`` and ``t |e|`` with ``e = setpoint - y`` (``inf`` if unstable).
    overshoot : float or None
        Setpoint response: percent above the final value (``>= 0``). Disturbances: ``None``.
    rise_time : float or None
        Setpoint response: 10-90 % rise time (``None`` if the response does not get there).
        Disturbances: ``None``.
    settling_time : float or None
        First time after which the response stays within the 2 % band: ``|y - r| <= 0.02 |r|`` for
        the setpoint, ``|y| <= 0.02 max|y|`` for disturbances; ``None`` if it never settles.
    peak_u : float
        ``max |u|``.
    tv_u : float
        Total variation of the control signal, ``sum |u[k+1] - u[k]|``.
    peak_y : float
        ``max y`` for the setpoint response, ``max |y - r|`` for disturbances.
    t_final : float
        Last time of the response.
    stable : bool
        Whether the loop is stable (as reported by the simulator).
    """

    iae: float
    ise: float
    itae: float
    overshoot: float | None
    rise_time: float | None
    settling_time: float | None
    peak_u: float
    tv_u: float
    peak_y: float
    t_final: float
    stable: bool

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict: floats, ``None`` for undefined or non-finite values, ``stable`` as bool."""
        out: dict[str, Any] = {}
        for key, value in asdict(self).items():
            if key == "stable":
                out[key] = bool(value)
            elif value is None or not math.isfinite(value):
                out[key] = None
            else:
                out[key] = float(value)
        return out


def _trapezoid_weights(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Weights ``w`` of the trapezoidal rule on the grid ``t``: ``int f dt = f @ w``."""
    w = np.zeros(t.size)
    if t.size > 1:
        dt = 0.5 * (t[1:] - t[:-1])
        w[1:] = dt
        w[:-1] += dt
    return w


def _crossing_time(t: NDArray[np.float64], y: NDArray[np.float64], level: float) -> float | None:
    """First time ``y`` reaches ``level`` from below (linear interpolation between samples)."""
    above = y >= level
    k = int(above.argmax())
    if not above[k]:
        return None
    if k == 0:
        return float(t[0])
    y0, y1 = y[k - 1], y[k]
    frac = (level - y0) / (y1 - y0) if y1 != y0 else 1.0
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def settling_time(t: ArrayLike, deviation: ArrayLike, band: float) -> float | None:
    """First time after which ``|deviation| <= band`` until the end of the record.

    Parameters
    ----------
    t, deviation : array_like
        Time grid and the deviation from the target (``y - r``, or ``y`` for a disturbance).
    band : float
        Half-width of the band (``>= 0``).

    Returns
    -------
    float or None
        The settling time, interpolated linearly at the last exit from the band; ``None`` if the
        last sample is outside the band.
    """
    t_arr = np.asarray(t, dtype=float)
    dev = np.abs(np.asarray(deviation, dtype=float))
    return _settling(t_arr, dev, band)


def _settling(t_arr: NDArray[np.float64], dev: NDArray[np.float64], band: float) -> float | None:
    """:func:`settling_time` of an absolute deviation ``dev`` (already ``|.|``)."""
    if dev.size == 0 or not dev[-1] <= band:
        return None
    outside = ~(dev <= band)
    k = dev.size - 1 - int(outside[::-1].argmax())
    if not outside[k]:
        return float(t_arr[0])
    d0, d1 = float(dev[k]), float(dev[k + 1])
    frac = (d0 - band) / (d0 - d1) if math.isfinite(d0) and d0 != d1 else 1.0
    return float(t_arr[k] + frac * (t_arr[k + 1] - t_arr[k]))


def _unstable_metrics(t: NDArray[np.float64], y: NDArray[np.float64], u: NDArray[np.float64],
                      setpoint: float, kind: str) -> Metrics:
    with np.errstate(all="ignore"):
        dev = np.abs(y - setpoint) if kind in DISTURBANCE_KINDS else y
        peak_y = float(np.nanmax(dev)) if dev.size else math.inf
        peak_u = float(np.nanmax(np.abs(u))) if u.size else math.inf
    return Metrics(
        iae=math.inf, ise=math.inf, itae=math.inf, overshoot=None, rise_time=None, settling_time=None,
        peak_u=math.inf if not math.isfinite(peak_u) else peak_u, tv_u=math.inf,
        peak_y=math.inf if not math.isfinite(peak_y) else peak_y,
        t_final=float(t[-1]) if t.size else 0.0, stable=False,
    )


def response_metrics(t: ArrayLike, y: ArrayLike, u: ArrayLike, *, setpoint: float, kind: str,
                     stable: bool = True) -> Metrics:
    """Metrics of one response.

    Parameters
    ----------
    t, y, u : array_like
        Time grid (increasing), output and control signal, of equal length.
    setpoint : float
        The reference ``r`` (1 for a setpoint step, 0 for a disturbance response).
    kind : {"setpoint", "load", "output"}
        Setpoint responses get overshoot and rise time; disturbance responses do not.
    stable : bool
        ``False`` marks the loop unstable: the integrals are ``inf``, the times ``None``.

    Returns
    -------
    Metrics

    Notes
    -----
    The error is ``e = setpoint - y``; ``IAE = int |e| dt``, ``ISE = int e^2 dt`` and
    ``ITAE = int t |e| dt`` by the trapezoidal rule. The overshoot is taken relative to the
    final value ``y[-1]`` (percent, clipped at 0); the rise time is the time from 10 % to 90 %
    of the final value. Nothing here raises for a diverging or non-finite response.
    """
    t_arr = np.asarray(t, dtype=float).ravel()
    y_arr = np.asarray(y, dtype=float).ravel()
    u_arr = np.asarray(u, dtype=float).ravel()
    if not stable or t_arr.size == 0 or not _all_finite(y_arr, u_arr):
        return _unstable_metrics(t_arr, y_arr, u_arr, setpoint, kind)
    return finite_metrics(t_arr, y_arr, u_arr, setpoint, kind)


def finite_metrics(t_arr: NDArray[np.float64], y_arr: NDArray[np.float64], u_arr: NDArray[np.float64],
                   setpoint: float, kind: str, step: float | None = None) -> Metrics:
    """:func:`response_metrics` of a stable response with finite, non-empty 1-D float arrays.

    ``step``: the grid is uniform with this step (the integrals are then plain sums).
    """
    err = setpoint - y_arr
    abs_err = np.abs(err)
    if step is None or t_arr.size < 2:
        weights = _trapezoid_weights(t_arr)
        iae = float(abs_err @ weights)
        ise = float((err * err) @ weights)
        itae = float(abs_err @ (t_arr * weights))
    else:
        ends = 0.5 * (abs_err[0] + abs_err[-1])
        iae = step * (float(abs_err.sum()) - ends)
        ise = step * (float(err @ err) - 0.5 * (err[0] * err[0] + err[-1] * err[-1]))
        itae = step * (float(abs_err @ t_arr) - 0.5 * (t_arr[0] * abs_err[0] + t_arr[-1] * abs_err[-1]))
    peak_u = max(float(u_arr.max()), -float(u_arr.min())) if u_arr.size else 0.0
    tv_u = float(np.abs(np.diff(u_arr)).sum())
    t_final = float(t_arr[-1])
    if kind in DISTURBANCE_KINDS:
        peak_y = float(abs_err.max())
        return Metrics(iae=iae, ise=ise, itae=itae, overshoot=None, rise_time=None,
                       settling_time=_settling(t_arr, abs_err, SETTLING_BAND * peak_y),
                       peak_u=peak_u, tv_u=tv_u, peak_y=peak_y, t_final=t_final, stable=True)
    overshoot, rise = _step_shape(t_arr, y_arr)
    return Metrics(iae=iae, ise=ise, itae=itae, overshoot=overshoot, rise_time=rise,
                   settling_time=_settling(t_arr, abs_err, SETTLING_BAND * abs(setpoint)),
                   peak_u=peak_u, tv_u=tv_u, peak_y=float(y_arr.max()), t_final=t_final, stable=True)


def _all_finite(*arrays: NDArray[np.float64]) -> bool:
    """Whether every value is finite (a finite sum settles it; an overflowing one is checked exactly)."""
    with np.errstate(all="ignore"):
        if all(math.isfinite(float(a.sum())) for a in arrays):
            return True
    return all(bool(np.isfinite(a).all()) for a in arrays)


def _step_shape(t: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float | None, float | None]:
    """Overshoot (percent of the final value) and 10-90 % rise time of a step response."""
    y0, final = float(y[0]), float(y[-1])
    span = final - y0
    if span == 0.0 or final == 0.0:
        return None, None
    sign = 1.0 if span > 0 else -1.0
    rel = sign * (y - y0)
    overshoot = max(0.0, float(rel.max() - abs(span)) / abs(final) * 100.0)
    t10 = _crossing_time(t, rel, 0.1 * abs(span))
    t90 = _crossing_time(t, rel, 0.9 * abs(span))
    rise = t90 - t10 if t10 is not None and t90 is not None else None
    return overshoot, rise
