"""Loop frequency response, stability margins and Nyquist stability with the exact dead time.

The loop is ``L(s) = C(s) G(s) exp(-theta s)`` with ``C`` and ``G`` rational. The dead time is never
approximated: ``L(j w)`` is evaluated with ``exp(-j w theta)``, so the phase wraps without end and there are
infinitely many phase crossovers.

Method
------
* Scan grid: 40 log-spaced points per decade from two decades below to two decades above every loop feature
  (corner frequencies bounded from the coefficients, ``1/theta``, asymptotic gain crossovers), extra points
  around lightly damped controller zeros/poles and, with a dead time, points ``0.5/theta`` apart (0.5 rad of
  delay phase) up to two phase turns past the last frequency where ``|L| >= 0.05`` (or, for a biproper loop,
  where ``|L|`` still differs from its high-frequency value): the scanned range of the phase crossovers.
* Every sign change of ``log|L|`` (gain crossover) or of ``arg(-L)`` (phase crossover) on the grid is refined
  by Newton's method on the exact function, vectorised over all crossings and safeguarded by the grid bracket;
  near-tangencies hidden between grid points (a grid extremum close to 0) are resolved by Brent's method.
* ``Ms`` and ``Mt``: the highest grid maxima refined by Brent's method, compared with the limits at
  ``w -> 0`` and ``w -> inf`` (a biproper loop with delay ripples up to ``1/(1 - |L(j inf)|)``).
* Stability: Nyquist criterion on the exact curve, counting the signed crossings of the ray ``(-inf, -1)``,
  with the integrators indented and the open-loop right-half-plane poles of the controller counted.

Conventions (identical to :func:`control.stability_margins` on delay-free loops)
------------------------------------------------------------------------------
* Gain margin: over every phase crossover ``w_i`` (``L(j w_i)`` real and ``<= 0``; ``w = 0`` counts when the
  loop has no integrator and ``L(0) < 0``), ``GM_i = 1/|L(j w_i)|``; the reported one minimises
  ``|log GM_i|`` (the crossing closest to instability, up or down), the lowest frequency on ties.
* Phase margin: over every gain crossover ``w_i`` (``|L(j w_i)| = 1``), ``PM_i = mod(arg L, 360) - 180`` in
  ``[-180, 180)``; the reported one minimises ``|PM_i|``, the lowest frequency on ties.
* Delay margin: ``min_i mod(arg L(j w_i) + 180 deg, 360 deg) / w_i`` in radians over the gain crossovers, the
  extra dead time that first brings a crossover point onto ``-1`` (also reported for an unstable loop, for
  which it has no protective meaning: read ``stable``).
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError, check_int
from .lti import Rational
from .models import ProcessModel

FloatArray = NDArray[np.floating[Any]]
ComplexArray = NDArray[np.complexfloating[Any, Any]]

#: Complex root pairs of the controller damped less than this get extra scan points.
_LIGHT_DAMPING = 0.5
#: Below this damping the default 500-point grid is too coarse to unwrap the phase step by step.
_UNWRAP_DAMPING = 0.1
#: Grid extrema of log|L| or arg(-L) closer to 0 than this are checked for two hidden crossings.
_TOUCH_LEVEL = 0.1
#: Frequencies (rad per time unit) the loop features are clipped to.
_BAND_LIMITS = (1e-12, 1e12)
#: Log-grid density of the margin scan (points per decade).
_POINTS_PER_DECADE = 40
#: Largest dead-time phase step (rad) between two scan points.
_DELAY_STEP = 0.5
#: Cap on the number of delay-resolving scan points (pathological loops only).
_MAX_LINEAR_POINTS = 20000
#: Loop gains below this (and not near a biproper loop's high-frequency gain) no longer matter for margins.
_NEGLIGIBLE_GAIN = 0.05
#: Halley's method stops after a relative step this small: the next iterate is then exact to ~1e-12.
_FINAL_STEP = 1e-4
#: Halley steps tried before falling back to the bracket-keeping Newton method.
_FAST_STEPS = 4
#: The bracket-keeping Newton method stops after a relative step this small (next iterate ~1e-12).
_SAFE_FINAL_STEP = 1e-6
#: Absolute tolerance in log(w) of the peak search for |S| and |T|.
_PEAK_XTOL = 1e-8
#: A second grid maximum of |S| or |T| is refined too when at least this fraction of the first.
_PEAK_RIVAL = 0.9


@dataclass(frozen=True)
class FrequencyData:
    """Loop frequency response on a grid.

    Attributes
    ----------
    omega : ndarray
        Frequencies, rad per time unit, increasing.
    L : ndarray
        Complex loop response ``C(j w) G(j w) exp(-j w theta)``.
    magnitude, magnitude_db : ndarray
        ``|L|`` and ``20 log10 |L|``.
    phase_deg : ndarray
        Unwrapped phase of ``L`` in degrees, anchored at the low-frequency asymptote (``-90 k`` for ``k``
        integrators, a further ``-180`` for a negative loop gain) and including the exact ``-w theta``.
    sensitivity, complementary : ndarray
        ``|S| = |1/(1+L)|`` and ``|T| = |L/(1+L)|``.
    """

    omega: FloatArray
    L: ComplexArray
    magnitude: FloatArray
    magnitude_db: FloatArray
    phase_deg: FloatArray
    sensitivity: FloatArray
    complementary: FloatArray


@dataclass(frozen=True)
class Margins:
    """Stability margins of a loop with exact dead time (conventions in the module docstring).

    Attributes
    ----------
    gm, gm_db : float
        Gain margin (ratio, ``inf`` without a phase crossover) and in dB.
    w180 : float or None
        Phase-crossover frequency of ``gm``.
    pm_deg : float
        Phase margin in degrees (``inf`` if ``|L|`` never crosses 1).
    wc : float or None
        Gain-crossover frequency of ``pm_deg``.
    delay_margin : float
        Smallest extra dead time that makes a gain-crossover point hit ``-1`` (``inf`` without crossover).
    ms, w_ms : float
        Peak sensitivity ``max |S|`` and where (``w_ms = inf`` when the peak is the high-frequency limit).
    mt, w_mt : float
        Peak complementary sensitivity ``max |T|`` and where (``0`` for the low-frequency limit).
    gain_crossovers : tuple of float
        Every frequency with ``|L| = 1``.
    phase_crossovers : tuple of float
        Every frequency in the scanned range where ``L`` crosses the negative real axis.
    stable : bool
        Closed-loop stability by the Nyquist criterion with the exact delay.
    """

    gm: float
    gm_db: float
    w180: float | None
    pm_deg: float
    wc: float | None
    delay_margin: float
    ms: float
    w_ms: float
    mt: float
    w_mt: float
    gain_crossovers: tuple[float, ...]
    phase_crossovers: tuple[float, ...]
    stable: bool

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly dictionary; non-finite numbers become ``None``.

        Returns
        -------
        dict
            Keys ``gm, gm_db, w180, pm_deg, wc, delay_margin, ms, w_ms, mt, w_mt, gain_crossovers,
            phase_crossovers, stable``.
        """
        out: dict[str, Any] = {}
        for name in ("gm", "gm_db", "w180", "pm_deg", "wc", "delay_margin", "ms", "w_ms", "mt", "w_mt"):
            out[name] = _finite_or_none(getattr(self, name))
        out["gain_crossovers"] = [float(w) for w in self.gain_crossovers]
        out["phase_crossovers"] = [float(w) for w in self.phase_crossovers]
        out["stable"] = bool(self.stable)
        return out


