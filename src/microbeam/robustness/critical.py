"""Critical perturbations of a fixed-gain closed loop (section 4, eqs. 27–28; section 5, Figure 4).

The plant is re-derived at a perturbed parameter value ``p = p0 (1 + delta)``
(eq. 28, :meth:`microbeam.model.plant.Plant.with_changes`) while the controller stays
designed on the nominal model. Stability of the fixed-gain closed loop is decided by
the eigenvalues of its linearisation (:func:`microbeam.closed_loop.linearize`,
evaluated for the whole grid of deltas at once); the critical deltas are the nearest
zeros of the largest real part on either side of 0, found by bracketing on the grid
and Brent's method. The paper's own test, eq. (34), is evaluated beside it
(:mod:`microbeam.robustness.paper_condition`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from microbeam.closed_loop import Controller, check_design_pair, linearize
from microbeam.control.lagrangian import ControlledLagrangian
from microbeam.display import HtmlRepr
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, check_uncertain_parameter
from microbeam.robustness.paper_condition import paper_condition
from microbeam.robustness.ranges import check_delta_range
from microbeam.roots import brentq

__all__ = [
    "MARGINAL_TOL",
    "CriticalPerturbation",
    "RobustnessResult",
    "check_design_pair",
    "critical_perturbations",
    "max_real_part",
    "nearest_crossings",
    "perturbed_plant",
]

#: ``|max Re(lambda)| / omega_1`` at or below this is *marginal* (a centre to round-off, e.g.
#: omegabar = 0): neither asymptotically stable nor unstable, and no critical search is made.
MARGINAL_TOL = 1e-9


def perturbed_plant(model: HubBeamModel, name: str, delta: ArrayLike, n_modes: int | None = None, *,
                    plant: Plant | None = None) -> Plant:
    """Plant(s) re-derived with ``name`` changed by ``delta`` (eq. 28), N modes (default: the model's).

    Parameters
    ----------
    model : HubBeamModel
        Nominal model (device and theory).
    name : str
        Parameter name.
    delta : float or array_like
        Relative change(s) [-]; an array gives a batch of plants.
    n_modes : int, optional
        Modes of the plant.
    plant : Plant, optional
        The nominal plant to perturb instead of ``model`` itself (e.g. a high-fidelity plant with
        other kinetics, nonlinearity or mode count than the design model).

    Returns
    -------
    Plant
        The perturbed plant(s).
    """
    base = plant if plant is not None else Plant.from_model(model, n_modes)
    return base.with_changes({name: delta})


@filldoc
def max_real_part(
    model: HubBeamModel, controller: Controller, name: str, delta: ArrayLike, *, n_modes: int | None = None,
    plant: Plant | None = None,
) -> tuple[Any, Any]:
    """Largest real part of the closed-loop eigenvalues for one perturbation or a grid of them.

    Parameters
    ----------
    model : HubBeamModel
        Nominal (design) model.
    {controller_fixed}
    {param_name}
    delta : float or array_like
        Relative change(s) [-].
    {n_modes_plant}
    plant : Plant, optional
        Nominal plant to perturb (default ``model`` with ``n_modes`` modes).

    Returns
    -------
    tuple
        ``(max real part / omega_1, eigenvalue [1/s])``: the real part normalised by the
        nominal first frequency, and the eigenvalue that attains it (arrays for a grid).
    """
    check_design_pair(model, controller)
    ev = linearize(perturbed_plant(model, name, delta, n_modes, plant=plant), controller).eigenvalues[..., 0]
    mr = ev.real / abs(model.omega1)
    if np.ndim(ev) == 0:
        return float(mr), complex(ev)
    return mr, ev


@dataclass(frozen=True)
class CriticalPerturbation:
    """Where the fixed-gain closed loop loses stability on one side of delta = 0.

    Attributes
    ----------
    delta : float
        Critical relative change [-] (to ``xtol``).
    crossing : str
        ``"hopf"`` (a complex pair crosses: flutter) or ``"divergence"`` (a real eigenvalue).
    frequency_rad_s : float
        Imaginary part of the crossing eigenvalue [rad/s] (0 for divergence).
    """

    delta: float
    crossing: str
    frequency_rad_s: float

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {"delta": self.delta, "crossing": self.crossing, "frequency_rad_s": self.frequency_rad_s}


def _crossing(model, controller, name, a, b, fa, xtol, n_modes, plant) -> CriticalPerturbation:
    def f(d):
        return max_real_part(model, controller, name, d, n_modes=n_modes, plant=plant)[0]

    f_a, f_b = f(a), f(b)
    if f_a * f_b > 0:  # the grid's sign change is within round-off of zero: take the nearer end
        root = a if abs(f_a) < abs(f_b) else b
    else:
        root = brentq(f, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps)
    # classify with the eigenvalue just on the unstable side of the root
    unstable_side = b if fa < 0 else a
    probe = root + math.copysign(min(xtol, abs(unstable_side - root)), unstable_side - root)
    _, ev = max_real_part(model, controller, name, probe, n_modes=n_modes, plant=plant)
    hopf = abs(ev.imag) > 1e-6 * abs(model.omega1)
    return CriticalPerturbation(delta=float(root), crossing="hopf" if hopf else "divergence",
                                frequency_rad_s=float(abs(ev.imag)) if hopf else 0.0)


@filldoc
def nearest_crossings(
    model: HubBeamModel,
    controller: Controller,
    name: str,
    deltas: np.ndarray,
    max_real: np.ndarray,
    xtol: float,
    n_modes: int | None = None,
    plant: Plant | None = None,
) -> tuple[bool, CriticalPerturbation | None, CriticalPerturbation | None]:
    """Refine the sign changes of the largest real part nearest to delta = 0 on either side.

    Parameters
    ----------
    {model_nominal}
    {controller_fixed}
    {param_name}
    deltas : numpy.ndarray
        Sorted grid containing 0.
    max_real : numpy.ndarray
        ``max Re(lambda) / omega_1`` on the grid.
    xtol : float
        Tolerance of Brent's method.
    n_modes : int, optional
        Modes of the plant.
    plant : Plant, optional
        Nominal plant to perturb (default ``model`` with ``n_modes`` modes).

    Returns
    -------
    tuple
        ``(nominal_stable, lower, upper)``; no search is made unless the nominal loop is
        asymptotically stable (``max Re / omega_1 < -MARGINAL_TOL``). An unstable window
        narrower than the grid step can be missed.
    """
    i0 = int(np.searchsorted(deltas, 0.0))
    nominal_stable = bool(max_real[i0] < -MARGINAL_TOL)
    lower = upper = None
    if nominal_stable:
        for j in range(i0, 0, -1):
            if max_real[j - 1] >= 0:
                lower = _crossing(model, controller, name, deltas[j - 1], deltas[j], max_real[j - 1],
                                  xtol, n_modes, plant)
                break
        for j in range(i0, deltas.size - 1):
            if max_real[j + 1] >= 0:
                upper = _crossing(model, controller, name, deltas[j], deltas[j + 1], max_real[j],
                                  xtol, n_modes, plant)
                break
    return nominal_stable, lower, upper


@dataclass(frozen=True, eq=False)
class RobustnessResult(HtmlRepr):
    """Result of :func:`critical_perturbations`.

    Attributes
    ----------
    param : str
        Parameter perturbed.
    deltas : numpy.ndarray
        Grid of relative changes.
    max_real : numpy.ndarray
        Largest closed-loop real part on the grid, normalised by omega_1 [-].
    lower, upper : CriticalPerturbation or None
        Nearest critical change below / above 0 within the range (None if none).
    paper_condition : numpy.ndarray or None
        Verdict of eq. (34) on the grid (True: the paper's condition holds); None where it
        does not apply (a controller other than the CL, or a plant with N > 1 modes).
    nominal_stable : bool
        Whether the nominal closed loop (delta = 0) is asymptotically stable.
    """

    param: str
    deltas: np.ndarray
    max_real: np.ndarray
    lower: CriticalPerturbation | None
    upper: CriticalPerturbation | None
    paper_condition: np.ndarray | None
    nominal_stable: bool

    @property
    def stable(self) -> np.ndarray:
        """Eigenvalue verdict on the grid: asymptotically stable (max Re / omega_1 < -MARGINAL_TOL)."""
        return self.max_real < -MARGINAL_TOL

    @property
    def nominal(self) -> str:
        """Verdict at delta = 0: ``"stable"``, ``"marginal"`` (within MARGINAL_TOL) or ``"unstable"``."""
        m = float(self.max_real[int(np.searchsorted(self.deltas, 0.0))])
        return "stable" if m < -MARGINAL_TOL else ("marginal" if m <= MARGINAL_TOL else "unstable")

    def agreement(self) -> dict:
        """Where the paper's condition and the eigenvalues agree, and where it is only sufficient or fails.

        Returns
        -------
        dict
            ``applicable`` and, where it applies, counts of grid points where both say
            stable, both say unstable, the paper says stable but the loop is unstable
            (the condition *fails*), the paper says nothing but the loop is stable (the
            condition is only *sufficient*); for the last two the span ``*_range``
            (smallest and largest delta) and the contiguous ``*_intervals`` of the grid.
        """
        if self.paper_condition is None:
            return {"applicable": False,
                    "reason": "eq. (34) is derived for the CL controller on the one-mode plant of eq. (4)"}
        st, pc = self.stable, self.paper_condition

        def span(mask):
            return [float(self.deltas[mask].min()), float(self.deltas[mask].max())] if mask.any() else None

        def intervals(mask):
            edges = np.flatnonzero(np.diff(np.concatenate([[False], mask, [False]]).astype(np.int8)))
            starts, stops = edges[::2], edges[1::2]
            d = self.deltas
            return [[float(d[a]), float(d[b - 1])] for a, b in zip(starts, stops, strict=True)]

        return {
            "applicable": True,
            "agree_stable": int(np.sum(st & pc)),
            "agree_unstable": int(np.sum(~st & ~pc)),
            "paper_fails": int(np.sum(~st & pc)),
            "paper_fails_range": span(~st & pc),
            "paper_fails_intervals": intervals(~st & pc),
            "paper_only_sufficient": int(np.sum(st & ~pc)),
            "paper_only_sufficient_range": span(st & ~pc),
            "paper_only_sufficient_intervals": intervals(st & ~pc),
        }

    def to_dict(self) -> dict:
        """JSON-friendly dict with the keys of the CLI's ``--json`` output."""
        def side(c):
            return (None, None, None) if c is None else (c.delta, c.crossing, c.frequency_rad_s)

        lo, hi = side(self.lower), side(self.upper)
        return {
            "param": self.param,
            "critical_lower": lo[0],
            "critical_upper": hi[0],
            "crossing_lower": lo[1],
            "crossing_upper": hi[1],
            "frequency_lower_rad_s": lo[2],
            "frequency_upper_rad_s": hi[2],
            "nominal_stable": self.nominal_stable,
            "nominal": self.nominal,
            "paper_condition": (
                {"holds_everywhere": bool(self.paper_condition.all()),
                 "holds_nowhere": bool(not self.paper_condition.any()), **self.agreement()}
                if self.paper_condition is not None else self.agreement()
            ),
            "deltas": self.deltas.tolist(),
            "max_real_over_omega1": self.max_real.tolist(),
            "paper_condition_grid": (None if self.paper_condition is None
                                     else self.paper_condition.tolist()),
        }

    @filldoc
    def plot(self, ax=None, *, omega1: float | None = None):
        """Draw this result (:func:`microbeam.figures.plot_robustness`).

        Parameters
        ----------
        {ax}
        omega1 : float, optional
            Nominal omega_1 [rad/s] for a right-hand axis in 1/s.

        Returns
        -------
        {returns_ax}
        """
        from microbeam.figures import plot_robustness

        return plot_robustness(self, ax, omega1=omega1)


@filldoc
def critical_perturbations(
    model: HubBeamModel,
    controller: Controller,
    name: str,
    *,
    delta_range: tuple[float, float] = (-0.5, 0.5),
    n_grid: int = 201,
    xtol: float = 1e-6,
    n_modes: int | None = None,
    plant: Plant | None = None,
) -> RobustnessResult:
    """Critical relative changes of one parameter for a fixed-gain controller.

    Parameters
    ----------
    {model_nominal}
    {controller_fixed}
    name : str
        Parameter (:data:`microbeam.model.params.PARAMETER_NAMES`).
    {delta_range}
    n_grid : int
        Grid points for bracketing (the nearest sign change on each side of 0 is refined).
    xtol : float
        Absolute tolerance of the critical delta.
    {n_modes_plant}
    plant : Plant, optional
        Nominal plant to perturb instead of the design model (a plant with other kinetics,
        nonlinearity or modes: the controller judged on the beam it will really drive).

    Returns
    -------
    RobustnessResult
        Curve of the largest real part, critical deltas with crossing kind and frequency,
        and the paper's condition of eq. (34) on the same grid.
    """
    check_uncertain_parameter(name, model)
    lo, hi = check_delta_range(delta_range)
    if n_grid < 5:
        raise ParameterError(f"n_grid = {n_grid!r} must be >= 5; use e.g. 201.")
    check_design_pair(model, controller)
    deltas = np.union1d(np.linspace(lo, hi, n_grid), [0.0])
    mr, _ = max_real_part(model, controller, name, deltas, n_modes=n_modes, plant=plant)
    nominal_stable, lower, upper = nearest_crossings(model, controller, name, deltas, mr, xtol, n_modes,
                                                     plant)
    # eq. (34) is derived for the one-mode plant; the linearisation about rest does not depend on the
    # kinetics or the cubic (docs/high_fidelity.md), so it applies to every one-mode plant of the device
    paper_plant = plant is None or (plant.n_modes == 1 and plant.model.device == model.device)
    if isinstance(controller, ControlledLagrangian) and (n_modes or model.n_modes) == 1 and paper_plant:
        pc = np.array([paper_condition(model, controller, name, d).holds for d in deltas])
    else:
        pc = None
    return RobustnessResult(param=name, deltas=deltas, max_real=np.asarray(mr), lower=lower, upper=upper,
                            paper_condition=pc, nominal_stable=nominal_stable)
