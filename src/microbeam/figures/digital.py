"""Figures of the digital implementation (compute first, plot second: :mod:`microbeam.implement`).

Every function takes a result of :mod:`microbeam.implement` and optional axes (or a figure) and
returns them; object-oriented matplotlib only, so they work with the Agg backend.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from microbeam.docstrings import filldoc

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from microbeam.implement import (
        HybridResult,
        Implementation,
        MinRateResult,
        NoiseRMS,
        SampledRobustness,
        SaturationRegion,
    )

__all__ = [
    "plot_hybrid",
    "plot_min_rate",
    "plot_noise_budget",
    "plot_rate_map",
    "plot_sampled_robustness",
    "plot_saturation_region",
]


def _axes(ax: Axes | None, size: tuple[float, float] = (6.4, 4.2)) -> Axes:
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained").add_subplot()


def _setup_text(impl: Implementation) -> str:
    d = impl.to_dict()
    obs = d["observer"] if d["observer"] == "none" else f"{d['observer']} ({','.join(d['sensors'])})"
    return (
        f"f_s = {d['sample_rate_hz'] / 1e6:.4g} MHz, delay = {d['delay_samples']:.3g} "
        f"sample{'' if d['delay_samples'] == 1 else 's'} "
        f"({d['delay_s'] * 1e6:.3g} us), observer {obs}"
    )


@filldoc
def plot_hybrid(result: HybridResult, fig: Figure | None = None) -> Figure:
    """Tip deflection, hub angle, torque and energy of a hybrid run.

    Parameters
    ----------
    result : HybridResult
        Result of :func:`microbeam.implement.simulate_hybrid`.
    {fig_hybrid}

    Returns
    -------
    {returns_fig}
    """
    from matplotlib.figure import Figure

    ds = result.dataset
    fig = fig if fig is not None else Figure(figsize=(9.0, 6.0), layout="constrained")
    ax = fig.subplots(2, 2, sharex=True).ravel()
    t = ds.time.values * 1e3
    ax[0].plot(t, ds.tip_deflection.values * 1e9, lw=0.8, label="plant")
    ax[0].set_ylabel("tip deflection w(L) [nm]")
    ax[1].plot(t, ds.q_theta.values * 1e6, lw=0.8, label="plant")
    ax[1].set_ylabel(r"hub angle $q_\theta$ [$\mu$rad]")
    if "q_theta_estimate" in ds:
        tip1 = (
            float(np.asarray(result.dataset.tip_deflection.values[0]) / ds.q_f.values[0, 0])
            if ds.q_f.values[0, 0]
            else 2.0
        )
        ax[0].plot(t, ds.q_f_estimate.values * tip1 * 1e9, lw=0.6, ls="--", label="estimate")
        ax[1].plot(t, ds.q_theta_estimate.values * 1e6, lw=0.6, ls="--", label="estimate")
        ax[0].legend(fontsize=8)
    ax[2].plot(t, ds.tau_command.values * 1e12, lw=0.8, label="law")
    ax[2].plot(t, ds.tau_sent.values * 1e12, lw=0.6, ls="--", label="sent")
    if result.impl.tau_max is not None:
        for s in (1, -1):
            ax[2].axhline(s * result.impl.tau_max * 1e12, color="k", lw=0.6, ls=":")
    ax[2].set_ylabel("torque [pN m]")
    ax[2].legend(fontsize=8)
    e = np.abs(ds.energy.values)
    ax[3].semilogy(t, np.where(e > 0, e, np.nan), lw=0.8)
    ax[3].set_ylabel(r"$\hat E$ [J]")
    for a in ax[2:]:
        a.set_xlabel("time [ms]")
    fig.suptitle(f"{_setup_text(result.impl)}: {ds.attrs['status']}", fontsize=10)
    return fig


@filldoc
def plot_min_rate(result: MinRateResult, ax: Axes | None = None) -> Axes:
    """Decay rate ``f_s ln rho`` of the sampled loop against the rate, with the minimum stable rate.

    Parameters
    ----------
    result : MinRateResult
        Result of :func:`microbeam.implement.min_sample_rate`.
    {ax}

    Returns
    -------
    {returns_ax}
    """
    ax = _axes(ax)
    ax.semilogx(result.rates_hz, result.rates_hz * np.log(result.radii), ".", ms=2,
                label=r"$f_s \ln\rho$ (rates evaluated)")
    ax.axhline(0.0, color="k", lw=0.6)
    if result.rate_hz is not None:
        ax.axvline(result.rate_hz, color="C3", lw=0.8, label=f"f* = {result.rate_hz / 1e3:.4g} kHz")
    if result.predicted_hz is not None:
        ax.axvline(result.predicted_hz, color="C2", lw=0.8, ls="--",
                   label=f"(D + 1/2)/tau* = {result.predicted_hz / 1e3:.4g} kHz")
    ax.set_xlabel("sample rate f_s [Hz]")
    ax.set_ylabel("decay rate of the sampled loop [1/s] (< 0: stable)")
    ax.set_title(_setup_text(result.impl), fontsize=8)
    ax.legend(fontsize=8)
    return ax


@filldoc
def plot_rate_map(ds: xr.Dataset, ax: Axes | None = None) -> Axes:
    """Stability map over sample rate and delay: the growth rate ``f_s ln rho``, its zero and f*(delay).

    Parameters
    ----------
    ds : xarray.Dataset
        Result of :func:`microbeam.implement.rate_map`.
    {ax}

    Returns
    -------
    {returns_ax}
    """
    from matplotlib.colors import TwoSlopeNorm

    ax = _axes(ax, (7.0, 4.6))
    f = ds.sample_rate.values
    dl = ds.delay.values * (1e6 if ds.attrs["delay_unit"] == "s" else 1.0)
    z = ds.decay_rate.values.T
    finite = z[np.isfinite(z)]
    lo = min(float(finite.min()), -1e-9) if finite.size else -1.0
    hi = max(float(finite.max()), 1e-9) if finite.size else 1.0
    mesh = ax.pcolormesh(f, dl, z, shading="nearest", cmap="RdBu_r", norm=TwoSlopeNorm(0.0, lo, hi))
    # ticks on both sides of 0: the two halves of the bar have different scales
    ticks = np.unique(np.concatenate([np.linspace(lo, 0.0, 3), np.linspace(0.0, hi, 4)]))
    ax.figure.colorbar(mesh, ax=ax, ticks=ticks, format="%.3g",
                       label=r"growth rate $f_s \ln\rho$ [1/s] (< 0: stable)")
    if f.size > 1 and dl.size > 1:
        ax.contour(f, dl, ds.spectral_radius.values.T, levels=[1.0], colors="k", linewidths=0.8)
        ax.plot([], [], "k-", lw=0.8, label=r"$\rho = 1$ on the grid")
    if np.any(np.isfinite(ds.min_sample_rate.values)):
        ax.plot(ds.min_sample_rate.values, dl, "k--", lw=0.8, label="f* (minimum stable rate)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="upper left")
    ax.set_xscale("log")
    ax.set_xlabel("sample rate f_s [Hz]")
    ax.set_ylabel("delay [us]" if ds.attrs["delay_unit"] == "s" else "delay [samples]")
    return ax


@filldoc
def plot_noise_budget(result: NoiseRMS, ax: Axes | None = None) -> Axes:
    """RMS tip deflection caused by each noise source (they add in variance).

    Parameters
    ----------
    result : NoiseRMS
        Result of :func:`microbeam.implement.stationary_rms`.
    {ax}

    Returns
    -------
    {returns_ax}
    """
    ax = _axes(ax)
    names = list(result.contributions)
    vals = [result.contributions[n]["tip_rms_m"] * 1e9 for n in names]
    ax.barh(names, vals)
    ax.set_xlabel("RMS tip deflection [nm]")
    ax.set_title(f"total {result.tip_rms_m * 1e9:.3g} nm; {_setup_text(result.impl)}", fontsize=8)
    return ax


@filldoc
def plot_saturation_region(result: SaturationRegion, ax: Axes | None = None) -> Axes:
    """Initial states that converge under saturation, and the Lyapunov level set ``E-hat = c*``.

    Parameters
    ----------
    result : SaturationRegion
        Result of :func:`microbeam.implement.saturation_region`.
    {ax}

    Returns
    -------
    {returns_ax}
    """
    ax = _axes(ax)
    ds = result.dataset
    qf, qt = np.meshgrid(ds.q_f0.values * 1e9, ds.q_theta0.values * 1e3, indexing="ij")
    conv = ds.converged.values
    ax.plot(qf[conv], qt[conv], "o", color="C2", ms=4, label="converges")
    ax.plot(qf[~conv], qt[~conv], "x", color="C3", ms=4, label="does not converge")
    if conv.shape[0] > 1 and conv.shape[1] > 1:
        ax.contour(
            qf, qt, ds.initial_energy.values, levels=[result.level_set.energy_J], colors="k", linewidths=0.8
        )
        ax.plot([], [], "k-", lw=0.8, label=r"$\hat E = c^*$ (Lyapunov level set)")
    ax.axvline(result.level_set.q_f0_m * 1e9, color="k", lw=0.6, ls="--",
               label=r"its $q_{f0}$ at $q_{\theta 0} = 0$")
    ax.set_xlabel("initial deflection q_f0 [nm]")
    ax.set_ylabel(r"initial hub angle $q_{\theta 0}$ [mrad]")
    ax.set_title(f"tau_max = {result.impl.tau_max * 1e12:.3g} pN m; {_setup_text(result.impl)}", fontsize=8)
    ax.legend(fontsize=8)
    return ax


@filldoc
def plot_sampled_robustness(result: SampledRobustness, ax: Axes | None = None) -> Axes:
    """Spectral radius against a parameter change for the sampled state and output feedback.

    Parameters
    ----------
    result : SampledRobustness
        Result of :func:`microbeam.implement.critical_errors`.
    {ax}

    Returns
    -------
    {returns_ax}
    """
    ax = _axes(ax)
    ax.plot(result.deltas, result.radius_state, label="sampled state feedback")
    if result.radius_output is not None:
        ax.plot(
            result.deltas, result.radius_output, label=f"sampled output feedback ({result.impl.observer})"
        )
    ax.axhline(1.0, color="k", lw=0.6)
    for (name, crit), color in zip(result.critical.items(), ("k", "C0", "C1"), strict=False):
        for c in crit:
            if c is not None:
                ax.axvline(c, color=color, lw=0.6, ls=":" if name == "continuous" else "--")
    ax.set_xlabel(f"relative change of {result.param} [-]")
    ax.set_ylabel(r"spectral radius $\rho$ [-]")
    ax.set_title(_setup_text(result.impl), fontsize=8)
    ax.legend(fontsize=8)
    return ax
