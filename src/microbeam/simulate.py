"""Nonlinear closed-loop simulation of any plant under any controller -> :class:`xarray.Dataset`.

The equations integrated are eq. (4) (N modes) of the plant with the torque
of the controller (eq. 15 for the controlled Lagrangian), in the
nondimensional variables of :class:`~microbeam.scaling.Scales`. Methods come
from a registry: the compiled Dormand–Prince 5(4) engine (``"dopri5"``,
default) and :func:`scipy.integrate.solve_ivp` references (``"scipy-DOP853"``,
``"scipy-RK45"``, ``"scipy-Radau"``, ``"scipy-LSODA"``). Tolerances are in the
nondimensional units.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import xarray as xr

from microbeam import __version__
from microbeam.closed_loop import Controller, NondimSystem, as_plant, nondim_system
from microbeam.errors import ParameterError
from microbeam.feedback import embed_coordinates
from microbeam.integrate import PolySystem, Status, integrate_dopri5
from microbeam.plant import Plant

__all__ = ["METHODS", "initial_state", "simulate"]


@dataclass(frozen=True)
class _Run:
    t: np.ndarray  # nondimensional save times actually reached
    y: np.ndarray  # (m, 2n) nondimensional states
    status: Status
    message: str
    n_accepted: int
    n_rejected: int
    n_fev: int
    t_stop: float  # nondimensional time at which the integrator stopped


def _poly(sysnd: NondimSystem) -> PolySystem:
    return PolySystem(Minv=sysnd.Minv, K=sysnd.K, C=sysnd.C, b=sysnd.b, kq=sysnd.kq, kv=sysnd.kv,
                      qref=sysnd.qref, cm=sysnd.cm, kc=sysnd.kc, tau0=sysnd.tau0)


def _run_compiled(sysnd, y0, s_end, s_save, rtol, atol, bound, max_steps) -> _Run:
    r = integrate_dopri5(_poly(sysnd), y0, s_end, s_save, rtol=rtol, atol=atol,
                         bound=bound, max_steps=max_steps)
    return _Run(t=r.t_save[: r.n_valid], y=r.y_save[: r.n_valid], status=Status(r.status),
                message=r.message, n_accepted=r.n_accepted, n_rejected=r.n_rejected, n_fev=r.n_fev,
                t_stop=float(r.t_final))


def _scipy(method: str) -> Callable:
    def run(sysnd, y0, s_end, s_save, rtol, atol, bound, max_steps) -> _Run:
        from scipy.integrate import solve_ivp

        poly = _poly(sysnd)

        def blowup(t, y):
            return bound - np.max(np.abs(y))

        blowup.terminal = True
        sol = solve_ivp(poly.rhs_np, (0.0, s_end), y0, method=method, t_eval=s_save,
                        rtol=rtol, atol=atol, events=blowup)
        y = sol.y.T
        inside = np.all(np.isfinite(y), axis=1) & (np.abs(y).max(axis=1) <= bound)
        if sol.status == 1 or not np.all(inside) or np.abs(y0).max() > bound:
            # keep the samples up to the first one outside the bound (that one included, like dopri5)
            first_out = int(np.argmin(inside)) if not np.all(inside) else y.shape[0] - 1
            keep = np.arange(y.shape[0]) <= first_out
            keep &= np.all(np.isfinite(y), axis=1)
            y, t = y[keep], sol.t[keep]
            status = Status.DIVERGED
            msg = (f"The state left the bound |y| <= {bound:g} (nondimensional) at s = "
                   f"{sol.t_events[0][0] if sol.t_events and len(sol.t_events[0]) else t[-1]:.6g}; "
                   f"the closed loop diverged. Trajectory kept up to that time.")
        elif sol.status == 0:
            t, status, msg = sol.t, Status.SUCCESS, "The integration reached t_end."
        else:
            t, status, msg = sol.t, Status.STEP_UNDERFLOW, f"solve_ivp failed: {sol.message}"
        t_stop = float(sol.t_events[0][0]) if sol.status == 1 else float(t[-1] if t.size else 0.0)
        return _Run(t=t, y=y, status=status, message=msg, n_accepted=-1,
                    n_rejected=-1, n_fev=int(sol.nfev), t_stop=t_stop)

    return run


#: Registry of integration methods: name -> runner.
METHODS: dict[str, Callable] = {
    "dopri5": _run_compiled,
    "scipy-DOP853": _scipy("DOP853"),
    "scipy-RK45": _scipy("RK45"),
    "scipy-Radau": _scipy("Radau"),
    "scipy-LSODA": _scipy("LSODA"),
}

_STATUS_NAMES = {
    Status.SUCCESS: "success",
    Status.DIVERGED: "diverged",
    Status.MAX_STEPS: "max_steps",
    Status.STEP_UNDERFLOW: "step_underflow",
    Status.NONFINITE: "diverged",
}


def initial_state(plant: Plant, q_f: float = 1e-7, q_theta: float = 0.0) -> np.ndarray:
    """The paper's initial condition in plant coordinates (section 5).

    ``q_f = 1e-7`` for the first mode (the paper's "1e-7 um" read as metres,
    DESIGN.md: a 0.2 um tip deflection), all other coordinates and velocities zero.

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


