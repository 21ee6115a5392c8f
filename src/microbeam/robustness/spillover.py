"""Spillover: a controller designed on the one-mode model (eq. 4) acting on N-mode plants (eq. 3).

The controlled Lagrangian is derived for the one-mode truncation of eq. (3). On a
Rayleigh–Ritz plant with N > 1 modes the controller measures the first modal
coordinate and the hub angle (a modal filter,
:func:`microbeam.feedback.embed_coordinates`); the higher modes are neither
measured nor shaped. For each N this module reports the eigenvalues of the
linearised closed loop (nominal stability, largest real part, eigenvalue margin
``min(-Re lambda)`` and the least-damped pole), the critical relative changes of
one parameter (:func:`microbeam.robustness.critical_perturbations` on the N-mode
plant), and a short nonlinear simulation of the worst case (the N with the
smallest margin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from microbeam.closed_loop import Controller, linearize
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.integrate.options import DEFAULT_METHOD, SolverOptions
from microbeam.integrate.status import Status
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, check_uncertain_parameter
from microbeam.record import Record, quantity
from microbeam.robustness.critical import CriticalPerturbation, critical_perturbations
from microbeam.simulate import initial_state, simulate
from microbeam.verdict import envelope_ratio, nonlinear_stable

if TYPE_CHECKING:  # xarray loads when a dataset is built
    import xarray as xr

__all__ = ["SpilloverCase", "SpilloverResult", "WorstCaseResponse", "spillover"]


def _side(c: CriticalPerturbation | None) -> dict:
    if c is None:
        return {"delta": None, "crossing": None, "frequency_rad_s": None}
    return {"delta": c.delta, "crossing": c.crossing, "frequency_rad_s": c.frequency_rad_s}


@dataclass(frozen=True)
class SpilloverCase:
    """The one-mode controller on one N-mode plant.

    Attributes
    ----------
    n_modes : int
        Modes N of the plant.
    nominal_stable : bool
        All eigenvalues of the nominal closed loop have negative real part.
    max_real_rad_s : float
        Largest real part of the closed-loop eigenvalues [1/s].
    max_real_over_omega1 : float
        The same divided by the nominal omega_1 [-].
    margin_rad_s : float
        Eigenvalue margin ``min over eigenvalues of -Re lambda`` [1/s] (= -max_real_rad_s).
    least_damped_frequency_rad_s : float
        ``|Im lambda|`` of the eigenvalue with the largest real part [rad/s].
    least_damped_ratio : float
        Its damping ratio ``-Re lambda / |lambda|`` [-].
    lower, upper : CriticalPerturbation or None
        Critical relative changes of the parameter on this plant.
    """

    n_modes: int
    nominal_stable: bool
    max_real_rad_s: float
    max_real_over_omega1: float
    margin_rad_s: float
    least_damped_frequency_rad_s: float
    least_damped_ratio: float
    lower: CriticalPerturbation | None
    upper: CriticalPerturbation | None

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "n_modes": self.n_modes,
            "nominal_stable": self.nominal_stable,
            "max_real_rad_s": self.max_real_rad_s,
            "max_real_over_omega1": self.max_real_over_omega1,
            "margin_rad_s": self.margin_rad_s,
            "least_damped_frequency_rad_s": self.least_damped_frequency_rad_s,
            "least_damped_ratio": self.least_damped_ratio,
            "critical_lower": _side(self.lower)["delta"],
            "critical_upper": _side(self.upper)["delta"],
            "crossing_lower": _side(self.lower)["crossing"],
            "crossing_upper": _side(self.upper)["crossing"],
            "frequency_lower_rad_s": _side(self.lower)["frequency_rad_s"],
            "frequency_upper_rad_s": _side(self.upper)["frequency_rad_s"],
        }


@dataclass(frozen=True, repr=False)
class WorstCaseResponse(Record):
    """Nonlinear response of the worst-case plant from the paper's initial condition.

    Attributes
    ----------
    n_modes : int
        Modes N of the simulated plant.
    status : Status
        Outcome of :func:`microbeam.simulate.simulate` (its label in :meth:`to_dict`).
    t_end_s : float
        Requested horizon [s].
    t_final_s : float
        Time reached [s].
    peak_q_f_m : tuple of float
        ``max |q_r|`` over the run for each mode r [m].
    q_f_envelope_last_m : tuple of float
        ``max |q_r|`` over the last tenth of the run for each mode r [m].
    tip_envelope_first_m, tip_envelope_last_m : float
        ``max |w(L)|`` over the first and the last tenth of the run [m].
    decay_ratio : float
        ``tip_envelope_last_m / tip_envelope_first_m`` [-] (< 1: the response decays).
    peak_tau_N_m : float
        ``max |tau|`` [N m].
    energy_ratio : float
        Final over initial value of the controller's energy function [-].
    dataset : xarray.Dataset
        The simulation (not part of :meth:`to_dict`).
    """

    n_modes: int = quantity("count", "modes N of the simulated plant")
    status: Status = quantity("", "outcome of the simulation")
    t_end_s: float = quantity("s", "requested horizon")
    t_final_s: float = quantity("s", "time reached")
    peak_q_f_m: tuple[float, ...] = quantity("m", "max |q_r| over the run, per mode")
    q_f_envelope_last_m: tuple[float, ...] = quantity("m", "max |q_r| over the last tenth, per mode")
    tip_envelope_first_m: float = quantity("m", "max |w(L)| over the first tenth")
    tip_envelope_last_m: float = quantity("m", "max |w(L)| over the last tenth")
    decay_ratio: float = quantity("1", "last over first tip envelope (< 1: the response decays)")
    peak_tau_N_m: float = quantity("N m", "max |tau|")
    energy_ratio: float = quantity("1", "final over initial value of the controller's energy function")
    dataset: xr.Dataset = quantity(serialise=False, repr=False)

    @property
    def stable(self) -> bool:
        """The nonlinear verdict (:func:`microbeam.verdict.nonlinear_stable`): reached the horizon and
        :attr:`decay_ratio` < 1."""
        return nonlinear_stable(self.status, self.decay_ratio)


@dataclass(frozen=True)
class SpilloverResult:
    """Result of :func:`spillover`.

    Attributes
    ----------
    param : str
        Parameter whose critical changes were computed.
    delta_range : tuple of float
        Range searched.
    controller : dict
        ``controller.describe()``.
    omega1_rad_s : float
        First locked-hub frequency of the design model [rad/s].
    cases : tuple of SpilloverCase
        One per N, increasing.
    worst_n_modes : int
        N with the smallest eigenvalue margin.
    response : WorstCaseResponse or None
        Simulation of the worst case (None if not requested).
    """

    param: str
    delta_range: tuple[float, float]
    controller: dict
    omega1_rad_s: float
    cases: tuple[SpilloverCase, ...]
    worst_n_modes: int
    response: WorstCaseResponse | None

    def case(self, n_modes: int) -> SpilloverCase:
        """The case of one plant mode count.

        Parameters
        ----------
        n_modes : int
            Modes N of the plant.

        Returns
        -------
        SpilloverCase
            Its row.
        """
        for c in self.cases:
            if c.n_modes == n_modes:
                return c
        raise ParameterError(
            f"No spillover case with n_modes = {n_modes!r}; available: {[c.n_modes for c in self.cases]}."
        )

    def plot(self, fig=None):
        """Draw the margin, the critical changes and the worst-case response per N
        (:func:`microbeam.figures.uncertainty.plot_spillover`).

        Parameters
        ----------
        fig : matplotlib.figure.Figure, optional
            Figure to draw on; default a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        from microbeam.figures.uncertainty import plot_spillover

        return plot_spillover(self, fig)

    def to_dict(self) -> dict:
        """JSON-friendly dict with one entry per N and the worst-case response."""
        return {
            "param": self.param,
            "delta_range": list(self.delta_range),
            "controller": self.controller,
            "omega1_rad_s": self.omega1_rad_s,
            "cases": [c.to_dict() for c in self.cases],
            "worst_n_modes": self.worst_n_modes,
            "worst_response": None if self.response is None else self.response.to_dict(),
        }


