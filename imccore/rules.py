"""The tuning-rule registry: the seed's Table 1 rows A-H and the rules engineers compare against.

A rule is data (key, model kinds, structure, formulas, lambda guidance, source) plus one small
function from the model and the tuning parameter to a :class:`~imccore.pid.PID`. The formulas are
LaTeX templates; :meth:`Tuning.formulas_latex` substitutes the numbers.

Table 1 (Rivera, Morari & Skogestad 1986; Bequette 2003, Table 9.x as quoted in the seed) is
re-derived here with :func:`imccore.imc.design`; the seed's typos are corrected (see
:mod:`imccore.paper` for the list) and the tests prove every row symbolically.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from .errors import ParameterError, check_choice, check_int, check_range
from .imc import IMCDesign, design
from .models import ProcessModel
from .pid import DEFAULT_N, PID

Compute = Callable[[ProcessModel, float | None, int | None, float], PID]


@dataclass(frozen=True)
class Derivation:
    """How an IMC rule follows from :func:`imccore.imc.design` (used by the tests and the app).

    ``lumped`` means the Padé lag is lumped into the process time constant and the delay is then
    neglected in the feedback formula (row D).
    """

    delay: str
    factorization: str
    order: int
    lumped: bool = False


@dataclass(frozen=True)
class Rule:
    """One tuning rule.

    Attributes
    ----------
    key : str
        Identifier used by the API, the CLI (``--rule``) and the app.
    title : str
        Short human-readable name.
    models : tuple of str
        Model kinds it applies to (``fopdt``, ``sopdt``, ``ipdt``, ``gain-delay``, ``any``).
    structure : str
        ``PI``, ``PID`` (ideal, filtered derivative in simulation), ``PID (series)`` or ``PID+lag``.
    formulas : dict of str to str
        LaTeX templates per parameter (``kc``, ``ti``, ``td``, ``tf``) in ``{K} {tau} {tau2} {theta} {lam}``;
        ``{x}`` marks a product (empty in the symbolic form, a dot between numbers).
    parameter : str or None
        Name of the tuning parameter (``"lambda"``, ``"tau_c"``) or ``None`` for fixed rules.
    guidance : str
        Recommended range of the tuning parameter and its source.
    source : str
        Reference.
    table1_row : str or None
        Row letter in the seed's Table 1.
    derivation : Derivation or None
        IMC recipe reproducing the rule.
    """

    key: str
    title: str
    models: tuple[str, ...]
    structure: str
    formulas: dict[str, str]
    parameter: str | None
    guidance: str
    source: str
    compute: Compute = field(repr=False)
    lam_min: Callable[[ProcessModel], float] | None = field(default=None, repr=False)
    lam_hard_min: Callable[[ProcessModel], float] | None = field(default=None, repr=False)
    table1_row: str | None = None
    derivation: Derivation | None = None

    def applies_to(self, model: ProcessModel) -> bool:
        """Whether the rule can be applied to ``model`` as it is."""
        return "any" in self.models or model.kind in self.models

    def describe(self) -> dict[str, Any]:
        """JSON-friendly description (for ``imc-tune rules --json`` and the app)."""
        return {
            "key": self.key, "title": self.title, "models": list(self.models), "structure": self.structure,
            "parameter": self.parameter, "guidance": self.guidance, "source": self.source,
            "table1_row": self.table1_row, "formulas": dict(self.formulas),
        }


@dataclass(frozen=True)
class Tuning:
    """The result of applying a rule to a model.

    Attributes
    ----------
    rule : Rule
    model : ProcessModel
        The model the rule was applied to.
    pid : PID
        The controller (ideal form; ``tf`` set for PID+lag rules).
    lam : float or None
        The tuning parameter used (lambda or tau_c).
    lam_min : float or None
        The recommended minimum of the tuning parameter for this model.
    warnings : tuple of str
        For example, lambda below the recommended minimum.
    imc : IMCDesign or None
        The IMC design behind the rule, when there is one (derived when first read).
    """

    rule: Rule
    model: ProcessModel
    pid: PID
    lam: float | None
    lam_min: float | None
    order: int | None = None
    warnings: tuple[str, ...] = ()

    @cached_property
    def imc(self) -> IMCDesign | None:
        # Derived on demand: the derivation costs more than the rule's closed form, and a
        # dashboard update does not show it.
        if self.lam is None:
            return None
        if self.rule.key == "imc-maclaurin":
            return maclaurin_design(self.model, self.lam, self.order)
        if self.rule.derivation is not None:
            return design_for_row(self.rule, self.model, self.lam)
        return None

    def as_dict(self) -> dict[str, Any]:
        """``{"rule", "structure", "kc", "ti", "td", "tf", "lam", "lam_min", ...}`` (``None`` where absent)."""
        return {
            "rule": self.rule.key, "structure": self.pid.structure, "kc": self.pid.kc, "ti": self.pid.ti,
            "td": self.pid.td, "tf": self.pid.tf, "lam": self.lam, "lam_min": self.lam_min,
            "order": self.order, "n": self.pid.n if self.pid.td and not self.pid.tf else None,
            "model": self.model.params(), "warnings": list(self.warnings),
        }

    def formulas_latex(self) -> dict[str, str]:
        """Each formula with the model's numbers substituted, ``= value`` appended."""
        values = {"kc": self.pid.kc, "ti": self.pid.ti, "td": self.pid.td, "tf": self.pid.tf}
        numbers = _numbers(self.model, self.lam)
        out = {}
        for name, template in self.rule.formulas.items():
            value = values.get(name)
            if value is None:
                continue
            out[name] = (
                f"{SYMBOLS[name]} = {template.format(**SYMBOLIC)} = {template.format(**numbers)} = {value:.4g}"
            )
        return out