def _validate(x0, n_state: int, t_end: float, rtol: float, atol: float, n_save: int, method: str,
              bound: float):
    if method not in METHODS:
        raise ParameterError(f"Unknown method {method!r}; valid methods are {', '.join(METHODS)}.")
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
    if not (1e-14 <= rtol <= 1e-1):
        raise ParameterError(f"rtol = {rtol!r} is out of range; choose 1e-14 <= rtol <= 1e-1.")
    if not (np.isfinite(atol) and atol > 0):
        raise ParameterError(f"atol = {atol!r} must be finite and > 0 (nondimensional units).")
    if isinstance(n_save, bool) or not isinstance(n_save, int | np.integer) or n_save < 2:
        raise ParameterError(f"n_save = {n_save!r} must be an integer >= 2.")
    if not bound > 0:
        raise ParameterError(
            f"bound = {bound!r} must be > 0: it is the divergence bound on the nondimensional state."
        )
    return x0


def simulate(
    plant: Plant,
    controller: Controller,
    x0: np.ndarray,
    t_end: float,
    *,
    method: str = "dopri5",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    n_save: int = 2001,
    bound: float = 1e3,
    max_steps: int = 5_000_000,
) -> xr.Dataset:
    """Simulate the nonlinear closed loop of ``plant`` under ``controller``.

    Parameters
    ----------
    plant : Plant or HubBeamModel
        The plant (its own device, N and theory); the controller may have been
        designed on a different model (robustness, spillover).
    controller : Controller
        Controlled Lagrangian, PD or LQR (:mod:`microbeam.control`).
    x0 : array_like
        ``(2(N+1),)`` initial state in plant coordinates [m, rad, m/s, rad/s].
    t_end : float
        Horizon [s].
    method : str
        A key of :data:`METHODS`.
    rtol, atol : float
        Tolerances in the nondimensional units of :class:`~microbeam.scaling.Scales`.
    n_save : int
        Number of equally spaced output times in [0, t_end].
    bound : float
        Divergence bound on the nondimensional state (status ``"diverged"``); the
        default 1e3 is a deflection of 1000 thicknesses (6 beam lengths for Table 1),
        far outside the model's validity, so growth is reported quickly.
    max_steps : int
        Step budget of the compiled engine (the scipy methods have none).

    Returns
    -------
    xarray.Dataset
        Variables ``q_f`` (time, mode) [m], ``q_theta`` [rad], ``qdot_f``,
        ``qdot_theta``, ``tau`` [N m], ``energy`` (the controller's Lyapunov
        function, E-hat of eq. 17 for the CL) [J], ``energy_rate`` [W] (exact
        chain rule along the computed states), ``tip_deflection`` [m]; for the
        CL also ``energy_rate_predicted`` = ``-omega (W-hat^T qdot)^2`` (eq. 16).
        Attributes record the plant, controller (normalised and SI gains),
        solver, tolerances, status, message and package version; ``t_final_s`` is
        the last saved sample, ``t_stop_s`` the time the integrator stopped. A
        diverged run keeps the samples it reached (no NaN).
    """
    p = as_plant(plant)
    model = p.model
    n = model.n_dof
    x0 = _validate(x0, 2 * n, float(t_end), float(rtol), float(atol), n_save, method, float(bound))
    law = controller.feedback_law(p.n_modes)
    sysnd = nondim_system(p, law)
    sc = sysnd.scales
    s_end = float(t_end) / sc.time
    s_save = np.linspace(0.0, s_end, int(n_save))
    run = METHODS[method](sysnd, sc.to_nondim(x0), s_end, s_save, float(rtol), float(atol),
                          float(bound), int(max_steps))
    x = sc.to_si(run.y)
    q, qd = x[:, :n], x[:, n:]
    tau = law.torque(q, qd)
    qdd = np.linalg.solve(model.mass_matrix, (np.outer(tau, np.eye(n)[-1]) - model.elastic_force(q)).T).T
    pm = embed_coordinates(controller.model.n_modes, p.n_modes)
    qc, qdc, qddc = q @ pm.T, qd @ pm.T, qdd @ pm.T
    energy = controller.energy(qc, qdc)
    gq, gv = controller.energy_gradient(qc, qdc)
    rate = np.sum(gq * qdc, axis=-1) + np.sum(gv * qddc, axis=-1)
    time = run.t * sc.time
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
        "solver": method,
        "rtol": float(rtol),
        "atol": float(atol),
        "tolerance_units": "nondimensional (time 1/omega_1, deflection h, angle h/L)",
        "time_scale_s": sc.time,
        "t_end_s": float(t_end),
        "t_final_s": float(time[-1]) if time.size else 0.0,
        "t_stop_s": run.t_stop * sc.time,
        "status": _STATUS_NAMES[run.status],
        "message": f"{run.message} (times nondimensional: 1 unit = {sc.time:.6g} s)",
        "n_accepted": run.n_accepted,
        "n_rejected": run.n_rejected,
        "n_fev": run.n_fev,
    }
    return xr.Dataset(
        data,
        coords={"time": ("time", time, {"units": "s"}),
                "mode": ("mode", np.arange(1, p.n_modes + 1))},
        attrs=attrs,
    )