def _worst_response(model: HubBeamModel, controller: Controller, n_modes: int, t_end: float,
                    method: str, n_save: int, q_f: float) -> WorstCaseResponse:
    plant = Plant.from_model(model, n_modes)
    ds = simulate(plant, controller, initial_state(plant, q_f=q_f), t_end,
                  options=SolverOptions(method=method), n_save=n_save)
    tip = np.abs(ds["tip_deflection"].values)
    k = max(1, tip.size // 10)
    first, last = float(tip[:k].max()), float(tip[-k:].max())
    e = ds["energy"].values
    return WorstCaseResponse(
        n_modes=n_modes,
        status=Status.of(ds),
        t_end_s=float(t_end),
        t_final_s=float(ds.attrs["t_final_s"]),
        peak_q_f_m=tuple(float(x) for x in np.abs(ds["q_f"].values).max(axis=0)),
        q_f_envelope_last_m=tuple(float(x) for x in np.abs(ds["q_f"].values[-k:]).max(axis=0)),
        tip_envelope_first_m=first,
        tip_envelope_last_m=last,
        decay_ratio=envelope_ratio(tip),
        peak_tau_N_m=float(np.abs(ds["tau"].values).max()),
        energy_ratio=float(e[-1] / e[0]) if e[0] != 0 else float("nan"),
        dataset=ds,
    )


@filldoc
def spillover(
    model: HubBeamModel,
    controller: Controller,
    *,
    max_modes: int = 8,
    min_modes: int = 1,
    name: str = "length",
    delta_range: tuple[float, float] = (-0.5, 0.5),
    n_grid: int = 101,
    xtol: float = 1e-6,
    simulate_worst: bool = True,
    t_end: float = 2e-3,
    method: str = DEFAULT_METHOD,
    n_save: int = 2001,
    q_f: float = 1e-7,
) -> SpilloverResult:
    """Apply a controller designed on the one-mode model to plants with N = min_modes..max_modes.

    Parameters
    ----------
    model : HubBeamModel
        Design model the controller was built on (one mode for the CL, eq. 4).
    controller : Controller
        The controller (kept fixed).
    max_modes, min_modes : int
        Range of plant mode counts N (``model.n_modes <= min_modes <= max_modes``).
    name : str
        Parameter whose critical relative changes are computed for every N.
    {delta_range}
    n_grid : int
        Bracketing grid of the critical search.
    xtol : float
        Tolerance of the critical deltas [-].
    simulate_worst : bool
        Simulate the plant with the smallest eigenvalue margin.
    t_end : float
        Horizon of that simulation [s].
    method : str
        Integration method (:data:`microbeam.simulate.METHODS`).
    n_save : int
        Output samples of the simulation.
    q_f : float
        Initial first-mode deflection [m] (the paper's section 5 value by default).

    Returns
    -------
    SpilloverResult
        One :class:`SpilloverCase` per N, the worst N and its nonlinear response.
    """
    for what, v in (("max_modes", max_modes), ("min_modes", min_modes)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            raise ParameterError(f"{what} = {v!r} must be an integer number of modes.")
    if not model.n_modes <= min_modes <= max_modes:
        raise ParameterError(
            f"Plant mode counts {min_modes}..{max_modes} must satisfy {model.n_modes} (the design "
            f"model's N) <= min_modes <= max_modes; e.g. min_modes=1, max_modes=8."
        )
    check_uncertain_parameter(name, model)
    if not (math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end = {t_end!r} s must be finite and > 0, e.g. 2e-3.")
    w1 = float(model.omega1)
    cases = []
    for n in range(int(min_modes), int(max_modes) + 1):
        lin = linearize(Plant.from_model(model, n), controller)
        ev = lin.eigenvalues[0]
        res = critical_perturbations(model, controller, name, delta_range=delta_range, n_grid=n_grid,
                                     xtol=xtol, n_modes=n)
        cases.append(SpilloverCase(
            n_modes=n,
            nominal_stable=bool(lin.max_real < 0),
            max_real_rad_s=float(ev.real),
            max_real_over_omega1=float(ev.real / w1),
            margin_rad_s=float(-ev.real),
            least_damped_frequency_rad_s=float(abs(ev.imag)),
            least_damped_ratio=float(-ev.real / abs(ev)) if ev != 0 else float("nan"),
            lower=res.lower,
            upper=res.upper,
        ))
    worst = max(cases, key=lambda c: c.max_real_rad_s).n_modes
    response = (_worst_response(model, controller, worst, float(t_end), method, n_save, q_f)
                if simulate_worst else None)
    return SpilloverResult(
        param=name,
        delta_range=(float(delta_range[0]), float(delta_range[1])),
        controller=controller.describe(),
        omega1_rad_s=w1,
        cases=tuple(cases),
        worst_n_modes=worst,
        response=response,
    )
