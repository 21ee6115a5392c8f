"""Nonlinear closed-loop simulation of any plant under any controller -> :class:`xarray.Dataset`.

The equations integrated are eq. (4) (N modes) of the plant with the torque
of the controller (eq. 15 for the controlled Lagrangian), in the
nondimensional variables of :class:`~microbeam.scaling.Scales`. Methods come
from a registry (:data:`microbeam.integrate.METHODS`): the compiled Dormand–Prince
8(5,3) (``"dop853"``, default) and 5(4) (``"dopri5"``) engines and :mod:`scipy.integrate` references
(``"scipy-DOP853"``, ``"scipy-RK45"``, ``"scipy-Radau"``, ``"scipy-LSODA"``), all with
the same :class:`~microbeam.integrate.SolverOptions`. Tolerances are in the
nondimensional units.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from microbeam import __version__
from microbeam.closed_loop import Controller, nondim_system
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.feedback import embed_coordinates
from microbeam.integrate import METHODS, SolverOptions, run_method, state_derivatives
from microbeam.model.plant import Plant, as_plant
from microbeam.model.validity import check_slope

if TYPE_CHECKING:  # xarray (and through it pandas, pint's and Dask's duck-array checks) loads on use
    import xarray as xr

__all__ = ["METHODS", "SimulationArrays", "initial_state", "simulate", "simulate_arrays"]


def initial_state(plant: Plant, q_f: float = 1e-7, q_theta: float = 0.0) -> np.ndarray:
    """The paper's initial condition in plant coordinates (section 5).

    ``q_f = 1e-7`` for the first mode (the paper's "1e-7 um" read as metres, a 0.2 um
    tip deflection: docs/model.md explains the reading), all other coordinates and
    velocities zero.

    Parameters
    ----------
    plant : Plant or HubBeamModel
        The plant.
    q_f : float
        First modal coordinate [m].
    q_theta : float
        Hub angle [rad].

    Returns
    -------
    numpy.ndarray
        ``(2(N+1),)`` SI state.
    """
    p = as_plant(plant)
    x = np.zeros(2 * p.model.n_dof)
    x[0] = q_f
    x[p.model.n_dof - 1] = q_theta
    return x


def _validate(x0, n_state: int, t_end: float, n_save: int) -> np.ndarray:
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (n_state,):
        raise ParameterError(
            f"x0 has shape {x0.shape} but the plant's state has {n_state} entries "
            f"(q_1..q_N, q_theta, then their rates); build it with initial_state(plant, ...)."
        )
    if not np.all(np.isfinite(x0)):
        raise ParameterError(f"All components of the initial state x0 must be finite; got {x0.tolist()}.")
    if not np.isfinite(t_end) or t_end <= 0:
        raise ParameterError(f"t_end = {t_end!r} s must be finite and > 0.")
    if isinstance(n_save, bool) or not isinstance(n_save, int | np.integer) or n_save < 2:
        raise ParameterError(f"n_save = {n_save!r} must be an integer >= 2.")
    return x0


@dataclass(frozen=True, eq=False)
class SimulationArrays:
    """The variables of one closed-loop run as numpy arrays, before any Dataset is built.

    What :func:`simulate` returns as an :class:`xarray.Dataset`, held as plain arrays:
    building the Dataset imports xarray and pandas (and xarray's checks for Dask and pint
    arrays), which costs more than a short run itself. ``run["q_f"]`` is the ``(time, mode)``
    array of the variable ``q_f``; :meth:`to_dataset` gives the Dataset of :func:`simulate`.

    Attributes
    ----------
    data : Mapping
        Name -> ``(dims, values, attrs)`` of the data variables (the variables of :func:`simulate`).
    coords : Mapping
        Name -> ``(dim, values, attrs)`` of the coordinates ``time`` [s] and ``mode``.
    attrs : Mapping
        The attributes of :func:`simulate`'s Dataset (plant, controller, solver, status, ...).
    """

    data: Any
    coords: Any
    attrs: Any = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("data", "coords", "attrs"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))

    def __getitem__(self, name: str) -> np.ndarray:
        """The values of data variable or coordinate ``name``."""
        if name in self.data:
            return self.data[name][1]
        if name in self.coords:
            return self.coords[name][1]
        raise KeyError(f"{name!r} is not a variable of the run; it has "
                       f"{sorted(self.data) + sorted(self.coords)}.")

    def __contains__(self, name: object) -> bool:
        return name in self.data or name in self.coords

    def assign_attrs(self, **attrs: Any) -> SimulationArrays:
        """A copy with ``attrs`` updated (as :meth:`xarray.Dataset.assign_attrs`)."""
        return SimulationArrays(self.data, self.coords, {**self.attrs, **attrs})

    def to_dataset(self) -> xr.Dataset:
        """The run as the :class:`xarray.Dataset` of :func:`simulate`.

        Returns
        -------
        xarray.Dataset
            Data variables, coordinates and attributes of this run.
        """
        return dataset(dict(self.data), dict(self.coords), dict(self.attrs))


@filldoc
def simulate(
    plant: Plant,
    controller: Controller,
    x0: np.ndarray,
    t_end: float,
    *,
    options: SolverOptions | None = None,
    n_save: int = 2001,
) -> xr.Dataset:
    """Simulate the nonlinear closed loop of ``plant`` under ``controller``.

    {section_simulate}

    Returns
    -------
    xarray.Dataset
        Variables ``q_f`` (time, mode) [m], ``q_theta`` [rad], ``qdot_f``,
        ``qdot_theta``, ``tau`` [N m], ``energy`` (the controller's Lyapunov
        function, E-hat of eq. 17 for the CL) [J], ``energy_rate`` [W] (exact
        chain rule along the computed states), ``tip_deflection`` [m]; for the
        CL also ``energy_rate_predicted`` = ``-omega (W-hat^T qdot)^2`` (eq. 16); on a damped
        plant (``device.damping_ratio > 0``) also ``damping_power`` = ``-qdot_f.D qdot_f`` [W]
        (the rate of the physical energy T + U taken by the structural damping), and the predicted
        rate gains the damping's share ``dE/dqdot . M(0)^-1 (-D qdot_f)``.
        Attributes record the plant, controller (normalised and SI gains),
        solver, tolerances, status, message and package version; ``t_final_s`` is
        the last saved sample, ``t_stop_s`` the time the integrator stopped. A
        diverged run keeps the samples it reached (no NaN).

    See Also
    --------
    simulate_arrays : the same run as numpy arrays (no xarray import, no Dataset).
    """
    return simulate_arrays(plant, controller, x0, t_end, options=options, n_save=n_save).to_dataset()


@filldoc
def simulate_arrays(
    plant: Plant,
    controller: Controller,
    x0: np.ndarray,
    t_end: float,
    *,
    options: SolverOptions | None = None,
    n_save: int = 2001,
) -> SimulationArrays:
    """The run of :func:`simulate` as numpy arrays, without building a Dataset.

    {section_simulate}

    Returns
    -------
    SimulationArrays
        The variables, coordinates and attributes of :func:`simulate`'s Dataset.
    """
    p = as_plant(plant)
    model = p.model
    n = model.n_dof
    opts = SolverOptions.resolve(options)
    x0 = _validate(x0, 2 * n, float(t_end), n_save)
    law = controller.feedback_law(p.n_modes)
    loop = nondim_system(p, law)
    sc = loop.scales
    s_end = float(t_end) / sc.time
    s_save = np.linspace(0.0, s_end, int(n_save))
    run = run_method(loop.system, sc.to_nondim(x0), s_end, s_save, opts)
    y = run.y_save[: run.n_valid]
    t_nd = run.t_save[: run.n_valid]
    x = sc.to_si(y)
    q, qd = np.ascontiguousarray(x[:, :n]), np.ascontiguousarray(x[:, n:])
    tau = law.torque(q, qd)
    # accelerations from the integrated vector field itself (compiled, one pass over the samples)
    ydot, _ = state_derivatives(loop.system, t_nd, y)
    qdd = ydot[:, n:] * (sc.state[n:] / sc.time)
    pm = embed_coordinates(controller.model.n_modes, p.n_modes)
    qc, qdc, qddc = q @ pm.T, qd @ pm.T, qdd @ pm.T
    energy = controller.energy(qc, qdc)
    gq, gv = controller.energy_gradient(qc, qdc)
    rate = np.einsum("...i,...i->...", gq, qdc) + np.einsum("...i,...i->...", gv, qddc)
    time = t_nd * sc.time
    data = {
        "q_f": (("time", "mode"), q[:, :-1], {"units": "m", "long_name": "modal deflection q_f"}),
        "q_theta": ("time", q[:, -1], {"units": "rad", "long_name": "hub angle q_theta"}),
        "qdot_f": (("time", "mode"), qd[:, :-1], {"units": "m/s", "long_name": "modal velocity"}),
        "qdot_theta": ("time", qd[:, -1], {"units": "rad/s", "long_name": "hub angular velocity"}),
        "tau": ("time", tau, {"units": "N m", "long_name": "hub torque"}),
        "energy": ("time", energy, {"units": "J", "long_name": "closed-loop (shaped) energy"}),
        "energy_rate": ("time", rate, {"units": "W", "long_name": "d energy / dt"}),
        "tip_deflection": ("time", model.tip_deflection(q), {"units": "m", "long_name": "tip deflection"}),
    }
    if hasattr(controller, "energy_rate"):
        data["energy_rate_predicted"] = ("time", controller.energy_rate(qdc),
                                         {"units": "W", "long_name": "-omega (W-hat^T qdot)^2, eq. (16)"})
    if model.damped:  # structural damping: the power it takes, and its share of the predicted rate
        fd = np.zeros_like(qd)
        fd[:, :-1] = -np.einsum("...rs,...s->...r", model.damping, qd[:, :-1])
        data["damping_power"] = ("time", np.einsum("...i,...i->...", qd, fd),
                                 {"units": "W", "long_name": "structural damping power -qdot_f.D qdot_f"})
        if "energy_rate_predicted" in data:
            extra = np.einsum("...i,...i->...", gv, np.linalg.solve(model.mass_matrix, fd.T).T @ pm.T)
            rate_p = data["energy_rate_predicted"]
            data["energy_rate_predicted"] = ("time", rate_p[1] + extra,
                                             {"units": "W", "long_name": "-omega (W-hat^T qdot)^2 (eq. 16) "
                                              "+ dE/dqdot . M0^-1 (-D qdot_f)"})
    desc = controller.describe()
    attrs = {
        "title": "microbeam closed-loop simulation",
        "microbeam_version": __version__,
        "plant": json.dumps(p.describe()),
        "design_model": json.dumps({"device": controller.model.device.to_dict(),
                                    "n_modes": controller.model.n_modes,
                                    "theory": controller.model.theory}),
        "controller": desc["controller"],
        "gains": json.dumps(desc["gains"]),
        "gains_si": json.dumps(desc["gains_si"]),
        "target_angle_rad": desc["target_angle_rad"],
        "solver": opts.method,
        "rtol": opts.rtol,
        "atol": opts.atol,
        "max_steps": opts.max_steps,
        "bound": opts.bound,
        "tolerance_units": "nondimensional (time 1/omega_1, deflection h, angle h/L)",
        "time_scale_s": sc.time,
        "t_end_s": float(t_end),
        "t_final_s": float(time[-1]) if time.size else 0.0,
        "t_stop_s": run.t_final * sc.time,
        "status": run.status.outcome,
        "message": f"{run.message} (times nondimensional: 1 unit = {sc.time:.6g} s)",
        "n_accepted": run.n_accepted,
        "n_rejected": run.n_rejected,
        "n_fev": run.n_fev,
        **check_slope(model, q, time, warn=run.status.success),
    }
    coords = {"time": ("time", time, {"units": "s", "long_name": "time"}),
              "mode": ("mode", np.arange(1, p.n_modes + 1),
                       {"units": "1", "long_name": "mode number r of the assumed modes (eq. 3)"})}
    return SimulationArrays(data, coords, attrs)


def dataset(data: dict, coords: dict, attrs: dict) -> xr.Dataset:
    """``xarray.Dataset(data, coords=coords, attrs=attrs)`` through xarray's public constructor.

    Parameters
    ----------
    data : dict
        Name -> ``(dims, values, attrs)`` of the data variables.
    coords : dict
        Name -> ``(name, values, attrs)`` of the 1-D dimension coordinates.
    attrs : dict
        Dataset attributes.

    Returns
    -------
    xarray.Dataset
        The dataset.
    """
    import xarray as xr

    return xr.Dataset(data, coords=coords, attrs=attrs)
