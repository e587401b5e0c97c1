"""One complete analysis of a tuned loop: what the dashboard shows after every change.

The tuned PID loop and the ideal IMC structure (exact internal model with its dead time) are
simulated on the *plant*, which may differ from the model the rule was applied to (model-plant
mismatch in K, tau, theta, or the higher-order process behind a half-rule reduction).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .errors import check_range
from .frequency import FrequencyData, Margins, frequency_analysis
from .imc import IMCDesign, design
from .lti import Rational
from .models import ProcessModel
from .rules import Tuning, default_lam
from .simulate import DEFAULT_GD_TAU, KINDS, Response, paired_responses


@dataclass(frozen=True)
class Analysis:
    """Responses, frequency data and margins of one tuned loop.

    Attributes
    ----------
    tuning : Tuning
    plant : ProcessModel
        The process simulated (model, mismatch applied, or the original higher-order process).
    controller : Rational
        The exact controller transfer function in the loop.
    feedback : dict of str to Response
        The PID loop's ``setpoint``, ``load`` and ``output`` responses.
    imc : dict of str to Response
        The IMC structure's responses (exact internal model) for the same kinds and horizons.
    imc_design : IMCDesign
        The ideal IMC design simulated (``delay="exact"``, proper ``q``).
    frequency : FrequencyData
    margins : Margins
    disturbance : Rational
        The output-disturbance model ``Gd``.
    """

    tuning: Tuning
    plant: ProcessModel
    controller: Rational
    feedback: dict[str, Response]
    imc: dict[str, Response]
    imc_design: IMCDesign
    frequency: FrequencyData
    margins: Margins
    disturbance: Rational

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: ``tuning``, ``margins``, and per kind the PID loop's metrics; ``imc`` likewise."""
        out: dict[str, Any] = {"tuning": self.tuning.as_dict(), "margins": self.margins.as_dict(),
                               "plant": self.plant.params()}
        for kind, resp in self.feedback.items():
            out[kind] = resp.metrics.as_dict()
        out["imc"] = {kind: resp.metrics.as_dict() for kind, resp in self.imc.items()}
        return out


def ideal_imc(model: ProcessModel, lam: float, order: int | None = None) -> IMCDesign:
    """The IMC controller with the exact dead time and the smallest filter order that makes ``q`` proper."""
    probe = design(model, lam, 2 if model.integrating else 1, delay="exact", factorization="plain")
    needed = max(probe.p_minus.relative_degree, 2 if model.integrating else 1)
    n = max(order or 1, needed)
    return probe if n == probe.order else design(model, lam, n, delay="exact", factorization="plain")


def analyze(
    tuning: Tuning,
    plant: ProcessModel | None = None,
    *,
    gd_tau: float = DEFAULT_GD_TAU,
    t_final: float | None = None,
    n_points: int = 1000,
    kinds: tuple[str, ...] = KINDS,
    imc_order: int | None = None,
) -> Analysis:
    """Simulate and analyse the tuned loop on ``plant`` (default: the tuning's model).

    Parameters
    ----------
    tuning : Tuning
        From :func:`imccore.tune`.
    plant : ProcessModel, optional
        The real process; defaults to ``tuning.model`` (no mismatch).
    gd_tau : float
        Time constant of the output-disturbance model ``Gd = 1/(gd_tau s + 1)`` (the seed's 30).
    t_final : float, optional
        Horizon of every response; automatic from the dynamics when omitted.
    n_points : int
        Resolution of each response.
    kinds : tuple of str
        Which responses to compute.
    imc_order : int, optional
        Filter order of the ideal IMC controller (at least what makes ``q`` proper).
    """
    gd_tau = check_range("gd_tau", gd_tau, 1e-6, 1e6)
    if t_final is not None:
        t_final = check_range("t_final", t_final, 0.0, 1e7, low_open=True)
    plant = tuning.model if plant is None else plant
    controller = tuning.pid.rational()
    disturbance = Rational.of([1.0], [gd_tau, 1.0])
    lam = tuning.lam if tuning.lam is not None else default_lam_for_imc(tuning)
    imc_design = ideal_imc(tuning.model, lam, imc_order or tuning.order)
    # The IMC structure on the PID loop's horizons (and, without mismatch, on its grids).
    feedback, imc = paired_responses(plant, controller, tuning.model, imc_design.q, disturbance=disturbance,
                                     kinds=kinds, t_final=t_final, n_points=n_points)
    frequency, loop_margins = frequency_analysis(plant, controller)
    return Analysis(
        tuning=tuning, plant=plant, controller=controller, feedback=feedback, imc=imc, imc_design=imc_design,
        frequency=frequency, margins=loop_margins, disturbance=disturbance,
    )


def default_lam_for_imc(tuning: Tuning) -> float:
    """lambda for the IMC comparison of a fixed rule (AMIGO, Ziegler-Nichols): the IMC default."""
    from .rules import RULES

    lam = default_lam(RULES["imc-maclaurin"], tuning.model)
    return lam if lam is not None else 1.0
