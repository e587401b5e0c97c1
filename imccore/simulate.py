"""Closed-loop time responses with the exact dead time.

Two structures are simulated on a plant ``G(s) e^{-theta s}``:

* the classical feedback loop ``u = C (r - y)``;
* the IMC structure with the exact internal model ``Gm(s) e^{-theta_m s}`` (its own dead time):
  ``u = Q (r - (y - y_model))``.

Each for three inputs: a unit setpoint step, a unit load step at the plant input (before the dead
time) and a unit step ``d`` through the output-disturbance model ``Gd`` (``y = G e^{-theta s} u + Gd d``).

Method
------
The dead time is never replaced by a rational approximation.

* Delays move to block outputs (LTI blocks commute with delays): ``zeta_p = G u`` is rational and
  the plant output is ``zeta_p(t - theta)``. The loop is cut at the delayed signal(s); what is left
  is one continuous *joint* state space (:class:`_Joint`): ``Gd`` and a copy of the plant driven
  by the load step (delayed on the grid) upstream, then the controller and the products
  ``F G`` (and ``F Gm``) driven by the controller input. Zeros of the controller that equal model
  poles (IMC ``q``, a PI zero on the plant lag, ``s`` against an integrator) are cancelled exactly.
* One matrix exponential per grid gives the exact zero-order-hold response to the steps and the
  exact first-order-hold response to the feedback signal ``w``. All exogenous responses are exact
  (computed in state space by doubling, ``log2 n`` products, robust to slow poles); the *only*
  approximation is the linear interpolation of the smooth delayed feedback signal inside a step,
  ``O(h^2)``. Jumps that a biproper loop sends around the delay are tracked with left and right
  limits (exact when the delay is a whole number of steps).
* The grid step makes the plant's dead time a whole number of steps (an exact shift); a second,
  different delay (the internal model's) is read by linear interpolation. The step also resolves
  the loop's bandwidth (``h w_b <= 0.3``), and a grid whose a-posteriori interpolation-error
  estimate is too large is refined once. Short grids are simulated on the half step first (a run
  costs mostly its fixed overhead): every other sample is the grid, estimated on those samples,
  and the half step itself is the refinement when that is fine enough.
* The IMC structure with the exact model has no feedback; :func:`paired_responses` simulates it
  on the feedback loop's grids from the same matrix exponential and step-response doubling.
* Through the delays the loop is a rational function of ``z``; its response is one recursion
  (``scipy.signal.lfilter``), on the whole loop polynomial or block by block for long delays,
  whichever is cheaper among the well-conditioned ones. Open-loop filters with several slow poles
  near ``z = 1`` switch to a state-space scan.

Stability is decided once per loop on the discretised characteristic polynomial by the argument
principle (sampled on the unit circle by FFT, refined where the phase moves fast) plus structural
checks (``Q``, ``Gd``); unstable responses are cut where they exceed 1e6 times their scale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, cast

import numpy as np
import scipy.signal
from numpy.typing import NDArray

try:  # the compiled core of scipy.signal.lfilter (see _lfilter)
    from scipy.signal._sigtools import _linear_filter
except ImportError:  # pragma: no cover - a SciPy that moved it: the public function
    _linear_filter = None

from .errors import ParameterError, check_int, check_range
from .lti import FloatArray, Rational, as_poly, drop_s_factors, lowest_order
from .metrics import Metrics, finite_metrics, response_metrics
from .models import ProcessModel

KINDS = ("setpoint", "load", "output")
LOOPS = ("feedback", "imc")

#: Resolution limits accepted for ``n_points``.
MIN_POINTS, MAX_POINTS = 20, 200_000
#: Responses are cut where ``|y|`` or ``|u|`` exceeds this many times their early scale.
BLOWUP_FACTOR = 1e6
#: Longest horizon (in multiples of the initial estimate) the automatic horizon may reach.
_MAX_HORIZON_PASSES = 3
#: The automatic horizon aims at this multiple of the settling time...
_TARGET_MARGIN = 1.5
#: ...and accepts any horizon between these multiples of it.
_ACCEPT_LOW, _ACCEPT_HIGH = 1.2, 2.6
#: A response that settled early is cut to its target horizon if this fraction of n_points remains.
_MIN_KEPT = 0.6
_CONVERGENCE_BAND = 0.02
#: Grids finer than ``1/_MAX_REFINE`` of the nominal step are not used to align a tiny delay.
_MAX_REFINE = 20
#: The grid step times the loop's bandwidth (highest frequency with loop gain >= _BANDWIDTH_GAIN) is at
#: most _STEP_BANDWIDTH, which keeps the interpolation error of the feedback signal well below 1e-3...
_STEP_BANDWIDTH, _BANDWIDTH_GAIN = 0.3, 0.5
#: ...with at most this many times n_points samples per response.
_MAX_OVERSAMPLING = 16
#: Direct-form recursions are used while their error amplification stays below this (else state space).
_SAFE_CONDITION = 1e9
#: A posteriori control: a grid whose estimated interpolation error of the delayed signals (absolute,
#: unit steps), or its effect on u through the controller (relative to max(1, |u|)), exceeds these
#: is refined once.
_TOL_Y, _TOL_U = 1.2e-3, 1e-3


@dataclass(frozen=True)
class Response:
    """One closed-loop time response.

    Attributes
    ----------
    kind : str
        ``"setpoint"``, ``"load"`` or ``"output"``.
    loop : str
        ``"feedback"`` (classical loop with the controller) or ``"imc"`` (IMC structure).
    t, y, u : numpy.ndarray
        Time grid (uniform, from 0), plant output and control signal (right limits at jumps).
    setpoint : float
        1.0 for the setpoint response, 0.0 for the disturbance responses.
    stable : bool
        Whether the loop is stable. Unstable responses are cut before they overflow.
    metrics : Metrics
        :func:`imccore.metrics.response_metrics` of this response.
    """

    kind: str
    loop: str
    t: NDArray[np.float64] = field(repr=False)
    y: NDArray[np.float64] = field(repr=False)
    u: NDArray[np.float64] = field(repr=False)
    setpoint: float
    stable: bool
    metrics: Metrics

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: ``kind``, ``loop``, ``setpoint``, ``stable``, the arrays as lists, ``metrics``."""
        return {"kind": self.kind, "loop": self.loop, "setpoint": self.setpoint, "stable": self.stable,
                "t": self.t.tolist(), "y": self.y.tolist(), "u": self.u.tolist(), "metrics": self.metrics.as_dict()}


# --------------------------------------------------------------------------------------------------
# Continuous realisations
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _SS:
    """Continuous SISO state space ``x' = A x + b v``, ``out = c x + d v`` with the eigenvalues of ``A``."""

    a: FloatArray
    b: FloatArray
    c: FloatArray
    d: float
    poles: NDArray[np.complex128]

    @property
    def n(self) -> int:
        return int(self.b.size)


def _roots(p: FloatArray) -> NDArray[np.complex128]:
    """Roots of a small polynomial (closed forms up to degree 2)."""
    p = as_poly(p)
    deg = p.size - 1
    if deg <= 0:
        return np.zeros(0, dtype=complex)
    if deg == 1:
        return np.array([-p[1] / p[0]], dtype=complex)
    if deg == 2:
        a, b, c = p.tolist()
        disc = complex(b * b - 4 * a * c) ** 0.5
        q = -(b + (disc if b >= 0 else -disc)) / 2
        if q == 0:
            return np.zeros(2, dtype=complex)
        return np.array([q / a, c / q], dtype=complex)
    zeros = 0
    while p[deg - zeros] == 0.0:  # roots at s = 0 (p[0] != 0 ends the loop)
        zeros += 1
    if zeros:
        return np.concatenate([_roots(p[: p.size - zeros]), np.zeros(zeros, dtype=complex)])
    companion = np.eye(deg, k=-1)  # what numpy.roots does, without its argument handling
    companion[0, :] = -p[1:] / p[0]
    return np.linalg.eigvals(companion).astype(complex)


def _ss_rational(r: Rational) -> _SS:
    """Controllable-canonical realisation of a proper rational function (coefficients already trimmed)."""
    num, den = r.num, r.den
    lead = den[0]
    n = den.size - 1
    d = float(num[0] / lead) if num.size == den.size else 0.0
    if n == 0:
        return _SS(np.zeros((0, 0)), np.zeros(0), np.zeros(0), d, np.zeros(0, dtype=complex))
    den_n = den[1:] / lead
    num_n = np.zeros(n)
    tail = num / lead if num.size <= n else num[1:] / lead
    num_n[n - tail.size:] = tail
    a = np.eye(n, k=-1)
    a[0, :] = -den_n
    b = np.zeros(n)
    b[0] = 1.0
    c = num_n - d * den_n
    return _SS(a, b, c, d, _roots(den))


def _ss_factors(gain: float, lags: tuple[float, ...], leads: tuple[float, ...], integrators: int) -> _SS:
    """Cascade of first-order sections ``gain * prod(T s + 1) / (s^i prod(tau s + 1))``."""
    sections: list[tuple[float, float, float, float]] = []  # (a, b, c, d) of each section
    rest = list(leads)
    for tau in lags:
        if rest:
            lead = rest.pop(0)
            sections.append((-1.0 / tau, 1.0 / tau, 1.0 - lead / tau, lead / tau))
        else:
            sections.append((-1.0 / tau, 1.0 / tau, 1.0, 0.0))
    for _ in range(integrators):
        sections.append((0.0, 1.0, 1.0, rest.pop(0) if rest else 0.0))
    if rest:
        raise ValueError("improper factor list")  # internal misuse
    n = len(sections)
    a = np.zeros((n, n))
    b = np.zeros(n)
    row = np.zeros(n)  # the current signal as coefficients on the states ...
    through = 1.0  # ... plus this times the input
    for i, (ai, bi, ci, di) in enumerate(sections):
        a[i, :] = bi * row
        a[i, i] = ai
        b[i] = bi * through
        row = di * row
        row[i] += ci
        through *= di
    poles = np.array([s[0] for s in sections], dtype=complex)
    return _SS(a, b, gain * row, gain * through, poles)


def _ss_model(model: ProcessModel) -> _SS:
    """Cascade realisation of a model's rational part (its dead time is handled separately)."""
    return _ss_factors(model.gain, tuple(model.lags), tuple(model.leads), int(model.integrating))


def _series(first: _SS, second: _SS) -> _SS:
    """``second(first(v))``."""
    n1, n2 = first.n, second.n
    a = np.zeros((n1 + n2, n1 + n2))
    a[:n1, :n1] = first.a
    a[n1:, :n1] = np.outer(second.b, first.c)
    a[n1:, n1:] = second.a
    b = np.concatenate([first.b, second.b * first.d])
    c = np.concatenate([second.d * first.c, second.c])
    return _SS(a, b, c, second.d * first.d, np.concatenate([first.poles, second.poles]))