SYMBOLS = {"kc": "k_c", "ti": r"\tau_I", "td": r"\tau_D", "tf": r"\tau_F"}
SYMBOLIC = {"K": "K", "tau": r"\tau", "tau2": r"\tau_2", "theta": r"\theta", "lam": r"\lambda", "x": ""}


def _num(x: float | None) -> str:
    if x is None:
        return "?"
    text = f"{x:.4g}"
    return f"({text})" if x < 0 else text


def _numbers(model: ProcessModel, lam: float | None) -> dict[str, str]:
    lags = model.lags
    return {
        "K": _num(model.gain), "tau": _num(lags[0] if lags else None), "tau2": _num(lags[1] if len(lags) > 1 else None),
        "theta": _num(model.dead_time), "lam": _num(lam), "x": r"\cdot ",
    }


# --- Table 1 (IMC-based PID for stable and integrating time-delay processes) -----------------------

def _row_a(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, tau, th, lam = m.gain, m.lags[0], m.dead_time, _need(lam)
    return PID(kc=(tau + th / 2) / (k * (lam + th)), ti=tau + th / 2, td=_pos(tau * th / (2 * tau + th)),
               tf=_pos(lam * th / (2 * (lam + th))), n=n)


def _row_b(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, tau, th, lam = m.gain, m.lags[0], m.dead_time, _need(lam)
    return PID(kc=(tau + th / 2) / (k * (lam + th / 2)), ti=tau + th / 2, td=_pos(tau * th / (2 * tau + th)), n=n)


def _row_c(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, tau, lam = m.gain, m.lags[0], _need(lam)
    return PID(kc=tau / (k * lam), ti=tau, n=n)


def _row_d(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, tau, th, lam = m.gain, m.lags[0], m.dead_time, _need(lam)
    return PID(kc=(tau + th / 2) / (k * lam), ti=tau + th / 2, n=n)


def _row_e(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, th, lam = m.gain, m.dead_time, _need(lam)
    return PID(kc=(2 * lam + th) / (k * (lam + th) ** 2), ti=2 * lam + th, n=n)


def _row_f(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, th, lam = m.gain, m.dead_time, _need(lam)
    return PID(kc=(2 * lam + th) / (k * (lam + th / 2) ** 2), ti=2 * lam + th,
               td=_pos((lam * th + th**2 / 4) / (2 * lam + th)), n=n)


def _row_g(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, th, lam = m.gain, _need_delay(m), _need(lam)
    return PID(kc=th / (k * (2 * lam + th)), ti=th / 2, n=n)


def _row_h(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, th, lam = m.gain, _need_delay(m), _need(lam)
    tf = (2 * lam**2 - th**2 / 6) / (4 * lam + th)
    if tf <= 0:
        raise ParameterError("lam", lam, f"must be > theta/sqrt(12) = {th / math.sqrt(12):.4g} for row H (tau_F > 0)")
    return PID(kc=th / (k * (4 * lam + th)), ti=th / 2, td=th / 6, tf=tf, n=n)


def _need(lam: float | None) -> float:
    if lam is None:
        raise ParameterError("lam", lam, "is required by this rule")
    return lam


def _need_delay(m: ProcessModel) -> float:
    if m.dead_time <= 0:
        raise ParameterError("theta", m.dead_time, "must be > 0 for this rule")
    return m.dead_time


def _pos(x: float) -> float | None:
    return x if x > 0 else None


# --- rules engineers compare against -------------------------------------------------------------

def _simc_pi(m: ProcessModel, tau_c: float | None, order: int | None, n: float) -> PID:
    k, th, tc = m.gain, m.dead_time, _need(tau_c)
    if m.integrating:
        return PID(kc=1 / (k * (tc + th)), ti=4 * (tc + th), n=n)
    tau = m.lags[0]
    return PID(kc=tau / (k * (tc + th)), ti=min(tau, 4 * (tc + th)), n=n)


def _simc_pid(m: ProcessModel, tau_c: float | None, order: int | None, n: float) -> PID:
    k, (tau1, tau2), th, tc = m.gain, m.lags, m.dead_time, _need(tau_c)
    return PID.from_series(kc=tau1 / (k * (tc + th)), ti=min(tau1, 4 * (tc + th)), td=tau2, n=n)


def _amigo_pi(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, th = m.gain, _need_delay(m)
    if m.integrating:
        return PID(kc=0.35 / (k * th), ti=13.4 * th, n=n)
    tau = m.lags[0]
    kc = 0.15 / k + (0.35 - th * tau / (th + tau) ** 2) * tau / (k * th)
    return PID(kc=kc, ti=0.35 * th + 13 * th * tau**2 / (tau**2 + 12 * th * tau + 7 * th**2), n=n)


def _amigo_pid(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, th = m.gain, _need_delay(m)
    if m.integrating:
        return PID(kc=0.45 / (k * th), ti=8 * th, td=0.5 * th, n=n)
    tau = m.lags[0]
    return PID(kc=(0.2 + 0.45 * tau / th) / k, ti=(0.4 * th + 0.8 * tau) / (th + 0.1 * tau) * th,
               td=0.5 * th * tau / (0.3 * th + tau), n=n)


def _zn_slope(m: ProcessModel) -> float:
    """Ziegler-Nichols ``a = K theta / tau`` (FOPDT) or ``K theta`` (IPDT): the tangent's intercept."""
    th = _need_delay(m)
    return m.gain * th if m.integrating else m.gain * th / m.lags[0]


def _zn_pi(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    return PID(kc=0.9 / _zn_slope(m), ti=3 * m.dead_time, n=n)


def _zn_pid(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    return PID(kc=1.2 / _zn_slope(m), ti=2 * m.dead_time, td=0.5 * m.dead_time, n=n)


def _lambda_pi(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    k, th, lam = m.gain, m.dead_time, _need(lam)
    if m.integrating:
        return PID(kc=(2 * lam + th) / (k * (lam + th) ** 2), ti=2 * lam + th, n=n)
    tau = m.lags[0]
    return PID(kc=tau / (k * (lam + th)), ti=tau, n=n)


def maclaurin_design(model: ProcessModel, lam: float, order: int | None) -> IMCDesign:
    """The design behind ``imc-maclaurin``: exact dead time, plain factorisation (Lee et al. 1998)."""
    return design(model, lam, order, delay="exact", factorization="plain")


def _maclaurin(m: ProcessModel, lam: float | None, order: int | None, n: float) -> PID:
    return maclaurin_design(m, _need(lam), order).pid(n)


def _theta_times(factor: float) -> Callable[[ProcessModel], float]:
    return lambda m: factor * m.dead_time


def _simc_min(m: ProcessModel) -> float:
    return m.dead_time


_LAMBDA = "lambda"
_SEED = "seed Table 1; Rivera, Morari & Skogestad (1986), Ind. Eng. Chem. Process Des. Dev. 25:252; Bequette (2003)"

RULES: dict[str, Rule] = {r.key: r for r in (
    Rule("imc-a", "IMC row A: PID + lag (Padé, all-pass)", ("fopdt",), "PID+lag",
         {"kc": r"\frac{{{tau} + {theta}/2}}{{{K}({lam} + {theta})}}", "ti": r"{tau} + {theta}/2",
          "td": r"\frac{{{tau}{x}{theta}}}{{2{x}{tau} + {theta}}}",
          "tf": r"\frac{{{lam}{x}{theta}}}{{2({lam} + {theta})}}"},
         _LAMBDA, "λ > 0.25θ (Morari & Zafiriou 1989)", _SEED, _row_a, _theta_times(0.25),
         table1_row="A", derivation=Derivation("pade1", "allpass", 1)),
    Rule("imc-b", "IMC row B: PID (Padé)", ("fopdt",), "PID",
         {"kc": r"\frac{{{tau} + {theta}/2}}{{{K}({lam} + {theta}/2)}}", "ti": r"{tau} + {theta}/2",
          "td": r"\frac{{{tau}{x}{theta}}}{{2{x}{tau} + {theta}}}"},
         _LAMBDA, "λ > 0.8θ (Rivera et al. 1986)", _SEED, _row_b, _theta_times(0.8),
         table1_row="B", derivation=Derivation("pade1", "plain", 1)),
    Rule("imc-c", "IMC row C: PI (delay neglected)", ("fopdt",), "PI",
         {"kc": r"\frac{{{tau}}}{{{K}{x}{lam}}}", "ti": r"{tau}"},
         _LAMBDA, "λ > 1.7θ (Rivera et al. 1986)", _SEED, _row_c, _theta_times(1.7),
         table1_row="C", derivation=Derivation("none", "plain", 1)),
    Rule("imc-d", "IMC row D: improved PI (Padé lag lumped)", ("fopdt",), "PI",
         {"kc": r"\frac{{{tau} + {theta}/2}}{{{K}{x}{lam}}}", "ti": r"{tau} + {theta}/2"},
         _LAMBDA, "λ > 1.7θ (Rivera et al. 1986)", _SEED, _row_d, _theta_times(1.7),
         table1_row="D", derivation=Derivation("none", "plain", 1, lumped=True)),
    Rule("imc-e", "IMC row E: PI for integrator + delay (Taylor)", ("ipdt",), "PI",
         {"kc": r"\frac{{2{x}{lam} + {theta}}}{{{K}({lam} + {theta})^2}}", "ti": r"2{x}{lam} + {theta}"},
         _LAMBDA, "λ ≥ 1.92θ (Ms ≤ 2, computed here; none given in the seed)", _SEED, _row_e, _theta_times(1.92),
         table1_row="E", derivation=Derivation("taylor", "plain", 2)),
    Rule("imc-f", "IMC row F: PID for integrator + delay (Padé)", ("ipdt",), "PID",
         {"kc": r"\frac{{2}}{{{K}({lam} + {theta}/2)}}", "ti": r"2{x}{lam} + {theta}",
          "td": r"\frac{{{lam}{x}{theta} + {theta}^2/4}}{{2{x}{lam} + {theta}}}"},
         _LAMBDA, "λ ≥ 2.09θ (Ms ≤ 2, computed here; none given in the seed)", _SEED, _row_f, _theta_times(2.09),
         table1_row="F", derivation=Derivation("pade1", "plain", 2)),
    Rule("imc-g", "IMC row G: PI for gain + delay (Padé)", ("gain-delay",), "PI",
         {"kc": r"\frac{{{theta}}}{{{K}(2{x}{lam} + {theta})}}", "ti": r"{theta}/2"},
         _LAMBDA, "λ ≥ 0.81θ (Ms ≤ 2, computed here; none given in the seed)", _SEED, _row_g, _theta_times(0.81),
         table1_row="G", derivation=Derivation("pade1", "plain", 1)),
    Rule("imc-h", "IMC row H: PID + lag for gain + delay (Padé 2)", ("gain-delay",), "PID+lag",
         {"kc": r"\frac{{{theta}}}{{{K}(4{x}{lam} + {theta})}}", "ti": r"{theta}/2", "td": r"{theta}/6",
          "tf": r"\frac{{2{x}{lam}^2 - {theta}^2/6}}{{4{x}{lam} + {theta}}}"},
         _LAMBDA, "λ > θ/√2 (seed, eq. 53); τF > 0 needs λ > θ/√12", _SEED, _row_h,
         _theta_times(1 / math.sqrt(2)), _theta_times(1 / math.sqrt(12)),
         table1_row="H", derivation=Derivation("pade2", "plain", 2)),
    Rule("imc-maclaurin", "IMC-PID by Maclaurin series, exact delay (Lee et al. 1998)", ("any",), "PID",
         {}, _LAMBDA, "λ ≈ θ or larger; any filter order n",
         "Lee, Park, Lee & Brosilow (1998), AIChE J. 44:106; Shamsuzzoha & Lee (2007), Ind. Eng. Chem. Res. 46:2077",
         _maclaurin, _theta_times(1.0)),
    Rule("simc-pi", "SIMC PI", ("fopdt", "ipdt"), "PI",
         {"kc": r"\frac{{{tau}}}{{{K}({lam} + {theta})}}", "ti": r"\min({tau}, 4({lam} + {theta}))"},
         "tau_c", "τc = θ (default, 'tight but robust'); larger for smoother control",
         "Skogestad (2003), J. Process Control 13:291", _simc_pi, _simc_min),
    Rule("simc-pid", "SIMC PID (series form)", ("sopdt",), "PID (series)",
         {"kc": r"\frac{{{tau}}}{{{K}({lam} + {theta})}}", "ti": r"\min({tau}, 4({lam} + {theta}))",
          "td": r"{tau2}"},
         "tau_c", "τc = θ (default); PID recommended when τ2 > θ",
         "Skogestad (2003), J. Process Control 13:291", _simc_pid, _simc_min),
    Rule("amigo-pi", "AMIGO PI", ("fopdt", "ipdt"), "PI", {}, None, "fixed rule (targets Ms ≈ 1.4)",
         "Åström & Hägglund (2004), J. Process Control 14:635; Advanced PID Control (2006)", _amigo_pi),
    Rule("amigo-pid", "AMIGO PID", ("fopdt", "ipdt"), "PID", {}, None, "fixed rule (targets Ms ≈ 1.4)",
         "Åström & Hägglund (2004), J. Process Control 14:635; Advanced PID Control (2006)", _amigo_pid),
    Rule("zn-pi", "Ziegler-Nichols PI (step response)", ("fopdt", "ipdt"), "PI", {}, None,
         "fixed rule (aggressive: quarter-decay ratio)", "Ziegler & Nichols (1942), Trans. ASME 64:759", _zn_pi),
    Rule("zn-pid", "Ziegler-Nichols PID (step response)", ("fopdt", "ipdt"), "PID", {}, None,
         "fixed rule (aggressive: quarter-decay ratio)", "Ziegler & Nichols (1942), Trans. ASME 64:759", _zn_pid),
    Rule("lambda-pi", "Lambda tuning PI", ("fopdt", "ipdt"), "PI",
         {"kc": r"\frac{{{tau}}}{{{K}({lam} + {theta})}}", "ti": r"{tau}"},
         _LAMBDA, "λ from θ (fast) to 3τ (industrial default λ ≈ τ)",
         "Dahlin (1968); Bialkowski (1996), Control Handbook; O'Dwyer (2009), Handbook of PI and PID Tuning Rules",
         _lambda_pi, _theta_times(1.0)),
)}


def rules_for(model: ProcessModel) -> list[Rule]:
    """The rules that apply to ``model`` as it is, in registry order."""
    return [r for r in RULES.values() if r.applies_to(model)]


def default_lam(rule: Rule, model: ProcessModel) -> float | None:
    """A sensible default tuning parameter: the recommended minimum, or a third of the dominant lag."""
    if rule.parameter is None:
        return None
    floor = rule.lam_min(model) if rule.lam_min else 0.0
    if floor > 0:
        return max(floor, model.dead_time)
    scale = model.lags[0] if model.lags else 1.0
    return scale / 3


def tune(
    model: ProcessModel,
    rule: str = "imc-b",
    lam: float | None = None,
    order: int | None = None,
    n: float = DEFAULT_N,
) -> Tuning:
    """Apply a tuning rule.

    Parameters
    ----------
    model : ProcessModel
        The process model (reduce higher-order models first with :func:`imccore.half_rule`).
    rule : str
        A key of :data:`RULES`.
    lam : float, optional
        The rule's tuning parameter (lambda, or tau_c for SIMC); default :func:`default_lam`.
        Ignored by fixed rules (AMIGO, Ziegler-Nichols).
    order : int, optional
        IMC filter order for ``imc-maclaurin`` (1 to 10).
    n : float
        Derivative filter divisor for rules that give an ideal PID.

    Returns
    -------
    Tuning

    Raises
    ------
    ParameterError
        Unknown rule, a rule that does not apply to the model, or a tuning parameter out of range.
    """
    r = RULES[check_choice("rule", rule, tuple(RULES))]
    if not r.applies_to(model):
        raise ParameterError("rule", rule, f"applies to {'/'.join(r.models)} models, not {model.kind}")
    if order is not None:
        order = check_int("order", order, 1, 10)
    if r.parameter is None:
        lam = None
    elif lam is None:
        lam = default_lam(r, model)
    else:
        lam = check_range("lam" if r.parameter == _LAMBDA else "tau_c", lam, 0.0, 1e6, low_open=True)
    hard = r.lam_hard_min(model) if r.lam_hard_min else None
    if lam is not None and hard is not None and lam <= hard:
        raise ParameterError("lam", lam, f"must be > {hard:.4g} for {r.key}")
    pid = r.compute(model, lam, order, n)
    lam_min = r.lam_min(model) if r.lam_min and lam is not None else None
    warnings = []
    if lam is not None and lam_min is not None and lam < lam_min:
        warnings.append(f"{'λ' if r.parameter == _LAMBDA else 'τc'} = {lam:.4g} is below the recommended "
                        f"minimum {lam_min:.4g} ({r.guidance})")
    if r.key == "imc-maclaurin" and lam is not None:
        order = maclaurin_design(model, lam, order).order
    elif r.derivation is not None and lam is not None:
        order = r.derivation.order
    return Tuning(rule=r, model=model, pid=pid, lam=lam, lam_min=lam_min, order=order, warnings=tuple(warnings))


def design_for_row(rule: Rule, model: ProcessModel, lam: float) -> IMCDesign:
    """The IMC design that reproduces a Table 1 row (row D on the lumped model ``tau + theta/2``)."""
    d = rule.derivation
    if d is None:
        raise ParameterError("rule", rule.key, "has no IMC derivation")
    if d.lumped:
        from .models import FOPDT

        model = FOPDT(K=model.gain, tau=model.lags[0] + model.dead_time / 2, theta=model.dead_time)
    return design(model, lam, d.order, delay=d.delay, factorization=d.factorization)
