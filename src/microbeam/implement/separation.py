"""Robustness of the digital loop to plant error: the separation principle and its loss (eqs. 27-28).

On the design model the observer-based loop has the eigenvalues of the state-feedback loop and
of the observer (:meth:`~microbeam.implement.loop.DigitalLoop.separated_eigenvalues`). When the
plant differs from the design model, ``p = p0 (1 + delta)`` (eq. 28, :meth:`Plant.with_changes`),
the observer predicts with the wrong model and the two couple. :func:`critical_errors` finds the
critical relative change of one parameter on either side of 0 for three loops with the same
gains: the continuous state feedback (:func:`microbeam.robustness.critical_perturbations`), the
sampled state feedback and the sampled output feedback of ``impl``. Stability of a sampled loop is
``rho(F) < 1``; the sign changes of ``rho - 1`` nearest to 0 on a grid are refined with Brent's
method.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from microbeam.closed_loop import Controller, check_design_pair
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.implement.implementation import Implementation
from microbeam.implement.loop import digital_loop
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, check_uncertain_parameter
from microbeam.progress import progress_bar
from microbeam.robustness import critical_perturbations
from microbeam.robustness.ranges import check_delta_range
from microbeam.roots import brentq

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["SampledRobustness", "critical_errors"]


@dataclass(frozen=True, eq=False)
class SampledRobustness:
    """Critical relative changes of one parameter for the continuous, sampled and observer-based loops.

    Attributes
    ----------
    param : str
        The parameter changed.
    impl : Implementation
        The implementation of the sampled loops.
    deltas : numpy.ndarray
        The grid of relative changes.
    radius_state : numpy.ndarray
        ``rho`` of the sampled state-feedback loop on the grid.
    radius_output : numpy.ndarray or None
        ``rho`` of the sampled output-feedback loop (None without an observer).
    critical : dict
        ``{"continuous" | "sampled_state" | "sampled_output": (lower, upper)}`` (None: none in range).
    """

    param: str
    impl: Implementation
    deltas: np.ndarray
    radius_state: np.ndarray
    radius_output: np.ndarray | None
    critical: dict

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "param": self.param,
            "critical": {k: list(v) for k, v in self.critical.items()},
            "deltas": self.deltas.tolist(),
            "spectral_radius_state": self.radius_state.tolist(),
            "spectral_radius_output": None if self.radius_output is None else self.radius_output.tolist(),
            **self.impl.to_dict(),
        }

    @filldoc
    def plot(self, ax: Axes | None = None) -> Axes:
        """Draw rho against delta (:func:`microbeam.figures.digital.plot_sampled_robustness`).

        {section_plot_ax}
        """
        from microbeam.figures.digital import plot_sampled_robustness

        return plot_sampled_robustness(self, ax)


def _nearest(deltas: np.ndarray, g: np.ndarray, fun, xtol: float) -> tuple[float | None, float | None]:
    """Sign changes of ``g = rho - 1`` nearest to delta = 0 on each side, refined (None: none)."""
    i0 = int(np.searchsorted(deltas, 0.0))
    if g[i0] >= 0:
        return None, None
    lower = upper = None
    for j in range(i0, 0, -1):
        if g[j - 1] >= 0:
            lower = brentq(fun, deltas[j - 1], deltas[j], xtol=xtol)
            break
    for j in range(i0, deltas.size - 1):
        if g[j + 1] >= 0:
            upper = brentq(fun, deltas[j], deltas[j + 1], xtol=xtol)
            break
    return lower, upper


def critical_errors(
    model: HubBeamModel,
    controller: Controller,
    impl: Implementation,
    name: str = "length",
    *,
    delta_range: tuple[float, float] = (-0.5, 0.5),
    n_grid: int = 101,
    xtol: float = 1e-6,
    progress: bool = False,
) -> SampledRobustness:
    """Critical relative changes of ``name`` for the continuous, sampled and observer-based loops.

    Parameters
    ----------
    model : HubBeamModel
        Nominal (design) model.
    controller : Controller
        Controller designed on ``model`` (kept fixed, as its observer).
    impl : Implementation
        Rate, delay, sensors, observer of the sampled loops.
    name : str
        Perturbed parameter (:data:`microbeam.model.params.PARAMETER_NAMES`).
    delta_range : tuple of float
        ``(lo, hi)`` of the relative change, -1 < lo < 0 < hi.
    n_grid : int
        Grid points in delta (>= 5).
    xtol : float
        Absolute tolerance of the critical deltas [-].
    progress : bool
        Show a rich progress bar on stderr.

    Returns
    -------
    SampledRobustness
        Spectral radii on the grid and the critical deltas of the three loops.
    """
    check_uncertain_parameter(name, model)
    lo, hi = check_delta_range(delta_range)
    if n_grid < 5:
        raise ParameterError(f"n_grid = {n_grid!r} must be >= 5; use e.g. 101.")
    check_design_pair(model, controller)
    deltas = np.union1d(np.linspace(lo, hi, int(n_grid)), [0.0])
    nominal = Plant.from_model(model)
    kinds = {"sampled_state": replace(impl, observer="none", noise=None)}
    if impl.observer != "none":
        kinds["sampled_output"] = impl

    def rho(kind, delta):
        return digital_loop(nominal.perturbed(name, float(delta)), controller, kinds[kind]).spectral_radius

    radii = {k: np.empty(deltas.size) for k in kinds}
    with progress_bar(progress, deltas.size, f"sampled robustness ({name})") as advance:
        for i, dl in enumerate(deltas):
            for k in kinds:
                radii[k][i] = rho(k, dl)
            advance(1)
    cont = critical_perturbations(
        model, controller, name, delta_range=(lo, hi), n_grid=int(n_grid), xtol=xtol
    )
    critical = {
        "continuous": (
            None if cont.lower is None else cont.lower.delta,
            None if cont.upper is None else cont.upper.delta,
        )
    }
    for k in kinds:
        critical[k] = _nearest(deltas, radii[k] - 1.0, lambda d, k=k: rho(k, d) - 1.0, xtol)
    return SampledRobustness(
        param=name,
        impl=impl,
        deltas=deltas,
        radius_state=radii["sampled_state"],
        radius_output=radii.get("sampled_output"),
        critical=critical,
    )
