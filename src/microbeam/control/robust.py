"""A robust design at the same budget: static state feedback tuned for the worst case of the set.

The issue a reviewer raises against any structured design (the controlled Lagrangian has three
normalised gains) is whether an unstructured law at the same actuator budget does better. A
mixed-sensitivity H-infinity controller (python-control ``mixsyn``) is a *dynamic* output feedback
whose order is that of the plant and its weights; it needs slycot, and the package's sampled-data
analysis, hybrid simulation and ball-arithmetic proof carry static state feedback (eq. 15 and its
linearisation). The robust design here is the direct minimax alternative used by structured
H-infinity/nonsmooth tools (HIFOO, MATLAB's ``systune``): a static state feedback
``tau = kq.q + kv.qdot`` on the design model's coordinates whose gains maximise

    min over the set of the sampled decay rate  -f_s ln rho(F(delta))

on the truth plant (every mode, ZOH at the hardware's rate with its delay: the objective of
:mod:`microbeam.control.tune.sampled`), subject to the peak commanded torque of the nominal
sampled loop from the initial deflection staying within ``tau_max``. The search is a bounded
Nelder-Mead from each given start (the LQR at the budget and the tuned controlled Lagrangian's
linearised law): it returns the best point found, not a proven optimum, and says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from microbeam.closed_loop import Controller, linearize
from microbeam.control.state_feedback import StateFeedback
from microbeam.control.tune.sampled import sampled_decay, sampled_points, sampled_torque_peak
from microbeam.control.tune.uncertainty import UncertaintySet
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant

__all__ = ["RobustDesign", "design_robust_feedback"]

#: Weight of a relative torque-budget violation in the minimised value [1/s per unit violation].
TORQUE_PENALTY = 1e9


@dataclass(frozen=True, eq=False)
class RobustDesign:
    """Result of :func:`design_robust_feedback`.

    Attributes
    ----------
    controller : StateFeedback
        The design (``name`` ``"robust"``).
    worst_decay_on_search_points_1_s : float
        Worst sampled decay rate on the search points [1/s].
    peak_torque_N_m : float
        Peak commanded torque of the nominal sampled linearised loop [N m].
    starts : dict
        Per start: its worst decay before and after, and the evaluations.
    optimality : str
        What the result is (best found, not a proven optimum).
    """

    controller: StateFeedback
    worst_decay_on_search_points_1_s: float
    peak_torque_N_m: float
    starts: dict
    optimality: str

    def to_dict(self) -> dict:
        """JSON-friendly dict (the gains, the search summary)."""
        return {"gains_si": self.controller.describe()["gains_si"],
                "worst_decay_on_search_points_1_s": self.worst_decay_on_search_points_1_s,
                "peak_torque_N_m": self.peak_torque_N_m, "starts": self.starts, "optimality": self.optimality}


def design_robust_feedback(
    plant: Plant,
    model: HubBeamModel,
    uncertainty: UncertaintySet,
    hardware,
    starts: dict[str, Controller],
    *,
    initial_deflection: float = 1e-7,
    torque_periods: float = 3.0,
    points_per_axis: int = 9,
    maxfev: int = 800,
) -> RobustDesign:
    """Maximise the worst sampled decay over the set by static state feedback (module docstring).

    Parameters
    ----------
    plant : Plant
        The nominal truth plant (every mode).
    model : HubBeamModel
        The design model whose coordinates the law reads (one mode: ``q_1``, ``q_theta``).
    uncertainty : UncertaintySet
        The set (eq. 28).
    hardware : Implementation
        Its ``rate_hz``, ``delay`` and ``tau_max`` [N m] (required).
    starts : dict
        Label -> controller whose linearised law on ``model`` starts a search.
    initial_deflection : float
        q_1(0) [m] of the peak torque.
    torque_periods : float
        Horizon of the peak torque [periods of the first locked mode].
    points_per_axis : int
        Grid of the set used by the search (>= 2).
    maxfev : int
        Evaluations per start.

    Returns
    -------
    RobustDesign
        The best design found.
    """
    from scipy.optimize import minimize

    if hardware.tau_max is None:
        raise ParameterError("the robust design needs the actuator limit (hardware tau_max [N m]).")
    if not starts:
        raise ParameterError("starts is empty; pass at least one {label: controller} to start from.")
    tau_max = float(hardware.tau_max)
    pts = uncertainty.grid(points_per_axis)
    plants = plant.with_changes(uncertainty.changes(pts))
    first = next(iter(starts.values()))
    sp = sampled_points(plants, first, hardware.rate_hz, hardware.delay)
    sp0 = sampled_points(plant, first, hardware.rate_hz, hardware.delay,
                         initial_deflection=initial_deflection, torque_periods=torque_periods)
    n = model.n_dof

    def law(k0: np.ndarray, x: np.ndarray) -> StateFeedback:
        k = k0 + x * np.maximum(np.abs(k0), 1e-30)
        return StateFeedback(model=model, kq=k[:n], kv=k[n:], label="robust")

    def measure(ctrl: StateFeedback) -> tuple[float, float]:
        a = np.asarray(linearize(plants, ctrl).state_matrix_nondim)
        dec = sampled_decay(sp, a.reshape(1, len(pts), *a.shape[-2:]))[0]
        worst = float(np.min(np.nan_to_num(dec, nan=-np.inf)))
        a0 = np.asarray(linearize(plant, ctrl).state_matrix_nondim)
        return worst, float(sampled_torque_peak(sp0, a0.reshape(1, *a0.shape[-2:]))[0])

    def value(worst: float, peak: float) -> float:
        over = max(0.0, peak / tau_max - 1.0) if np.isfinite(peak) else 1e3
        return -max(worst, -1e12) + TORQUE_PENALTY * over

    best, best_f, summary = None, np.inf, {}
    for label, ctrl in starts.items():
        fl = ctrl.feedback_law(model.n_modes)
        k0 = np.concatenate([np.asarray(fl.kq, dtype=float), np.asarray(fl.kv, dtype=float)])
        w0, p0 = measure(law(k0, np.zeros(2 * n)))
        simplex = np.vstack([np.zeros(2 * n), 0.5 * np.eye(2 * n)])
        r = minimize(lambda x, k0=k0: value(*measure(law(k0, x))), np.zeros(2 * n), method="Nelder-Mead",
                     options={"maxfev": maxfev, "initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-3})
        ctrl_r = law(k0, r.x)
        w1, p1 = measure(ctrl_r)
        summary[label] = {"start_worst_decay_1_s": w0, "start_peak_torque_N_m": p0, "worst_decay_1_s": w1,
                          "peak_torque_N_m": p1, "evaluations": int(r.nfev), "converged": bool(r.success),
                          "message": str(r.message)}
        if float(r.fun) < best_f:
            best, best_f = ctrl_r, float(r.fun)
    worst, peak = measure(best)
    agree = all(s["converged"] for s in summary.values())
    text = ("best found, not a proven optimum: Nelder-Mead from each start"
            + (" met its tolerance" if agree else " stopped at its evaluation limit for some start")
            + f"; {len(pts)} points of the set in the search, the certificate re-checks the whole set")
    return RobustDesign(controller=best, worst_decay_on_search_points_1_s=worst, peak_torque_N_m=peak,
                        starts=summary, optimality=text)
