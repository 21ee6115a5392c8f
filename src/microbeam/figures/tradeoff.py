"""Figures of the gain tuning: the Pareto front and the certified decay rate over a set (docs/tuning.md).

Compute first, plot second: the functions take a :class:`~microbeam.control.ParetoFront` or a
:class:`~microbeam.control.Certificate` and optional axes (object-oriented matplotlib only).
"""

from __future__ import annotations

import numpy as np

from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError

__all__ = ["plot_certificate", "plot_pareto"]


def _size_axis(uncertainty) -> tuple[float, str]:
    """Factor from scale r to the plotted set size, and the axis label."""
    if uncertainty.dimension == 1 and uncertainty.hi[0] > 0 and -uncertainty.lo[0] == uncertainty.hi[0]:
        name = uncertainty.names[0]
        return uncertainty.hi[0], rf"robust set: $\pm\Delta$ of {name} (relative) [-]"
    return 1.0, f"robust set: scale r of {uncertainty} [-]"


@filldoc
def plot_pareto(front, axes=None):
    """Draw a Pareto front: set size against worst-case decay rate, and decay rate against torque.

    The tuned points are joined by a line; the paper's default gains are the dashed curve
    (their certified worst-case decay rate on each set) and a star at their nominal rate.

    Parameters
    ----------
    front : ParetoFront
        Result of :func:`microbeam.control.pareto_front`.
    axes : sequence of two matplotlib.axes.Axes, optional
        Axes to draw on; default a new figure with two panels.

    Returns
    -------
    {returns_fig}
    """
    from matplotlib.figure import Figure

    if axes is None:
        fig = Figure(figsize=(10.5, 4.4), layout="constrained")
        axes = fig.subplots(1, 2)
    elif len(axes) != 2:
        raise ParameterError(f"axes has {len(axes)} entries; pass two axes (size-decay and decay-torque).")
    ax0, ax1 = axes
    k, label = _size_axis(front.uncertainty)
    ax0.plot(front.scales * k, front.decay, "o-", color="C0", label="tuned gains (certified worst case)")
    ax0.plot(front.default_scales * k, front.default_decay, "--", color="C3", label="paper's default gains")
    ax0.plot([0.0], [front.default_decay[0]], "*", ms=12, color="C3", label="defaults, nominal decay")
    ax0.axhline(0.0, color="0.5", lw=0.8)
    ax0.set_xlabel(label)
    ax0.set_ylabel(r"worst-case decay rate $-\max\,\mathrm{Re}\,\lambda$ [1/s]")
    ax0.set_yscale("symlog", linthresh=max(1.0, 0.01 * float(np.nanmax(np.abs(front.decay)))))
    ax0.legend(loc="best", fontsize=8)
    ax0.set_title("robust set size against decay rate")
    sc = ax1.scatter(front.peak_torque, front.decay, c=front.scales * k, cmap="viridis", zorder=3)
    ax1.plot(front.peak_torque, front.decay, "-", color="0.6", zorder=2)
    ax1.plot([front.default_peak_torque], [front.default_decay[0]], "*", ms=12, color="C3",
             label="defaults (nominal)")
    ax1.set_xscale("log")
    ax1.set_xlabel(r"peak torque $\max|\tau|$, nominal response [N m]")
    ax1.set_ylabel("worst-case decay rate [1/s]")
    ax1.legend(loc="best", fontsize=8)
    ax1.set_title("decay rate against torque")
    ax1.figure.colorbar(sc, ax=ax1, label=label.replace("robust set: ", ""))
    return ax0.figure


@filldoc
def plot_certificate(certificate, ax=None):
    """Draw the decay rate over a certified set, with the vertices, grid and local-search points.

    One parameter: the decay rate against the relative change. Several: the grid points in the
    plane of the first two parameters, coloured by their decay rate.

    Parameters
    ----------
    certificate : Certificate
        Result of :func:`microbeam.control.certify` (or ``TuneResult.certificate``).
    {ax}

    Returns
    -------
    {returns_ax}
    """
    from matplotlib.figure import Figure

    if ax is None:
        ax = Figure(figsize=(7.0, 4.6), layout="constrained").add_subplot()
    u, g = certificate.uncertainty, certificate.grid
    worst = certificate.worst_case_point
    if u.dimension == 1:
        order = np.argsort(g.points[:, 0])
        ax.plot(g.points[order, 0], g.decay[order], "-", color="C0", label="grid")
        v, loc = certificate.vertices, certificate.local
        ax.plot(v.points[:, 0], v.decay, "s", color="C1", label="vertices")
        ax.plot(loc.points[:, 0], loc.decay, "x", color="C2", ms=9, label="local search")
        ax.plot([worst[u.names[0]]], [certificate.worst_case_decay_rate], "o", mfc="none", ms=14, color="C3",
                label=f"worst case {certificate.worst_case_decay_rate:.4g} 1/s")
        ax.set_xlabel(f"relative change of {u.names[0]} [-]")
        ax.set_ylabel(r"decay rate $-\max\,\mathrm{Re}\,\lambda$ [1/s]")
        ax.axhline(0.0, color="0.5", lw=0.8)
    else:
        sc = ax.scatter(g.points[:, 0], g.points[:, 1], c=g.decay, cmap="viridis", s=12)
        ax.figure.colorbar(sc, ax=ax, label="decay rate [1/s]")
        ax.plot([worst[u.names[0]]], [worst[u.names[1]]], "o", mfc="none", ms=14, color="C3",
                label=f"worst case {certificate.worst_case_decay_rate:.4g} 1/s")
        ax.set_xlabel(f"relative change of {u.names[0]} [-]")
        ax.set_ylabel(f"relative change of {u.names[1]} [-]")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"certified decay rate over {u}")
    return ax