#: A zero of the controller within this relative distance of a model pole cancels it exactly.
_CANCEL_TOL = 1e-9


@dataclass(frozen=True)
class _Chain:
    """``front * model.rational`` with common factors cancelled: ``front_num/front.den * K leads/(lags s^i)``."""

    ss: _SS
    lags: tuple[float, ...]  # the model lags left after the cancellation
    integrators: int


def _chain(front: Rational, model: ProcessModel) -> _Chain:
    """Realisation of ``front * model.rational`` with the model's poles cancelled against ``front``'s zeros.

    The IMC ``q`` is built from the inverse of the model: uncancelled, ``q Gm`` would carry
    uncontrollable modes (a marginal root at ``z = 1`` for an integrating model, and slow modes
    that make the loop polynomial ill-conditioned). A PI zero equal to the plant lag cancels the
    same way. The cancelled modes are uncontrollable from the controller input; the exogenous
    paths (``P d_l``) keep them.
    """
    k = min(lowest_order(front.num), int(model.integrating))
    num = drop_s_factors(front.num, k) if k else front.num
    lags = []
    for tau in model.lags:
        quot = _divide_lag(num, tau) if num.size > 1 else None
        if quot is None:
            lags.append(tau)
        else:
            num = quot
    leads = list(model.leads)
    integ = int(model.integrating) - k
    while len(leads) > len(lags) + integ:  # a lead left without a pole moves to the front block
        num = np.convolve(num, [leads.pop(), 1.0])
    back = _ss_factors(model.gain, tuple(lags), tuple(leads), integ)
    return _Chain(_series(_ss_rational(Rational(as_poly(num), front.den)), back), tuple(lags), integ)


def _divide_lag(num: FloatArray, tau: float) -> FloatArray | None:
    """``num / (tau s + 1)`` if the division is exact (to :data:`_CANCEL_TOL`), else ``None``."""
    root = -1.0 / tau
    quot = np.empty(num.size - 1)
    acc = 0.0
    for i, coef in enumerate(num[:-1]):  # synthetic division by (s - root)
        acc = acc * root + coef
        quot[i] = acc
    rem = acc * root + num[-1]
    if abs(rem) > _CANCEL_TOL * max(map(abs, num.tolist())):
        return None
    return quot / tau


def _chain_poles(chain: _Chain) -> NDArray[np.complex128]:
    """The model poles kept in a chain (the front's poles excluded)."""
    return np.concatenate([np.array([-1.0 / t for t in chain.lags], dtype=complex),
                           np.zeros(chain.integrators, dtype=complex)])


# --------------------------------------------------------------------------------------------------
# Exact first-order-hold discretisation and discrete transfer functions
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _DTF:
    """One FOH-discretised block driven by a signal ``v``: as polynomials in ``z^-1`` and as a state space.

    The output samples are ``(num * v - num_minus * c) / den`` where ``v`` are the input's right
    limits at the grid points and ``c`` its jumps there (``v(t_k+) - v(t_k-)``). Equivalently, in
    state space (:meth:`scan`), the block's continuous realisation ``(c, d)`` discretised with
    ``phi`` and the first-order-hold input vectors ``gamma_a``, ``gamma_b``.
    """

    den: FloatArray
    num: FloatArray
    num_minus: FloatArray
    phi: FloatArray
    gamma_a: FloatArray
    gamma_b: FloatArray
    c: FloatArray
    d: float

    def apply(self, v: FloatArray, jumps: FloatArray) -> FloatArray:
        """The block's response to ``v`` (rows = kinds), robust against slow poles near ``z = 1``."""
        if _condition(self.den, v.shape[-1]) > _SAFE_CONDITION:
            return self.scan(v, jumps)
        out = _lfilter(self.num, self.den, v)
        if jumps.any():
            out = out - _lfilter(self.num_minus, self.den, jumps)
        return out

    def scan(self, v: FloatArray, jumps: FloatArray) -> FloatArray:
        """:meth:`apply` in state space, by a parallel prefix scan (``log2 n`` products with powers of ``phi``).

        ``xi_k+1 = phi xi_k + g_v v_k + g_c c_k``, ``out_k = c xi_k + d_v v_k + d_c c_k``.
        """
        pgb = self.phi @ self.gamma_b
        cgb = float(self.c @ self.gamma_b)
        g_v, g_c, d_v, d_c = self.gamma_a + pgb, -pgb, self.d + cgb, -cgb
        n = v.shape[-1]
        drive = np.multiply.outer(g_v, v) + np.multiply.outer(g_c, jumps)  # (states, rows, n)
        xi = np.zeros_like(drive)
        xi[..., 1:] = drive[..., :-1]
        shift, power = 1, self.phi
        while shift < n:
            xi[..., shift:] = xi[..., shift:] + np.tensordot(power, xi[..., :-shift], axes=1)
            shift *= 2
            if shift < n:
                power = power @ power
        return np.tensordot(self.c, xi, axes=1) + d_v * v + d_c * jumps


def _condition(poly: FloatArray, n: int) -> float:
    """Error amplification of a recursion on ``poly`` over ``n`` samples (its gain at the lowest frequency).

    Direct-form recursions lose about ``eps * condition`` in relative accuracy: several poles near
    ``z = 1`` (slow modes, integrators) make it large.
    """
    if poly.size <= 1:
        return 1.0
    if poly.size <= 24:
        zinv = complex(math.cos(math.pi / n), -math.sin(math.pi / n))
        acc = 0j
        coeffs = poly.tolist()
        for coef in reversed(coeffs):
            acc = acc * zinv + coef
        value, total = abs(acc), sum(map(abs, coeffs))
    else:
        value = abs(np.dot(poly, np.exp(-1j * np.pi / n * np.arange(poly.size))))
        total = float(np.abs(poly).sum())
    return total / value if value > 0 else math.inf


# --------------------------------------------------------------------------------------------------
# Discrete-time helpers: delays, FIR, the loop recursion, stability
# --------------------------------------------------------------------------------------------------


def _split_delay(theta: float, h: float) -> tuple[int, float]:
    """``theta = (m + phi) h`` with integer ``m >= 0`` and ``0 <= phi < 1`` (``phi = 0`` when aligned)."""
    ratio = theta / h
    m = int(round(ratio))
    if abs(ratio - m) <= 1e-9 * max(1.0, ratio):
        return m, 0.0
    m = int(math.floor(ratio))
    return m, ratio - m


def _delay(x: FloatArray, m: int, phi: float) -> FloatArray:
    """``x(t - (m + phi) h)`` on the grid, zero before the start, linear interpolation for ``phi``."""
    out = np.zeros_like(x)
    n = x.shape[-1]
    if m < n:
        out[..., m:] = x[..., : n - m]
    if phi:
        late = np.zeros_like(x)
        if m + 1 < n:
            late[..., m + 1:] = x[..., : n - m - 1]
        out = (1.0 - phi) * out + phi * late
    return out


def _delay_poly(p: FloatArray, m: int, phi: float) -> FloatArray:
    """Coefficients of ``z^-m ((1 - phi) + phi z^-1) p(z^-1)``."""
    core = np.convolve(p, [1.0 - phi, phi]) if phi else p
    return np.concatenate([np.zeros(m), core])


def _lfilter(b: FloatArray, a: FloatArray, x: FloatArray, zi: FloatArray | None = None) -> Any:
    """:func:`scipy.signal.lfilter` of float arrays along the last axis (``(out, zf)`` with ``zi``).

    Calls its compiled core directly: the public wrapper's argument handling costs more than the
    short filters of a run, which makes a few hundred such calls.
    """
    if _linear_filter is None:  # pragma: no cover
        return scipy.signal.lfilter(b, a, x, axis=-1, zi=zi)
    return _linear_filter(b, a, x, -1) if zi is None else _linear_filter(b, a, x, -1, zi)


_ONE, _FIR_DEN = np.ones(1), np.array([1.0, 0.0])
_ONE.setflags(write=False)
_FIR_DEN.setflags(write=False)


def _fir(p: FloatArray, x: FloatArray) -> FloatArray:
    """Causal FIR filter along the last axis (``a = [1, 0]`` keeps scipy on its compiled recursion)."""
    return _lfilter(p, _FIR_DEN, x)


def _pad_add(a: FloatArray, b: FloatArray) -> FloatArray:
    """Sum of two coefficient arrays in ``z^-1`` (aligned at ``z^0``)."""
    n = max(a.size, b.size)
    out = np.zeros(n)
    out[: a.size] += a
    out[: b.size] += b
    return out


@dataclass(frozen=True)
class _Term:
    """A delayed feedback term ``sign * z^-m (1 - phi + phi z^-1) poly(z^-1)`` of the loop polynomial."""

    sign: float
    m: int
    phi: float
    poly: FloatArray

    def dense(self) -> FloatArray:
        return self.sign * _delay_poly(self.poly, self.m, self.phi)


def _loop_polynomial(base: FloatArray, terms: list[_Term]) -> FloatArray:
    out = base
    for term in terms:
        out = _pad_add(out, term.dense())
    return out


#: Cost model of the two ways to run the loop recursion (seconds): per filter tap and sample, per block.
_COST_TAP, _COST_BLOCK, _COST_FFT = 0.7e-9, 10e-6, 12e-6


