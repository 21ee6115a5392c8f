"""Noise performance of the sampled loop: stationary RMS from the discrete Lyapunov equation, and Monte Carlo.

With the per-sample noise ``nu[k]`` (independent, zero mean, variances ``Sigma``:
:mod:`microbeam.implement.loop`), the linearised loop ``z[k+1] = F z[k] + G nu[k]`` has the
stationary covariance

    P = F P F^T + G Sigma G^T          (scipy.linalg.solve_discrete_lyapunov; needs rho(F) < 1),

so at the sample instants ``E w(L)^2 = t P t^T`` (tip row ``t``) and ``E u^2 = h P h^T`` (the
commanded torque, row ``h``); the applied torque adds the DAC and driver variances of the
present sample. The equation is linear in ``Sigma``: solved with one noise source at a time it
gives each source's contribution, and they add in variance. A held command is piecewise
constant, so the time RMS of the torque equals its sample RMS.

:func:`monte_carlo_rms` checks the numbers by the hybrid nonlinear simulation
(:mod:`microbeam.implement.hybrid`), written from the physical description (sensors, command
FIFO, observer, RK4 between samples), not from F and G: independent seeded chains from rest
at the set point, a burn-in of ``10 / (1 - rho)`` samples, then the mean square at the samples;
the spread of the chain means gives a normal confidence interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg as sla

from microbeam.closed_loop import Controller
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.implement.hybrid import hybrid_setup
from microbeam.implement.implementation import Implementation, check_count
from microbeam.implement.loop import DigitalLoop
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.progress import progress_bar

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["MonteCarloRMS", "NoiseRMS", "monte_carlo_rms", "stationary_rms"]


@dataclass(frozen=True, eq=False)
class NoiseRMS:
    """Stationary RMS of the sampled loop under white noise (Lyapunov), with each source's share.

    Attributes
    ----------
    impl : Implementation
        Rate, delay, sensors, observer, noise.
    spectral_radius : float
        ``rho(F)``.
    tip_rms_m : float
        RMS tip deflection at the samples [m].
    hub_angle_rms_rad : float
        RMS hub angle [rad].
    torque_rms_N_m : float
        RMS commanded torque [N m].
    applied_torque_rms_N_m : float
        RMS applied torque (command + DAC quantisation + driver noise) [N m].
    contributions : dict
        ``{source: {"tip_rms_m", "torque_rms_N_m"}}`` (they add in variance).
    """

    impl: Implementation
    spectral_radius: float
    tip_rms_m: float
    hub_angle_rms_rad: float
    torque_rms_N_m: float
    applied_torque_rms_N_m: float
    contributions: dict

    def to_dict(self) -> dict:
        """JSON-friendly dict (``rms_tip_deflection_m``, ``rms_torque_N_m``, ...)."""
        return {
            "rms_tip_deflection_m": self.tip_rms_m,
            "rms_hub_angle_rad": self.hub_angle_rms_rad,
            "rms_torque_N_m": self.torque_rms_N_m,
            "rms_applied_torque_N_m": self.applied_torque_rms_N_m,
            "spectral_radius": self.spectral_radius,
            "contributions": self.contributions,
            **self.impl.to_dict(),
        }

    @filldoc
    def plot(self, ax: Axes | None = None) -> Axes:
        """Draw the contributions (:func:`microbeam.figures.digital.plot_noise_budget`).

        {section_plot_ax}
        """
        from microbeam.figures.digital import plot_noise_budget

        return plot_noise_budget(self, ax)


def _covariance(loop: DigitalLoop, cols: np.ndarray) -> np.ndarray:
    g = loop.g[:, cols]
    p = sla.solve_discrete_lyapunov(loop.f, (g * loop.noise_variance[cols]) @ g.T)
    return 0.5 * (p + p.T)


def stationary_rms(loop: DigitalLoop) -> NoiseRMS:
    """Stationary RMS tip deflection, hub angle and torque of the sampled loop (Lyapunov).

    Parameters
    ----------
    loop : DigitalLoop
        The linearised sampled loop (:func:`~microbeam.implement.loop.digital_loop`).

    Returns
    -------
    NoiseRMS
        RMS values at the sample instants and each noise source's contribution.

    Raises
    ------
    ParameterError
        If the loop is unstable (no stationary state).
    """
    rho = loop.spectral_radius
    if rho >= 1.0:
        raise ParameterError(
            f"The sampled loop is unstable (spectral radius {rho:.6g} >= 1), so it has no "
            "stationary noise level; raise the rate or shorten the delay."
        )
    n_dof = loop.plant.n_modes + 1
    hub = np.zeros(loop.f.shape[0])
    hub[n_dof - 1] = loop.plant.state_unit[n_dof - 1]

    def rms(p, row):
        return math.sqrt(max(float(row @ p @ row), 0.0))

    p = _covariance(loop, np.arange(loop.g.shape[1]))
    contributions = {}
    for j, name in enumerate(loop.noise_names):
        if loop.noise_variance[j] > 0:
            pj = _covariance(loop, np.array([j]))
            contributions[name] = {
                "tip_rms_m": rms(pj, loop.tip_row),
                "torque_rms_N_m": rms(pj, loop.torque_row),
            }
    torque = rms(p, loop.torque_row)
    applied = math.sqrt(torque**2 + float(np.sum(loop.noise_variance[-2:])))
    return NoiseRMS(
        impl=loop.impl,
        spectral_radius=rho,
        tip_rms_m=rms(p, loop.tip_row),
        hub_angle_rms_rad=rms(p, hub),
        torque_rms_N_m=torque,
        applied_torque_rms_N_m=applied,
        contributions=contributions,
    )


@dataclass(frozen=True, eq=False)
class MonteCarloRMS:
    """Monte Carlo estimate of the stationary mean squares, with a normal confidence interval.

    Attributes
    ----------
    impl : Implementation
        The implementation (its seed seeds the chains).
    n_chains, n_burn, n_record : int
        Chains, burn-in and recorded samples per chain.
    level : float
        Confidence level of the intervals.
    tip_ms : tuple of float
        ``(mean, low, high)`` of the mean-square tip deflection at the samples [m^2].
    torque_ms : tuple of float
        The same for the commanded torque [N^2 m^2].
    lyapunov : NoiseRMS
        The Lyapunov prediction of the same loop.
    """

    impl: Implementation
    n_chains: int
    n_burn: int
    n_record: int
    level: float
    tip_ms: tuple[float, float, float]
    torque_ms: tuple[float, float, float]
    lyapunov: NoiseRMS

    @property
    def tip_inside(self) -> bool:
        """Whether the Lyapunov mean-square tip deflection lies inside the interval."""
        return self.tip_ms[1] <= self.lyapunov.tip_rms_m**2 <= self.tip_ms[2]

    @property
    def torque_inside(self) -> bool:
        """Whether the Lyapunov mean-square torque lies inside the interval."""
        return self.torque_ms[1] <= self.lyapunov.torque_rms_N_m**2 <= self.torque_ms[2]

    def to_dict(self) -> dict:
        """JSON-friendly dict: RMS estimates with intervals (square roots of the mean-square bounds)."""

        def rt(t):
            return [math.sqrt(max(v, 0.0)) for v in t]

        return {
            "rms_tip_deflection_mc_m": rt(self.tip_ms)[0],
            "rms_tip_deflection_mc_interval_m": rt(self.tip_ms)[1:],
            "rms_torque_mc_N_m": rt(self.torque_ms)[0],
            "rms_torque_mc_interval_N_m": rt(self.torque_ms)[1:],
            "confidence_level": self.level,
            "lyapunov_inside": {"tip": self.tip_inside, "torque": self.torque_inside},
            "n_chains": self.n_chains,
            "n_burn": self.n_burn,
            "n_record": self.n_record,
            **self.impl.to_dict(),
        }


@filldoc
def monte_carlo_rms(
    plant: Plant | HubBeamModel,
    controller: Controller,
    impl: Implementation,
    *,
    n_chains: int = 100,
    n_record: int | None = None,
    level: float = 0.99,
    substeps: int | None = None,
    progress: bool = False,
) -> MonteCarloRMS:
    """Mean-square tip deflection and torque by hybrid simulation of independent seeded chains.

    Parameters
    ----------
    {plant_digital}
    {controller_any}
    impl : Implementation
        With noise; ``impl.seed`` seeds the chains (``SeedSequence(seed).spawn``).
    n_chains : int
        Independent chains (>= 2).
    n_record : int, optional
        Recorded samples per chain (default ``20 / (1 - rho)``, about 20 correlation times).
    level : float
        Confidence level of the intervals, in (0, 1).
    substeps : int, optional
        RK4 steps per sample (default :func:`~microbeam.implement.hybrid.hybrid_setup`'s).
    progress : bool
        Show a rich progress bar on stderr.

    Returns
    -------
    MonteCarloRMS
        Means and intervals beside the Lyapunov prediction.
    """
    n_chains = check_count("n_chains", n_chains, 2)
    if n_record is not None:
        n_record = check_count("n_record", n_record, 1)
    if not 0 < level < 1:
        raise ParameterError(f"level = {level!r} must lie in (0, 1), e.g. 0.99.")
    if impl.noiseless:
        raise ParameterError(
            "impl has no noise, so every chain stays at rest; give impl.noise "
            "(e.g. NoiseSpec.parse('default') with observer 'kalman')."
        )
    setup = hybrid_setup(plant, controller, impl, substeps=substeps)
    lyap = stationary_rms(setup.loop)
    n_burn = math.ceil(10.0 / (1.0 - lyap.spectral_radius))
    if n_record is None:
        n_record = math.ceil(20.0 / (1.0 - lyap.spectral_radius))
    loop = setup.loop
    tip = loop.tip_row[: loop.plant.n_states]
    x0 = np.zeros(loop.plant.n_states)  # at rest at the set point (zero deflection, target angle)
    x0[: loop.plant.n_states // 2] = loop.plant.law_system.qref
    xh0 = None
    if loop.design is not None:
        xh0 = np.zeros(loop.design.n_states)
        xh0[: loop.design.n_states // 2] = loop.design.law_system.qref
    tip2, tau2 = np.empty(n_chains), np.empty(n_chains)
    seeds = np.random.SeedSequence(impl.seed).spawn(n_chains)
    with progress_bar(progress, n_chains, "Monte Carlo noise chains", unit="chains") as advance:
        for i, ss in enumerate(seeds):
            _, n_done, ys, _, ucmd, _, _ = setup.run(x0, n_burn + n_record, np.random.default_rng(ss), xh0)
            if n_done < n_burn + n_record:
                raise ParameterError(
                    f"chain {i} diverged at sample {n_done}; the noise drives the loop out of "
                    "its linear range (lower the noise or check the loop)."
                )
            tip2[i] = np.mean((ys[n_burn:-1] @ tip) ** 2)
            tau2[i] = np.mean((ucmd[n_burn:] * setup.law_torque_unit) ** 2)
            advance(1)
    from scipy.stats import norm  # scipy.stats (and scipy.optimize) load only for the interval

    z = float(norm.ppf(0.5 + level / 2))

    def interval(x):
        m, s = float(np.mean(x)), float(np.std(x, ddof=1) / math.sqrt(x.size))
        return (m, m - z * s, m + z * s)

    return MonteCarloRMS(
        impl=impl,
        n_chains=int(n_chains),
        n_burn=n_burn,
        n_record=int(n_record),
        level=level,
        tip_ms=interval(tip2),
        torque_ms=interval(tau2),
        lyapunov=lyap,
    )
