"""One call for the questions a builder asks first: is the sampled loop stable, how fast must it run,
how noisy is it, how much torque does it need (what ``microbeam implement`` prints).

:func:`analyse` assembles the linearised sampled loop (:func:`~microbeam.implement.loop.digital_loop`),
its minimum stable rate for the same delay (:func:`~microbeam.implement.rates.min_sample_rate`),
the stationary noise RMS when noise is given (:func:`~microbeam.implement.noise.stationary_rms`,
optionally confirmed by :func:`~microbeam.implement.noise.monte_carlo_rms`) and a hybrid nonlinear
run from ``x0`` (:func:`~microbeam.implement.hybrid.simulate_hybrid`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from microbeam.closed_loop import Controller
from microbeam.control.margins import StabilityMargins, stability_margins
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.implement.hybrid import simulate_hybrid
from microbeam.implement.implementation import Implementation
from microbeam.implement.loop import DigitalLoop, digital_loop
from microbeam.implement.noise import MonteCarloRMS, NoiseRMS, monte_carlo_rms, stationary_rms
from microbeam.implement.rates import MinRateResult, min_sample_rate
from microbeam.implement.trajectory import HybridResult
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant
from microbeam.record import Record

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["ImplementationReport", "analyse"]


@filldoc
@dataclass(frozen=True, eq=False, repr=False)
class ImplementationReport(Record):
    """Stability, minimum rate, noise RMS and a hybrid run of one digital implementation.

    Attributes
    ----------
    {impl_full}
    loop : DigitalLoop
        The linearised sampled loop.
    min_rate : MinRateResult or None
        Minimum stable rate for the same delay (None: not computed).
    noise : NoiseRMS or None
        Stationary RMS (None: noiseless, or the loop is unstable).
    monte_carlo : MonteCarloRMS or None
        Monte Carlo check of ``noise`` (None: not run).
    hybrid : HybridResult or None
        The hybrid nonlinear run (None: not run).
    margins : StabilityMargins or None
        Gain, phase, disk and delay margins at the plant input of the sampled loop with its delay
        (:func:`microbeam.control.margins.stability_margins`; None with an observer).
    """

    impl: Implementation
    loop: DigitalLoop
    min_rate: MinRateResult | None
    noise: NoiseRMS | None
    monte_carlo: MonteCarloRMS | None
    hybrid: HybridResult | None
    margins: StabilityMargins | None = None

    def to_dict(self) -> dict:
        """JSON-friendly dict with the keys of ``microbeam implement --json``."""
        loop = self.loop
        out = {
            "stable": loop.stable,
            "spectral_radius": loop.spectral_radius,
            "decay_rate_per_s": loop.decay_rate,
            "continuous_max_real_per_s": float(loop.plant.eigenvalues.real.max()),
            "min_sample_rate_hz": None if self.min_rate is None else self.min_rate.rate_hz,
            "delay_margin_s": None if self.min_rate is None else self.min_rate.delay_margin.delay_s,
            "observer_poles": None if loop.observer is None else loop.observer.poles,
            "margins": None if self.margins is None else self.margins.to_dict(),
            **self.impl.to_dict(),
        }
        if self.noise is not None:
            out.update({k: v for k, v in self.noise.to_dict().items() if k.startswith(("rms", "contrib"))})
        elif not self.impl.noiseless:
            out.update({"rms_tip_deflection_m": None, "rms_torque_N_m": None})
        if self.monte_carlo is not None:
            out["monte_carlo"] = {
                k: v
                for k, v in self.monte_carlo.to_dict().items()
                if k.startswith(("rms", "confidence", "lyapunov", "n_"))
            }
        if self.hybrid is not None:
            h = self.hybrid.to_dict()
            out.update(
                {
                    k: h[k]
                    for k in (
                        "status",
                        "message",
                        "n_samples",
                        "t_final_s",
                        "tau_peak_N_m",
                        "tau_sent_peak_N_m",
                        "saturated_fraction",
                        "q_f_peak_m",
                        "q_f_final_m",
                        "tip_final_m",
                        "energy_ratio",
                        "substeps",
                    )
                }
            )
            if self.impl.tau_max is not None and h["tau_peak_N_m"]:
                out["tau_max_over_peak"] = self.impl.tau_max / h["tau_peak_N_m"]
        return out

    @filldoc
    def plot(self, fig: Figure | None = None) -> Figure:
        """Draw the hybrid run (:func:`microbeam.figures.digital.plot_hybrid`).

        {section_plot_fig}
        """
        if self.hybrid is None:
            raise ParameterError(
                "this report has no hybrid run to draw; call analyse(..., t_end=...) with a horizon."
            )
        return self.hybrid.plot(fig)


@filldoc
def analyse(
    plant: Plant | HubBeamModel,
    controller: Controller,
    impl: Implementation,
    *,
    x0: np.ndarray | None = None,
    t_end: float | None = 3e-3,
    find_min_rate: bool = True,
    monte_carlo: int = 0,
    substeps: int | None = None,
    progress: bool = False,
) -> ImplementationReport:
    """Analyse one digital implementation of ``controller`` on ``plant``.

    Parameters
    ----------
    {plant_digital}
    {controller_any}
    {impl_full}
    x0 : array_like, optional
        Initial plant state of the hybrid run [SI]; default the paper's ``q_f = 1e-7 m``.
    t_end : float or None
        Horizon of the hybrid run [s]; None: no run.
    find_min_rate : bool
        Compute the minimum stable rate for the same delay.
    monte_carlo : int
        Chains of a Monte Carlo check of the noise RMS (0: none; needs noise).
    substeps : int, optional
        RK4 steps per sample of the hybrid runs.
    progress : bool
        Show rich progress bars on stderr.

    Returns
    -------
    ImplementationReport
        Everything above, with the implementation.
    """
    if (
        isinstance(monte_carlo, bool)
        or not isinstance(monte_carlo, int | np.integer)
        or monte_carlo < 0
        or monte_carlo == 1
    ):
        raise ParameterError(f"monte_carlo = {monte_carlo!r} must be 0 (none) or a number of chains >= 2.")
    if monte_carlo and impl.noiseless:
        raise ParameterError(
            "a Monte Carlo check needs noise; give impl.noise (--noise), e.g. 'default' "
            "with observer 'kalman'."
        )
    p = as_plant(plant)
    if x0 is None:
        from microbeam.simulate import initial_state

        x0 = initial_state(p, q_f=1e-7)
    loop = digital_loop(p, controller, impl)
    min_rate = min_sample_rate(p, controller, impl, progress=progress) if find_min_rate else None
    noise = stationary_rms(loop) if (not impl.noiseless and loop.stable) else None
    mc = None
    if monte_carlo:
        if noise is None:
            raise ParameterError(
                "a Monte Carlo check needs a stable sampled loop; raise the rate above the minimum "
                "stable rate."
            )
        mc = monte_carlo_rms(
            p, controller, impl, n_chains=int(monte_carlo), substeps=substeps, progress=progress
        )
    hybrid = None if t_end is None else simulate_hybrid(p, controller, impl, x0, t_end, substeps=substeps)
    margins = stability_margins(p, controller, impl) if impl.observer == "none" else None
    return ImplementationReport(
        impl=impl, loop=loop, min_rate=min_rate, noise=noise, monte_carlo=mc, hybrid=hybrid, margins=margins
    )
