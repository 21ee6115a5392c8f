"""Designs compared on an N-mode plant: margin, decay of every mode, critical length error (docs/nmode.md).

For each controller (the paper's one-mode design, the N-mode controlled Lagrangian, LQR, ...)
:func:`compare_designs` linearises the closed loop on the nominal N-mode plant
(:func:`microbeam.closed_loop.linearize`), labels the eigenvalues -- the N complex pairs of
highest frequency are the flexible modes 1..N, the rest belong to the hub -- and reports the
eigenvalue margin ``min(-Re lambda)``, the decay rate and damping ratio of every mode, the
critical relative changes of one parameter on that plant
(:func:`microbeam.robustness.critical_perturbations`, eqs. 27-28) and the peak torque of the
nonlinear response from the paper's initial condition.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from microbeam.closed_loop import Controller, linearize, nondim_system
from microbeam.control.tune.scores import nominal_peak_torque
from microbeam.errors import ParameterError
from microbeam.model.plant import Plant

__all__ = ["DesignComparison", "DesignRow", "check_designs", "compare_designs", "mode_table"]


def mode_table(eigenvalues: np.ndarray, n_modes: int) -> list[dict]:
    """Label closed-loop eigenvalues [1/s]: the N upper pairs of highest frequency are modes 1..N.

    Parameters
    ----------
    eigenvalues : numpy.ndarray
        ``(2(N+1),)`` eigenvalues of one closed loop [1/s].
    n_modes : int
        Flexible modes N of the plant.

    Returns
    -------
    list of dict
        One row per hub eigenvalue (real ones, and pairs below the flexible ones) then per mode:
        ``label``, ``eigenvalue``, ``decay_rate_1_s`` (``-Re``), ``damping_ratio``, ``frequency_rad_s``.
    """
    ev = np.asarray(eigenvalues)
    tol = 1e-9 * np.max(np.abs(ev))
    upper = ev[ev.imag > tol]
    upper = upper[np.argsort(upper.imag)]
    flex = upper[len(upper) - n_modes :] if len(upper) >= n_modes else upper
    hub = list(upper[: len(upper) - len(flex)]) + list(ev[np.abs(ev.imag) <= tol])
    rows = [("hub", lam) for lam in hub] + [(f"mode {r + 1}", lam) for r, lam in enumerate(flex)]
    return [
        {
            "label": name,
            "eigenvalue": complex(lam),
            "decay_rate_1_s": float(-lam.real),
            "damping_ratio": float(-lam.real / abs(lam)) if abs(lam) else 0.0,
            "frequency_rad_s": float(abs(lam.imag)),
        }
        for name, lam in rows
    ]


@dataclass(frozen=True)
class DesignRow:
    """One design on the plant.

    Attributes
    ----------
    name : str
        Label of the design.
    margin_1_s : float
        ``min(-Re lambda)`` [1/s].
    modes : tuple of dict
        :func:`mode_table` rows.
    critical_lower, critical_upper : float or None
        Critical relative changes of the parameter (None: none in the range).
    peak_torque_N_m : float
        ``max |tau|`` of the nominal nonlinear response [N m].
    max_feedback_gain : float
        Largest nondimensional feedback gain ``max |kq|, |kv|`` on the plant.
    """

    name: str
    margin_1_s: float
    modes: tuple
    critical_lower: float | None
    critical_upper: float | None
    peak_torque_N_m: float
    max_feedback_gain: float

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "name": self.name,
            "margin_1_s": self.margin_1_s,
            "modes": list(self.modes),
            "critical_lower": self.critical_lower,
            "critical_upper": self.critical_upper,
            "peak_torque_N_m": self.peak_torque_N_m,
            "max_feedback_gain": self.max_feedback_gain,
        }


@dataclass(frozen=True)
class DesignComparison:
    """Result of :func:`compare_designs`.

    Attributes
    ----------
    n_modes : int
        Modes N of the plant.
    param : str
        Parameter of the critical changes.
    delta_range : tuple of float
        Range searched.
    rows : tuple of DesignRow
        One per design.
    """

    n_modes: int
    param: str
    delta_range: tuple[float, float]
    rows: tuple[DesignRow, ...]

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "n_modes_plant": self.n_modes,
            "param": self.param,
            "delta_range": list(self.delta_range),
            "designs": [r.to_dict() for r in self.rows],
        }


def check_designs(plant: Plant, designs: dict[str, Controller]) -> None:
    """Refuse what is not a plant, or an empty set of designs, before a comparison.

    Parameters
    ----------
    plant : Plant
        The plant of the comparison.
    designs : dict
        Label -> controller.

    Raises
    ------
    ParameterError
        If ``plant`` is not a :class:`~microbeam.model.plant.Plant` or ``designs`` is empty.
    """
    if not isinstance(plant, Plant):
        raise ParameterError(f"plant must be a microbeam.Plant, got {type(plant).__name__}.")
    if not designs:
        raise ParameterError("designs is empty; pass at least one {label: controller}.")


def compare_designs(
    plant: Plant,
    designs: dict[str, Controller],
    *,
    param: str = "length",
    delta_range: tuple[float, float] = (-0.5, 0.5),
    n_grid: int = 201,
    initial_deflection: float = 1e-7,
    torque_periods: float = 3.0,
) -> DesignComparison:
    """Compare controllers on one nominal plant (see the module docstring).

    Parameters
    ----------
    plant : Plant
        The nominal N-mode plant.
    designs : dict
        Label -> controller (each designed on a model of the plant's device).
    param : str
        Parameter of the critical changes (:data:`microbeam.model.params.PARAMETER_NAMES`).
    delta_range : tuple of float
        ``(lo, hi)`` searched, -1 < lo < 0 < hi.
    n_grid : int
        Grid of the critical search.
    initial_deflection : float
        First modal coordinate of the nonlinear response [m].
    torque_periods : float
        Its horizon in periods of the first locked mode.

    Returns
    -------
    DesignComparison
        One row per design.
    """
    check_designs(plant, designs)
    # robustness builds on control, so it is imported when called
    from microbeam.robustness.critical import critical_perturbations

    rows = []
    for name, ctrl in designs.items():
        lin = linearize(plant, ctrl)
        crit = critical_perturbations(
            ctrl.model, ctrl, param, delta_range=delta_range, n_grid=n_grid, n_modes=plant.n_modes
        )
        sysm = nondim_system(plant, ctrl.feedback_law(plant.n_modes)).system
        rows.append(
            DesignRow(
                name=name,
                margin_1_s=float(-lin.eigenvalues.real.max()),
                modes=tuple(mode_table(lin.eigenvalues, plant.n_modes)),
                critical_lower=None if crit.lower is None else crit.lower.delta,
                critical_upper=None if crit.upper is None else crit.upper.delta,
                peak_torque_N_m=nominal_peak_torque(plant, ctrl, initial_deflection, torque_periods),
                max_feedback_gain=float(max(np.max(np.abs(sysm.kq)), np.max(np.abs(sysm.kv)))),
            )
        )
    return DesignComparison(
        n_modes=plant.n_modes, param=param, delta_range=tuple(delta_range), rows=tuple(rows)
    )
