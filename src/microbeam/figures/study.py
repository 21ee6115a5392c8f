"""Figures of a study (``microbeam study``): decay over the set, the nonlinear confirmation, the designs.

Compute first, plot second: every function takes arrays or the rows of ``study.json`` and
returns a new :class:`matplotlib.figure.Figure` (object-oriented matplotlib only; pyplot never
sees it).

* :func:`decay_over_set`: the decay rate of the linearised loop (the largest real part of its
  eigenvalues, negated; eqs. 27-28 for the perturbed plant) against the relative change of one
  parameter, one line per design; below zero the loop is unstable;
* :func:`confirmation`: tip deflection, hub torque and energy of the nonlinear confirmation run,
  with the actuator limit;
* :func:`comparison_bars`: each criterion of the comparison, every design's value normalised to
  the best design's (1 = best).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from microbeam.errors import ParameterError
from microbeam.figures.responses import si_prefix

__all__ = ["COMPARISON_CRITERIA", "Criterion", "comparison_bars", "confirmation", "decay_over_set",
           "json_number"]


@dataclass(frozen=True)
class Criterion:
    """One column of a study's comparison (the report's table and :func:`comparison_bars`).

    Attributes
    ----------
    path : tuple of str
        Keys from a row of ``comparison.designs`` to the value.
    label, unit : str
        A short label; the value's unit.
    larger : bool
        Whether a larger score is better.
    magnitude : bool
        Rank by the absolute value (a gain margin in dB: -3 dB is as far from 0 dB as +3 dB).
    """

    path: tuple[str, ...]
    label: str
    unit: str
    larger: bool
    magnitude: bool = False

    @property
    def key(self) -> str:
        """The value's JSON key (the last of :attr:`path`)."""
        return self.path[-1]

    def value(self, row: dict):
        """The JSON value of a row (None where the row or a part of the path is missing).

        Parameters
        ----------
        row : dict
            One design of ``comparison.designs``.

        Returns
        -------
        object
            The value as written in the JSON.
        """
        v = row
        for k in self.path:
            v = v.get(k) if isinstance(v, dict) else None
        return v

    def score(self, value) -> float:
        """A value as the float to rank by: NaN where missing, ``|value|`` when :attr:`magnitude`.

        Parameters
        ----------
        value : object
            The JSON value of a row (:meth:`value`).

        Returns
        -------
        float
            The score.
        """
        x = json_number(value)
        return abs(x) if self.magnitude else x


#: The criteria of a study's comparison, in the order of the report's columns.
COMPARISON_CRITERIA: tuple[Criterion, ...] = (
    Criterion(("worst_case_decay_rate_1_s",), "worst-case decay", "1/s", True),
    Criterion(("margins", "gain_margin_db"), "gain margin", "dB", True, magnitude=True),
    Criterion(("margins", "phase_margin_deg"), "phase margin", "deg", True),
    Criterion(("margins", "disk_margin"), "disk margin", "1", True),
    Criterion(("margins", "delay_margin_s"), "delay margin", "s", True),
    Criterion(("min_sample_rate_hz",), "min. sample rate", "Hz", False),
    Criterion(("peak_torque_N_m",), "peak torque", "N m", False),
    Criterion(("noise_rms", "rms_tip_deflection_m"), "noise RMS tip", "m", False),
    Criterion(("noise_rms", "rms_torque_N_m"), "noise RMS torque", "N m", False),
    Criterion(("saturation_region", "simulated_q_f0_m"), "saturation region (simulated)", "m", True),
)


def json_number(x) -> float:
    """A JSON value as a float: ``"inf"``/``"-inf"`` (:func:`microbeam.io.to_jsonable`) as infinities,
    None and anything else that is not a number as NaN.

    Parameters
    ----------
    x : object
        The value.

    Returns
    -------
    float
        The number.
    """
    if x is None:
        return math.nan
    if isinstance(x, str):
        return {"inf": math.inf, "-inf": -math.inf}.get(x, math.nan)
    if isinstance(x, bool) or not isinstance(x, int | float):
        return math.nan
    return float(x)


