"""Which initial deflections the saturated loop still brings back: simulation grid and Lyapunov estimate.

With ``|tau| <= tau_max`` the law of eq. (15) is applied exactly only where it asks for less
than ``tau_max``. The shaped energy E-hat of eq. (17) is a Lyapunov function of the unsaturated
loop (eq. 16: ``dE-hat/dt = -omega (W-hat^T qdot)^2 <= 0`` on the matched plant), so the level set

    Omega_c = {x : E-hat(x) < c*},    c* = min {E-hat(x) : |tau(x)| = tau_max},

contains no saturated state; a trajectory starting in it stays in it and converges (LaSalle).
``c*`` is found from the quadratic approximation ``c = tau_max^2 / (2 k^T H^-1 k)`` (H the
Hessian of E-hat, eq. 21, k the torque gradient) refined by a constrained minimisation of the
full quartic energy and cubic torque (both odd/even in x, so ``+tau_max`` suffices). The
estimate is *sufficient*: the simulated region (hybrid runs on a grid of initial ``q_f`` and
``q_theta``, converged when ``E-hat(t_end) <= tol E-hat(0)``) is larger. The argument holds for the
continuous loop on the design model; at a rate well above the minimum it carries over.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from microbeam.closed_loop import Controller
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.implement.hybrid import simulate_hybrid
from microbeam.implement.implementation import Implementation
from microbeam.integrate.status import Status
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant
from microbeam.progress import progress_bar
from microbeam.roots import brentq
from microbeam.scaling import Scales
from microbeam.simulate import initial_state

if TYPE_CHECKING:  # xarray and scipy.optimize load when they are used
    import xarray as xr
    from matplotlib.axes import Axes

__all__ = ["LevelSet", "SaturationRegion", "lyapunov_level", "saturation_region"]


@dataclass(frozen=True)
class LevelSet:
    """The largest level set of the controller's Lyapunov function free of saturation.

    Attributes
    ----------
    energy_J : float
        ``c*`` [J].
    quadratic_energy_J : float
        Its quadratic approximation ``tau_max^2 / (2 k^T H^-1 k)`` [J].
    q_f0_m : float
        The initial deflection (other coordinates zero) on its boundary [m].
    tau_max : float
        The saturation [N m].
    """

    energy_J: float
    quadratic_energy_J: float
    q_f0_m: float
    tau_max: float

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "level_set_energy_J": self.energy_J,
            "level_set_energy_quadratic_J": self.quadratic_energy_J,
            "level_set_q_f0_m": self.q_f0_m,
            "tau_max_N_m": self.tau_max,
        }


def lyapunov_level(controller: Controller, tau_max: float) -> LevelSet:
    """``c* = min {E-hat : |tau| = tau_max}`` on the design model (module docstring).

    Parameters
    ----------
    controller : Controller
        Controller with an ``energy`` (E-hat of eq. 17 for the CL) and ``energy_gradient``.
    tau_max : float
        Saturation [N m] (> 0).

    Returns
    -------
    LevelSet
        ``c*``, its quadratic estimate and the deflection on its boundary.
    """
    if not (isinstance(tau_max, int | float) and math.isfinite(tau_max) and tau_max > 0):
        raise ParameterError(f"tau_max = {tau_max!r} must be a finite torque > 0 [N m].")
    model = controller.model
    sc = Scales.from_model(model)
    s = sc.state
    n = model.n_dof
    e0, tq = float(sc.energy), float(sc.torque)
    law = controller.feedback_law(model.n_modes)
    ref = np.concatenate([law.q_ref, np.zeros(n)]) / s

    def energy(z):
        x = z * s
        return float(controller.energy(x[:n], x[n:])) / e0

    def grad(z):
        x = z * s
        gq, gv = controller.energy_gradient(x[:n], x[n:])
        return np.concatenate([gq, gv]) * s / e0

    def torque(z):
        x = z * s
        return float(law.torque(x[:n], x[n:])) / tq

    step = 1e-6
    hess = np.array([(grad(ref + step * e) - grad(ref - step * e)) / (2 * step) for e in np.eye(2 * n)])
    hess = 0.5 * (hess + hess.T)
    k = np.concatenate([law.kq, law.kv]) * s / tq
    hk = np.linalg.solve(hess, k)
    u = tau_max / tq
    c_quad = u**2 / (2 * float(k @ hk))
    start = ref + u * hk / float(k @ hk)
    from scipy.optimize import minimize

    best = minimize(
        energy,
        start,
        jac=grad,
        method="SLSQP",
        constraints=[{"type": "eq", "fun": lambda z: torque(z) - u}],
        options={"ftol": 1e-14},
    )
    c_nd = float(best.fun) if best.success and abs(torque(best.x) - u) < 1e-8 * u else c_quad
    c_nd = min(c_nd, energy(start))
    q = np.zeros(2 * n)

    def along(a):
        q[0] = a
        return energy(ref + q) - c_nd

    hi = 1.0
    while along(hi) < 0:
        hi *= 2.0
    a = brentq(along, 0.0, hi, xtol=1e-14)
    return LevelSet(
        energy_J=c_nd * e0, quadratic_energy_J=c_quad * e0, q_f0_m=a * float(s[0]), tau_max=tau_max
    )


@dataclass(frozen=True, eq=False)
class SaturationRegion:
    """Result of :func:`saturation_region`.

    Attributes
    ----------
    dataset : xarray.Dataset
        ``converged``, ``inside_level_set``, ``initial_energy``, ``energy_ratio``, ``tau_peak`` over
        ``(q_f0, q_theta0)``.
    level_set : LevelSet
        The Lyapunov estimate.
    impl : Implementation
        The implementation simulated.
    """

    dataset: xr.Dataset
    level_set: LevelSet
    impl: Implementation

    @property
    def estimate_inside(self) -> bool:
        """Whether every grid point inside the level set converged in the simulation."""
        ds = self.dataset
        return bool(np.all(ds.converged.values[ds.inside_level_set.values]))

    @property
    def simulated_q_f0_m(self) -> float:
        """Largest grid ``q_f0`` (at the ``q_theta0`` nearest 0) below which every run converged [m]."""
        ds = self.dataset
        row = ds.converged.sel(q_theta0=0.0, method="nearest").values
        q = np.abs(ds.q_f0.values)
        order = np.argsort(q)
        bad = np.flatnonzero(~row[order])
        return float(q[order][-1] if bad.size == 0 else (q[order][bad[0] - 1] if bad[0] else 0.0))

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        ds = self.dataset
        return {
            **self.level_set.to_dict(),
            "simulated_q_f0_m": self.simulated_q_f0_m,
            "estimate_inside_simulated_region": self.estimate_inside,
            "n_converged": int(ds.converged.sum()),
            "n_runs": int(ds.converged.size),
            "t_end_s": ds.attrs["t_end_s"],
            "tolerance": ds.attrs["tolerance"],
            **self.impl.to_dict(),
        }

    @filldoc
    def plot(self, ax: Axes | None = None) -> Axes:
        """Draw the region (:func:`microbeam.figures.digital.plot_saturation_region`).

        {section_plot_ax}
        """
        from microbeam.figures.digital import plot_saturation_region

        return plot_saturation_region(self, ax)


def saturation_region(
    plant: Plant | HubBeamModel,
    controller: Controller,
    impl: Implementation,
    q_f0: ArrayLike,
    q_theta0: ArrayLike = (0.0,),
    *,
    t_end: float = 5e-3,
    tol: float = 1e-2,
    substeps: int | None = None,
    progress: bool = False,
) -> SaturationRegion:
    """Simulate the saturated sampled loop from a grid of initial deflections and compare with c*.

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant.
    controller : Controller
        Any controller of :mod:`microbeam.control` with a Lyapunov ``energy``.
    impl : Implementation
        With ``tau_max``; best without noise: under noise E-hat settles at its noise floor, so a
        small initial deflection never reaches ``tol E-hat(0)`` and counts as not converged.
    q_f0 : array_like
        Initial first-mode deflections [m].
    q_theta0 : array_like
        Initial hub angles [rad] (relative to the controller's target).
    t_end : float
        Horizon of each run [s].
    tol : float
        Converged when ``E-hat(t_end) <= tol E-hat(0)`` (and the run did not diverge), in (0, 1).
    substeps : int, optional
        RK4 steps per sample.
    progress : bool
        Show a rich progress bar on stderr.

    Returns
    -------
    SaturationRegion
        The grid verdicts beside the level-set estimate.
    """
    if impl.tau_max is None:
        raise ParameterError(
            "impl.tau_max is None: without saturation every stable run converges; give "
            "Implementation(..., tau_max=1e-10)."
        )
    if not 0 < tol < 1:
        raise ParameterError(f"tol = {tol!r} must lie in (0, 1), e.g. 1e-2.")
    qf = np.asarray(q_f0, dtype=float).ravel()
    qt = np.asarray(q_theta0, dtype=float).ravel()
    for name, v in (("q_f0", qf), ("q_theta0", qt)):
        if v.size == 0 or not np.all(np.isfinite(v)):
            raise ParameterError(f"{name} = {v.tolist()} must be a non-empty list of finite numbers.")
    p = as_plant(plant)
    level = lyapunov_level(controller, impl.tau_max)
    target = float(getattr(controller, "target_angle", 0.0))
    shape = (qf.size, qt.size)
    conv, ratio, peak, e0 = (
        np.zeros(shape, bool),
        np.full(shape, np.nan),
        np.full(shape, np.nan),
        np.zeros(shape),
    )
    n = controller.model.n_dof
    with progress_bar(progress, qf.size * qt.size, "saturation region") as advance:
        for i, a in enumerate(qf):
            for j, b in enumerate(qt):
                x0 = initial_state(p, q_f=float(a), q_theta=target + float(b))
                qd = np.zeros(n)
                qd[0], qd[-1] = a, target + b
                e0[i, j] = float(controller.energy(qd, np.zeros(n)))
                res = simulate_hybrid(p, controller, impl, x0, t_end, substeps=substeps)
                e = res.dataset.energy.values
                ratio[i, j] = e[-1] / e[0] if e[0] > 0 else 0.0
                # the map's own rule (E-hat ratio, no divergence), not the run's status: a run saturated
                # most of the time is "not_converged" even when its energy still fell below tol
                conv[i, j] = res.status is not Status.DIVERGED and ratio[i, j] <= tol
                peak[i, j] = float(np.nanmax(np.abs(res.dataset.tau_command.values)))
                advance(1)
    dims = ("q_f0", "q_theta0")
    import xarray as xr

    ds = xr.Dataset(
        {
            "converged": (
                dims,
                conv,
                {"units": "1", "long_name": f"E-hat(t_end) <= {tol:g} E-hat(0), no divergence"},
            ),
            "inside_level_set": (
                dims,
                e0 < level.energy_J,
                {"units": "1", "long_name": "E-hat(x0) < c* (Lyapunov estimate)"},
            ),
            "initial_energy": (dims, e0, {"units": "J", "long_name": "E-hat at the initial state"}),
            "energy_ratio": (dims, ratio, {"units": "1", "long_name": "E-hat(t_end) / E-hat(0)"}),
            "tau_peak": (dims, peak, {"units": "N m", "long_name": "peak torque asked by the law"}),
        },
        coords={
            "q_f0": ("q_f0", qf, {"units": "m", "long_name": "initial first-mode deflection"}),
            "q_theta0": ("q_theta0", qt, {"units": "rad", "long_name": "initial hub angle error"}),
        },
        attrs={
            "title": "microbeam saturation region",
            "t_end_s": float(t_end),
            "tolerance": float(tol),
            "implementation": json.dumps(impl.to_dict()),
            **level.to_dict(),
        },
    )
    return SaturationRegion(dataset=ds, level_set=level, impl=impl)
