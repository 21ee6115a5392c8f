"""Designs compared at an equal torque budget: peak torque, margins, worst-case decay, minimum sample rate.

A controller that decays faster because it pushes harder proves nothing; a fair comparison gives
every design the same actuator. :func:`lqr_at_peak_torque` chooses the LQR input weight ``r``
(:func:`~microbeam.control.baselines.design_lqr`) so that the peak torque of its nonlinear response
from the same initial condition equals a given budget (Brent's method on ``log r``; the peak torque
falls monotonically as ``r`` grows). :func:`compare_at_equal_budget` then reports, per design,

* ``peak_torque_N_m``: peak ``|tau|`` of the nonlinear response from ``q_1(0) = initial_deflection``
  (:func:`~microbeam.control.tune.scores.nominal_peak_torque`);
* ``margins``: gain, phase, disk and delay margins at the plant input
  (:func:`~microbeam.control.margins.stability_margins`, continuous);
* ``worst_case_decay_rate_1_s``: the worst decay rate over the uncertainty set on the plant
  (:func:`~microbeam.control.tune.set_certificate.certify`, linearised, eqs. 27-28);
* ``min_sample_rate_hz``: the minimum stable sample rate with the given computation delay
  (:func:`~microbeam.implement.rates.min_sample_rate`),

and :meth:`BudgetComparison.verdicts` says plainly on which rows another design beats the reference.

Robust-control design: a mixed-sensitivity H-infinity controller (python-control ``mixsyn``, slycot)
is a dynamic output-feedback law, which the package's controllers (static state feedback, eq. 15)
cannot carry; it is not built here. The LQR at equal peak torque is the baseline.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from microbeam.closed_loop import Controller
from microbeam.control.baselines import LQR, design_lqr
from microbeam.control.margins import StabilityMargins, stability_margins
from microbeam.control.nmode.compare import check_designs
from microbeam.control.tune.scores import nominal_peak_torque
from microbeam.control.tune.uncertainty import UncertaintySet
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant

__all__ = ["BudgetComparison", "BudgetRow", "compare_at_equal_budget", "lqr_at_peak_torque"]

LOG10_R_RANGE = (-10.0, 10.0)


def lqr_at_peak_torque(
    plant: Plant,
    peak_torque: float,
    *,
    model: HubBeamModel | None = None,
    state_weights=None,
    initial_deflection: float = 1e-7,
    torque_periods: float = 3.0,
    rtol: float = 1e-6,
) -> LQR:
    """The LQR whose nonlinear response from ``q_1(0)`` has the given peak torque.

    Parameters
    ----------
    plant : Plant
        The plant the torque is measured on.
    peak_torque : float
        Budget [N m] (> 0), e.g. the peak torque of the controlled Lagrangian it is compared with.
    model : HubBeamModel, optional
        Design model of the LQR; default the plant's model.
    state_weights : array_like, optional
        Diagonal of Q (:func:`~microbeam.control.baselines.design_lqr`); default all ones.
    initial_deflection : float
        First modal coordinate q_1(0) [m] of the response.
    torque_periods : float
        Its horizon in periods of the plant's first locked mode.
    rtol : float
        Relative tolerance on the peak torque.

    Returns
    -------
    LQR
        The design (its ``input_weight`` is the ``r`` found).
    """
    if not isinstance(plant, Plant):
        raise ParameterError(f"plant must be a microbeam.Plant, got {type(plant).__name__}.")
    budget = float(peak_torque)
    if not (math.isfinite(budget) and budget > 0):
        raise ParameterError(f"peak_torque = {peak_torque!r} N m must be finite and > 0, e.g. 1e-10.")
    design = plant.model if model is None else model

    def make(log_r: float) -> LQR:
        return design_lqr(design, state_weights=state_weights, input_weight=10.0**log_r)

    def gap(log_r: float) -> float:
        return math.log(nominal_peak_torque(plant, make(log_r), initial_deflection, torque_periods) / budget)

    def safe_gap(log_r: float) -> float | None:  # None: the Riccati equation is too ill-conditioned there
        try:
            return gap(log_r)
        except (ValueError, np.linalg.LinAlgError):
            return None

    # bracket the budget by decades from r = 1 (the peak torque falls as r grows), within LOG10_R_RANGE
    lo = hi = 0.0
    g_lo = g_hi = safe_gap(0.0)
    while g_hi is not None and g_hi > 0 and hi < LOG10_R_RANGE[1]:
        lo, g_lo, hi = hi, g_hi, hi + 1.0
        g_hi = safe_gap(hi)
    while g_lo is not None and g_lo < 0 and lo > LOG10_R_RANGE[0]:
        hi, g_hi, lo = lo, g_lo, lo - 1.0
        g_lo = safe_gap(lo)
    if g_lo is None or g_hi is None or not (g_lo >= 0 >= g_hi):
        raise ParameterError(
            f"no LQR input weight r in 1e{LOG10_R_RANGE[0]:g}..1e{LOG10_R_RANGE[1]:g} (where its Riccati "
            f"equation can be solved) gives the peak torque {budget:.4g} N m; choose another budget."
        )
    if g_lo == 0 or g_hi == 0:
        return make(lo if g_lo == 0 else hi)
    return make(brentq(gap, lo, hi, rtol=rtol * 1e-2, xtol=rtol))


@dataclass(frozen=True)
class BudgetRow:
    """One design of :func:`compare_at_equal_budget`.

    Attributes
    ----------
    name : str
        Label.
    peak_torque_N_m : float
        Peak torque of the nonlinear response [N m].
    margins : StabilityMargins
        Margins at the plant input (continuous).
    worst_case_decay_rate_1_s : float
        Worst decay rate over the set [1/s] (< 0: unstable somewhere in the set).
    worst_case_point : dict
        Where it occurs (relative changes).
    min_sample_rate_hz : float or None
        Minimum stable sample rate [Hz] with the comparison's delay (None: no rate is stable).
    """

    name: str
    peak_torque_N_m: float
    margins: StabilityMargins
    worst_case_decay_rate_1_s: float
    worst_case_point: dict
    min_sample_rate_hz: float | None

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "name": self.name,
            "peak_torque_N_m": self.peak_torque_N_m,
            "margins": self.margins.to_dict(),
            "worst_case_decay_rate_1_s": self.worst_case_decay_rate_1_s,
            "worst_case_point": dict(self.worst_case_point),
            "min_sample_rate_hz": self.min_sample_rate_hz,
        }


#: Rows of the comparison: (key, label, larger is better, value of a row).
_CRITERIA = (
    ("worst_case_decay_rate_1_s", "worst-case decay rate over the set", True,
     lambda r: r.worst_case_decay_rate_1_s),
    ("disk_margin", "disk margin", True, lambda r: r.margins.disk_margin),
    ("delay_margin_s", "delay margin", True, lambda r: r.margins.delay_margin_s),
    ("min_sample_rate_hz", "minimum sample rate", False,
     lambda r: math.inf if r.min_sample_rate_hz is None else r.min_sample_rate_hz),
)


@dataclass(frozen=True)
class BudgetComparison:
    """Result of :func:`compare_at_equal_budget`.

    Attributes
    ----------
    reference : str
        The design the budget was taken from.
    rows : tuple of BudgetRow
        One per design (the reference first).
    uncertainty : UncertaintySet
        The set of the worst-case decay.
    plant : dict
        The plant's description (modes, kinetics, nonlinearity).
    delay_samples : float
        Computation delay of the minimum sample rates [samples].
    initial_deflection : float
        q_1(0) of the peak torques [m].
    """

    reference: str
    rows: tuple[BudgetRow, ...]
    uncertainty: UncertaintySet
    plant: dict
    delay_samples: float
    initial_deflection: float

    def row(self, name: str) -> BudgetRow:
        """The row of one design.

        Parameters
        ----------
        name : str
            Its label.

        Returns
        -------
        BudgetRow
            The row.
        """
        for r in self.rows:
            if r.name == name:
                return r
        raise ParameterError(f"no design {name!r}; the designs are {', '.join(r.name for r in self.rows)}.")

    def verdicts(self) -> list[str]:
        """Plain sentences: every criterion on which another design beats the reference."""
        ref = self.row(self.reference)
        out = []
        for _, label, larger, value in _CRITERIA:
            for r in self.rows:
                if r.name == self.reference:
                    continue
                a, b = value(r), value(ref)
                if (a > b) if larger else (a < b):
                    out.append(f"{r.name} beats {self.reference} on the {label}: {a:.4g} against {b:.4g}.")
        return out

    def to_dict(self) -> dict:
        """JSON-friendly dict: the rows, the set, the plant and the verdicts."""
        return {
            "reference": self.reference,
            "uncertainty": self.uncertainty.to_dict(),
            "plant": dict(self.plant),
            "delay_samples": self.delay_samples,
            "initial_deflection_m": self.initial_deflection,
            "designs": [r.to_dict() for r in self.rows],
            "verdicts": self.verdicts(),
        }


def compare_at_equal_budget(
    plant: Plant,
    designs: dict[str, Controller],
    uncertainty: UncertaintySet,
    *,
    reference: str | None = None,
    add_lqr: bool = True,
    delay_samples: float = 0.0,
    initial_deflection: float = 1e-7,
    torque_periods: float = 3.0,
    n_grid: int | None = None,
) -> BudgetComparison:
    """Compare designs on one plant with the reference design's peak torque as the budget.

    Parameters
    ----------
    plant : Plant
        The plant (its modes, kinetics and nonlinearity are those of every row).
    designs : dict
        Label -> controller; the reference first unless ``reference`` names it.
    uncertainty : UncertaintySet
        Set of relative parameter changes for the worst-case decay.
    reference : str, optional
        The design whose peak torque is the budget; default the first.
    add_lqr : bool
        Add ``"lqr"``: the LQR at the reference's peak torque (:func:`lqr_at_peak_torque`).
    delay_samples : float
        Computation delay of the minimum sample rates [samples].
    initial_deflection : float
        q_1(0) of every peak torque [m].
    torque_periods : float
        Horizon of the torque responses, in periods of the first locked mode.
    n_grid : int, optional
        Grid points per axis of the certificate (:func:`~microbeam.control.tune.set_certificate.certify`).

    Returns
    -------
    BudgetComparison
        One row per design.
    """
    from microbeam.control.tune.set_certificate import certify
    from microbeam.implement.implementation import Implementation
    from microbeam.implement.rates import min_sample_rate

    check_designs(plant, designs)
    if not isinstance(uncertainty, UncertaintySet):
        raise ParameterError(
            f"uncertainty must be an UncertaintySet, got {type(uncertainty).__name__}; "
            "build one with parse_uncertainty('length=-0.1:0.1')."
        )
    ref = next(iter(designs)) if reference is None else reference
    if ref not in designs:
        raise ParameterError(f"reference {ref!r} is not one of the designs {', '.join(designs)}.")
    if add_lqr and "lqr" in designs:
        raise ParameterError("designs already has a 'lqr' entry; rename it or pass add_lqr=False.")
    budget = nominal_peak_torque(plant, designs[ref], initial_deflection, torque_periods)
    all_designs = {ref: designs[ref], **{k: v for k, v in designs.items() if k != ref}}
    if add_lqr:
        all_designs["lqr"] = lqr_at_peak_torque(
            plant, budget, initial_deflection=initial_deflection, torque_periods=torque_periods
        )
    impl = Implementation(rate_hz=1e6, delay_samples=delay_samples)
    rows = []
    for name, ctrl in all_designs.items():
        cert = certify(ctrl, plant, uncertainty, n_grid=n_grid, confirm=False)
        rate = min_sample_rate(plant, ctrl, impl)
        peak = budget if name == ref else nominal_peak_torque(plant, ctrl, initial_deflection, torque_periods)
        rows.append(
            BudgetRow(
                name=name,
                peak_torque_N_m=peak,
                margins=stability_margins(plant, ctrl),
                worst_case_decay_rate_1_s=cert.worst_case_decay_rate,
                worst_case_point=cert.worst_case_point,
                min_sample_rate_hz=rate.rate_hz,
            )
        )
    m = plant.model
    return BudgetComparison(
        reference=ref,
        rows=tuple(rows),
        uncertainty=uncertainty,
        plant={"n_modes": plant.n_modes, "kinetics": m.kinetics, "nonlinearity": m.nonlinearity},
        delay_samples=float(delay_samples),
        initial_deflection=float(initial_deflection),
    )