def _finite_or_none(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


# --------------------------------------------------------------------------------------------------------------
# The loop
# --------------------------------------------------------------------------------------------------------------


@dataclass(slots=True)
class _Loop:
    """Loop data: ``num/den`` coefficients (highest power first, as Python lists), dead time and asymptotes."""

    num: list[float]
    den: list[float]
    theta: float
    integrators: int  # net poles at s = 0: L ~ g0 / s**integrators at low frequency
    g0: float
    rel_degree: int  # L ~ g_inf / s**rel_degree at high frequency
    g_inf: float
    unstable_poles: int  # open-loop right-half-plane poles (the controller's)
    resonances: tuple[tuple[float, float], ...]  # (w_n, |zeta|) of the controller's lightly damped root pairs

    def rational(self, omega: FloatArray) -> ComplexArray:
        """``num(j w) / den(j w)``."""
        s = 1j * omega
        return _horner(self.num, s) / _horner(self.den, s)

    def delay(self, omega: FloatArray) -> ComplexArray:
        """``exp(-j w theta)``.

        On long grids ``cos`` and ``sin`` of ``-w theta`` give the same values as the complex ``np.exp`` about
        10 % faster (no exponential of the zero real part); on a few points the single call is cheaper.
        """
        if omega.size < 128:
            return np.exp(-1j * self.theta * omega)
        phase = -self.theta * omega
        out = np.empty(phase.shape, dtype=complex)
        np.cos(phase, out=out.real)
        np.sin(phase, out=out.imag)
        return out

    def __call__(self, omega: FloatArray) -> ComplexArray:
        """Exact ``L(j w)``."""
        out = self.rational(omega)
        return out * self.delay(omega) if self.theta > 0.0 else out

    def at(self, w: float) -> complex:
        """Exact ``L(j w)`` at one frequency (plain Python arithmetic: cheaper than numpy for a few points)."""
        s = 1j * w
        n = d = 0j
        for c in self.num:
            n = n * s + c
        for c in self.den:
            d = d * s + c
        return n / d * cmath.exp(-1j * self.theta * w)


def _horner(coeffs: list[float], s: ComplexArray) -> ComplexArray:
    """``p(s)`` by Horner's rule (in place, few temporaries)."""
    if len(coeffs) == 1:
        return np.full(s.shape, coeffs[0], dtype=complex)
    acc = coeffs[0] * s
    acc += coeffs[1]
    for c in coeffs[2:]:
        acc *= s
        acc += c
    return acc


def _make_loop(plant: ProcessModel, controller: Rational) -> _Loop:
    if not isinstance(controller, Rational):
        raise ParameterError("controller", controller, "must be an imccore.lti.Rational")
    try:
        rat, theta = plant.rational, float(plant.dead_time)
    except (AttributeError, TypeError, ValueError):
        raise ParameterError("plant", plant, "must be a process model (imccore.models.ProcessModel)") from None
    c_num, c_den = np.asarray(controller.num, dtype=float), np.asarray(controller.den, dtype=float)
    num = _trimmed(np.convolve(np.asarray(rat.num, dtype=float), c_num))
    den = _trimmed(np.convolve(np.asarray(rat.den, dtype=float), c_den))
    if not num or not den or not all(map(math.isfinite, num + den)) or not (math.isfinite(theta) and theta >= 0.0):
        raise ParameterError("controller", controller, "the loop transfer function must be non-zero and finite")
    kn, kd = _zero_roots(num), _zero_roots(den)
    ctrl_num, ctrl_den = _trimmed(c_num), _trimmed(c_den)
    return _Loop(
        num=num,
        den=den,
        theta=theta,
        integrators=kd - kn,
        g0=num[-1 - kn] / den[-1 - kd],
        rel_degree=len(den) - len(num),
        g_inf=num[0] / den[0],
        unstable_poles=_rhp_root_count(ctrl_den),
        resonances=tuple(_light_resonances(ctrl_num) + _light_resonances(ctrl_den)),
    )


def _trimmed(poly: FloatArray) -> list[float]:
    """Coefficients without leading zeros, as a list (empty for the zero polynomial)."""
    coeffs = poly.tolist()
    start = 0
    while start < len(coeffs) and coeffs[start] == 0.0:
        start += 1
    return coeffs[start:]


def _zero_roots(coeffs: list[float]) -> int:
    """Multiplicity of the root ``s = 0`` (trailing zero coefficients)."""
    k = 0
    while k < len(coeffs) - 1 and coeffs[-1 - k] == 0.0:
        k += 1
    return k


def _rhp_root_count(coeffs: list[float]) -> int:
    """Number of roots with positive real part (sign test for degree <= 2, eigenvalues beyond)."""
    if not coeffs:
        return 0
    p = coeffs[: len(coeffs) - _zero_roots(coeffs)]
    if len(p) <= 1:
        return 0
    if len(p) <= 3 and (all(c > 0.0 for c in p) or all(c < 0.0 for c in p)):
        return 0
    return int(np.count_nonzero(np.roots(p).real > 0.0))


def _light_resonances(coeffs: list[float]) -> list[tuple[float, float]]:
    """``(w_n, |zeta|)`` of the complex root pairs with damping ``|zeta| < 0.5`` (closed form for quadratics).

    Only controllers are inspected: process models have real time constants.
    """
    p = coeffs[: len(coeffs) - _zero_roots(coeffs)] if coeffs else []
    if len(p) < 3:
        return []
    if len(p) == 3:
        a, b, c = p
        if b * b >= 4.0 * a * c:
            return []
        pairs = [(math.sqrt(c / a), abs(b) / (2.0 * math.sqrt(a * c)))]
    else:
        pairs = [(abs(r), abs(r.real) / abs(r)) for r in np.roots(p).tolist() if r.imag > 0.0]
    return [(wn, zeta) for wn, zeta in pairs if zeta < _LIGHT_DAMPING]


def _resonance_points(resonances: tuple[tuple[float, float], ...], w_lo: float, w_hi: float) -> FloatArray:
    """Extra scan frequencies around lightly damped root pairs, within ``[w_lo, w_hi]``.

    A pair turns the phase by pi within about ``2 zeta`` in ``log w`` (and notches or peaks the gain there):
    points ``zeta/4`` apart within ``2 zeta`` of ``w_n``, then 25 % farther apart each, out to ``0.1``.
    """
    chunks = []
    for wn, zeta in resonances:
        z = max(zeta, 1e-12)
        core = np.linspace(-2.0 * z, 2.0 * z, 17)
        wings = 2.0 * z * 1.25 ** np.arange(1, max(int(math.log(0.05 / z) / math.log(1.25)), 0) + 2)
        chunks.append(wn * np.exp(np.concatenate((-wings[::-1], core, wings))))
    points = np.concatenate(chunks)
    return points[(points > w_lo) & (points < w_hi)]


def _fujiwara(p: list[float]) -> float:
    """Fujiwara's upper bound on the moduli of the roots of ``p`` (``p[0] != 0``, degree >= 1)."""
    n = len(p) - 1
    lead = abs(p[0])
    best = 0.0
    for i in range(1, n + 1):
        ratio = abs(p[i]) / lead
        if i == n:
            ratio *= 0.5
        if ratio > 0.0:
            root = ratio ** (1.0 / i)
            if root > best:
                best = root
    return 2.0 * best


def _band(loop: _Loop) -> tuple[float, float]:
    """Frequencies ``(low, high)`` bracketing every loop feature: corners, ``1/theta``, asymptotic crossovers."""
    marks: list[float] = []
    for coeffs in (loop.num, loop.den):
        p = coeffs[: len(coeffs) - _zero_roots(coeffs)]
        if len(p) > 1:  # bounds on the non-zero roots
            marks += [1.0 / _fujiwara(p[::-1]), _fujiwara(p)]
    if loop.theta > 0.0:
        marks.append(1.0 / loop.theta)
    if loop.integrators > 0:
        marks.append(abs(loop.g0) ** (1.0 / loop.integrators))
    if loop.rel_degree > 0:
        marks.append(abs(loop.g_inf) ** (1.0 / loop.rel_degree))
    # No valid model has features outside [1e-12, 1e12] (time constants are within [1e-6, 1e6]); a dead time
    # of 1e-200 would otherwise stretch the grid to overflow.
    marks = [min(max(m, _BAND_LIMITS[0]), _BAND_LIMITS[1]) for m in marks if m > 0.0]
    return (min(marks), max(marks)) if marks else (1.0, 1.0)


def _log_grid(w_lo: float, w_hi: float, n: int) -> FloatArray:
    """``n >= 2`` log-spaced frequencies from ``w_lo`` to ``w_hi``."""
    return w_lo * np.exp(math.log(w_hi / w_lo) / (n - 1) * np.arange(n))


def _low_frequency_phase(loop: _Loop) -> float:
    """Phase (rad) of the low-frequency asymptote ``g0 / (j w)**k``: ``-k pi/2``, ``-pi`` more if ``g0 < 0``."""
    return -0.5 * math.pi * loop.integrators - (math.pi if loop.g0 < 0.0 else 0.0)


# --------------------------------------------------------------------------------------------------------------
# Public functions
# --------------------------------------------------------------------------------------------------------------


def loop_response(plant: ProcessModel, controller: Rational, omega: ArrayLike) -> ComplexArray:
    """Exact loop frequency response ``C(j w) G(j w) exp(-j w theta)``.

    Parameters
    ----------
    plant : ProcessModel
        Process model (rational part and dead time).
    controller : Rational
        Controller transfer function.
    omega : array_like
        Frequencies (rad per time unit), any shape.

    Returns
    -------
    ndarray of complex
        ``L(j w)``, same shape as ``omega``.
    """
    loop = _make_loop(plant, controller)
    w = np.asarray(omega, dtype=float)
    return loop(w.ravel()).reshape(w.shape)


def frequency_data(
    plant: ProcessModel, controller: Rational, n_points: int = 500, omega: ArrayLike | None = None
) -> FrequencyData:
    """Loop frequency response, unwrapped phase, ``|S|`` and ``|T|`` on a grid.

    Parameters
    ----------
    plant : ProcessModel
        Process model.
    controller : Rational
        Controller transfer function.
    n_points : int
        Number of log-spaced points of the default grid (2 to 100000); ignored if ``omega`` is given.
    omega : array_like, optional
        Strictly increasing positive frequencies. By default ``n_points`` log-spaced points from two decades
        below the lowest loop feature (corner, asymptotic crossover, ``1/theta``) to one decade above the highest.

    Returns
    -------
    FrequencyData

    Raises
    ------
    ParameterError
        For an invalid grid or a zero / non-finite loop.
    """
    return _frequency_data(_make_loop(plant, controller), n_points, omega)


def _frequency_data(
    loop: _Loop, n_points: int, omega: ArrayLike | None, band: tuple[float, float] | None = None
) -> FrequencyData:
    low, high = _band(loop) if band is None else band
    w, fine = _data_grid(loop, n_points, omega, low, high)
    return _frequency_data_on(loop, w, loop.rational(w), 1e-2 * low, fine)


def _data_grid(
    loop: _Loop, n_points: int, omega: ArrayLike | None, low: float, high: float
) -> tuple[FloatArray, bool]:
    """Frequencies of :func:`frequency_data` and whether their phase can be unwrapped step by step."""
    if omega is None:
        valid = type(n_points) is int and 2 <= n_points <= 100000  # the common case, without the checker's call
        n = n_points if valid else check_int("n_points", n_points, 2, 100000)
        w = _log_grid(1e-2 * low, 10.0 * high, n)
        fine = math.log10(1e3 * high / low) / (n - 1) <= 1.0 / _POINTS_PER_DECADE
    else:
        w = _check_omega(omega)
        fine = w.size == 1 or float(np.diff(np.log(w)).max()) <= math.log(10.0) / _POINTS_PER_DECADE * (1.0 + 1e-9)
    return w, fine and all(zeta >= _UNWRAP_DAMPING for _, zeta in loop.resonances)


def _frequency_data_on(loop: _Loop, w: FloatArray, lr: ComplexArray, w_low: float, fine: bool) -> FrequencyData:
    """:class:`FrequencyData` from the rational part ``lr`` of the loop response at ``w``."""
    phase = _rational_phase(loop, w, lr, w_low, fine)
    l_exact = lr
    if loop.theta > 0.0:
        phase -= loop.theta * w
        l_exact = lr * loop.delay(w)
    phase *= 180.0 / math.pi
    mag = np.abs(lr)
    with np.errstate(divide="ignore", invalid="ignore"):
        sens = 1.0 / np.abs(1.0 + l_exact)
        mag_db = 20.0 * np.log10(mag)
    return FrequencyData(
        omega=w,
        L=l_exact,
        magnitude=mag,
        magnitude_db=mag_db,
        phase_deg=phase,
        sensitivity=sens,
        complementary=mag * sens,
    )


def margins(plant: ProcessModel, controller: Rational) -> Margins:
    """Gain, phase and delay margins, peak sensitivities and Nyquist stability with the exact dead time.

    Parameters
    ----------
    plant : ProcessModel
        Process model (proper rational part; integrating models allowed).
    controller : Rational
        Controller transfer function (PI / PID; poles at ``s = 0`` allowed, right-half-plane poles are counted
        in the Nyquist criterion, other imaginary-axis poles are not supported).

    Returns
    -------
    Margins
        See the module docstring for which crossing each margin reports.

    Raises
    ------
    ParameterError
        For a zero or non-finite loop.
    """
    return _margins(_make_loop(plant, controller))


def frequency_analysis(plant: ProcessModel, controller: Rational, n_points: int = 500) -> tuple[FrequencyData, Margins]:
    """``(frequency_data(plant, controller, n_points), margins(plant, controller))`` from one loop build."""
    loop = _make_loop(plant, controller)
    low, high = band = _band(loop)
    w, fine = _data_grid(loop, n_points, None, low, high)
    w_log, dln = _scan_log_grid(loop, band)
    lr = loop.rational(np.concatenate((w, w_log)))  # one pass for both grids
    fd = _frequency_data_on(loop, w, lr[: w.size], 1e-2 * low, fine)
    return fd, _margins(loop, band, (w_log, dln, lr[w.size :]))


def _margins(
    loop: _Loop,
    band: tuple[float, float] | None = None,
    log_part: tuple[FloatArray, float, ComplexArray] | None = None,
) -> Margins:
    omega, lr, phase_end = _scan_grid(loop, band, log_part)
    l_exact = lr * loop.delay(omega) if loop.theta > 0.0 else lr
    mag = np.abs(lr)
    with np.errstate(divide="ignore", invalid="ignore"):  # log|L| of 0, |S| at L = -1, Newton on a pole...
        gc_arr, l_gc_arr, pc_arr, l_pc_arr, down_arr = _crossovers(loop, omega, mag, l_exact, phase_end)
        (ms, w_ms), (mt, w_mt) = _peaks(loop, omega, mag, l_exact)
    gc, l_gc, pc, downward = gc_arr.tolist(), l_gc_arr.tolist(), pc_arr.tolist(), down_arr.tolist()
    gains = [abs(value) for value in l_pc_arr.tolist()]
    gm, w180 = _gain_margin(pc, gains)
    pm, wc = _phase_margin(gc, l_gc)
    # |L| >= 1 where the delay-resolved scan stops only when it was cut short (pathological loop): more than
    # a thousand phase turns outside the unit circle, hence unstable.
    cut_short = loop.theta > 0.0 and mag[int(omega.searchsorted(phase_end, side="right")) - 1] >= 1.0
    return Margins(
        gm=gm,
        gm_db=20.0 * math.log10(gm) if gm > 0.0 else -math.inf,
        w180=w180,
        pm_deg=pm,
        wc=wc,
        delay_margin=_delay_margin(gc, l_gc),
        ms=ms,
        w_ms=w_ms,
        mt=mt,
        w_mt=w_mt,
        gain_crossovers=tuple(gc),
        phase_crossovers=tuple(pc),
        stable=not cut_short and _nyquist_stable(loop, complex(l_exact[0]), gains, downward, pc, ms),
    )


def _check_omega(omega: ArrayLike) -> FloatArray:
    try:
        w = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError("omega", omega, "must be an array of frequencies") from None
    if w.ndim != 1 or w.size < 1 or not np.all(np.isfinite(w)) or np.any(w <= 0.0) or np.any(np.diff(w) <= 0.0):
        raise ParameterError("omega", omega, "must be a strictly increasing 1-D array of positive finite frequencies")
    return w


# --------------------------------------------------------------------------------------------------------------
# Phase unwrapping
# --------------------------------------------------------------------------------------------------------------


def _rational_phase(loop: _Loop, w: FloatArray, lr: ComplexArray, w_low: float, fine: bool) -> FloatArray:
    """Continuous phase (rad) of the rational part, anchored at the low-frequency asymptote.

    On a grid that starts at (or below) ``w_low`` and is at least as fine as the scan grid, the phase steps
    are accumulated directly. Otherwise every point takes the branch nearest to a reference phase unwrapped
    on a fine log grid from ``w_low``.
    """
    if fine and w[0] <= w_low * (1.0 + 1e-9):
        phase = np.empty(w.size)
        phase[0] = 0.0
        ratio = lr[1:] / lr[:-1]
        np.add.accumulate(np.arctan2(ratio.imag, ratio.real), out=phase[1:])  # cumsum of np.angle, unwrapped
        first = cmath.phase(complex(lr[0]))
        phase += first + 2.0 * math.pi * round((_low_frequency_phase(loop) - first) / (2.0 * math.pi))
        return phase
    start = min(w_low, float(w[0]))
    top = max(float(w[-1]), 2.0 * start)
    ref_w = _log_grid(start, top, int(math.ceil(_POINTS_PER_DECADE * math.log10(top / start))) + 1)
    if loop.resonances:
        ref_w = np.unique(np.concatenate((ref_w, _resonance_points(loop.resonances, start, top))))
    ref = _rational_phase(loop, ref_w, loop.rational(ref_w), start, True)
    guess = np.interp(np.log(w), np.log(ref_w), ref)
    raw = np.angle(lr)
    return raw + 2.0 * math.pi * np.round((guess - raw) / (2.0 * math.pi))


# --------------------------------------------------------------------------------------------------------------
# Scan grid and crossings
# --------------------------------------------------------------------------------------------------------------


def _scan_grid(
    loop: _Loop,
    band: tuple[float, float] | None = None,
    log_part: tuple[FloatArray, float, ComplexArray] | None = None,
) -> tuple[FloatArray, ComplexArray, float]:
    """Scan frequencies, the rational response there, and the end of the range scanned for phase crossovers.

    A log grid (40 points per decade) spans two decades beyond every loop feature. With a dead time, points
    ``0.5 / theta`` apart are added from where the log grid gets coarser than that in ``w theta`` up to two
    phase turns past the last frequency where ``|L|`` still matters (see :func:`_last_relevant_frequency`).
    ``log_part`` is the log grid, its step in ``log w`` and the rational response there when already known.
    """
    low, high = _band(loop) if band is None else band
    w_hi = 1e2 * high
    if log_part is None:
        w_log, dln = _scan_log_grid(loop, (low, high))
        lr_log = loop.rational(w_log)
    else:
        w_log, dln, lr_log = log_part
    if loop.theta == 0.0:
        return w_log, lr_log, w_hi
    delay_dln = loop.theta * dln
    if delay_dln <= 0.0 or _DELAY_STEP / delay_dln >= 2.0 * w_hi:  # the delay phase never outruns the log grid
        return w_log, lr_log, _DELAY_STEP / delay_dln if delay_dln > 0.0 else math.inf
    w_lin0 = _DELAY_STEP / delay_dln
    w_stop = min(_last_relevant_frequency(w_log, np.abs(lr_log)) + 4.0 * math.pi / loop.theta, 2.0 * w_hi)
    if w_stop <= w_lin0:
        return w_log, lr_log, w_lin0
    step = _DELAY_STEP / loop.theta
    n_lin = min(int(math.ceil((w_stop - w_lin0) / step)), _MAX_LINEAR_POINTS) + 1
    w_lin = w_lin0 + step * np.arange(n_lin)
    if loop.resonances:  # keep the resonance points inside the linear part too
        w_lin = np.unique(np.concatenate((w_lin, _resonance_points(loop.resonances, w_lin0, w_lin[-1]))))
    i0 = int(w_log.searchsorted(w_lin0))
    i1 = int(w_log.searchsorted(w_lin[-1], side="right"))
    omega = np.concatenate((w_log[:i0], w_lin, w_log[i1:]))
    lr = np.concatenate((lr_log[:i0], loop.rational(w_lin), lr_log[i1:]))
    return omega, lr, float(w_lin[-1])


def _scan_log_grid(loop: _Loop, band: tuple[float, float]) -> tuple[FloatArray, float]:
    """The log part of the scan grid (with the resonance points) and its step in ``log w``."""
    w_lo, w_hi = 1e-2 * band[0], 1e2 * band[1]
    n_log = max(int(math.ceil(_POINTS_PER_DECADE * math.log10(w_hi / w_lo))) + 1, 2)
    w_log = _log_grid(w_lo, w_hi, n_log)
    if loop.resonances:
        w_log = np.unique(np.concatenate((w_log, _resonance_points(loop.resonances, w_lo, w_hi))))
    return w_log, math.log(w_hi / w_lo) / (n_log - 1)


def _last_relevant_frequency(w: FloatArray, mag: FloatArray) -> float:
    """Grid frequency just past the last point where ``|L| >= 1`` or ``|L|`` is not yet negligible.

    Negligible is ``|L| < 0.05`` or, for a biproper loop, within 2 % of its high-frequency gain: later phase
    crossovers cannot change stability and have gain margins no closer to 1 than the ones before.
    """
    tail = float(mag[-1])
    if tail < 0.8 * _NEGLIGIBLE_GAIN:  # then |L| >= 0.05 already implies |L - tail| > 2 % of tail (and |L| >= 1 does)
        relevant = mag >= _NEGLIGIBLE_GAIN
    else:
        relevant = (mag >= 1.0) | ((mag >= _NEGLIGIBLE_GAIN) & (np.abs(mag - tail) > 0.02 * tail))
    idx = relevant.nonzero()[0]
    last = int(idx[-1]) + 1 if idx.size else 0
    return float(w[min(last, w.size - 1)])


def _crossovers(
    loop: _Loop, omega: FloatArray, mag: FloatArray, l_exact: ComplexArray, phase_end: float
) -> tuple[FloatArray, ComplexArray, FloatArray, ComplexArray, NDArray[np.bool_]]:
    """Gain crossovers and ``L`` there; phase crossovers, ``L`` there and whether ``L`` moves downwards.

    Gain crossovers are sign changes of ``log|L|`` on the whole grid, phase crossovers sign changes of
    ``arg(-L)`` (through 0, not through pi) up to ``phase_end``, plus pairs of crossings hidden between grid
    points near a grid extremum of either function (:func:`_touching_brackets`); all are refined together
    (:func:`_newton_in_brackets`). ``w = 0`` is a phase crossover of a loop without integrator with ``L(0) < 0``.
    Called under ``np.errstate(divide="ignore", invalid="ignore")`` (``log 0``, Newton steps on a pole).
    """
    log_mag = np.log(mag)
    above = log_mag >= 0.0
    ig = (above[:-1] != above[1:]).nonzero()[0]
    n = int(omega.searchsorted(phase_end, side="right"))
    minus = -l_exact[:n]
    ang = np.arctan2(minus.imag, minus.real)  # np.angle(-L) without its wrapper
    positive = ang > 0.0
    ip = (positive[:-1] != positive[1:]).nonzero()[0]
    abs_ang = np.abs(ang)
    ip = ip[abs_ang[ip] + abs_ang[ip + 1] < math.pi]
    rows = np.concatenate((ig, ip))
    lo, hi = omega[rows], omega[rows + 1]
    f_lo = np.concatenate((log_mag[ig], ang[ip]))
    f_hi = np.concatenate((log_mag[ig + 1], ang[ip + 1]))
    is_gain = np.arange(rows.size) < ig.size
    touching = _touching_brackets(loop, omega, log_mag, True) + _touching_brackets(loop, omega[:n], ang, False)
    if touching:
        extra = [np.array(col) for col in zip(*touching, strict=True)]
        lo, hi, f_lo, f_hi, is_gain = (
            np.concatenate((col, more)) for col, more in zip((lo, hi, f_lo, f_hi, is_gain), extra, strict=True)
        )
    roots, values = _newton_in_brackets(loop, lo, hi, f_lo, f_hi, is_gain)
    if touching:
        order = np.argsort(roots, kind="stable")
        roots, values, is_gain, f_lo = roots[order], values[order], is_gain[order], f_lo[order]
    is_phase = ~is_gain
    gc, l_gc = roots[is_gain], values[is_gain]
    pc, l_pc, downward = roots[is_phase], values[is_phase], ~(f_lo[is_phase] > 0.0)
    keep = l_pc.real < 0.0
    pc, l_pc, downward = pc[keep], l_pc[keep], downward[keep]
    if loop.integrators == 0 and loop.g0 < 0.0:
        pc = np.concatenate(([0.0], pc))
        l_pc = np.concatenate(([complex(loop.g0)], l_pc))
        downward = np.concatenate(([False], downward))
    return gc, l_gc, pc, l_pc, downward


def _touching_brackets(
    loop: _Loop, omega: FloatArray, f: FloatArray, is_gain: bool
) -> list[tuple[float, float, float, float, bool]]:
    """Brackets of two crossings of ``f = 0`` that lie between the neighbours of a grid extremum of ``f``.

    ``f`` is ``log|L|`` (``is_gain``) or ``arg(-L)`` on the grid. Near-tangencies (``|f| < 0.1`` at a strict
    grid extremum with both neighbours on the same side of 0) are refined by Brent's method; when the true
    extremum is across 0, the two sides become brackets ``(lo, hi, f_lo, f_hi, is_gain)``.
    """
    slope = f[1:] - f[:-1]  # np.diff without its wrapper
    near = ((slope[:-1] * slope[1:] < 0.0) & (np.abs(f[1:-1]) < _TOUCH_LEVEL)).nonzero()[0] + 1
    if near.size == 0:
        return []
    fc = f[near]
    near = near[(f[near - 1] * fc > 0.0) & (f[near + 1] * fc > 0.0)]

    out: list[tuple[float, float, float, float, bool]] = []
    for i in near.tolist():
        side = 1.0 if f[i] > 0.0 else -1.0  # look for the extremum towards 0: a maximum of -side * f

        def towards_zero(t: float, side: float = side) -> float:
            value = loop.at(math.exp(t))
            return -side * (math.log(abs(value)) if is_gain else cmath.phase(-value))

        lo, hi = math.log(omega[i - 1]), math.log(omega[i + 1])
        t, best = _brent_maximum(towards_zero, lo, hi, math.log(omega[i]), -side * float(f[i]))
        if best > 0.0:  # f changes sign at the extremum: two crossings
            w, f_t = math.exp(t), -side * best
            out.append((float(omega[i - 1]), w, float(f[i - 1]), f_t, is_gain))
            out.append((w, float(omega[i + 1]), f_t, float(f[i + 1]), is_gain))
    return out


def _newton_in_brackets(
    loop: _Loop,
    lo: FloatArray,
    hi: FloatArray,
    f_lo: FloatArray,
    f_hi: FloatArray,
    is_gain: NDArray[np.bool_],
) -> tuple[FloatArray, ComplexArray]:
    """Roots of ``log|L|`` (where ``is_gain``) or of ``arg(-L)`` in the brackets ``[lo, hi]``, and ``L`` there.

    Halley's method on all brackets at once, from the linear interpolation of the bracket values, with the
    analytic first and second derivatives of ``log L`` (real parts for ``log|L|``, imaginary parts for the
    argument; see :func:`_crossing_function`). It converges cubically, so once every relative step is below
    ``1e-4`` the next iterate is exact to about ``1e-12``: it is returned with the exact ``L`` there. If an
    iterate leaves its bracket or the iteration has not settled after a few steps, the bracket-keeping
    :func:`_safeguarded_newton` takes over. Called under ``np.errstate(divide="ignore", invalid="ignore")``.
    """
    if lo.size == 0:
        return lo, np.empty(0, dtype=complex)
    powers, coeffs = _value_and_derivative_matrix(loop)
    pick = _part_picker(is_gain)
    count = lo.size
    x = _interpolated_start(lo, hi, f_lo, f_hi)
    for _ in range(_FAST_STEPS):
        f, df, d2f = _crossing_function(loop, x, pick, powers, coeffs)
        step = 2.0 * f * df / (2.0 * df * df - f * d2f)  # Halley: cubic convergence
        x_new = x - step
        # np.count_nonzero(...) == size is a cheaper .all(); the bracket test also catches NaN steps
        if np.count_nonzero((x_new >= lo) & (x_new <= hi)) < count:
            break
        if np.count_nonzero(np.abs(step) <= _FINAL_STEP * x) == count:
            return x_new, loop(x_new)
        x = x_new
    return _safeguarded_newton(loop, lo, hi, f_lo, f_hi, pick, powers, coeffs)


def _interpolated_start(lo: FloatArray, hi: FloatArray, f_lo: FloatArray, f_hi: FloatArray) -> FloatArray:
    """Zeros of the secants through the bracket ends, or the midpoints where those fall outside (or are NaN)."""
    x = lo + f_lo / (f_lo - f_hi) * (hi - lo)
    inside = (x >= lo) & (x <= hi)
    if np.count_nonzero(inside) == x.size:
        return x
    return np.where(inside, x, 0.5 * (lo + hi))


def _safeguarded_newton(
    loop: _Loop,
    lo: FloatArray,
    hi: FloatArray,
    f_lo: FloatArray,
    f_hi: FloatArray,
    pick: NDArray[np.intp],
    powers: NDArray[np.int_],
    coeffs: ComplexArray,
    max_iter: int = 100,
) -> tuple[FloatArray, ComplexArray]:
    """Newton's method that keeps each bracket around its sign change and bisects when a step would leave it."""
    positive_lo = f_lo > 0.0
    x = _interpolated_start(lo, hi, f_lo, f_hi)
    for _ in range(max_iter):
        f, df, _ = _crossing_function(loop, x, pick, powers, coeffs)
        same = (f > 0.0) == positive_lo
        lo, hi = np.where(same, x, lo), np.where(same, hi, x)
        x_new = x - f / df
        clipped = np.clip(x_new, lo, hi)
        bisect = ~(np.abs(clipped - x_new) <= 1e-9 * x)  # a rounding-level poke outside is clipped, not bisected
        x_new = np.where(bisect, 0.5 * (lo + hi), clipped)
        move = x_new - x
        if (np.abs(move) <= _SAFE_FINAL_STEP * x).all() or (hi - lo <= 1e-14 * x).all():
            return x_new, loop(x_new)
        x = x_new
    return x, loop(x)


def _value_and_derivative_matrix(loop: _Loop) -> tuple[NDArray[np.int_], ComplexArray]:
    """Powers ``p`` and matrix ``M`` with ``(s**p) @ M = [num, den, num', den', num'', den'']`` at ``s``."""
    size = max(len(loop.num), len(loop.den))
    coeffs = np.zeros((size, 6), dtype=complex)
    for col, poly in enumerate((loop.num, loop.den)):
        deg = len(poly) - 1
        coeffs[size - 1 - deg :, col] = poly
        coeffs[size - deg :, col + 2] = [c * (deg - i) for i, c in enumerate(poly[:-1])]
        coeffs[size - deg + 1 :, col + 4] = [c * (deg - i) * (deg - i - 1) for i, c in enumerate(poly[:-2])]
    return np.arange(size - 1, -1, -1), coeffs


def _crossing_function(
    loop: _Loop, w: FloatArray, pick: NDArray[np.intp], powers: NDArray[np.int_], coeffs: ComplexArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``log|L|`` or ``arg(-L)`` at ``w`` (rows chosen by ``pick``) and its first two ``w``-derivatives.

    Both functions are parts of ``log(-L)`` (argument in ``(-pi, pi]``). With ``a = num'/num``, ``b = den'/den``
    at ``s = j w``: ``d log(L)/dw = j (a - b) - j theta`` and ``d2 log(L)/dw2 = -(num''/num - a**2 - den''/den
    + b**2)``. ``pick`` indexes the real and imaginary parts of a complex array viewed as floats (see
    :func:`_part_picker`): one gather instead of ``np.where`` on the real and imaginary views.
    """
    # Complex powers and product on purpose: a real-arithmetic evaluation is a little cheaper but moves the roots
    # by an ulp, which margins such as the phase margin at a large ``theta wc`` amplify to ~1e-11.
    n, d, dn, dd, d2n, d2d = (np.power.outer(1j * w, powers) @ coeffs).T
    value = n / d
    a, b = dn / n, dd / d
    dlog = 1j * (a - b)
    d2log = a * a - b * b - d2n / n + d2d / d
    if loop.theta > 0.0:
        value *= loop.delay(w)
        dlog -= 1j * loop.theta
    return np.log(-value).view(float)[pick], dlog.view(float)[pick], d2log.view(float)[pick]


def _part_picker(is_gain: NDArray[np.bool_]) -> NDArray[np.intp]:
    """Indices into ``z.view(float)`` of ``z.real`` where ``is_gain`` and of ``z.imag`` elsewhere."""
    return 2 * np.arange(is_gain.size) + ~is_gain


# --------------------------------------------------------------------------------------------------------------
# Margins
# --------------------------------------------------------------------------------------------------------------


def _gain_margin(pc: list[float], gains: list[float]) -> tuple[float, float | None]:
    """``GM`` closest to 1 in the log sense over the phase crossovers (first on ties), and its frequency.

    ``gains`` are the ``|L|`` at the phase crossovers ``pc``.
    """
    best_dist, best_gain, w180 = math.inf, 0.0, None
    for w, gain in zip(pc, gains, strict=True):
        dist = abs(math.log(gain)) if gain > 0.0 else math.inf
        if dist < best_dist or w180 is None:
            best_dist, best_gain, w180 = dist, gain, w
    if w180 is None:
        return math.inf, None
    return (1.0 / best_gain if best_gain > 0.0 else math.inf), w180


def _phase_margin(gc: list[float], l_gc: list[complex]) -> tuple[float, float | None]:
    """``PM`` (deg, in ``[-180, 180)``) smallest in magnitude over the gain crossovers, and its frequency."""
    best: tuple[float, float | None] = (math.inf, None)
    for w, value in zip(gc, l_gc, strict=True):
        pm = math.degrees(cmath.phase(value)) % 360.0 - 180.0
        if abs(pm) < abs(best[0]):
            best = (pm, w)
    return best


def _delay_margin(gc: list[float], l_gc: list[complex]) -> float:
    """``min PM_i / w_i`` with ``PM_i`` in radians wrapped to ``[0, 2 pi)``; ``inf`` without gain crossover."""
    return min(
        ((cmath.phase(v) + math.pi) % (2.0 * math.pi) / w for w, v in zip(gc, l_gc, strict=True)), default=math.inf
    )


# --------------------------------------------------------------------------------------------------------------
# Peaks of |S| and |T|
# --------------------------------------------------------------------------------------------------------------


def _peaks(
    loop: _Loop, omega: FloatArray, mag: FloatArray, l_exact: ComplexArray
) -> tuple[tuple[float, float], tuple[float, float]]:
    """``(Ms, w_ms), (Mt, w_mt)``: grid maxima refined locally, compared with the ``w -> 0`` and ``w -> inf`` limits.

    Called under ``np.errstate(divide="ignore")`` (``|S| = inf`` where ``L = -1`` on the grid).
    """
    sens = 1.0 / np.abs(1.0 + l_exact)
    comp = mag * sens
    (s0, t0), (s_inf, t_inf) = _limits(loop)
    s_peak = _refined_peak(loop, omega, sens, _sensitivity_at, ((0.0, s0), (math.inf, s_inf)))
    t_peak = _refined_peak(loop, omega, comp, _complementary_at, ((0.0, t0), (math.inf, t_inf)))
    return s_peak, t_peak


def _sensitivity_at(loop: _Loop, log_w: float) -> float:
    d = abs(1.0 + loop.at(math.exp(log_w)))
    return 1.0 / d if d > 0.0 else math.inf


def _complementary_at(loop: _Loop, log_w: float) -> float:
    value = loop.at(math.exp(log_w))
    d = abs(1.0 + value)
    return abs(value) / d if d > 0.0 else math.inf


def _refined_peak(
    loop: _Loop,
    omega: FloatArray,
    values: FloatArray,
    func: Callable[[_Loop, float], float],
    limits: tuple[tuple[float, float], ...],
) -> tuple[float, float]:
    """The supremum of ``values`` (``|S|`` or ``|T|``) and where: the best refined grid maximum, or a limit.

    Grid maxima well below a limit (``w -> 0`` or ``w -> inf``) are not refined: they cannot beat it.
    """
    best_v, best_w = -math.inf, math.nan
    top = int(values.argmax())
    if values[top] >= _PEAK_RIVAL * max(v for _, v in limits):
        for i in _peak_candidates(values, top):
            w, v = _refine_maximum(loop, omega, values, i, func)
            if v > best_v:
                best_v, best_w = v, w
    for w, v in limits:
        if v >= best_v or math.isnan(best_v):
            best_v, best_w = v, w
    return best_v, best_w


def _peak_candidates(values: FloatArray, top: int, count: int = 3) -> list[int]:
    """The grid maximum ``top`` and the highest other grid local maxima at least 90 % as high (``count`` in all)."""
    inner = values[1:-1]
    rivals = ((inner >= _PEAK_RIVAL * values[top]) & (inner >= values[:-2]) & (inner > values[2:])).nonzero()[0] + 1
    rivals = rivals[rivals != top]
    if rivals.size >= count:
        rivals = rivals[np.argsort(values[rivals])[::-1][: count - 1]]
    return [top, *rivals.tolist()]


def _refine_maximum(
    loop: _Loop, omega: FloatArray, values: FloatArray, i: int, func: Callable[[_Loop, float], float]
) -> tuple[float, float]:
    """Maximum of ``func`` over ``log w`` between the grid neighbours of the grid maximum ``i``: ``(w, value)``.

    Brent's method (golden section with parabolic steps) keeps the bracket, so it also finds a peak much
    narrower than the grid spacing (near-marginal loops); a grid end keeps its grid value.
    """
    if i == 0 or i == omega.size - 1:
        return float(omega[i]), float(values[i])
    lo, hi, x = math.log(omega[i - 1]), math.log(omega[i + 1]), math.log(omega[i])
    x, value = _brent_maximum(partial(func, loop), lo, hi, x, float(values[i]))
    return math.exp(x), value


def _brent_maximum(
    f: Callable[[float], float], a: float, b: float, x: float, fx: float, xtol: float = _PEAK_XTOL
) -> tuple[float, float]:
    """Brent's bracketed maximisation of ``f`` on ``[a, b]`` from the interior point ``x`` with ``f(x) = fx``."""
    golden = 0.3819660112501051
    w = v = x
    fw = fv = fx
    d = e = 0.0
    for _ in range(200):
        mid = 0.5 * (a + b)
        tol1 = xtol + 1e-12 * abs(x)
        if abs(x - mid) <= 2.0 * tol1 - 0.5 * (b - a):
            break
        golden_step = True
        if abs(e) > tol1:  # try the vertex of the parabola through x, w, v
            r = (x - w) * (fv - fx)
            q = (x - v) * (fw - fx)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            if abs(p) < abs(0.5 * q * e) and q * (a - x) < p < q * (b - x):
                e, d = d, p / q
                golden_step = False
                if (x + d) - a < 2.0 * tol1 or b - (x + d) < 2.0 * tol1:
                    d = math.copysign(tol1, mid - x)
        if golden_step:
            e = (b - x) if x < mid else (a - x)
            d = golden * e
        u = x + (d if abs(d) >= tol1 else math.copysign(tol1, d))
        fu = f(u)
        if fu >= fx:
            if u < x:
                b = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu >= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu >= fv or v in (x, w):
                v, fv = u, fu
    return x, fx


def _limits(loop: _Loop) -> tuple[tuple[float, float], tuple[float, float]]:
    """``(|S|, |T|)`` as ``w -> 0``, and their suprema as ``w -> inf``."""
    if loop.integrators > 0:
        low = (0.0, 1.0)
    elif loop.integrators < 0:
        low = (1.0, 0.0)
    else:
        low = _s_t_of(loop.g0)
    if loop.rel_degree > 0:
        high = (1.0, 0.0)
    elif loop.rel_degree < 0:
        high = (0.0, 1.0)
    elif loop.theta == 0.0:
        high = _s_t_of(loop.g_inf)
    else:  # |L| -> r while the phase keeps turning: sup |S| = 1/|1 - r|, sup |T| = r/|1 - r|
        high = _s_t_of(-abs(loop.g_inf))
    return low, high


def _s_t_of(value: float) -> tuple[float, float]:
    d = abs(1.0 + value)
    return (math.inf, math.inf) if d == 0.0 else (1.0 / d, abs(value) / d)


# --------------------------------------------------------------------------------------------------------------
# Nyquist stability
# --------------------------------------------------------------------------------------------------------------


def _nyquist_stable(
    loop: _Loop, l_low: complex, gains: list[float], downward: list[bool], pc: list[float], ms: float
) -> bool:
    """Closed-loop stability: no closed-loop pole in the closed right half plane (``Z = P - W = 0``).

    The Nyquist contour runs up the imaginary axis, around ``s = 0`` on the right (integrators), and closes
    at infinity. ``P`` is the number of open-loop RHP poles; the counter-clockwise winding of ``L`` about
    ``-1`` is ``W = 2 c + m``: ``c`` is the signed count of crossings of the ray ``(-inf, -1)`` above the
    first scan frequency ``w_low`` (``+1`` downwards), and ``m`` folds the winding of the piece
    ``|w| < w_low`` (about ``-k pi`` for ``k`` integrators) to whole turns with the argument of
    ``1 + L(j w_low)`` (``l_low``); ``gains`` are the ``|L|`` at the phase crossovers ``pc``. The closing arc
    at infinity adds nothing when ``|L(j inf)| < 1``; a loop with ``|L(j inf)| >= 1`` and a dead time has
    infinitely many unstable closed-loop poles (delay-free ones are decided by the characteristic polynomial).
    """
    if not math.isfinite(ms):
        return False
    if loop.rel_degree < 0 or (loop.rel_degree == 0 and abs(loop.g_inf) >= 1.0):
        return loop.theta == 0.0 and _closed_loop_poles_stable(loop)
    c = 0
    for w, gain, down in zip(pc, gains, downward, strict=True):
        if w > 0.0 and abs(gain - 1.0) <= 1e-12:
            return False  # -1 on the Nyquist plot: marginal
        if w > 0.0 and gain > 1.0:
            c += 1 if down else -1
    k = max(loop.integrators, 0)
    m = round((-k * math.pi - 2.0 * cmath.phase(1.0 + l_low)) / (2.0 * math.pi))
    return loop.unstable_poles - (2 * c + m) == 0


def _closed_loop_poles_stable(loop: _Loop) -> bool:
    """Stability of a delay-free loop from the roots of ``den + num``."""
    n = max(len(loop.num), len(loop.den))
    char = np.pad(loop.den, (n - len(loop.den), 0)) + np.pad(loop.num, (n - len(loop.num), 0))
    coeffs = _trimmed(char)
    if not coeffs:
        return False
    return len(coeffs) == 1 or bool(np.all(np.roots(coeffs).real < 0.0))