def decay_over_set(deltas: dict[str, np.ndarray], decay: dict[str, np.ndarray], name: str) -> Figure:
    """Decay rate against the relative change of one parameter, one line per design.

    Parameters
    ----------
    deltas : dict
        Design -> relative changes ``delta`` of the parameter, ``p = p0 (1 + delta)`` (eq. 28) [-].
    decay : dict
        Design -> decay rate at each ``delta`` [1/s] (negated largest real part of the closed-loop
        eigenvalues; NaN where not computed); the same keys and lengths as ``deltas``.
    name : str
        The parameter (e.g. ``"length"``).

    Returns
    -------
    matplotlib.figure.Figure
        One axes; the zero line is drawn and the region below it (unstable) is shaded.
    """
    if not deltas or set(deltas) != set(decay):
        raise ParameterError(f"decay_over_set needs the same designs in deltas and decay; got "
                             f"{sorted(deltas)} and {sorted(decay)}.")
    for k in deltas:
        if np.shape(deltas[k]) != np.shape(decay[k]) or np.ndim(deltas[k]) != 1:
            raise ParameterError(f"design {k!r}: deltas and decay must be 1-d arrays of one length; got "
                                 f"shapes {np.shape(deltas[k])} and {np.shape(decay[k])}.")
    fig = Figure(figsize=(6.8, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for k in deltas:
        d = np.asarray(deltas[k], dtype=float)
        order = np.argsort(d)
        ax.plot(100 * d[order], np.asarray(decay[k], dtype=float)[order], marker=".", ms=3, label=k)
    ax.axhline(0.0, color="k", lw=0.9)
    lo, hi = ax.get_ylim()
    lo = min(lo, -0.08 * (hi - lo))
    ax.axhspan(lo, 0.0, color="#cf222e", alpha=0.08, lw=0)
    ax.set_ylim(lo, hi)
    ax.text(0.01, 0.02, "unstable below 0", transform=ax.transAxes, color="#cf222e", fontsize=8, va="bottom")
    ax.set_xlabel(f"relative change of {name} [%]")
    ax.set_ylabel("decay rate [1/s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def confirmation(t_s: np.ndarray, tip_m: np.ndarray, torque_N_m: np.ndarray, energy_J: np.ndarray,
                 tau_max: float | None) -> Figure:
    """The nonlinear confirmation run: tip deflection, hub torque (with ``+-tau_max``) and energy.

    Parameters
    ----------
    t_s : numpy.ndarray
        Time [s].
    tip_m : numpy.ndarray
        Tip deflection w(L, t) [m].
    torque_N_m : numpy.ndarray
        Hub torque sent to the plant [N m].
    energy_J : numpy.ndarray
        Energy of the run (the shaped energy of eq. 17 for the controlled Lagrangian) [J].
    tau_max : float or None
        Actuator limit [N m]; ``None``: no saturation (no limit lines).

    Returns
    -------
    matplotlib.figure.Figure
        Three stacked panels sharing the time axis (energy on a log scale).
    """
    t = np.asarray(t_s, dtype=float)
    series = [np.asarray(v, dtype=float) for v in (tip_m, torque_N_m, energy_J)]
    if t.ndim != 1 or any(s.shape != t.shape for s in series):
        raise ParameterError(f"confirmation needs 1-d arrays of one length; got shapes {t.shape} and "
                             f"{[s.shape for s in series]}.")
    if tau_max is not None and not (math.isfinite(tau_max) and tau_max > 0):
        raise ParameterError(f"tau_max must be a positive torque [N m] or None; got {tau_max!r}.")
    tip, tau, energy = series
    fig = Figure(figsize=(7.0, 7.0), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    ft, ut = si_prefix(float(np.nanmax(np.abs(t))) if t.size else 0.0, "s")
    fw, uw = si_prefix(float(np.nanmax(np.abs(tip))) if t.size else 0.0, "m")
    peak_tau = max(float(np.nanmax(np.abs(tau))) if t.size else 0.0, tau_max or 0.0)
    fq, uq = si_prefix(peak_tau, "N m")
    axes[0].plot(t / ft, tip / fw, lw=0.8)
    axes[0].set_ylabel(f"tip deflection [{uw}]")
    axes[1].plot(t / ft, tau / fq, lw=0.8, label="torque")
    if tau_max is not None:
        for s in (1, -1):
            axes[1].axhline(s * tau_max / fq, color="k", lw=0.8, ls="--",
                            label=r"$\pm\tau_{max}$" if s == 1 else None)
        axes[1].legend(fontsize=8, loc="upper right")
    axes[1].set_ylabel(f"hub torque [{uq}]")
    e = np.abs(energy)
    axes[2].semilogy(t / ft, np.where(e > 0, e, np.nan), lw=0.8)
    axes[2].set_ylabel("energy [J]")
    axes[2].set_xlabel(f"time [{ut}]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig


def _relative(v: np.ndarray, larger: bool) -> np.ndarray:
    """``value / best`` (larger is better) or ``best / value``; NaN where there is no positive value."""
    ok = np.isfinite(v) & (v > 0)
    rel = np.full(v.shape, np.nan)
    if larger and np.isposinf(v).any():
        rel[np.isposinf(v)] = 1.0
    elif ok.any():
        rel[ok] = v[ok] / v[ok].max() if larger else v[ok].min() / v[ok]
    return rel


def _no_bar(c: Criterion, value: float, values: np.ndarray) -> str:
    if c.key == "worst_case_decay_rate_1_s" and np.isfinite(value):
        return "unstable"
    if c.larger and np.isfinite(value) and np.isposinf(values).any():
        return "finite (best: inf)"
    return "n/a"


def comparison_bars(rows: list[dict]) -> Figure:
    """Grouped bars: per criterion, each design's value relative to the best design's (1 = best).

    Parameters
    ----------
    rows : list of dict
        The designs of ``study.json``'s ``comparison.designs`` (``name``, ``worst_case_decay_rate_1_s``,
        ``margins``, ``min_sample_rate_hz``, ``peak_torque_N_m``, optional ``noise_rms`` and
        ``saturation_region``).

    Returns
    -------
    matplotlib.figure.Figure
        One axes, one bar container per design. Larger-is-better criteria show ``value / best``,
        smaller-is-better ones ``best / value``; the scale is logarithmic when a ratio is below
        0.1. A design unstable somewhere on the set, or whose value is missing, gets a label
        instead of a bar. Criteria no design has a value for are left out.
    """
    if not rows or any(not isinstance(r, dict) or "name" not in r for r in rows):
        raise ParameterError("comparison_bars needs a non-empty list of design rows, each with a 'name'.")
    groups = []
    for c in COMPARISON_CRITERIA:
        v = np.array([c.score(c.value(r)) for r in rows])
        rel = _relative(v, c.larger)
        if np.isfinite(rel).any():
            groups.append((c, v, rel))
    if not groups:
        raise ParameterError("comparison_bars: no design has a value for any criterion.")
    shown = np.concatenate([g[2][np.isfinite(g[2])] for g in groups])
    log = bool(shown.min() < 0.1)
    floor = 10.0 ** math.floor(math.log10(0.7 * shown.min())) if log else 0.0
    fig = Figure(figsize=(max(6.5, 0.8 * len(groups) + 2.0), 4.4), layout="constrained")
    ax = fig.add_subplot()
    if log:
        ax.set_yscale("log")
    width = 0.8 / len(rows)
    for j, r in enumerate(rows):
        x = np.arange(len(groups)) + (j - (len(rows) - 1) / 2) * width
        h = np.array([g[2][j] for g in groups])
        ax.bar(x, h - floor, width, bottom=floor, label=str(r["name"]))
        for xi, (c, v, _), hj in zip(x, groups, h, strict=True):
            if not np.isfinite(hj):
                ax.text(xi, floor * 1.15 if log else 0.01, _no_bar(c, v[j], v), rotation=90,
                        ha="center", va="bottom", fontsize=7, color="#cf222e")
    ax.set_ylim(floor, 1.6 if log else 1.15)
    ax.set_xlim(-0.5, len(groups) - 0.5)
    ax.axhline(1.0, color="k", lw=0.6, ls=":")
    labels = [f"|{c.label}|" if c.magnitude else c.label for c, _, _ in groups]
    ax.set_xticks(np.arange(len(groups)), labels, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("relative to the best design (1 = best)")
    ax.legend(fontsize=8, ncols=min(len(rows), 5), loc="upper center", bbox_to_anchor=(0.5, 1.14),
              frameon=False)
    ax.grid(True, axis="y", alpha=0.3)
    return fig
