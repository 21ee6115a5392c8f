"""Nonlinear confirmation of a certified worst point (docs/tuning.md, "The certificate").

:func:`confirm_worst_point` simulates the nonlinear closed loop at the worst point of a set
(:func:`microbeam.simulate.simulate`), started on the slowest eigenvector of the linearised loop
there, scaled to a nondimensional state norm ``amplitude / h`` (about the elastic energy of a
first-mode deflection ``amplitude``, so a high mode is not started at a large strain). Along the
trajectory the modulus of that mode's modal coordinate (projection on its left eigenvector) is the
envelope of the mode; its fitted exponential rate (:func:`envelope_rate`) must match the predicted
``max Re(lambda)``. Whether the run is stable at all is the one rule of :mod:`microbeam.verdict`
(:attr:`NonlinearConfirmation.stable`), as for the Monte Carlo confirmation and spillover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from microbeam.closed_loop import linearize
from microbeam.docstrings import filldoc
from microbeam.integrate.options import SolverOptions
from microbeam.integrate.status import Status
from microbeam.model.plant import Plant
from microbeam.record import Record, quantity
from microbeam.scaling import Scales
from microbeam.simulate import simulate
from microbeam.verdict import envelope_ratio, nonlinear_stable

__all__ = ["NonlinearConfirmation", "confirm_worst_point", "envelope_rate"]


@dataclass(frozen=True, repr=False)
class NonlinearConfirmation(Record):
    """Nonlinear simulation of the worst point (see the module docstring).

    Attributes
    ----------
    verdict : str
        ``"confirmed"`` (the envelope follows the predicted rate within 10 %, decaying or, at an
        unstable point, growing), ``"confirmed: diverged"`` (an unstable point whose response left
        the integrator's bound), ``"decays"`` (it decays at another rate), ``"does not decay"``, or
        ``"failed: <status>"``.
    envelope_rate_1_s : float
        Fitted exponential rate of the envelope of the slowest mode along the nonlinear response
        (modulus of its modal coordinate) [1/s] (< 0: decaying).
    predicted_rate_1_s : float
        ``max Re(lambda)`` of the linearised loop at the point [1/s].
    t_end_s : float
        Horizon [s].
    status : Status
        Outcome of the simulation (its label in :meth:`to_dict`).
    peak_torque_N_m : float
        ``max |tau|`` of the response [N m].
    initial_amplitude_m : float
        Largest modal deflection of the initial state [m].
    envelope_ratio : float
        The mode's envelope over the last tenth of the run over that over the first tenth [-]: with
        the status, the verdict of the rule shared with robustness and spillover (:attr:`stable`).
    """

    verdict: str = quantity("", "confirmed, decays, does not decay or failed: <status>")
    envelope_rate_1_s: float = quantity("1/s", "fitted exponential rate of the slowest mode's envelope")
    predicted_rate_1_s: float = quantity("1/s", "max Re(lambda) of the linearised loop at the point")
    t_end_s: float = quantity("s", "horizon")
    status: Status = quantity("", "outcome of the simulation")
    peak_torque_N_m: float = quantity("N m", "max |tau| of the response")
    initial_amplitude_m: float = quantity("m", "largest modal deflection of the initial state")
    envelope_ratio: float = quantity("1", "the slowest mode's envelope, last tenth over first tenth "
                                          "(microbeam.verdict)", default=math.nan)

    @property
    def stable(self) -> bool:
        """The nonlinear verdict of :func:`microbeam.verdict.nonlinear_stable` (the rule of the Monte Carlo
        confirmation and of spillover): reached the horizon and :attr:`envelope_ratio` < 1."""
        return nonlinear_stable(self.status, self.envelope_ratio)


def envelope_rate(time: np.ndarray, amplitude: np.ndarray, skip: float = 0.05) -> float:
    """Exponential rate [1/s] of an envelope: least-squares slope of ``log(amplitude)`` against time.

    Parameters
    ----------
    time : numpy.ndarray
        ``(k,)`` sample times [s].
    amplitude : numpy.ndarray
        ``(k,)`` envelope samples (> 0; any unit), e.g. the modulus of a modal coordinate.
    skip : float
        Fraction of the samples left out at the start.

    Returns
    -------
    float
        The fitted rate (NaN with fewer than three usable samples).
    """
    t, a = np.asarray(time, dtype=float), np.asarray(amplitude, dtype=float)
    keep = (np.arange(t.size) >= skip * t.size) & (a > 0) & np.isfinite(a)
    if keep.sum() < 3:
        return math.nan
    return float(np.polyfit(t[keep], np.log(a[keep]), 1)[0])


@filldoc
def confirm_worst_point(
    controller, plant: Plant, point: dict, amplitude: float, max_periods: float
) -> NonlinearConfirmation:
    """Simulate one point of a set from its slowest eigenvector; fit the rate of that mode's envelope.

    Parameters
    ----------
    {controller_one}
    {plant_nominal}
    point : dict
        Parameter -> relative change of the point (eq. 28).
    amplitude : float
        Size of the initial state [m]: nondimensional state norm ``amplitude / h``.
    max_periods : float
        Longest horizon, in periods of the first locked mode (the horizon is otherwise three
        time constants of the mode, at most 200 of its periods).

    Returns
    -------
    NonlinearConfirmation
        Verdict, fitted and predicted rates, horizon, status and peak torque.
    """
    pw = plant.with_changes(point)
    sc = Scales.from_model(pw.model)
    w, v = np.linalg.eig(linearize(pw, controller).state_matrix_nondim)
    k = int(np.argmax(w.real))
    rate, freq = float(w[k].real / sc.time), float(abs(w[k].imag) / sc.time)
    vk = v[:, k] * np.exp(-1j * np.angle(v[int(np.argmax(np.abs(v[:, k]))), k]))
    y0 = np.real(vk) * (amplitude / pw.model.device.thickness) / np.linalg.norm(np.real(vk))
    n = pw.model.n_dof
    ref = np.zeros(2 * n)
    ref[n - 1] = getattr(controller, "target_angle", 0.0)
    x0 = sc.to_si(y0) + ref
    t_end = 3.0 / max(abs(rate), 1e-12)
    if freq > 0:
        t_end = min(t_end, 200 * 2 * math.pi / freq)
    t_end = min(t_end, max_periods * 2 * math.pi / pw.model.omega1)
    ds = simulate(pw, controller, x0, t_end, n_save=2001,
                  options=SolverOptions(rtol=1e-10, atol=1e-13, max_steps=2_000_000))
    status = Status.of(ds)
    x = np.concatenate(
        [ds.q_f.values, ds.q_theta.values[:, None], ds.qdot_f.values, ds.qdot_theta.values[:, None]], axis=1
    )
    z = np.abs((sc.to_nondim(x - ref)) @ np.linalg.inv(v)[k])  # the slowest mode's modal coordinate
    env = envelope_rate(ds.time.values, z)
    if status.diverged and rate > 0:
        verdict = "confirmed: diverged"
    elif not status.success:
        verdict = f"failed: {status.outcome}"
    elif math.isfinite(env) and np.sign(env) == np.sign(rate) and abs(env - rate) <= 0.1 * abs(rate):
        verdict = "confirmed"
    else:
        verdict = "decays" if env < 0 else "does not decay"
    return NonlinearConfirmation(
        verdict=verdict,
        envelope_rate_1_s=env,
        predicted_rate_1_s=rate,
        t_end_s=float(t_end),
        status=status,
        peak_torque_N_m=float(np.max(np.abs(ds.tau.values))),
        initial_amplitude_m=float(np.max(np.abs(x0[: n - 1]))),
        envelope_ratio=envelope_ratio(z),
    )
