"""Figures 2–4 of the paper: closed-loop responses drawn from simulation datasets.

Compute first, plot second: every function takes datasets from
:func:`microbeam.simulate.simulate` and optional axes. Each quantity is shown in one unit with
an SI prefix chosen from the data (:func:`response_units`); figures that are compared side by
side (Figures 2 and 3, the rows of Figure 4) share their units. Time is in ms, or in us for
horizons below 0.1 ms. A run that did not reach its horizon says so in the title and marks
where it stopped.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from microbeam.integrate.status import Status
from microbeam.paper.measures import energy_drift

__all__ = ["plant_label", "plot_figure4", "plot_response", "response_units", "si_prefix"]

_PREFIX = [(1e-18, "a"), (1e-15, "f"), (1e-12, "p"), (1e-9, "n"), (1e-6, "\u00b5"), (1e-3, "m"), (1.0, "")]
_VARIABLES = {"q_f": "m", "q_theta": "rad", "energy": "J", "qdot_f": "m/s"}


def plant_label(model) -> str:
    """``"on the K x C plant"`` for a model with other kinetics or nonlinearity than the paper's, else ``""``.

    Parameters
    ----------
    model : HubBeamModel
        The plant's model (its ``kinetics`` and ``nonlinearity``, eqs. 1-2 for the paper's).

    Returns
    -------
    str
        The phrase for a figure title (empty for the paper's plant, whose titles stay as they were).
    """
    if (model.kinetics, model.nonlinearity) == ("paper", "stretching"):
        return ""
    return f"on the {model.kinetics} x {model.nonlinearity} plant"


def si_prefix(peak: float, unit: str) -> tuple[float, str]:
    """The SI prefix that makes ``peak`` read between 1 and 1000.

    Parameters
    ----------
    peak : float
        The largest magnitude to show (in ``unit``).
    unit : str
        The SI unit, e.g. ``"m"``.

    Returns
    -------
    tuple of (float, str)
        The factor to divide by and the prefixed unit, e.g. ``(1e-9, "nm")``.
    """
    if peak == 0.0 or not np.isfinite(peak):
        return 1.0, unit
    for factor, prefix in reversed(_PREFIX):
        if peak >= factor:
            return factor, prefix + unit
    return _PREFIX[0][0], _PREFIX[0][1] + unit


def _values(ds: xr.Dataset, name: str) -> np.ndarray:
    v = ds[name]
    return (v.isel(mode=0) if "mode" in v.dims else v).values


def response_units(datasets: Sequence[xr.Dataset]) -> dict[str, tuple[float, str]]:
    """One unit per plotted quantity for a set of datasets shown side by side.

    Parameters
    ----------
    datasets : sequence of xarray.Dataset
        Simulation results.

    Returns
    -------
    dict
        ``{"q_f", "q_theta", "energy", "qdot_f", "time"}`` -> ``(factor, label)``: plot
        ``value / factor`` and label the axis with ``label`` (e.g. ``(1e-9, "nm")``).
    """
    out = {}
    for name, unit in _VARIABLES.items():
        peaks = [float(np.nanmax(np.abs(_values(ds, name)))) for ds in datasets if ds.sizes.get("time")]
        peaks = [p for p in peaks if np.isfinite(p)]
        out[name] = si_prefix(max(peaks, default=0.0), unit)
    t_end = max(float(ds.attrs.get("t_end_s", ds.time.values[-1])) for ds in datasets)
    out["time"] = (1e-6, "\u00b5s") if t_end < 1e-4 else (1e-3, "ms")
    return out


def _status_note(ds: xr.Dataset) -> str | None:
    status = Status.from_label(ds.attrs.get("status", Status.SUCCESS))
    if status.success:
        return None
    return f"{status.outcome} at t = {ds.attrs.get('t_stop_s', float(ds.time.values[-1])):.3g} s"


def _finish_axis(ax, ds: xr.Dataset, ft: float, time_axis: bool = True) -> None:
    """Grid, at most 6 ticks per axis (short horizons read cleanly), the stop of a failed run."""
    ax.grid(True, alpha=0.3)
    for axis, nbins in ((ax.xaxis, 6), (ax.yaxis, 6)):
        if axis.get_scale() == "linear":
            axis.set_major_locator(MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10]))
    if time_axis:
        ax.set_xlim(0.0, float(ds.attrs.get("t_end_s", ds.time.values[-1])) / ft)  # the whole horizon
    if time_axis and _status_note(ds) is not None:
        ax.axvline(float(ds.attrs.get("t_stop_s", ds.time.values[-1])) / ft, color="r", ls="--", lw=0.8)


def plot_response(ds: xr.Dataset, axes: Sequence | None = None, *, title: str | None = None,
                  label: str | None = None, log_energy: bool = False,
                  units: dict[str, tuple[float, str]] | None = None):
    """Four panels of Figures 2 and 3: q_f(t), q_theta(t), closed-loop energy, phase plane of q_f.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`microbeam.simulate.simulate`.
    axes : sequence of 4 matplotlib Axes, optional
        Where to draw; a new 2x2 figure when omitted.
    title : str, optional
        Figure title (a run that did not reach its horizon adds where it stopped).
    label : str, optional
        Legend label of the curves.
    log_energy : bool
        Plot the energy on a log scale (to show an exponential decay).
    units : dict, optional
        :func:`response_units` shared with other figures; default: from ``ds`` alone.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    if axes is None:
        fig = Figure(figsize=(10, 7), layout="constrained")
        grid = fig.subplots(2, 2)
        axes = grid.ravel()
    fig = axes[0].figure
    u = units or response_units([ds])
    ft, ut = u["time"]
    (fq, uq), (fth, uth), (fe, ue), (fv, uv) = u["q_f"], u["q_theta"], u["energy"], u["qdot_f"]
    t = ds.time.values / ft
    qf, th, e, qd = (_values(ds, n) for n in ("q_f", "q_theta", "energy", "qdot_f"))
    a, b, c, d = axes
    a.plot(t, qf / fq, lw=0.8, label=label)
    a.set(xlabel=f"time t [{ut}]", ylabel=f"beam deflection $q_f$ [{uq}]", title="(a) beam displacement")
    b.plot(t, th / fth, lw=0.8, label=label)
    b.set(xlabel=f"time t [{ut}]", ylabel=rf"hub angle $q_\theta$ [{uth}]",
          title="(b) hub angle (rigid variable)")
    if log_energy:
        c.semilogy(t, np.abs(e) / fe, lw=0.8, label=label)
    else:
        c.plot(t, e / fe, lw=0.8, label=label)
        rel = energy_drift(e)  # the drift summary.json reports, max |E - E0| / E0
        if e.size > 1 and rel < 1e-3:  # constant energy: show the band instead of a flat line at offset
            c.set_ylim((e[0] / fe) * (1 - 5e-3), (e[0] / fe) * (1 + 5e-3))
            c.text(0.02, 0.05, f"relative drift max|E - E0|/E0 = {rel:.2e}", transform=c.transAxes)
    c.set(xlabel=f"time t [{ut}]", ylabel=rf"closed-loop energy $\hat E$ [{ue}]",
          title="(c) total energy of the closed loop")
    d.plot(qf / fq, qd / fv, lw=0.6, label=label)
    if qf.size:
        d.plot([qf[0] / fq], [qd[0] / fv], "o", ms=4, color="k")
    d.set(xlabel=f"$q_f$ [{uq}]", ylabel=rf"$\dot q_f$ [{uv}]", title="(d) phase plane of $q_f$")
    for ax in (a, b, c):
        _finish_axis(ax, ds, ft)
    _finish_axis(d, ds, ft, time_axis=False)
    if label:
        a.legend(fontsize=8)
    note = _status_note(ds)
    if note is not None:
        a.text(0.02, 0.92, f"run {note}", transform=a.transAxes, color="r")
    if title or note:
        fig.suptitle(" - ".join(x for x in (title, None if note is None else f"run {note}") if x))
    return fig


def plot_figure4(datasets: Sequence[xr.Dataset], labels: Sequence[str], *, title: str | None = None):
    """Figure 4: beam displacement and hub angle under beam-length errors (fixed gains).

    Parameters
    ----------
    datasets : sequence of xarray.Dataset
        One simulation per length error (the paper: l~ = -0.06, -0.07, -0.09).
    labels : sequence of str
        Row labels (e.g. "l~ = -0.06: asymptotically stable").
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        A (len(datasets) x 2) grid: left q_f(t), right q_theta(t), every row in the same units.
    """
    n = len(datasets)
    fig = Figure(figsize=(11, 2.8 * n), layout="constrained")
    grid = fig.subplots(n, 2, squeeze=False)
    letters = "abcdefghij"
    u = response_units(datasets)
    ft, ut = u["time"]
    (fq, uq), (fth, uth) = u["q_f"], u["q_theta"]
    for i, (ds, lab) in enumerate(zip(datasets, labels, strict=True)):
        t = ds.time.values / ft
        ax1, ax2 = grid[i]
        ax1.plot(t, _values(ds, "q_f") / fq, lw=0.6)
        ax1.set(xlabel=f"time t [{ut}]", ylabel=f"$q_f$ [{uq}]",
                title=f"({letters[2 * i]}) beam displacement, {lab}")
        ax2.plot(t, _values(ds, "q_theta") / fth, lw=0.6, color="C1")
        short = lab.split(" (")[0]
        ax2.set(xlabel=f"time t [{ut}]", ylabel=rf"$q_\theta$ [{uth}]",
                title=f"({letters[2 * i + 1]}) hub angle, {short}")
        for ax in (ax1, ax2):
            _finish_axis(ax, ds, ft)
    if title:
        fig.suptitle(title)
    return fig
