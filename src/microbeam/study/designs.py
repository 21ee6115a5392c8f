"""The designs of a study, built from its stage records, and the row each gets in the comparison.

Every design is rebuilt from what its stage stored (normalised CL gains, the LQR weight, the robust
design's SI gains), so a resumed study continues with exactly the controllers it computed. Every
row is measured by the same functions on the same truth plant and hardware
(:func:`measure_design`): the worst sampled decay over the set
(:func:`~microbeam.control.tune.sampled.sampled_certificate`), the margins at the plant input
(:func:`~microbeam.control.margins.stability_margins`, continuous, and the delay margin of the
sampled loop), the minimum stable sample rate with the delay
(:func:`~microbeam.implement.rates.min_sample_rate`), the nonlinear saturated sampled run
(:func:`~microbeam.implement.hybrid.simulate_hybrid` on the truth plant: its peak commanded
torque, the ratio of the final to the initial :func:`state_energy`, the saturated share and the
outcome), the stationary noise RMS
(:func:`~microbeam.implement.noise.stationary_rms`, when the hardware has noise) and the saturation
region (:func:`~microbeam.implement.saturation.saturation_region`: the initial deflections from
which the saturated loop still converges).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from microbeam.closed_loop import Controller
from microbeam.control.baselines import design_lqr
from microbeam.control.gains import Gains
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.control.state_feedback import StateFeedback
from microbeam.docstrings import filldoc
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.study.spec import StudySpec

__all__ = ["SATURATION_FACTORS", "build_design", "measure_design", "run_horizon", "state_energy"]

#: Initial deflections of the saturation region, in multiples of the study's initial deflection.
SATURATION_FACTORS = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0)


def build_design(kind: str, record: dict, model: HubBeamModel) -> Controller:
    """The controller of one design from its stage record.

    Parameters
    ----------
    kind : str
        ``paper``/``tuned`` (``record["gains"]``: normalised CL gains), ``lqr``
        (``record["input_weight"]``) or ``robust`` (``record["gains_si"]``: ``kq``, ``kv``).
    record : dict
        What the stage stored.
    model : HubBeamModel
        The one-mode design model (eq. 2).

    Returns
    -------
    Controller
        The design.
    """
    if kind in ("paper", "tuned"):
        g = record["gains"]
        return design_controlled_lagrangian(
            model, Gains(abar=tuple(g["abar"]), epsbar=g["epsbar"], omegabar=g["omegabar"]))
    if kind == "lqr":
        return design_lqr(model, input_weight=float(record["input_weight"]))
    k = record["gains_si"]
    return StateFeedback(model=model, kq=np.asarray(k["kq"]), kv=np.asarray(k["kv"]), label="robust")


def state_energy(plant: Plant, ds) -> np.ndarray:
    """``|x~|^2`` of the plant state at the samples, in the units of the plant's scales [-].

    A measure of the distance to the set point that is the same for every design (a controller's
    own Lyapunov function is not: that of a static state feedback is of its design model only), so
    the confirmation of every row applies one criterion
    (:func:`~microbeam.implement.trajectory.convergence`).

    Parameters
    ----------
    plant : Plant
        The plant simulated.
    ds : xarray.Dataset
        A hybrid run (:func:`~microbeam.implement.hybrid.simulate_hybrid`).

    Returns
    -------
    numpy.ndarray
        One value per sample.
    """
    from microbeam.scaling import Scales

    x = np.concatenate([ds.q_f.values, ds.q_theta.values[:, None], ds.qdot_f.values,
                        ds.qdot_theta.values[:, None]], axis=1)
    return np.sum((x / np.asarray(Scales.from_model(plant.model).state, dtype=float)) ** 2, axis=1)


#: The nonlinear runs last at least this many time constants ``1 / decay`` of the nominal sampled loop.
TIME_CONSTANTS = 5.0
#: ... and at most this many times the study's horizon.
HORIZON_CAP = 20.0


@filldoc
def run_horizon(spec: StudySpec, plant: Plant, nominal_decay: float) -> float:
    """Horizon [s] of a design's nonlinear runs: the study's, or longer for a slowly decaying design.

    ``max(T_h, min(TIME_CONSTANTS / sigma, HORIZON_CAP T_h))`` with ``T_h`` the study's
    ``horizon_periods`` periods of the first locked mode and ``sigma`` the nominal sampled decay
    rate, so that a converging run has had time to converge (the energy falls by about
    ``exp(-2 TIME_CONSTANTS)``), whatever the design's speed.

    Parameters
    ----------
    {study_spec}
    {plant_truth}
    nominal_decay : float
        Decay rate of the nominal sampled loop [1/s] (<= 0: unstable, the study's horizon).

    Returns
    -------
    float
        The horizon [s].
    """
    base = 2.0 * math.pi * spec.horizon_periods / plant.model.omega1
    if not nominal_decay > 0:
        return base
    return max(base, min(TIME_CONSTANTS / nominal_decay, HORIZON_CAP * base))


def _finite(x) -> float | None:
    return float(x) if x is not None and math.isfinite(float(x)) else None


@filldoc
def measure_design(spec: StudySpec, plant: Plant, controller: Controller, *, saturation: bool = True,
                   dataset: Path | None = None) -> dict:
    """One row of the comparison: every criterion on the truth plant and hardware (module docstring).

    Parameters
    ----------
    spec : StudySpec
        The study (set, hardware, initial deflection, horizon).
    {plant_truth}
    controller : Controller
        The design.
    saturation : bool
        Also map the saturation region (a few hybrid runs).
    dataset : Path, optional
        Write the saturated hybrid run here (netCDF, atomically).

    Returns
    -------
    dict
        ``certificate`` (sampled, over the set), ``margins``, ``min_sample_rate_hz``,
        ``confirmation`` (the saturated hybrid run), ``peak_torque_N_m`` (its peak command),
        ``noise`` and ``saturation_region`` (None when not computed).
    """
    from microbeam.control.margins import stability_margins
    from microbeam.control.tune.sampled import sampled_certificate
    from microbeam.implement.hybrid import simulate_hybrid
    from microbeam.implement.rates import min_sample_rate
    from microbeam.implement.trajectory import convergence
    from microbeam.simulate import initial_state

    hw = spec.hardware
    cert = sampled_certificate(plant, controller, spec.uncertainty, hw, n_grid=spec.grid)
    full_state = hw.observer == "none"
    margins = stability_margins(plant, controller, hw if full_state else None).to_dict()
    rate = min_sample_rate(plant, controller, hw)
    t_end = run_horizon(spec, plant, cert["nominal_decay_rate_1_s"])
    x0 = initial_state(plant, spec.initial_deflection)
    run = simulate_hybrid(plant, controller, hw, x0, t_end)
    ds = run.dataset
    if dataset is not None:
        from microbeam.io import write_netcdf_atomic

        write_netcdf_atomic(ds, dataset)
    ok, reason, measures = convergence(state_energy(plant, ds), ds.tau_command.values, hw.tau_max)
    status = run.status
    cmd = ds.tau_command.values
    confirmation = {"status": status.outcome, "converged": bool(status.success and ok), "reason": reason,
                    "energy_ratio": measures["energy_ratio"], "energy": "state energy |x~|^2 (plant scales)",
                    "saturated_fraction": measures["saturated_fraction"],
                    "t_end_s": float(ds.time.values[-1]), "samples": int(ds.attrs["n_samples"])}
    noise = None
    if not hw.noiseless:
        from microbeam.implement.loop import digital_loop
        from microbeam.implement.noise import stationary_rms

        loop = digital_loop(plant, controller, hw)
        noise = stationary_rms(loop).to_dict() if loop.stable else None
    region = None
    if saturation:
        from microbeam.implement.saturation import saturation_region

        quiet = replace(hw, noise=None)
        q = [f * spec.initial_deflection for f in SATURATION_FACTORS]
        region = saturation_region(plant, controller, quiet, q, t_end=t_end).to_dict()
    return {
        "certificate": cert,
        "worst_case_decay_rate_1_s": cert["worst_case_decay_rate_1_s"],
        "stable_on_set": cert["stable_on_set"],
        "margins": margins,
        "min_sample_rate_hz": math.inf if rate.rate_hz is None else float(rate.rate_hz),  # inf: no rate
        "peak_torque_N_m": _finite(np.nanmax(np.abs(cmd))) if np.any(np.isfinite(cmd)) else None,
        "confirmation": confirmation,
        "noise": noise,
        "saturation_region": region,
    }
