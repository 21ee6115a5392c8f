"""The beam under a prescribed hub motion (spin-up, slew, constant rate) -> :class:`xarray.Dataset`.

A driven hub whose angle is *prescribed* is the classical test of a rotating-beam model (Kane,
Ryan & Banerjee 1987, docs/theory/kinematics.md): the hub is spun up smoothly,
``theta_t = Omega_s/T (t - T/(2 pi) sin(2 pi t/T))`` for ``t < T``, then ``Omega_s``. Under the
paper's kinetics (eq. 2) the beam only feels the hub's angular acceleration; under
``conventional`` kinetics it is softened by ``theta_t^2`` and diverges once ``theta_t`` exceeds
the first clamped-free frequency; under ``full`` kinetics it is stiffened and stays bounded.

The flexible rows of the equations of motion are integrated with the hub row replaced by the
profile (:class:`microbeam.integrate.HubProfile`); the torque the motion needs is reported.
SI at this API, nondimensional in the engines (:class:`microbeam.scaling.Scales`).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

import numpy as np
import xarray as xr

from microbeam import __version__
from microbeam.closed_loop import nondim_system
from microbeam.errors import ParameterError
from microbeam.feedback import FeedbackLaw
from microbeam.integrate import HubProfile, SolverOptions, Status, run_method, state_derivatives
from microbeam.model.kinetics import kinetic_energy_at
from microbeam.model.plant import Plant, as_plant
from microbeam.model.spec import Kinetics, ModelSpec, Nonlinearity
from microbeam.model.validity import check_slope
from microbeam.scaling import Scales

__all__ = ["MOTION_KINDS", "PRESCRIBED_DEFAULTS", "HubMotion", "simulate_prescribed"]

#: The model a prescribed-motion run (``microbeam spinup``) uses where neither a flag nor the scenario
#: says otherwise: ``full`` kinetics and the ``inextensible`` cubic, the rotating-frame model the
#: spin-up tests (docs/theory/kinematics.md). The one place where a command's defaults differ from
#: ``ModelSpec()`` (docs/cli.md).
PRESCRIBED_DEFAULTS = ModelSpec(kinetics=Kinetics.FULL, nonlinearity=Nonlinearity.INEXTENSIBLE)

#: Prescribed hub motions: kind -> (meaning of ``value``, its unit).
MOTION_KINDS: dict[str, tuple[str, str]] = {
    "spin-up": ("final hub rate Omega_s", "rad/s"),
    "slew": ("slew angle", "rad"),
    "constant-rate": ("hub rate", "rad/s"),
}


@dataclass(frozen=True)
class HubMotion:
    """A prescribed hub motion in SI units.

    Parameters
    ----------
    kind : str
        ``"spin-up"`` (smooth spin-up to ``value`` rad/s over ``duration`` s, then constant),
        ``"slew"`` (rest-to-rest by ``value`` rad over ``duration`` s, versine acceleration) or
        ``"constant-rate"`` (``value`` rad/s from t = 0; ``duration`` unused).
    value : float
        Final rate [rad/s] or slew angle [rad] (:data:`MOTION_KINDS`).
    duration : float
        Duration T of the manoeuvre [s] (> 0).
    """

    kind: str = "spin-up"
    value: float = 4.0
    duration: float = 15.0

    def __post_init__(self) -> None:
        if self.kind not in MOTION_KINDS:
            raise ParameterError(
                f"Unknown hub motion {self.kind!r}; valid motions are {', '.join(MOTION_KINDS)}."
            )
        for name in ("value", "duration"):
            v = getattr(self, name)
            if not isinstance(v, int | float | np.floating | np.integer) or not np.isfinite(v):
                raise ParameterError(f"HubMotion {name} = {v!r} must be a finite number.")
            object.__setattr__(self, name, float(v))
        if self.kind != "constant-rate" and self.duration <= 0.0:
            raise ParameterError(
                f"HubMotion duration = {self.duration!r} s must be > 0; give the manoeuvre time in seconds."
            )

    def to_profile(self, scales: Scales) -> HubProfile:
        """The nondimensional :class:`~microbeam.integrate.HubProfile` of this motion.

        Parameters
        ----------
        scales : Scales
            The plant's scales (angle unit h/L, time unit 1/omega_1).

        Returns
        -------
        HubProfile
            Rates scale by ``time/angle``, angles by ``1/angle``, durations by ``1/time``.
        """
        t_unit, a_unit = float(scales.time), float(scales.angle)
        duration = self.duration / t_unit if self.kind != "constant-rate" else 1.0
        if self.kind == "slew":
            return HubProfile.slew(self.value / a_unit, duration)
        if self.kind == "spin-up":
            return HubProfile.spin_up(self.value * t_unit / a_unit, duration)
        return HubProfile.constant_rate(self.value * t_unit / a_unit)

    def to_dict(self) -> dict:
        """The motion as a JSON-ready dictionary (``kind``, ``value`` with its unit, ``duration_s``)."""
        meaning, unit = MOTION_KINDS[self.kind]
        return {"kind": self.kind, "value": self.value, "value_meaning": meaning, "value_unit": unit,
                "duration_s": self.duration}


def _open_loop(n_dof: int) -> FeedbackLaw:
    z = np.zeros(n_dof)
    return FeedbackLaw(kq=z, kv=z, q_ref=z, cm=z)


def simulate_prescribed(
    plant: Plant,
    motion: HubMotion,
    t_end: float,
    *,
    q_f0: np.ndarray | None = None,
    options: SolverOptions | None = None,
    n_save: int = 2001,
) -> xr.Dataset:
    """Integrate the beam's flexible coordinates under a prescribed hub motion.

    The hub row of the equations of motion (eq. 4, with the plant's kinetics: the paper's
    eq. 2 or the rotating-frame kinetics of :mod:`microbeam.model.kinetics`) is replaced by the
    profile; the flexible rows are integrated and the torque the motion needs is returned.

    Parameters
    ----------
    plant : Plant or HubBeamModel
        The plant (device, modes, theory, kinetics, nonlinearity).
    motion : HubMotion
        The prescribed hub motion (SI).
    t_end : float
        Horizon [s], > 0.
    q_f0 : array_like, optional
        ``(N,)`` initial modal deflections [m]; default zero (beam at rest, undeformed).
    options : SolverOptions, optional
        Method and tolerances (nondimensional units); default
        :data:`~microbeam.integrate.DEFAULT_OPTIONS`. The divergence bound applies to the
        flexible coordinates and their rates (the prescribed hub angle grows without bound
        by design).
    n_save : int
        Number of equally spaced output times in [0, t_end] (>= 2).

    Returns
    -------
    xarray.Dataset
        ``q_f`` (time, mode) [m], ``q_theta`` [rad], ``qdot_f`` [m/s], ``qdot_theta`` [rad/s],
        ``tau`` (the torque the motion needs) [N m], ``tip_deflection`` [m] (rotating frame),
        ``mechanical_energy`` [J] and ``power`` (``theta_t tau``) [W]; on a damped plant also
        ``damping_power`` (``-qdot_f.D qdot_f``) [W], so that the energy's rate is their sum.
        Attributes: plant, motion, solver, status (``"diverged"`` also when ``|tip| > L``: the
        beam model is no longer valid), message and the summary ``tip_deflection_min_m``,
        ``tip_deflection_final_m``, ``torque_max_N_m``.
    """
    p = as_plant(plant)
    model = p.model
    if p.batch_shape:
        raise ParameterError("simulate_prescribed takes one plant; take a lane with plant.take(i).")
    if not (isinstance(t_end, int | float) and np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end = {t_end!r} s must be a finite number > 0.")
    if not isinstance(n_save, int | np.integer) or n_save < 2:
        raise ParameterError(f"n_save = {n_save!r} must be an integer >= 2.")
    n, N = model.n_dof, model.n_modes
    x0 = np.zeros(2 * n)
    if q_f0 is not None:
        qf = np.asarray(q_f0, dtype=float)
        if qf.shape != (N,) or not np.all(np.isfinite(qf)):
            raise ParameterError(f"q_f0 has shape {qf.shape}; give {N} finite modal deflections [m].")
        x0[:N] = qf
    opts = SolverOptions.resolve(options)
    loop = nondim_system(p, _open_loop(n))
    sc = loop.scales
    profile = motion.to_profile(sc)
    system = dataclasses.replace(loop.system, profile=profile)
    s_end = float(t_end) / sc.time
    s_save = np.linspace(0.0, s_end, int(n_save))
    run = run_method(system, sc.to_nondim(x0), s_end, s_save, opts)
    k = run.n_valid
    t_nd = run.t_save[:k]
    y = run.y_save[:k].copy()
    for i, ti in enumerate(t_nd):  # the saved hub coordinates are the profile's
        y[i, N], y[i, n + N], _ = profile.motion(float(ti))
    x = sc.to_si(y)
    q, qd = x[:, :n], x[:, n:]
    _, tau_nd = state_derivatives(system, t_nd, y)
    tau = tau_nd * sc.torque
    tip = model.tip_deflection(q)
    terms = model.inertia
    kinetic = kinetic_energy_at(terms, q, qd) if terms is not None else model.kinetic_energy(qd)
    energy = kinetic + model.potential_energy(q)
    status = run.status
    message = f"{run.message} (times nondimensional: 1 unit = {float(sc.time):.6g} s)"
    length = float(model.device.length)
    if np.any(np.abs(tip) > length):
        first = int(np.argmax(np.abs(tip) > length))
        status = Status.DIVERGED
        message = (f"|tip deflection| exceeded the beam length L = {length:g} m at t = "
                   f"{t_nd[first] * sc.time:.6g} s: the model no longer describes the beam.")
        k = first + 1
        q, qd, tau, tip, energy, t_nd = q[:k], qd[:k], tau[:k], tip[:k], energy[:k], t_nd[:k]
    time = t_nd * sc.time
    data = {
        "q_f": (("time", "mode"), q[:, :N], {"units": "m", "long_name": "modal deflection q_f"}),
        "q_theta": ("time", q[:, N], {"units": "rad", "long_name": "prescribed hub angle"}),
        "qdot_f": (("time", "mode"), qd[:, :N], {"units": "m/s", "long_name": "modal velocity"}),
        "qdot_theta": ("time", qd[:, N], {"units": "rad/s", "long_name": "prescribed hub rate"}),
        "tau": ("time", tau, {"units": "N m", "long_name": "hub torque the motion needs"}),
        "tip_deflection": ("time", tip, {"units": "m", "long_name": "tip deflection (rotating frame)"}),
        "mechanical_energy": ("time", energy, {"units": "J", "long_name": "kinetic + elastic energy"}),
        "power": ("time", qd[:, N] * tau, {"units": "W", "long_name": "hub power theta_t tau"}),
    }
    if model.damped:  # d mechanical_energy / dt = power + damping_power
        data["damping_power"] = ("time", -np.einsum("tr,...rs,ts->t", qd[:, :N], model.damping, qd[:, :N]),
                                 {"units": "W", "long_name": "structural damping power -qdot_f.D qdot_f"})
    attrs = {
        "title": "microbeam beam under a prescribed hub motion",
        "microbeam_version": __version__,
        "plant": json.dumps(p.describe()),
        "motion": json.dumps(motion.to_dict()),
        "solver": opts.method,
        "rtol": opts.rtol,
        "atol": opts.atol,
        "tolerance_units": "nondimensional (time 1/omega_1, deflection h, angle h/L)",
        "time_scale_s": float(sc.time),
        "t_end_s": float(t_end),
        "t_final_s": float(time[-1]) if time.size else 0.0,
        "status": status.outcome,
        "message": message,
        "n_accepted": run.n_accepted,
        "tip_deflection_min_m": float(tip.min()) if tip.size else float("nan"),
        "tip_deflection_max_m": float(tip.max()) if tip.size else float("nan"),
        "tip_deflection_final_m": float(tip[-1]) if tip.size else float("nan"),
        "torque_max_N_m": float(np.abs(tau).max()) if tau.size else float("nan"),
        **check_slope(model, q, time, warn=status.success),
    }
    return xr.Dataset(
        data,
        coords={"time": ("time", time, {"units": "s", "long_name": "time"}),
                "mode": ("mode", np.arange(1, N + 1), {"units": "1", "long_name": "assumed mode r (eq. 3)"})},
        attrs=attrs,
    )