def _solve_loop(base: FloatArray, terms: list[_Term], rhs: FloatArray, stable: bool = False,
                char: FloatArray | None = None) -> FloatArray:
    """Solve ``(base + sum terms) e = rhs`` (causal, zero initial state) along the last axis.

    Either one recursion on the whole loop polynomial, or blocks no longer than the shortest delay
    with a recursion on ``base`` only (cheaper for long delays). The better-conditioned one is
    used when only one of them is safe (several slow poles make ``base`` ill-conditioned).
    """
    if char is None:
        char = _loop_polynomial(base, terms)
    rows, n = rhs.shape
    block = min((t.m for t in terms), default=0)
    shared = rows > 1 and stable  # one impulse response, convolved with every row
    full_cost = n * char.size * (1 if shared else rows) * _COST_TAP + (rows * _COST_FFT if shared else 0.0)
    full_cond = _condition(char, n)
    if block >= 1:
        block_cost = -(-n // block) * _COST_BLOCK
        block_cond = _condition(base, n)
        use_blocks = (block_cost < full_cost) if (block_cond <= _SAFE_CONDITION) == (
            full_cond <= _SAFE_CONDITION) else block_cond <= _SAFE_CONDITION
        if use_blocks:
            return _solve_blocks(base, terms, rhs, block)
    if shared:
        impulse = np.zeros(n)
        impulse[0] = 1.0
        response = _lfilter(_ONE, char, impulse)
        return scipy.signal.fftconvolve(rhs, response[None, :], axes=-1)[:, :n]
    return _lfilter(_ONE, char, rhs)


def _solve_blocks(base: FloatArray, terms: list[_Term], rhs: FloatArray, block: int) -> FloatArray:
    """The loop recursion in blocks no longer than the shortest delay: each block only sees the past.

    The feedback terms ``poly * e`` are filtered block by block as ``e`` becomes known, so a block
    costs a few small calls whatever the delay.
    """
    rows, n = rhs.shape
    polys = [t.sign * (np.convolve(t.poly, [1.0 - t.phi, t.phi]) if t.phi else t.poly) for t in terms]
    width = max(p.size for p in polys) - 1
    pad = max(t.m for t in terms)
    e = np.zeros((rows, width + n))  # e[:, width + k] is sample k; the first columns stay zero
    fed = [np.zeros((rows, pad + n)) for _ in terms]  # fed[i][:, pad + k]: (poly_i * e) at sample k
    zi = np.zeros((rows, base.size - 1))
    for start in range(0, n, block):
        stop = min(start + block, n)
        x = rhs[:, start:stop]
        for term, f in zip(terms, fed, strict=True):
            if stop > term.m:
                x = x - f[:, pad + start - term.m: pad + stop - term.m]
        if zi.shape[1]:
            x, zi = _lfilter(_ONE, base, x, zi)
        else:
            x = x / base[0]
        e[:, width + start: width + stop] = x
        for poly, f in zip(polys, fed, strict=True):
            seg = e[:, width + start - poly.size + 1: width + stop]
            for r in range(rows):
                f[r, pad + start: pad + stop] = np.convolve(seg[r], poly, "valid")
    return e[:, width:]


def _winding_increments(values: NDArray[np.complex128]) -> NDArray[np.float64]:
    return np.angle(values[1:] * np.conj(values[:-1]))


def _poly_on_circle(c: FloatArray, omega: FloatArray) -> NDArray[np.complex128]:
    # einsum, not a BLAS product: OpenBLAS runs a complex matrix-vector product this size on
    # several threads, which stalls for milliseconds when another process keeps a core busy.
    return np.einsum("ij,j->i", np.exp(-1j * np.outer(omega, np.arange(c.size))), c)


def schur_stable(c: FloatArray) -> bool:
    """Whether all roots of ``c[0] z^d + c[1] z^(d-1) + ... + c[d]`` lie strictly inside the unit circle.

    Argument principle: ``F(w) = sum c_k e^{-i w k}`` must not wind around 0 on ``[0, 2 pi]``
    (by symmetry, on ``[0, pi]``). ``F`` is sampled by FFT, 16 points per root; the few intervals
    where the phase still moves fast (a root close to the circle, typically a slow mode near
    ``z = 1``) are resampled finely. A root on the circle (to rounding) counts as unstable.
    """
    c = np.asarray(c, dtype=float)
    if c.size == 0 or c[0] == 0.0 or not np.all(np.isfinite(c)):
        return False
    if c.size == 1:
        return True
    size = 1 << max(9, int(math.ceil(math.log2(16 * c.size))))
    while True:
        values = np.fft.rfft(c, size)  # w_j = 2 pi j / size, j = 0 .. size/2
        if np.any(values == 0):
            return False
        inc = _winding_increments(values)
        fast = np.flatnonzero(np.abs(inc) > 2.0)
        if fast.size <= 8 or size >= 1 << 20:
            break
        size *= 4
    step = 2 * np.pi / size
    for j in fast[:8]:
        lo = j * step
        grid = lo + step * (np.geomspace(1e-9, 1.0, 40) if j == 0 else np.linspace(0.0, 1.0, 33)[1:])
        fine = np.concatenate([[values[j]], _poly_on_circle(c, grid[:-1]), [values[j + 1]]])
        fine_inc = _winding_increments(fine)
        if np.max(np.abs(fine_inc)) <= 2.5:
            inc[j] = np.sum(fine_inc)
        elif j > 0:
            return False  # a root (numerically) on the unit circle: an undamped oscillation
        # else: roots within rounding of z = 1 (modes slower than ~1e8 steps): not decidable from the
        # coefficients; the principal value is kept and the simulated signals are checked for growth.
    if fast.size > 8:
        return False
    winding = float(np.sum(inc)) / np.pi  # the half circle [0, pi] counts half of the total
    return abs(winding) < 0.5


# --------------------------------------------------------------------------------------------------
# The two loop structures
# --------------------------------------------------------------------------------------------------


def _is_stable_continuous(poles: NDArray[np.complex128]) -> bool:
    return bool((poles.real < 0.0).all())


#: Inputs of a loop's joint system: setpoint, output-disturbance step, delayed load step, feedback w.
_R, _DO, _DL, _W = 0, 1, 2, 3


@dataclass(frozen=True)
class _Joint:
    """The rational parts of a loop cut at its delays, as one continuous state space.

    Upstream, ``Gd`` (driven by the output-disturbance step) gives ``y_d`` and a copy of the plant
    driven by the load step delayed by ``theta_p`` gives ``[P d_l](t - theta_p)``. The controller
    input is ``e = r - y_d - [P d_l](t - theta_p) + w``; it drives the blocks ``"u"`` (F), ``"p"``
    (F G, cancelled) and ``"m"`` (F Gm, cancelled, IMC with a mismatched model), whose outputs are
    ``u``, ``zeta_p`` and ``zeta_m``. Inputs: ``[r, d_out, d_load(t - theta_p), w]``; output rows:
    ``rows[name]`` for ``"u" "p" "m" "yd" "s"``.
    """

    a: FloatArray
    b: FloatArray
    c: FloatArray
    d: FloatArray
    rows: dict[str, int]
    blocks: dict[str, _SS]  # the e-driven blocks on their own
    first: int  # index of the first e-driven state (they follow the upstream states)
    n_gd: int  # the upstream states: Gd's first, then the load's plant copy


@dataclass(frozen=True)
class _Upstream:
    """The exogenous blocks of a plant's loops: ``Gd`` and the plant copy driven by the load step.

    Loop structures built from the same instance share these states (see :func:`paired_responses`).
    """

    gd: Rational
    g: _SS
    load: _SS


def _upstream(plant: ProcessModel, gd: Rational) -> _Upstream:
    return _Upstream(gd, _ss_rational(gd), _ss_model(plant))


def _joint(front: Rational, plant: ProcessModel, model: ProcessModel | None, up: _Upstream,
           ) -> tuple[_Joint, dict[str, NDArray[np.complex128]]]:
    """The joint system of a loop and the model poles left in each path after the cancellations."""
    g, load = up.g, up.load
    fp = _chain(front, plant)
    blocks = {"u": _ss_rational(front), "p": fp.ss}
    poles = {"p": _chain_poles(fp)}
    if model is not None:
        fm = _chain(front, model)
        blocks["m"] = fm.ss
        poles["m"] = _chain_poles(fm)
    first = g.n + load.n
    n = first + sum(blk.n for blk in blocks.values())
    names = list(blocks)
    rows = {name: i for i, name in enumerate(names + ["yd", "s"])}
    a, b = np.zeros((n, n)), np.zeros((n, 4))
    c, d = np.zeros((len(rows), n)), np.zeros((len(rows), 4))
    a[:g.n, :g.n], b[:g.n, _DO] = g.a, g.b
    a[g.n:first, g.n:first], b[g.n:first, _DL] = load.a, load.b
    c[rows["yd"], :g.n], d[rows["yd"], _DO] = g.c, g.d
    c[rows["s"], g.n:first], d[rows["s"], _DL] = load.c, load.d
    e_x = -c[rows["yd"]] - c[rows["s"]]  # e = e_x x + e_in v
    e_in = np.array([1.0, -g.d, -load.d, 1.0])
    pos = first
    for name in names:
        blk = blocks[name]
        sl = slice(pos, pos + blk.n)
        a[sl, :] = np.outer(blk.b, e_x)
        a[sl, sl] += blk.a
        b[sl, :] = np.outer(blk.b, e_in)
        c[rows[name], :] = blk.d * e_x
        c[rows[name], sl] += blk.c
        d[rows[name], :] = blk.d * e_in
        pos += blk.n
    return _Joint(a, b, c, d, rows, blocks, first, g.n), poles


@dataclass(frozen=True)
class _LoopSpec:
    """Everything about one loop structure that does not depend on the grid.

    With ``F`` the controller (``C`` or ``Q``) the control signal is
    ``u = F (r - y_d - [P d_l](t - theta_p) + w)``. The feedback part ``w`` is the only signal
    interpolated inside a step: ``w = -zeta_p(t - theta_p) (+ zeta_m(t - theta_m))`` with
    ``zeta_p = G u`` and, for the IMC structure with a mismatched model, ``zeta_m = Gm u``.
    Everything driven by the exogenous steps is exact (see :class:`_Joint`).
    """

    loop: str
    joint: _Joint
    theta_p: float
    theta_m: float
    open_loop: bool  # IMC with the exact model: no feedback at all
    front_poles: NDArray[np.complex128]
    path_poles: dict[str, NDArray[np.complex128]]  # model poles left in the "p" / "m" paths
    structurally_stable: dict[str, bool]
    scale_y: float
    scale_u: float
    rationals: tuple[Rational, Rational, Rational | None, Rational]  # front, plant, model, Gd
    h_max: float  # largest grid step that resolves the loop's crossover
    time_constants: list[float]  # the loop's time scales (for the automatic horizon)

    @property
    def has_model_path(self) -> bool:
        return "m" in self.joint.blocks

    def jumpy(self, path: str) -> bool:
        """Whether the delayed signal of ``path`` (``"p"`` or ``"m"``) can jump."""
        row = self.joint.rows.get(path)
        return row is not None and bool(np.any(self.joint.d[row, :3] != 0.0) or self.joint.blocks[path].d != 0.0)


def _same_model(a: ProcessModel, b: ProcessModel) -> bool:
    if a is b:
        return True
    ra, rb = a.rational.normalized(), b.rational.normalized()
    return (a.dead_time == b.dead_time and ra.num.shape == rb.num.shape and ra.den.shape == rb.den.shape
            and bool(np.all(ra.num == rb.num)) and bool(np.all(ra.den == rb.den)))


def _check_proper(name: str, r: Any) -> Rational:
    if not isinstance(r, Rational):
        raise ParameterError(name, r, "must be a Rational transfer function")
    num, den = as_poly(r.num), as_poly(r.den)
    if not (np.isfinite(num).all() and np.isfinite(den).all()) or den[0] == 0.0:
        raise ParameterError(name, r, "must have finite coefficients and a non-zero denominator")
    if num.size > den.size:
        raise ParameterError(name, r, "must be proper (numerator degree <= denominator degree)")
    return Rational(num, den)


def _scales(plant: ProcessModel, front: Rational) -> tuple[float, float]:
    k = abs(plant.gain)
    hf = abs(front.num[0] / front.den[0]) if front.num.size == front.den.size else 0.0
    return max(1.0, k), max(1.0, 1.0 / k, hf)


def _feedback_spec(plant: ProcessModel, controller: Rational, up: _Upstream) -> _LoopSpec:
    joint, poles = _joint(controller, plant, None, up)
    y_scale, u_scale = _scales(plant, controller)
    return _LoopSpec(
        loop="feedback", joint=joint, theta_p=plant.dead_time, theta_m=0.0, open_loop=False,
        front_poles=joint.blocks["u"].poles, path_poles=poles,
        structurally_stable={"setpoint": True, "load": True, "output": _is_stable_continuous(up.g.poles)},
        scale_y=y_scale, scale_u=u_scale, rationals=(controller, plant.rational, None, up.gd),
        h_max=_max_step(controller, plant, None), time_constants=_time_constants(controller, [plant]),
    )


def _imc_spec(plant: ProcessModel, model: ProcessModel, q: Rational, up: _Upstream) -> _LoopSpec:
    exact = _same_model(plant, model)
    joint, poles = _joint(q, plant, None if exact else model, up)
    gd_stable = _is_stable_continuous(up.g.poles)
    y_scale, u_scale = _scales(plant, q)
    common: dict[str, Any] = dict(
        loop="imc", joint=joint, theta_p=plant.dead_time, front_poles=joint.blocks["u"].poles,
        path_poles=poles, scale_y=y_scale, scale_u=u_scale,
        rationals=(q, plant.rational, model.rational, up.gd), time_constants=_time_constants(q, [plant, model]))
    if exact:
        # No feedback: stable iff q (and q G after the cancellations) is; for an integrating
        # process the load response is bounded only if q G = 1 at s = 0.
        qp = joint.blocks["p"]
        q_stable = _is_stable_continuous(joint.blocks["u"].poles) and _is_stable_continuous(qp.poles)
        load_ok = True
        if plant.integrating:
            dc = _dc_gain(qp)
            load_ok = bool(np.isfinite(dc) and abs(dc - 1.0) <= 1e-6)
        return _LoopSpec(
            **common, theta_m=0.0, open_loop=True,
            structurally_stable={"setpoint": q_stable, "load": q_stable and load_ok,
                                 "output": q_stable and gd_stable},
            h_max=math.inf,
        )
    return _LoopSpec(
        **common, theta_m=model.dead_time, open_loop=False,
        structurally_stable={"setpoint": True, "load": True, "output": gd_stable},
        h_max=_max_step(q, plant, model),
    )


def _time_constants(front: Rational, models: list[ProcessModel]) -> list[float]:
    """Time scales of a loop: lags, leads and dead times of the models, coefficient ratios of ``front``."""
    scales = [abs(t) for m in models for t in (*m.lags, *m.leads, m.dead_time) if t != 0]
    for p in (front.den, front.num):
        scales += [abs(p[i] / p[i + 1]) for i in range(p.size - 1) if p[i + 1] != 0 and p[i] != 0]
    return scales


def _max_step(front: Rational, plant: ProcessModel, model: ProcessModel | None) -> float:
    """Largest step resolving the feedback: ``_STEP_BANDWIDTH / w_b`` with ``w_b`` the highest
    frequency where the loop gain is at least ``_BANDWIDTH_GAIN``.

    Only the feedback signal is interpolated inside a step; its content lies below ``w_b``. The
    classical loop gain is ``|C G|`` (the delay does not change it); for the IMC structure the bound
    ``|Q| (|G| + |Gm|)`` is used. A loop gain that stays large at high frequency (biproper loop:
    its jumps are handled exactly) sets no limit.
    """
    models = [plant] + ([model] if model is not None else [])
    scales = _time_constants(front, models)
    scales = [t for t in scales if t >= 1e-9 * max(scales, default=0.0)]
    if not scales:
        return math.inf
    w_lo, w_hi = 1e-3 / max(scales), 1e4 / min(scales)
    omega = w_lo * np.exp(math.log(w_hi / w_lo) / 95 * np.arange(96))  # 96 log-spaced points
    s = 1j * omega
    with np.errstate(all="ignore"):
        gain = np.abs(front(s)) * sum(_model_gain(m, omega) for m in models)
    high = np.flatnonzero(~(gain < _BANDWIDTH_GAIN))
    if high.size == 0 or high[-1] == omega.size - 1:
        return math.inf
    k = int(high[-1])
    g0, g1 = math.log(gain[k]), math.log(max(gain[k + 1], 1e-300))
    frac = (g0 - math.log(_BANDWIDTH_GAIN)) / (g0 - g1) if g0 != g1 else 0.0
    w_b = omega[k] * (omega[k + 1] / omega[k]) ** frac
    return _STEP_BANDWIDTH / w_b


def _model_gain(model: ProcessModel, omega: FloatArray) -> FloatArray:
    """``|G(j w)|`` of a model's rational part from its factors (no polynomial products)."""
    gain = np.full(omega.shape, abs(model.gain))
    for t in model.leads:
        gain *= np.hypot(1.0, omega * t)
    for t in model.lags:
        gain /= np.hypot(1.0, omega * t)
    if model.integrating:
        gain /= omega
    return gain


def _dc_gain(blk: _SS) -> float:
    if blk.n == 0:
        return blk.d
    try:
        return float(blk.d - blk.c @ np.linalg.solve(blk.a, blk.b))
    except np.linalg.LinAlgError:
        return math.inf


# --------------------------------------------------------------------------------------------------
# One grid: all requested kinds of one loop at once
# --------------------------------------------------------------------------------------------------


def _poly_from_poles(poles: NDArray[np.complex128], h: float) -> FloatArray:
    """``prod (1 - exp(p h) z^-1)`` as coefficients in ``z^-1`` (complex poles in conjugate pairs)."""
    if poles.size == 0:
        return np.ones(1)
    if not poles.imag.any():  # real poles: the product in plain floats (cheaper than numpy for a few factors)
        coeffs = [1.0]
        for p in poles.real.tolist():
            z = math.exp(p * h)
            coeffs = [a - z * b for a, b in zip([*coeffs, 0.0], [0.0, *coeffs], strict=True)]
        return np.array(coeffs)
    return np.real(np.poly(np.exp(poles * h)))


def _jump_train(sources: FloatArray, terms: list[tuple[int, float]]) -> FloatArray:
    """Jumps ``c`` of the feedback signal at the grid points: ``c (1 + sum g z^-m) = sources``.

    A jump passes through the feedthrough of a path and comes back one delay later; ``sources``
    (sparse, rows = kinds) are the jumps the exogenous steps send around the delays.
    """
    active = [(m, g) for m, g in terms if g != 0.0]
    if not active or not sources.any():
        return sources
    n = sources.shape[1]
    if len(active) > 1 or active[0][0] == 0:
        poly = np.zeros(max(m for m, _ in active) + 1)
        poly[0] = 1.0
        for m, g in active:
            poly[m] += g
        if poly[0] == 0.0:
            return np.full_like(sources, np.inf)
        return _lfilter(_ONE, poly, sources)
    m, g = active[0]
    out = np.zeros_like(sources)
    for col in np.flatnonzero(np.any(sources != 0.0, axis=0)):
        count = (n - 1 - col) // m + 1
        out[:, col::m] += np.outer(sources[:, col], (-g) ** np.arange(count))
    return out


@dataclass(frozen=True)
class _Run:
    """Raw responses of one grid: rows in the order of ``kinds``."""

    t: FloatArray
    y: FloatArray
    u: FloatArray
    stable: bool
    refine: float = 0.0  # estimated interpolation error / tolerance (> 1: the grid is too coarse)
    #: ``(y, u)`` of the open-loop companion, if simulated, on the grid of the estimate's stride.
    side: tuple[FloatArray, FloatArray] | None = None

    def every(self, stride: int, refine: float) -> _Run:
        """Every ``stride``-th sample (a coarser grid), with that grid's error estimate."""
        return _Run(self.t[::stride], self.y[:, ::stride], self.u[:, ::stride], self.stable, refine, self.side)


def _interp_error(x: FloatArray, skip: NDArray[np.intp]) -> float:
    """Largest linear-interpolation error of the samples ``x`` (rows), from second differences.

    ``skip`` are the samples next to a jump or a kink of ``x`` (exact there: not an interpolation error).
    """
    if x.shape[-1] < 3:
        return 0.0
    d2 = x[:, 2:] + x[:, :-2]
    d2 -= x[:, 1:-1]
    d2 -= x[:, 1:-1]
    d2[:, skip[(skip >= 1) & (skip <= x.shape[-1] - 2)] - 1] = 0.0
    np.abs(d2, out=d2)
    return float(d2.max()) / 8.0


def _kink_samples(jumps: FloatArray, mp: int, php: float, mm: int | None, phm: float) -> NDArray[np.intp]:
    """Samples of the delayed feedback signal next to a jump or a start-up kink (indices, may repeat).

    Kinks start at 0 and at the load's entrance ``theta_p`` and travel around the delays; after a
    few round trips the loop has smoothed them.
    """
    offsets = (-1, 0, 1, 2)  # the samples around a kink left out
    ms = [(mp, php)] + ([(mm, phm)] if mm is not None else [])
    starts = {0, mp} | ({mm} if mm is not None else set())
    trips = [j * m + int(phi > 0) for m, phi in ms for j in (1, 2, 3)]
    marks = np.array([s + trip + k for s in starts for trip in trips for k in offsets])
    if jumps.any():
        hit = np.flatnonzero((jumps != 0.0).any(axis=0))
        marks = np.concatenate([marks, (hit[:, None] + np.array(offsets)).ravel()])
    return marks


def _align_delay(spec: _LoopSpec) -> float:
    """The dead time the grid is aligned with: the one whose delayed signal may jump, else the plant's."""
    if spec.has_model_path and (spec.theta_p == 0.0 or (spec.jumpy("m") and not spec.jumpy("p"))):
        return spec.theta_m
    return spec.theta_p


def _grid(spec: _LoopSpec, horizon: float, n_points: int, factor: float = 1.0) -> tuple[float, int]:
    """Step ``h`` and number of samples for ``horizon``, with the aligned dead time a multiple of ``h``.

    About ``n_points`` samples (times ``factor``), more if the loop's bandwidth needs them, at most
    ``_MAX_OVERSAMPLING`` times more.
    """
    h0 = min(horizon / (n_points - 1) / factor, spec.h_max)
    h0 = max(h0, horizon / (_MAX_OVERSAMPLING * (n_points - 1)))
    theta = _align_delay(spec)
    h = h0
    if theta > 0.0:
        m = int(round(theta / h0))
        if m >= 1:
            h = theta / m
        elif (spec.jumpy("p") or spec.jumpy("m")) and theta * _MAX_REFINE * (n_points - 1) >= horizon:
            h = theta
    return h, int(round(horizon / h)) + 1


def _run(spec: _LoopSpec, kinds: tuple[str, ...], h: float, n: int, stable: bool | None = None,
         stride: int = 1, companion: _LoopSpec | None = None) -> _Run:
    """Simulate the kinds ``kinds`` on the grid ``t_k = k h``, ``k < n``.

    ``stable`` is the loop's stability if already known (it does not depend on the grid). The
    interpolation-error estimate (``refine``) is that of the grid made of every ``stride``-th sample.
    An open-loop ``companion`` loop on the same plant is simulated on the same grid, from the same
    discretisation (:attr:`_Run.side`).
    """
    with np.errstate(all="ignore"):
        return _run_unguarded(spec, kinds, h, n, stable, stride, companion)


def _exogenous(spec: _LoopSpec, kinds: tuple[str, ...], h: float, n: int, mp: int, php: float,
               companion: _LoopSpec | None = None, side_stride: int = 1,
               ) -> tuple[dict[str, FloatArray], dict[str, _DTF], dict[str, FloatArray], dict[str, FloatArray],
                          dict[str, FloatArray]]:
    """Discretise the joint system once; exact responses to the exogenous steps with ``w = 0``.

    Returns the responses (rows of ``spec.joint.rows``, each ``(kinds, n)``), the transfer
    functions of the ``w``-driven blocks, their denominators' factors (:func:`_path_dens`), the
    jumps of the exogenous ``zeta_p`` (``zeta_m``) at the grid points, and the responses of the
    open-loop ``companion`` (same plant, see :func:`paired_responses`) discretised along with it,
    on the grid of every ``side_stride``-th sample.
    """
    jt = spec.joint
    nx = jt.a.shape[0]
    # The companion shares the upstream states (Gd and the load's plant copy, the same realisations):
    # only its controller-driven blocks are added, and only its own outputs u and zeta_p.
    up, rows = jt.first, jt.c.shape[0]
    ns = nx + (companion.joint.a.shape[0] - up if companion is not None else 0)
    mat = np.zeros((ns + 5, ns + 5))
    mat[:nx, :nx] = jt.a * h
    mat[:nx, ns:ns + 4] = jt.b * h
    mat[ns + 3, ns + 4] = 1.0
    c, d = jt.c, jt.d[:, :3]
    cols = [_INPUT_OF[k] for k in kinds]
    if companion is not None:
        cj = companion.joint
        own = [cj.rows["u"], cj.rows["p"]]
        mat[nx:ns, :up], mat[nx:ns, nx:ns] = cj.a[up:, :up] * h, cj.a[up:, up:] * h
        mat[nx:ns, ns:ns + 3] = cj.b[up:, :3] * h
        c = np.zeros((rows + 2, ns))
        c[:rows, :nx] = jt.c
        c[rows:, :up], c[rows:, nx:] = cj.c[own, :up], cj.c[own, up:]
        d = np.concatenate([d, cj.d[own, :3]])
    expo = _expm(mat)
    live = _excited_states(spec, kinds, ns)
    states = _doubling_states(expo[np.ix_(live, live)], expo[live, ns:ns + 3][:, cols], n)
    steps = _step_outputs(c[:, live], d[:, cols], states, len(cols))  # (rows, kinds, n)
    load = kinds.index("load") if "load" in kinds else None
    if load is not None:  # the load enters F delayed by theta_p
        steps[:, load] = _delay(steps[:, load], mp, php)
    out = {name: steps[row] for name, row in jt.rows.items()}
    side: dict[str, FloatArray] = {}
    if companion is not None:  # its outputs on the grid of every side_stride-th sample only
        sub = slice(None, None, side_stride)
        side = {"u": steps[rows, :, sub], "p": steps[rows + 1, :, sub], "yd": out["yd"][:, sub], "s": out["s"][:, sub]}
    jumps: dict[str, FloatArray] = {}
    if spec.open_loop:  # no feedback: the w-driven transfer functions and the jumps are not needed
        return out, {}, {}, jumps, side
    for name in jt.blocks:
        if name == "u":
            continue
        jump = np.zeros((len(kinds), n))
        row = jt.rows[name]
        for i, col in enumerate(cols):
            if col != _DL:
                jump[i, 0] = jt.d[row, col]
            elif php == 0.0 and mp < n:
                jump[i, mp] = jt.d[row, _DL]
        jumps[name] = jump
    dens = _path_dens(spec, h)
    tfs = _fb_transfer(spec, dens, expo[:nx, :nx], expo[:nx, ns + 3] - expo[:nx, ns + 4], expo[:nx, ns + 4])
    return out, tfs, dens, jumps, side


def _excited_states(spec: _LoopSpec, kinds: tuple[str, ...], ns: int) -> NDArray[np.intp]:
    """Indices of the states the steps of ``kinds`` move (the others stay zero: left out of the step responses).

    ``Gd``'s states move only with the output step, the load's plant copy only with the load step.
    """
    up, n_gd = spec.joint.first, spec.joint.n_gd
    keep = np.ones(ns, dtype=bool)
    keep[:n_gd] = "output" in kinds
    keep[n_gd:up] = "load" in kinds
    return np.flatnonzero(keep)


#: The joint system's input column of each kind's step.
_INPUT_OF = MappingProxyType({"setpoint": _R, "output": _DO, "load": _DL})


def _expm(a: FloatArray) -> FloatArray:
    """Matrix exponential of a small matrix: scaling and squaring with a degree-17 Taylor polynomial.

    With ``||a / 2^s||_1 <= 1`` the truncation error is below ``1/18!`` (about the unit roundoff),
    as accurate as :func:`scipy.linalg.expm`'s Padé approximant there. Only matrix products (no
    LAPACK solve): at these sizes they stay single-threaded in OpenBLAS, whose threaded small
    solves stall for milliseconds when another process keeps a core busy. The polynomial is
    evaluated by Paterson-Stockmeyer (six powers, two products with ``x^6``).
    """
    norm = float(np.abs(a).sum(axis=0).max()) if a.size else 0.0
    if not math.isfinite(norm):
        return np.full(a.shape, math.nan)
    squarings = max(0, math.ceil(math.log2(norm))) if norm > 1.0 else 0
    x = a * 0.5 ** squarings if squarings else a
    n = a.shape[0]
    powers = np.empty((6, n, n))
    powers[0] = np.eye(n)
    powers[1] = x
    for k in range(2, 6):
        np.matmul(powers[k - 1], x, out=powers[k])
    x6 = powers[5] @ x
    chunks = np.einsum("ck,kij->cij", _TAYLOR, powers)  # sum_k x^k / (6c + k)!, c = 0, 1, 2
    out = chunks[0] + x6 @ (chunks[1] + x6 @ chunks[2])
    for _ in range(squarings):
        out = out @ out
    return out


#: Taylor coefficients 1/k!, k = 0..17, in rows of six (Paterson-Stockmeyer chunks).
_TAYLOR = np.array([1.0 / math.factorial(k) for k in range(18)]).reshape(3, 6)
_TAYLOR.setflags(write=False)


def _doubling_states(phi: FloatArray, gamma: FloatArray, n: int) -> FloatArray:
    """States after ``k < n`` steps of ``x' = phi x + gamma`` from 0, one unit step per input, and 1.

    State space by doubling (``log2 n`` matrix products), exact for steps and robust against slow
    poles near ``z = 1`` (unlike a recursion on transfer-function coefficients). The sums are carried
    by the augmented matrix ``[[phi, gamma], [0, I]]``, whose powers applied to ``[0; I]`` are the
    states after ``k`` steps (no separate cumulative sum). Column ``k * inputs + i``: step ``k``, input ``i``.
    """
    nx, ni = gamma.shape
    na = nx + ni
    mat = np.zeros((na, na))
    mat[:nx, :nx] = phi
    mat[:nx, nx:] = gamma
    diag = np.arange(nx, na)
    mat[diag, diag] = 1.0
    v = np.empty((na, n * ni))
    v[:, :ni] = 0.0
    v[diag, diag - nx] = 1.0
    filled, power = 1, mat
    while filled < n:
        k = min(filled, n - filled)
        _small_matmul(power, v[:, : k * ni], v[:, filled * ni:(filled + k) * ni])
        filled += k
        if filled < n:
            power = power @ power
    return v


def _step_outputs(c: FloatArray, d: FloatArray, states: FloatArray, ni: int) -> FloatArray:
    """Outputs ``c x + d`` of the :func:`_doubling_states` trajectories: ``(outputs, inputs, samples)``."""
    cd = np.concatenate([c, d], axis=1)
    out = np.empty((cd.shape[0], states.shape[1]))
    _small_matmul(cd, states, out)
    return out.reshape(c.shape[0], -1, ni).transpose(0, 2, 1)


#: Matrix products are split into column chunks of at most this many multiply-adds: OpenBLAS runs
#: larger ones on several threads, which costs more than it saves at these sizes and stalls when
#: another process keeps a core busy.
_MATMUL_CHUNK = 50_000


def _small_matmul(a: FloatArray, b: FloatArray, out: FloatArray) -> None:
    """``out[:] = a @ b`` in column chunks small enough for single-threaded BLAS."""
    step = max(1, _MATMUL_CHUNK // max(1, a.shape[0] * a.shape[1]))
    if b.shape[1] <= step:
        np.matmul(a, b, out=out)
        return
    for start in range(0, b.shape[1], step):
        np.matmul(a, b[:, start:start + step], out=out[:, start:start + step])


def _fb_transfer(spec: _LoopSpec, dens: dict[str, FloatArray], phi: FloatArray, ga: FloatArray, gb: FloatArray,
                 ) -> dict[str, _DTF]:
    """Discrete transfer functions from ``w`` (first-order hold) to ``u``, ``zeta_p`` (and ``zeta_m``).

    Numerators from the Markov parameters ``c phi^k [Gamma_a, Gamma_b]`` of the ``w``-driven
    blocks (all at once: they are independent, so ``phi`` is block diagonal there).
    """
    jt = spec.joint
    e = slice(jt.first, phi.shape[0])
    pe, g = phi[e, e], np.column_stack([ga[e], gb[e]])
    names = list(jt.blocks)
    sizes = [jt.blocks[k].n for k in names]
    crow = np.zeros((len(names), pe.shape[0]))
    pos = 0
    for i, name in enumerate(names):
        crow[i, pos:pos + sizes[i]] = jt.blocks[name].c
        pos += sizes[i]
    n_max = max(sizes)
    markov = np.empty((n_max + 1, len(names), 2))
    for k in range(n_max + 1):
        markov[k] = crow @ g
        if k < n_max:
            g = pe @ g
    out = {}
    pos = 0
    for i, name in enumerate(names):
        blk, nb = jt.blocks[name], sizes[i]
        sl = slice(pos, pos + nb)
        pos += nb
        den = dens[name]
        n_plus = np.convolve(den, np.concatenate([[blk.d], markov[:nb, i, 0]]))[: nb + 1]
        n_minus = np.convolve(den, markov[: nb + 1, i, 1])[: nb + 1]
        out[name] = _DTF(den, n_plus + n_minus, n_minus, pe[sl, sl], ga[e][sl], gb[e][sl], blk.c, blk.d)
    return out


def _path_dens(spec: _LoopSpec, h: float) -> dict[str, FloatArray]:
    """Denominators of the ``w``-driven blocks, built from shared factors (kept bit-identical)."""
    g_poly = _poly_from_poles(spec.front_poles, h)
    if not spec.has_model_path:
        return {"u": g_poly, "p": np.convolve(g_poly, _poly_from_poles(spec.path_poles["p"], h))}
    common, p_only, m_only = _split_common(spec.path_poles["p"], spec.path_poles["m"])
    c_poly = np.convolve(g_poly, _poly_from_poles(common, h))
    return {"u": g_poly, "p": np.convolve(c_poly, _poly_from_poles(p_only, h)),
            "m": np.convolve(c_poly, _poly_from_poles(m_only, h)), "p_only": _poly_from_poles(p_only, h),
            "m_only": _poly_from_poles(m_only, h)}


def _split_common(a: NDArray[np.complex128], b: NDArray[np.complex128],
                  ) -> tuple[NDArray[np.complex128], NDArray[np.complex128], NDArray[np.complex128]]:
    """``(common, a_only, b_only)`` of two multisets of poles (exact equality)."""
    rest = list(b)
    common, a_only = [], []
    for p in a:
        if p in rest:
            rest.remove(p)
            common.append(p)
        else:
            a_only.append(p)
    as_arr = lambda x: np.array(x, dtype=complex)  # noqa: E731
    return as_arr(common), as_arr(a_only), as_arr(rest)


def _run_unguarded(spec: _LoopSpec, kinds: tuple[str, ...], h: float, n: int, stable: bool | None,
                   stride: int, companion: _LoopSpec | None) -> _Run:
    mp, php = _split_delay(spec.theta_p, h)
    mm, phm = _split_delay(spec.theta_m, h) if spec.has_model_path else (0, 0.0)
    t = cast(FloatArray, np.arange(n) * h)
    exo, tfs, dens, exo_jumps, side_exo = _exogenous(spec, kinds, h, n, mp, php, companion, stride)
    side = _open_loop_output(side_exo, *_split_delay(spec.theta_p, h * stride)) if companion is not None else None
    if spec.open_loop:  # IMC with the exact model: everything is an exact delayed step response
        return _Run(t, *_open_loop_output(exo, mp, php), True)
    known = exo["s"] + exo["yd"]  # [P d_l](t - theta_p) + y_d
    w, jumps, stable = _close_loop(spec, tfs, dens, exo, exo_jumps, (mp, php), (mm, phm), stable)
    if w is None:
        bad = np.full((len(kinds), n), np.inf)
        return _Run(t, bad, bad, False, side=side)
    u = exo["u"] + tfs["u"].apply(w, jumps)
    # y = zeta_p(t - theta_p) + [P d_l](t - theta_p) + y_d, and w = -zeta_p(t - theta_p) + zeta_m(t - theta_m).
    y = known - w
    delayed = [w]
    if spec.has_model_path:
        wm = _delay(exo["m"] + tfs["m"].apply(w, jumps), mm, phm)
        y = y + wm
        delayed.append(wm)
    sub = slice(None, None, stride)
    refine = _refine_ratio(spec, h * stride, [x[:, sub] for x in delayed], jumps[:, sub], u[:, sub]) if stable else 0.0
    return _Run(t, y, u, stable, refine, side)


def _open_loop_output(exo: dict[str, FloatArray], mp: int, php: float) -> tuple[FloatArray, FloatArray]:
    """``(y, u)`` of the IMC structure with the exact model.

    ``y = zeta_p(t - theta_p) + [P d_l](t - theta_p) + y_d``.
    """
    return _delay(exo["p"], mp, php) + (exo["s"] + exo["yd"]), exo["u"]


def _refine_ratio(spec: _LoopSpec, h: float, delayed: list[FloatArray], jumps: FloatArray, u: FloatArray) -> float:
    """Estimated interpolation error of the delayed signals on the grid of step ``h``, over its tolerance."""
    mp, php = _split_delay(spec.theta_p, h)
    mm, phm = _split_delay(spec.theta_m, h) if spec.has_model_path else (0, 0.0)
    skip = _kink_samples(jumps, mp, php, mm if spec.has_model_path else None, phm)
    err = max(_interp_error(x, skip) for x in delayed)
    # The interpolation error reaches y directly and u through the controller's gain at the grid scale.
    gain = _abs_at(spec.rationals[0], 1j / h)
    u_scale = max(1.0, _peak(u))
    return max(err / _TOL_Y, gain * err / (_TOL_U * u_scale))


def _abs_at(r: Rational, s: complex) -> float:
    """``|r(s)|`` at one point (plain complex Horner: cheaper than numpy for one point)."""
    num = den = 0j
    for c in r.num.tolist():
        num = num * s + c
    for c in r.den.tolist():
        den = den * s + c
    return abs(num / den) if den != 0 else math.inf


def _close_loop(spec: _LoopSpec, tfs: dict[str, _DTF], dens: dict[str, FloatArray], exo: dict[str, FloatArray],
                exo_jumps: dict[str, FloatArray], dp: tuple[int, float], dm: tuple[int, float], stable: bool | None,
                ) -> tuple[FloatArray | None, FloatArray, bool]:
    """The feedback signal ``w`` (rows = kinds), its jumps and whether the loop is stable.

    ``w = -D_p zeta_p + D_m zeta_m`` with ``zeta = exo + (num w - num_minus c) / den``; multiplied by
    the common denominator ``base`` this is one linear recursion ``char(z^-1) w = rhs``.
    """
    (mp, php), (mm, phm) = dp, dm
    paths = [("p", 1.0, mp, php)] + ([("m", -1.0, mm, phm)] if spec.has_model_path else [])
    if spec.has_model_path:  # common denominator g * common * p_only * m_only
        weights = {"p": dens["m_only"], "m": dens["p_only"]}
        base = np.convolve(dens["p"], dens["m_only"])
    else:
        weights = {"p": _ONE}
        base = tfs["p"].den
    # Jumps of w at the grid points (aligned delays only).
    sources = np.zeros_like(exo["u"])
    terms = []
    for name, sign, m, phi in paths:
        if phi == 0.0:
            sources -= sign * _delay(exo_jumps[name], m, 0.0)
            terms.append((m, sign * spec.joint.blocks[name].d))
    jumps = _jump_train(sources, terms)
    any_jump = bool(jumps.any())
    fb_terms: list[_Term] = []
    rhs: FloatArray | None = None
    for name, sign, m, phi in paths:
        tf, wt = tfs[name], weights[name]
        fb_terms.append(_Term(sign, m, phi, tf.num if wt is _ONE else np.convolve(wt, tf.num)))
        part = _fir(base, exo[name])
        if any_jump:
            part -= _fir(tf.num_minus if wt is _ONE else np.convolve(wt, tf.num_minus), jumps)
        part = _delay(part, m, phi)
        rhs = -sign * part if rhs is None else rhs - sign * part
    char = _loop_polynomial(base, fb_terms)
    if char[0] == 0.0 or (any_jump and not np.isfinite(jumps).all()):
        return None, jumps, False
    stable = schur_stable(char) if stable is None else stable
    assert rhs is not None  # the plant's path is always there
    return _solve_loop(base, fb_terms, rhs, stable, char), jumps, stable


# --------------------------------------------------------------------------------------------------
# Automatic horizon
# --------------------------------------------------------------------------------------------------


def _pade2(theta: float, scale: float) -> tuple[FloatArray, FloatArray]:
    """Second-order Padé approximant of ``exp(-theta s)`` (numerator, denominator, highest power first).

    A dead time negligible against the time scale ``scale`` is dropped (its coefficients would underflow).
    """
    if theta <= 1e-9 * scale:
        return np.ones(1), np.ones(1)
    t2 = theta * theta / 12.0
    return np.array([t2, -theta / 2.0, 1.0]), np.array([t2, theta / 2.0, 1.0])


def _kind_rationals(spec: _LoopSpec, kinds: tuple[str, ...]) -> dict[str, tuple[FloatArray, FloatArray, NDArray]]:
    """Padé-approximated closed-loop transfer functions (input of the kind to ``y``): ``(num, den, poles)``.

    The denominators share factors (the loop's characteristic polynomial); each factor's roots
    are computed once.
    """
    fr, pl, gd = spec.rationals[0], spec.rationals[1], spec.rationals[3]
    nc, dc, np_, dp = fr.num, fr.den, pl.num, pl.den
    scale = _time_scale(spec)
    ndp, ddp = _pade2(spec.theta_p, scale)
    cv = np.convolve
    full: dict[str, tuple[FloatArray, list[FloatArray]]]
    if spec.loop == "feedback":
        ol_den, ol_num = cv(cv(dc, dp), ddp), cv(cv(nc, np_), ndp)
        char = _padd(ol_den, ol_num)
        full = {"setpoint": (ol_num, [char]), "load": (cv(cv(np_, ndp), dc), [char]),
                "output": (cv(gd.num, ol_den), [gd.den, char])}
    elif spec.open_loop:
        qp_den, qp_num = cv(cv(dc, dp), ddp), cv(cv(nc, np_), ndp)
        sens = _padd(qp_den, -qp_num)  # 1 - q p e  over  qp_den
        full = {"setpoint": (qp_num, [qp_den]), "load": (cv(cv(np_, ndp), sens), [cv(dp, ddp), qp_den]),
                "output": (cv(gd.num, sens), [gd.den, qp_den])}
    else:
        md = spec.rationals[2]
        assert md is not None  # a loop with a model path has its model
        nm, dm = md.num, md.den
        ndm, ddm = _pade2(spec.theta_m, scale)
        pd_, md_ = cv(dp, ddp), cv(dm, ddm)  # plant and model denominators with their delays
        pn_, mn_ = cv(np_, ndp), cv(nm, ndm)
        char = _padd(cv(cv(dc, pd_), md_), cv(nc, _padd(cv(pn_, md_), -cv(mn_, pd_))))
        sens_m = _padd(cv(dc, md_), -cv(nc, mn_))
        full = {"setpoint": (cv(cv(nc, pn_), md_), [char]), "load": (cv(pn_, sens_m), [char]),
                "output": (cv(cv(gd.num, sens_m), pd_), [gd.den, char])}
    roots: dict[int, NDArray] = {}
    out = {}
    for kind in kinds:
        num, factors = full[kind]
        for f in factors:
            if id(f) not in roots:
                roots[id(f)] = _poly_roots(f)
        poles = np.concatenate([roots[id(f)] for f in factors])
        den = factors[0] if len(factors) == 1 else cv(factors[0], factors[1])
        num, den = as_poly(num), as_poly(den)
        k = min(lowest_order(num), lowest_order(den))
        if k:
            zero = np.flatnonzero(poles == 0)[:k]
            poles = np.delete(poles, zero)
        out[kind] = (drop_s_factors(num, k), drop_s_factors(den, k), poles)
    return out


def _poly_roots(p: FloatArray) -> NDArray:
    """Roots of a polynomial, ``nan`` if its coefficients are degenerate."""
    p = as_poly(p)
    if p.size <= 1:
        return np.zeros(0, dtype=complex)
    scale = _peak(p)  # > 0: the leading coefficient is not zero
    if not math.isfinite(scale):
        return np.full(1, np.nan, dtype=complex)
    return _roots(p / scale)


def _padd(a: FloatArray, b: FloatArray) -> FloatArray:
    """Sum of two polynomials (highest power first)."""
    if a.size < b.size:
        a, b = b, a
    out = a.copy()
    out[a.size - b.size:] += b
    return out


def _time_scale(spec: _LoopSpec) -> float:
    """The largest time scale of the loop (1 if there is none)."""
    return max(spec.time_constants, default=1.0) or 1.0


def _final_value(num: FloatArray, den: FloatArray) -> float | None:
    return float(num[-1] / den[-1]) if den[-1] != 0.0 else None


def _polyvals(p: FloatArray, powers: NDArray[Any]) -> NDArray[Any]:
    """``p`` (highest power first) at the points whose powers ``x**0, x**1, ...`` are the columns of ``powers``."""
    return powers[:, : p.size] @ p[::-1]


def _settle_estimate(num: FloatArray, den: FloatArray, poles: NDArray, kind: str) -> float | None:
    """2 % settling time of the step response of ``num/den`` from its poles and residues (``None``: unstable)."""
    if den.size <= 1:
        return 0.0
    decay = -poles.real
    if poles.size != den.size - 1 or not np.isfinite(poles).all() or (decay <= 0.0).any():
        return None
    with np.errstate(all="ignore"):
        scale = _peak(den)
        num, den = num / scale, den / scale  # the same function, coefficients of order 1
        powers: NDArray[Any] = poles[:, None] ** np.arange(max(num.size, den.size))
        dden = den[:-1] * np.arange(den.size - 1, 0, -1)
        res = np.fmin(np.abs(_polyvals(num, powers) / (poles * _polyvals(dden, powers))), 1e3)  # NaN -> 1e3
    final = _final_value(num, den)
    level = 1.0 if kind == "setpoint" else max(abs(final or 0.0), float(res.max()) / 2.0, 1e-300)
    tol = _CONVERGENCE_BAND * level / poles.size
    keep = res > tol
    if not keep.any():
        return 0.0
    return float((np.log(res[keep] / tol) / decay[keep]).max())


def _fallback_horizon(spec: _LoopSpec) -> float:
    """A generous horizon from the plant's and controller's time scales."""
    return 10.0 * (spec.theta_p + spec.theta_m + _time_scale(spec))


def _initial_horizons(spec: _LoopSpec, kinds: tuple[str, ...],
                      rats: dict[str, tuple[FloatArray, FloatArray, NDArray]]) -> dict[str, float]:
    out = {}
    delay = max(spec.theta_p, spec.theta_m)
    for kind in kinds:
        try:
            est = _settle_estimate(*rats[kind], kind=kind)
        except (ValueError, np.linalg.LinAlgError):  # degenerate coefficients: use the fallback
            est = None
        if est is not None and not math.isfinite(est):
            est = None
        out[kind] = _fallback_horizon(spec) if est is None else _TARGET_MARGIN * max(est, 1.5 * delay, 1e-12)
    return out


def _convergence_time(t: FloatArray, y: FloatArray, final: float | None) -> float | None:
    """Last time ``y`` is outside a 2 % band around its final value (``None``: still moving at the end)."""
    target = float(y[-1]) if final is None else final
    dev = np.abs(y - target)
    band = _CONVERGENCE_BAND * max(float(np.max(dev)), abs(target))
    if band == 0.0:
        return 0.0
    outside = np.flatnonzero(dev > band)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    if k >= t.size - 2:
        return None
    return float(t[k + 1])


# --------------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------------


def _check_kinds(kinds: Any) -> tuple[str, ...]:
    if isinstance(kinds, str):
        kinds = (kinds,)
    try:
        kinds = tuple(kinds)
    except TypeError:
        raise ParameterError("kinds", kinds, "must be a sequence of " + ", ".join(KINDS)) from None
    for kind in kinds:
        if kind not in KINDS:
            raise ParameterError("kinds", kind, "must be one of " + ", ".join(KINDS))
    return tuple(dict.fromkeys(kinds))


def _check_horizons(t_final: Any, kinds: tuple[str, ...]) -> dict[str, float | None]:
    if t_final is None:
        return dict.fromkeys(kinds)
    if isinstance(t_final, dict):
        for key in t_final:
            if key not in KINDS:
                raise ParameterError("t_final", key, "keys must be among " + ", ".join(KINDS))
        return {k: None if t_final.get(k) is None else check_range(f"t_final[{k}]", t_final[k], 0.0, 1e9,
                                                                   low_open=True) for k in kinds}
    value = check_range("t_final", t_final, 0.0, 1e9, low_open=True)
    return dict.fromkeys(kinds, value)


def _check_model(name: str, model: Any) -> ProcessModel:
    if not isinstance(model, ProcessModel):
        raise ParameterError(name, model, "must be a process model (FOPDT, SOPDT, IPDT, GainDelay, GeneralModel)")
    return model


def _peak(x: FloatArray) -> float:
    """``max |x|`` without a temporary (NaN if any value is NaN)."""
    # The ufuncs' own reductions: ndarray.max() adds a Python-level wrapper per call.
    return max(float(np.maximum.reduce(x, axis=None)), -float(np.minimum.reduce(x, axis=None))) if x.size else 0.0


def _cut(y: FloatArray, u: FloatArray, scale_y: float, scale_u: float) -> int:
    """Number of leading samples to keep: before a non-finite value or a blow-up."""
    limit_y, limit_u = BLOWUP_FACTOR * scale_y, BLOWUP_FACTOR * scale_u
    if _peak(y) <= limit_y and _peak(u) <= limit_u:
        return y.size
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(y) <= limit_y) | ~(np.abs(u) <= limit_u)
    idx = np.flatnonzero(bad)
    return int(idx[0]) if idx.size else y.size


def _build(spec: _LoopSpec, kind: str, t: FloatArray, y: FloatArray, u: FloatArray, stable: bool) -> Response:
    stable = bool(stable and spec.structurally_stable[kind])
    keep = _cut(y, u, spec.scale_y, spec.scale_u)
    if keep < y.size:
        stable = False
    keep = max(keep, 2) if y.size >= 2 else y.size
    t, y, u = t[:keep].copy(), y[:keep].copy(), u[:keep].copy()
    if keep < 3 and not (np.all(np.isfinite(y)) and np.all(np.isfinite(u))):  # a degenerate loop
        y, u = np.nan_to_num(y, posinf=0.0, neginf=0.0), np.nan_to_num(u, posinf=0.0, neginf=0.0)
        stable = False
    setpoint = 1.0 if kind == "setpoint" else 0.0
    if stable:  # nothing was cut: every value is finite (the grid is uniform)
        metrics = finite_metrics(t, y, u, setpoint, kind, step=float(t[1] - t[0]) if t.size > 1 else None)
    else:
        metrics = response_metrics(t, y, u, setpoint=setpoint, kind=kind, stable=False)
    return Response(kind=kind, loop=spec.loop, t=t, y=y, u=u, setpoint=setpoint, stable=stable, metrics=metrics)


#: Kinds whose horizons differ by less than this factor share one grid (one discretisation).
_SHARE_RATIO = 2.5
#: Grids with at most this many samples (times kinds) are first simulated on the half step.
_HALF_STEP_SAMPLES = 2500


@dataclass
class _Simulation:
    """The runs of one public call: grids shared between kinds, stability decided once."""

    spec: _LoopSpec
    n_points: int
    stable: bool | None = None
    #: An open-loop structure on the same plant, simulated on each first-pass grid along with ``spec``.
    companion: _LoopSpec | None = None
    #: Per kind, the latest first-pass run (the nominal grid: it carries the companion) and its row.
    nominal: dict[str, tuple[_Run, int]] = field(default_factory=dict)

    def run(self, kinds: tuple[str, ...], h: float, n: int, stride: int = 1, first: bool = False) -> _Run:
        run = _run(self.spec, kinds, h, n, self.stable, stride, self.companion if first else None)
        if self.stable is None and np.all(np.isfinite(run.y[:, :2])):
            self.stable = run.stable
        return run

    def fixed(self, horizons: dict[str, float]) -> dict[str, tuple[_Run, int, int]]:
        """Simulate with the given horizons; per kind ``(run, row, samples)``."""
        out: dict[str, tuple[_Run, int, int]] = {}
        # Longest horizons first: the coarsest grid has the shortest loop polynomial to decide stability on.
        for group in reversed(_groups(horizons)):
            shortest = horizons[group[0]]
            h, _ = _grid(self.spec, shortest, self.n_points)
            counts = [int(round(horizons[k] / h)) + 1 for k in group]
            run, fine = self._first_pass(group, h, max(counts), shortest)
            self.nominal.update({kind: (run, row) for row, kind in enumerate(group)})
            if run.refine > 1.0:  # too coarse for the loop's fast transients: one finer grid
                factor = min(1.25 * math.sqrt(run.refine), float(_MAX_OVERSAMPLING)) * shortest / h / (
                    self.n_points - 1)
                h2, _ = _grid(self.spec, shortest, self.n_points, factor)
                if h2 < h:
                    if fine is not None and h2 >= fine.t[1] * (1.0 - 1e-9):  # the half step is fine enough
                        run, h = fine, float(fine.t[1])
                        counts = [2 * c - 1 for c in counts]
                    else:
                        h = h2
                        counts = [int(round(horizons[k] / h)) + 1 for k in group]
                        run = self.run(group, h, max(counts))
            for row, (kind, count) in enumerate(zip(group, counts, strict=True)):
                out[kind] = (run, row, count)
        return out

    def _first_pass(self, group: tuple[str, ...], h: float, count: int, horizon: float) -> tuple[_Run, _Run | None]:
        """The run on the grid of step ``h``, and the run on the half step it was taken from (if any).

        A run costs mostly its fixed overhead, so when the grid is short it is simulated on the half
        step: its every other sample is the grid (more accurate), and if the error estimate asks
        for a finer grid the half step usually is one, without a second run.
        """
        if (self.spec.open_loop or len(group) * count > _HALF_STEP_SAMPLES
                or h / 2.0 < horizon / (_MAX_OVERSAMPLING * (self.n_points - 1))):
            return self.run(group, h, count, first=True), None
        fine = self.run(group, h / 2.0, 2 * count - 1, stride=2, first=True)
        return fine.every(2, fine.refine), fine

    def auto(self, kinds: tuple[str, ...]) -> dict[str, tuple[_Run, int, int]]:
        """Simulate with horizons from the dynamics: about 1.5 times the settling time."""
        rats = _kind_rationals(self.spec, kinds)
        finals = {k: _final_value(*rats[k][:2]) for k in kinds}
        pending = _initial_horizons(self.spec, kinds, rats)
        done: dict[str, tuple[_Run, int, int]] = {}
        for attempt in range(_MAX_HORIZON_PASSES):
            retry = {}
            for kind, (run, row, count) in self.fixed(pending).items():
                done[kind] = (run, row, count)
                if not run.stable or attempt == _MAX_HORIZON_PASSES - 1:
                    continue
                horizon = pending[kind]
                settle = _convergence_time(run.t[:count], run.y[row, :count], finals[kind])
                if settle is None:
                    retry[kind] = horizon * 3.0
                elif settle * _ACCEPT_HIGH < horizon:
                    target = max(_TARGET_MARGIN * settle, horizon / 20.0)
                    keep = int(round(target / run.t[1])) + 1
                    if keep >= _MIN_KEPT * self.n_points:  # the finer grid is fine: just cut it
                        done[kind] = (run, row, keep)
                    else:
                        retry[kind] = target
                elif settle * _ACCEPT_LOW > horizon:
                    retry[kind] = _TARGET_MARGIN * settle
            if not retry:
                break
            pending = retry
        return done


def _groups(horizons: dict[str, float]) -> list[tuple[str, ...]]:
    """Kinds sorted by horizon, grouped while within :data:`_SHARE_RATIO` of the group's shortest."""
    order = sorted(horizons, key=lambda k: horizons[k])
    groups: list[list[str]] = []
    for kind in order:
        if groups and horizons[kind] <= _SHARE_RATIO * horizons[groups[-1][0]]:
            groups[-1].append(kind)
        else:
            groups.append([kind])
    return [tuple(g) for g in groups]


def _responses(spec: _LoopSpec, kinds: Any, t_final: Any, n_points: Any,
               companion: _LoopSpec | None = None) -> tuple[dict[str, Response], _Simulation]:
    kinds = _check_kinds(kinds)
    n_points = check_int("n_points", n_points, MIN_POINTS, MAX_POINTS)
    horizons = _check_horizons(t_final, kinds)
    sim = _Simulation(spec, n_points, companion=companion)
    fixed = {k: v for k, v in horizons.items() if v is not None}
    runs = sim.fixed(fixed) if fixed else {}
    auto = tuple(k for k, v in horizons.items() if v is None)
    if auto:
        runs.update(sim.auto(auto))
    out = {}
    for kind in kinds:
        run, row, count = runs[kind]
        out[kind] = _build(spec, kind, run.t[:count], run.y[row, :count], run.u[row, :count], run.stable)
    return out, sim


def paired_responses(
    plant: ProcessModel,
    controller: Rational,
    model: ProcessModel,
    q: Rational,
    *,
    disturbance: Rational | None = None,
    kinds: Any = KINDS,
    t_final: float | dict[str, float] | None = None,
    n_points: int = 1000,
) -> tuple[dict[str, Response], dict[str, Response]]:
    """The feedback loop's responses and the IMC structure's on the same horizons, in one go.

    Equivalent to :func:`feedback_responses` followed by :func:`imc_responses` with
    ``t_final={k: r.t[-1] for k, r in feedback.items()}``, but cheaper: with the exact internal
    model (``model`` is the plant) the IMC structure has no feedback and is simulated on the
    feedback loop's nominal grids from the same discretisations.

    Parameters
    ----------
    plant, controller
        As in :func:`feedback_responses`.
    model, q
        As in :func:`imc_responses`.
    disturbance, kinds, t_final, n_points
        As in :func:`feedback_responses` (``t_final`` applies to the feedback loop).

    Returns
    -------
    tuple of dict of str to Response
        ``(feedback, imc)``, each in the order of ``kinds``.
    """
    plant = _check_model("plant", plant)
    model = _check_model("model", model)
    up = _upstream(plant, _default_disturbance(disturbance))  # shared: the IMC states can join the loop's
    fb_spec = _feedback_spec(plant, _check_proper("controller", controller), up)
    imc_spec = _imc_spec(plant, model, _check_proper("q", q), up)
    if not imc_spec.open_loop:
        feedback, _ = _responses(fb_spec, kinds, t_final, n_points)
        horizons = {kind: float(resp.t[-1]) for kind, resp in feedback.items()}
        return feedback, _responses(imc_spec, kinds, horizons, n_points)[0]
    feedback, sim = _responses(fb_spec, kinds, t_final, n_points, companion=imc_spec)
    horizons = {kind: float(resp.t[-1]) for kind, resp in feedback.items()}
    cut = {kind: horizons[kind] for kind, resp in feedback.items() if not resp.stable}  # maybe cut short
    alone = _responses(imc_spec, tuple(cut), cut, n_points)[0] if cut else {}
    imc = {}
    for kind in feedback:
        if kind in alone:
            imc[kind] = alone[kind]
            continue
        run, row = sim.nominal[kind]
        assert run.side is not None  # first passes carry the companion
        count = min(int(round(horizons[kind] / run.t[1])) + 1, run.t.size)
        y, u = run.side
        imc[kind] = _build(imc_spec, kind, run.t[:count], y[row, :count], u[row, :count], True)
    return feedback, imc


#: Time constant of the default output-disturbance model ``Gd = 1/(30 s + 1)`` (the seed paper's).
DEFAULT_GD_TAU = 30.0


def _default_disturbance(disturbance: Rational | None) -> Rational:
    if disturbance is None:
        return Rational.of([1.0], [DEFAULT_GD_TAU, 1.0])
    return _check_proper("disturbance", disturbance)


def feedback_responses(
    plant: ProcessModel,
    controller: Rational,
    *,
    disturbance: Rational | None = None,
    kinds: Any = KINDS,
    t_final: float | dict[str, float] | None = None,
    n_points: int = 1000,
) -> dict[str, Response]:
    """Time responses of the classical loop ``u = C (r - y)`` on a plant with its exact dead time.

    Parameters
    ----------
    plant : ProcessModel
        The process ``G(s) e^{-theta s}`` (strictly proper, biproper or integrating).
    controller : Rational
        The proper controller ``C(s)`` (PI, PID with derivative filter, PID with series lag...).
    disturbance : Rational, optional
        Output-disturbance model ``Gd``; default ``1/(30 s + 1)`` (the seed paper's).
    kinds : sequence of str
        Any of ``"setpoint"`` (unit step in ``r``), ``"load"`` (unit step ``d`` at the plant input,
        before the dead time: ``y = G e^{-theta s} (u + d)``) and ``"output"`` (``y = G e^{-theta s} u + Gd d``,
        ``r = 0``).
    t_final : float or dict, optional
        Horizon, for all kinds or per kind (``{"setpoint": 40.0, ...}``; missing kinds are automatic).
        Automatic: about 1.5 times the time the output needs to settle within 2 % of its final
        value, per kind (at most three tries). One float for all kinds is the cheapest call (one grid).
    n_points : int
        Resolution: about this many samples per horizon (20 to 200000). The grid step is adjusted
        so that the dead time is a whole number of steps; the last time is within half a step of
        the horizon. More samples (at most 16 times more) are used when the loop is much faster
        than the horizon or when the interpolation error needs a finer grid (then usually twice
        as many), and kinds whose horizons are within a factor 2.5 share the finer grid.

    Returns
    -------
    dict of str to Response
        One :class:`Response` per requested kind, in the order of ``kinds``.

    Raises
    ------
    ParameterError
        For an invalid argument (improper controller, unknown kind, horizon <= 0...).

    Notes
    -----
    The response is exact for the dead time (no Padé): the only approximation is the linear
    interpolation of the delayed signal inside one step, below 1e-3 for unit steps at the
    default resolution. An unstable loop is reported with ``stable=False`` and its arrays cut
    where ``|y|`` or ``|u|`` exceeds 1e6 times their scale.
    """
    plant = _check_model("plant", plant)
    controller = _check_proper("controller", controller)
    spec = _feedback_spec(plant, controller, _upstream(plant, _default_disturbance(disturbance)))
    return _responses(spec, kinds, t_final, n_points)[0]


def imc_responses(
    plant: ProcessModel,
    model: ProcessModel,
    q: Rational,
    *,
    disturbance: Rational | None = None,
    kinds: Any = KINDS,
    t_final: float | dict[str, float] | None = None,
    n_points: int = 1000,
) -> dict[str, Response]:
    """Time responses of the IMC structure with the exact internal model (dead time included).

    ``u = Q (r - (y - y_m))`` with ``y_m = Gm e^{-theta_m s} u`` and ``y`` the plant as in
    :func:`feedback_responses`. With ``plant`` equal to ``model`` there is no feedback and the
    setpoint response is exactly ``y = G Q e^{-theta s} r``; with a mismatch (gain, lags, dead time)
    both delays are simulated exactly in the loop.

    Parameters
    ----------
    plant : ProcessModel
        The real process.
    model : ProcessModel
        The internal model, with its own dead time.
    q : Rational
        The proper IMC controller ``Q(s)``.
    disturbance, kinds, t_final, n_points
        As in :func:`feedback_responses`. To compare with the feedback loop on the same axes pass
        its horizons: ``t_final={k: r.t[-1] for k, r in feedback.items()}``.

    Returns
    -------
    dict of str to Response

    Notes
    -----
    For an integrating model ``Q`` has a zero at ``s = 0``; it is cancelled exactly against the
    integrator in ``Q G`` (the IMC structure is only marginally stable for integrating processes:
    its internal signal ``y - y_m`` may ramp while ``y`` and ``u`` stay bounded).
    """
    plant = _check_model("plant", plant)
    model = _check_model("model", model)
    q = _check_proper("q", q)
    spec = _imc_spec(plant, model, q, _upstream(plant, _default_disturbance(disturbance)))
    return _responses(spec, kinds, t_final, n_points)[0]
