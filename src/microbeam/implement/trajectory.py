"""What a hybrid run produced: its dataset (states at the samples, torques, measurements, estimates).

:func:`hybrid_dataset` converts the kernel's nondimensional arrays to SI and records how the run
was made (rate, delay, sensors, observer, noise, seed, plant, controller, status);
:class:`HybridResult` holds the dataset with its summary (:meth:`HybridResult.to_dict`) and figure.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from microbeam import __version__
from microbeam.closed_loop import Controller
from microbeam.docstrings import filldoc
from microbeam.feedback import embed_coordinates
from microbeam.implement.implementation import Implementation
from microbeam.implement.loop import DigitalLoop
from microbeam.integrate import Status
from microbeam.model.plant import Plant
from microbeam.record import Record

if TYPE_CHECKING:  # xarray loads when a dataset is built
    import xarray as xr
    from matplotlib.figure import Figure

__all__ = ["ENERGY_GROWTH_LIMIT", "SATURATION_SHARE_LIMIT", "HybridResult", "convergence", "hybrid_dataset"]

#: A run that reached its horizon is ``not_converged`` when its final energy exceeds its initial
#: energy times this (it did not approach the set point) ...
ENERGY_GROWTH_LIMIT = 1.0
#: ... or when the commanded torque exceeded ``tau_max`` at more than this share of the samples.
SATURATION_SHARE_LIMIT = 0.5


def convergence(energy: np.ndarray, tau_command: np.ndarray, tau_max: float | None) -> tuple[bool, str, dict]:
    """Whether a run that reached its horizon approached its set point (docs/implement.md, "Outcomes").

    Parameters
    ----------
    energy : numpy.ndarray
        The controller's Lyapunov function at the samples [J] (E-hat of eq. 17 for the CL).
    tau_command : numpy.ndarray
        The law's torque at the samples before saturation [N m] (NaN entries ignored).
    tau_max : float or None
        Saturation level [N m]; None: unlimited.

    Returns
    -------
    tuple
        ``(converged, reason, measures)``: the reason is empty when converged; the measures are
        ``energy_ratio`` (final / initial, None for a zero initial energy) and ``saturated_fraction``.
    """
    e = np.asarray(energy, dtype=float)
    cmd = np.asarray(tau_command, dtype=float)
    cmd = cmd[np.isfinite(cmd)]
    ratio = float(e[-1] / e[0]) if e.size and e[0] != 0 and np.isfinite(e[-1]) else None
    share = float(np.mean(np.abs(cmd) > tau_max)) if tau_max is not None and cmd.size else 0.0
    reasons = []
    if ratio is not None and not ratio <= ENERGY_GROWTH_LIMIT:
        reasons.append(f"the energy grew x{ratio:.3g} over the run (it must not grow)")
    if share > SATURATION_SHARE_LIMIT:
        reasons.append(
            f"the torque was saturated at {100 * share:.1f} % of the samples (limit "
            f"{100 * SATURATION_SHARE_LIMIT:.0f} %)"
        )
    return not reasons, "; ".join(reasons), {"energy_ratio": ratio, "saturated_fraction": share}


@dataclass(frozen=True, eq=False, repr=False)
class HybridResult(Record):
    """One hybrid run: the dataset and its summary.

    Attributes
    ----------
    dataset : xarray.Dataset
        States at the samples, torques, measurements, estimates, energy (attributes: the
        implementation, plant, controller, status).
    impl : Implementation
        The implementation it ran.
    """

    dataset: xr.Dataset
    impl: Implementation

    @property
    def status(self) -> Status:
        """Outcome of the run: ``SUCCESS``, ``DIVERGED`` or ``NOT_CONVERGED`` (:func:`convergence`)."""
        return Status.of(self.dataset)

    def to_dict(self) -> dict:
        """JSON-friendly summary: status, peaks, final state, saturation, and the implementation."""
        ds = self.dataset
        cmd = ds.tau_command.values
        sent = ds.tau_sent.values
        _, _, measures = convergence(ds.energy.values, cmd, self.impl.tau_max)
        return {
            "status": self.status.outcome,
            "message": ds.attrs["message"],
            "n_samples": int(ds.attrs["n_samples"]),
            "t_final_s": float(ds.time.values[-1]),
            "tau_peak_N_m": float(np.nanmax(np.abs(cmd))) if np.any(np.isfinite(cmd)) else None,
            "tau_sent_peak_N_m": float(np.nanmax(np.abs(sent))) if np.any(np.isfinite(sent)) else None,
            "saturated_fraction": measures["saturated_fraction"],
            "q_f_peak_m": float(np.max(np.abs(ds.q_f.isel(mode=0).values))),
            "q_f_final_m": float(ds.q_f.isel(time=-1, mode=0)),
            "q_theta_final_rad": float(ds.q_theta.isel(time=-1)),
            "tip_final_m": float(ds.tip_deflection.isel(time=-1)),
            "energy_ratio": measures["energy_ratio"],
            "substeps": int(ds.attrs["substeps"]),
            **self.impl.to_dict(),
        }

    @filldoc
    def plot(self, fig: Figure | None = None) -> Figure:
        """Draw the run (:func:`microbeam.figures.digital.plot_hybrid`).

        {section_plot_fig}
        """
        from microbeam.figures.digital import plot_hybrid

        return plot_hybrid(self, fig)


def hybrid_dataset(
    loop: DigitalLoop,
    p: Plant,
    ctrl: Controller,
    tq: float,
    substeps: int,
    status: Status,
    arrays: tuple,
    t_end: float,
) -> xr.Dataset:
    """The dataset of a hybrid run from the kernel's arrays (SI, ``units`` on every variable).

    Parameters
    ----------
    loop : DigitalLoop
        The sampled loop (units, observer).
    p : Plant
        The plant.
    ctrl : Controller
        The controller (its ``energy`` is evaluated on the plant state).
    tq : float
        Torque unit of the law [N m].
    substeps : int
        RK4 steps per sample.
    status : Status
        Outcome of the kernel.
    arrays : tuple
        ``(n_done, states, estimates, commanded, sent, measured)`` from the kernel.
    t_end : float
        Requested horizon [s].

    Returns
    -------
    xarray.Dataset
        Variables and attributes of :func:`~microbeam.implement.hybrid.simulate_hybrid`.
    """
    impl = loop.impl
    n_done, ys, xhs, ucmd, usent, yms = arrays
    model = p.model
    nq = model.n_dof
    x = ys[: n_done + 1] * loop.plant.state_unit
    q, qd = x[:, :nq], x[:, nq:]
    time = np.arange(n_done + 1) / impl.rate_hz
    pad = np.full(1, np.nan)
    pm = embed_coordinates(ctrl.model.n_modes, p.n_modes)
    data = {
        "q_f": (
            ("time", "mode"),
            q[:, :-1],
            {"units": "m", "long_name": "modal deflection q_f at the samples"},
        ),
        "q_theta": ("time", q[:, -1], {"units": "rad", "long_name": "hub angle q_theta"}),
        "qdot_f": (("time", "mode"), qd[:, :-1], {"units": "m/s", "long_name": "modal velocity"}),
        "qdot_theta": ("time", qd[:, -1], {"units": "rad/s", "long_name": "hub angular velocity"}),
        "tip_deflection": (
            "time",
            model.tip_deflection(q),
            {"units": "m", "long_name": "tip deflection w(L)"},
        ),
        "tau_command": (
            "time",
            np.concatenate([ucmd[:n_done] * tq, pad]),
            {"units": "N m", "long_name": "torque computed by the law at the sample (NaN: last)"},
        ),
        "tau_sent": (
            "time",
            np.concatenate([usent[:n_done] * tq, pad]),
            {"units": "N m", "long_name": "torque sent to the actuator (saturated, quantised)"},
        ),
        "energy": (
            "time",
            ctrl.energy(q @ pm.T, qd @ pm.T),
            {"units": "J", "long_name": "controller's Lyapunov function on the plant state (E-hat)"},
        ),
    }
    coords = {
        "time": ("time", time, {"units": "s", "long_name": "sample instant k T"}),
        "mode": ("mode", np.arange(1, p.n_modes + 1), {"units": "1", "long_name": "mode number"}),
    }
    if loop.design is not None:
        xe = xhs[: n_done + 1] * loop.design.state_unit
        data["q_f_estimate"] = ("time", xe[:, 0], {"units": "m", "long_name": "observer estimate of q_f"})
        data["q_theta_estimate"] = (
            "time",
            xe[:, 1],
            {"units": "rad", "long_name": "observer estimate of q_theta"},
        )
        units = {"hub": "rad", "tip": "m", "root-strain": "1"}
        data["measurement"] = (
            ("time", "sensor"),
            np.concatenate([yms[:n_done], np.full((1, len(impl.sensors)), np.nan)]),
            {
                "units": ", ".join(units[s] for s in impl.sensors),
                "long_name": "sensor readings (noise, ADC) per sensor (NaN: last)",
            },
        )
        coords["sensor"] = ("sensor", list(impl.sensors), {"units": "1", "long_name": "sensor name"})
    message = (
        f"reached t_end = {t_end:g} s in {n_done} samples"
        if status is Status.SUCCESS
        else f"stopped at sample {n_done} (t = {n_done / impl.rate_hz:.6g} s): the state left the bound; the "
        "sampled loop is unstable for this rate, delay or saturation"
    )
    if status is Status.SUCCESS:
        ok, reason, _ = convergence(data["energy"][1], data["tau_command"][1], impl.tau_max)
        if not ok:
            status = Status.NOT_CONVERGED
            message = (
                f"reached t_end = {t_end:g} s in {n_done} samples but did not approach the set point: "
                f"{reason}; lower the gains, raise --tau-max or lengthen --t-end"
            )
    attrs = {
        "title": "microbeam hybrid simulation (sampled controller, continuous plant)",
        "microbeam_version": __version__,
        "implementation": json.dumps(impl.to_dict()),
        "sample_rate_hz": impl.rate_hz,
        "delay_s": impl.delay_s,
        "delay_samples": impl.delay,
        "sensors": ",".join(impl.reads),
        "observer": impl.observer,
        "noise": json.dumps(None if impl.noise is None else impl.noise.to_dict()),
        "seed": impl.seed,
        "plant": json.dumps(p.describe()),
        "controller": ctrl.describe()["controller"] if hasattr(ctrl, "describe") else ctrl.name,
        "substeps": substeps,
        "n_samples": n_done,
        "t_end_s": float(t_end),
        "status": status.outcome,
        "message": message,
    }
    import xarray as xr

    return xr.Dataset(data, coords=coords, attrs=attrs)
