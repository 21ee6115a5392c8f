"""Figure of a run under a prescribed hub motion: hub rate, tip deflection and hub torque.

Takes one or more datasets of :func:`microbeam.prescribed.simulate_prescribed` (for example the
same spin-up on plants with different kinetics) and draws them on shared axes; a run that
stopped early (``diverged``) is marked where it stopped.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from microbeam.figures.responses import si_prefix
from microbeam.integrate.status import Status

__all__ = ["plot_prescribed"]


def _label(ds: xr.Dataset) -> str:
    plant = json.loads(ds.attrs.get("plant", "{}"))
    model = plant.get("model", plant)
    parts = [model.get("kinetics"), model.get("nonlinearity")]
    n = model.get("n_modes")
    text = " x ".join(p for p in parts if p) or "plant"
    if n:
        text += f", N = {n}"
    status = Status.from_label(ds.attrs.get("status", Status.SUCCESS))
    if not status.success:
        text += f" ({status.outcome})"
    return text


def plot_prescribed(datasets: xr.Dataset | Sequence[xr.Dataset], *, title: str | None = None) -> Figure:
    """Hub rate, tip deflection (rotating frame) and the torque the motion needs, against time.

    Parameters
    ----------
    datasets : xarray.Dataset or sequence of xarray.Dataset
        Results of :func:`microbeam.prescribed.simulate_prescribed` (SI units: s, rad/s, m, N m).
    title : str, optional
        Figure title; default the motion's description.

    Returns
    -------
    matplotlib.figure.Figure
        Three stacked panels sharing the time axis.
    """
    runs = [datasets] if isinstance(datasets, xr.Dataset) else list(datasets)
    fig = Figure(figsize=(7.0, 7.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    tip_peak = max((float(np.nanmax(np.abs(ds.tip_deflection.values))) for ds in runs if ds.sizes["time"]),
                   default=0.0)
    tau_peak = max((float(np.nanmax(np.abs(ds.tau.values))) for ds in runs if ds.sizes["time"]), default=0.0)
    f_tip, u_tip = si_prefix(tip_peak, "m")
    f_tau, u_tau = si_prefix(tau_peak, "N m")
    for ds in runs:
        t = ds.time.values
        label = _label(ds)
        axes[0].plot(t, ds.qdot_theta.values, label=label)
        line, = axes[1].plot(t, ds.tip_deflection.values / f_tip, label=label)
        axes[2].plot(t, ds.tau.values / f_tau, label=label)
        if not Status.from_label(ds.attrs.get("status", Status.SUCCESS)).success and t.size:
            for ax, v in zip(axes[1:], (ds.tip_deflection.values[-1] / f_tip, ds.tau.values[-1] / f_tau),
                             strict=True):
                ax.plot(t[-1], v, "x", color=line.get_color(), markersize=9)
    axes[0].set_ylabel("hub rate [rad/s]")
    axes[1].set_ylabel(f"tip deflection [{u_tip}]")
    axes[2].set_ylabel(f"hub torque [{u_tau}]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[1].legend(loc="best", fontsize=8)
    if title is None:
        motion = json.loads(runs[0].attrs.get("motion", "{}"))
        title = (f"{motion.get('kind', 'prescribed')} to {motion.get('value', float('nan')):g} "
                 f"{motion.get('value_unit', '')} over {motion.get('duration_s', float('nan')):g} s")
    fig.suptitle(title)
    return fig
