"""Figures of the Monte Carlo and spillover studies (:mod:`microbeam.robustness`).

Compute first, plot second: :func:`plot_monte_carlo` draws a
:class:`~microbeam.robustness.MonteCarloResult` (the sampled relative changes of eq. 28 coloured by
the linear verdict, the distribution of the largest closed-loop real part and the probability of
stability with its interval), :func:`plot_spillover` a :class:`~microbeam.robustness.SpilloverResult`
(per plant mode count N: the eigenvalue margin, the critical changes, and the worst-case response).
Both return a plain :class:`matplotlib.figure.Figure` (no pyplot state, no backend change).
"""

from __future__ import annotations

import textwrap
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from microbeam.robustness.montecarlo import MonteCarloResult
    from microbeam.robustness.spillover import SpilloverResult

__all__ = ["plot_monte_carlo", "plot_spillover"]

#: Colours of the two verdicts.
STABLE, UNSTABLE = "tab:green", "tab:red"


def plot_monte_carlo(result: MonteCarloResult, fig: Figure | None = None) -> Figure:
    """The sampled relative changes coloured stable / unstable, max Re(lambda), and P(stable).

    Left: the relative changes of the first two parameters (a scatter; one parameter: a stacked
    histogram), stable samples green, unstable red. Middle: histogram of the largest closed-loop
    real part over omega_1, stacked by verdict. Right: the probability of stability with its
    confidence interval (``result.ci``).

    Parameters
    ----------
    result : MonteCarloResult
        Result of :func:`microbeam.robustness.monte_carlo`.
    fig : matplotlib.figure.Figure, optional
        Figure to draw on (three panels are added); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.figure import Figure

    fig = fig if fig is not None else Figure(figsize=(12.0, 4.2), layout="constrained")
    ax_s, ax_h, ax_p = fig.subplots(1, 3, width_ratios=(1.2, 1.2, 0.6))
    ok = np.asarray(result.stable, dtype=bool)
    d = np.asarray(result.samples) * 100.0
    labels = (f"stable ({int(ok.sum())})", f"unstable ({int((~ok).sum())})")
    if len(result.names) >= 2:
        for mask, colour, label in ((ok, STABLE, labels[0]), (~ok, UNSTABLE, labels[1])):
            ax_s.scatter(d[mask, 0], d[mask, 1], s=8, color=colour, alpha=0.7, linewidths=0, label=label)
        ax_s.set_xlabel(f"relative change of {result.names[0]} [%]")
        ax_s.set_ylabel(f"relative change of {result.names[1]} [%]")
        others = result.names[2:]
        if others:
            ax_s.set_title(f"also sampled: {', '.join(others)}", fontsize=9)
    else:
        edges = np.histogram_bin_edges(d[:, 0], bins=30)
        ax_s.hist([d[ok, 0], d[~ok, 0]], bins=edges, stacked=True, color=[STABLE, UNSTABLE], label=labels)
        ax_s.set_xlabel(f"relative change of {result.names[0]} [%]")
        ax_s.set_ylabel("samples")
    ax_s.legend(fontsize="small")
    ax_s.grid(True, alpha=0.3)
    z = np.asarray(result.max_real) / result.omega1
    edges = np.histogram_bin_edges(z, bins=30)
    ax_h.hist([z[ok], z[~ok]], bins=edges, stacked=True, color=[STABLE, UNSTABLE], label=labels)
    ax_h.axvline(0.0, color="0.3", lw=0.8)
    ax_h.set_xlabel(r"largest real part, max Re $\lambda/\omega_1$ [-]")
    ax_h.set_ylabel("samples")
    ax_h.grid(True, alpha=0.3)
    lo, hi = result.ci
    p = result.probability
    ax_p.errorbar([0.0], [p], yerr=[[p - lo], [hi - p]], fmt="o", color="k", capsize=6, markersize=7)
    ax_p.set_xlim(-1.0, 1.0)
    ax_p.set_xticks([])
    ax_p.set_ylim(min(0.0, lo - 0.05), 1.02)
    ax_p.set_ylabel("probability of stability [-]")
    ax_p.set_title(f"P = {p:.4f}\n{100 * result.confidence:g}% {result.interval}:\n[{lo:.4f}, {hi:.4f}]",
                   fontsize=9)
    ax_p.grid(True, axis="y", alpha=0.3)
    spec = ", ".join(f"{n} ~ {dist}" for n, dist in zip(result.names, result.distributions, strict=True))
    head = f"Monte Carlo: {result.n_samples} samples (seed {result.seed}), plant N = {result.n_modes}"
    fig.suptitle("\n".join([head, *textwrap.wrap(spec, 140)]), fontsize=10)
    return fig


def plot_spillover(result: SpilloverResult, fig: Figure | None = None) -> Figure:
    """Per plant mode count N: eigenvalue margin and verdict, critical changes, worst-case response.

    Left: the margin ``min(-Re lambda)`` [1/s] of the nominal closed loop against N (green:
    stable, red: not; a log axis when every loop is stable). Middle: the critical relative changes
    of ``result.param`` below and above 0 (a hollow marker at the end of the range searched: none
    there). Right (when simulated): the tip deflection of the nonlinear run of the worst case.

    Parameters
    ----------
    result : SpilloverResult
        Result of :func:`microbeam.robustness.spillover`.
    fig : matplotlib.figure.Figure, optional
        Figure to draw on (two or three panels are added); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.figure import Figure

    resp = result.response
    fig = fig if fig is not None else Figure(figsize=(12.0 if resp is not None else 8.5, 4.2),
                                             layout="constrained")
    axes = fig.subplots(1, 3 if resp is not None else 2)
    n = np.array([c.n_modes for c in result.cases])
    margin = np.array([c.margin_rad_s for c in result.cases])
    ok = np.array([c.nominal_stable for c in result.cases], dtype=bool)
    ax = axes[0]
    ax.plot(n, margin, color="0.5", lw=0.8)
    for mask, colour, label in ((ok, STABLE, "stable"), (~ok, UNSTABLE, "not stable")):
        if mask.any():
            ax.scatter(n[mask], margin[mask], color=colour, zorder=3, label=label)
    if np.all(margin > 0):
        ax.set_yscale("log")  # margins span decades as the higher modes are added
    else:
        ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel("plant modes N")
    ax.set_ylabel(r"eigenvalue margin min($-$Re $\lambda$) [1/s]")
    ax.set_title(f"worst case N = {result.worst_n_modes}", fontsize=9)
    ax.legend(fontsize="small")
    ax = axes[1]
    lo_end, hi_end = result.delta_range
    for side, end, marker in (("lower", lo_end, "v"), ("upper", hi_end, "^")):
        found = [(c.n_modes, getattr(c, side).delta) for c in result.cases if getattr(c, side) is not None]
        none = [c.n_modes for c in result.cases if getattr(c, side) is None]
        if found:
            x, y = zip(*found, strict=True)
            ax.plot(x, y, marker=marker, lw=1.0, label=f"critical {side}")
        if none:
            ax.scatter(none, [end] * len(none), marker=marker, facecolors="none", edgecolors="0.4",
                       label=f"none {'below' if side == 'lower' else 'above'} ({end:g})")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel("plant modes N")
    ax.set_ylabel(f"critical relative change of {result.param} [-]")
    ax.legend(fontsize="small")
    for a in axes[:2]:
        a.set_xticks(n)
        a.grid(True, alpha=0.3)
    if resp is not None:
        ds = resp.dataset
        ax = axes[2]
        ax.plot(ds["time"].values * 1e3, ds["tip_deflection"].values * 1e9, lw=0.8)
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("tip deflection w(L) [nm]")
        ax.set_title(f"worst case N = {resp.n_modes}: {resp.status.outcome}, envelope ratio "
                     f"{resp.decay_ratio:.3g}", fontsize=9)
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"Spillover: the controller on plants of N = {n[0]}..{n[-1]} modes", fontsize=10)
    return fig
