"""The result of :func:`microbeam.control.tune.search.tune` (frozen; JSON of ``microbeam tune``)."""

from __future__ import annotations

from dataclasses import dataclass

from microbeam.control.certificate import GainCheck
from microbeam.control.tune.hardware import certified_on
from microbeam.control.tune.objective import TuneObjective
from microbeam.control.tune.set_certificate import Certificate
from microbeam.control.tune.space import GainSpace
from microbeam.control.tune.uncertainty import UncertaintySet
from microbeam.display import HtmlRepr
from microbeam.docstrings import filldoc
from microbeam.model.plant import Plant

__all__ = ["TuneResult"]


@dataclass(frozen=True, eq=False)
class TuneResult(HtmlRepr):
    """Result of :func:`~microbeam.control.tune.search.tune` (frozen; :meth:`to_dict` is its JSON).

    Attributes
    ----------
    gains : Gains or NModeGains
        The tuned normalised gains.
    controller : Controller
        The controller they give on the design model.
    check : GainCheck
        Eqs. (22)-(26) (or their N-mode form) for the tuned gains.
    certificate : Certificate
        The certificate over :attr:`certified_set`.
    uncertainty : UncertaintySet
        The set given (the largest set of the size objective).
    certified_set : UncertaintySet
        The set certified (``set_scale`` times :attr:`uncertainty` for the size objective).
    set_scale : float or None
        Scale r of the certified set (size objective).
    objective : TuneObjective
        Objective and constraints.
    space : GainSpace
        The searched box of gains.
    plant : Plant
        Nominal plant.
    search : dict
        Search summary: objective value, worst decay on the search points, generations, message.
    nominal_peak_torque : float
        ``max |tau|`` of the nominal nonlinear response from ``objective.initial_deflection`` [N m].
    feasible : bool
        The gains satisfy eq. (26) and every constraint of :attr:`constraints`.
    constraints : dict
        Each constraint of the objective on the final design: ``limit``, ``value`` (the torque from
        :func:`microbeam.simulate.simulate`, the damping ratio over the certificate's points) and
        ``holds``.
    defaults : dict or None
        The paper's default gains (one-mode CL) certified on the same set.
    evaluations : int
        Candidate gain vectors evaluated.
    linearisations : int
        Closed loops linearised (search and certificates).
    seconds : float
        Wall time [s].
    seed : int
        Seed of the search.
    proof : dict or None
        The rigorous proof of the design over :attr:`certified_set`
        (:func:`~microbeam.control.tune.proof.prove_design`); None with ``proof=False``.
    sampled : dict or None
        With ``objective.sample_rate_hz``: the certificate of the sampled loop at that rate with its
        delay over :attr:`certified_set`
        (:func:`~microbeam.control.tune.sampled.sampled_certificate`); its worst decay is then the
        result's ``worst_case_decay_rate_1_s`` (the loop the design will drive).
    margins : dict or None
        Gain, phase, disk and delay margins of the design at the plant input on the nominal plant
        (:func:`~microbeam.control.margins.stability_margins`; sampled at ``sample_rate_hz`` with
        its delay when tuned so, else continuous).
    """

    gains: object
    controller: object
    check: GainCheck
    certificate: Certificate
    uncertainty: UncertaintySet
    certified_set: UncertaintySet
    set_scale: float | None
    objective: TuneObjective
    space: GainSpace
    plant: Plant
    search: dict
    nominal_peak_torque: float
    feasible: bool
    constraints: dict
    defaults: dict | None
    evaluations: int
    linearisations: int
    seconds: float
    seed: int
    proof: dict | None = None
    sampled: dict | None = None
    margins: dict | None = None

    @property
    def worst_case_decay_rate(self) -> float:
        """Certified worst-case decay rate over the certified set [1/s] (of the sampled loop if tuned so)."""
        if self.sampled is not None:
            return float(self.sampled["worst_case_decay_rate_1_s"])
        return self.certificate.worst_case_decay_rate

    def to_dict(self) -> dict:
        """JSON-friendly dict (the keys of ``microbeam tune --json``)."""
        cert = self.certificate
        design = self.controller.model
        return {
            "family": self.space.family,
            "gains": self.gains.to_dict(),
            "gains_si": self.controller.gains_si.to_dict(),
            "worst_case_decay_rate_1_s": self.worst_case_decay_rate,
            "worst_case_point": (cert.worst_case_point if self.sampled is None
                                 else self.sampled["worst_case_point"]),
            "certified_on": certified_on(self.plant, self.sampled),
            "converged": self.search.get("converged"),
            "optimality": self.search.get("optimality"),
            "nonlinear_confirmation": None if cert.nonlinear is None else cert.nonlinear.to_dict(),
            "conditions": [c.to_dict() for c in self.check.conditions],
            "gains_valid": self.check.valid,
            "feasible": self.feasible,
            "constraints": self.constraints,
            "evaluations": self.evaluations,
            "linearisations": self.linearisations,
            "seconds": self.seconds,
            "seed": self.seed,
            "objective": self.objective.to_dict(),
            "uncertainty": self.uncertainty.to_dict(),
            "certified_set": self.certified_set.to_dict(),
            "set_scale": self.set_scale,
            "certificate": cert.to_dict(),
            "nominal_decay_rate_1_s": cert.nominal_decay_rate,
            "nominal_peak_torque_N_m": self.nominal_peak_torque,
            "margins": self.margins,
            "search": self.search,
            "search_space": self.space.to_dict(),
            "n_modes_plant": self.plant.n_modes,
            "n_modes_design": design.n_modes,
            "theory": design.theory,
            "omega1_rad_s": design.omega1,
            "defaults": self.defaults,
            "describe": self.controller.describe(),
            **({} if self.proof is None else {"proof": self.proof}),
            **({} if self.sampled is None else {
                "sampled_certificate": self.sampled,
                "continuous_worst_case_decay_rate_1_s": cert.worst_case_decay_rate}),
        }

    @filldoc
    def plot(self, ax=None):
        """Draw the certified decay rate over the set (:func:`microbeam.figures.plot_certificate`).

        {section_plot_ax}
        """
        return self.certificate.plot(ax)
