"""Robustness figures: the largest real part against a parameter change, and stability maps.

Compute first, plot second: the functions take the results of
:func:`microbeam.robustness.critical_perturbations` and
:func:`microbeam.robustness.stability_map` and optional axes (object-oriented matplotlib
only, so they work with the Agg backend).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError

if TYPE_CHECKING:
    from microbeam.robustness.critical import RobustnessResult

__all__ = ["plot_robustness", "plot_stability_map"]

_AXIS_LABELS = {
    "abar1": r"$\bar a_1 = a_1/(M^{-1})_{11}$ [-]",
    "abar2": r"$\bar a_2 = a_2/(M^{-1})_{12}$ [-]",
    "abar3": r"$\bar a_3 = a_3/(M^{-1})_{22}$ [-]",
    "epsbar": r"$\bar\varepsilon = \varepsilon/(m_{22}\omega_1^2)$ [-]",
    "omegabar": r"$\bar\omega = \omega/(m_{22}\omega_1)$ [-]",
}



def _edges(v: np.ndarray) -> np.ndarray:
    if v.size == 1:
        w = 0.05 * abs(v[0]) or 0.5
        return np.array([v[0] - w, v[0] + w])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


@filldoc
def plot_stability_map(ds: xr.Dataset, ax=None, which: str = "critical_lower"):
    """Draw a map from :func:`stability_map` as a colour plot with a labelled colour bar.

    Cells with gains that violate eq. (26) are grey and hatched; valid gains without a
    crossing in the delta range are white and dotted.

    Parameters
    ----------
    ds : xarray.Dataset
        Result of :func:`stability_map`.
    {ax}
    which : str
        ``"critical_lower"`` (default) or ``"critical_upper"``.

    Returns
    -------
    {returns_ax}
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

    if which not in ("critical_lower", "critical_upper"):
        raise ParameterError(f"which = {which!r} must be 'critical_lower' or 'critical_upper'.")
    for v in (which, "valid_gains"):
        if v not in ds:
            raise ParameterError(f"The dataset has no variable {v!r}; pass the result of stability_map().")
    if ax is None:
        fig = Figure(figsize=(6.4, 4.8), layout="constrained")
        ax = fig.add_subplot()
    ax0, ax1 = ds[which].dims
    x, y = ds[ax0].values, ds[ax1].values
    z = np.ma.masked_invalid(ds[which].values.T)
    mesh = ax.pcolormesh(_edges(x), _edges(y), z, cmap="viridis", shading="flat")
    invalid = ~ds["valid_gains"].values.T
    none = ds["valid_gains"].values.T & ~np.isfinite(ds[which].values.T)
    ex, ey = _edges(x), _edges(y)
    styles = ((invalid, "0.75", "//", "gains violate eq. (26)"),
              (none, "white", "..", f"no crossing in [{ds.attrs.get('delta_lo', '?')}, "
                                    f"{ds.attrs.get('delta_hi', '?')}]"))
    handles = []
    for mask, face, hatch, label in styles:
        for iy, ix in zip(*np.nonzero(mask), strict=True):
            ax.add_patch(Rectangle((ex[ix], ey[iy]), ex[ix + 1] - ex[ix], ey[iy + 1] - ey[iy],
                                   facecolor=face, hatch=hatch, edgecolor="0.45", linewidth=0.0))
        if mask.any():
            handles.append(Patch(facecolor=face, hatch=hatch, edgecolor="0.45", label=label))
    side = "below" if which == "critical_lower" else "above"
    cb = ax.figure.colorbar(mesh, ax=ax)
    cb.set_label(f"critical relative change of {ds.attrs.get('param', '?')} {side} 0, "
                 r"$\delta = \Delta p/p_0$ [-]")
    ax.set_xlabel(_AXIS_LABELS.get(ax0, f"{ax0} [-]"))
    ax.set_ylabel(_AXIS_LABELS.get(ax1, f"{ax1} [-]"))
    ax.set_title(f"Fixed-gain robustness to {ds.attrs.get('param', '?')} (N = "
                 f"{ds.attrs.get('n_modes_plant', '?')} plant modes)")
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.0, -0.14), fontsize="small",
                  ncols=2, frameon=False)
    return ax


@filldoc
def plot_robustness(result: RobustnessResult, ax=None, *, omega1: float | None = None):
    """Largest closed-loop real part against the relative change, critical points marked.

    The grid points where the paper's condition, eq. (34), holds are shaded.

    Parameters
    ----------
    result : RobustnessResult
        From :func:`microbeam.robustness.critical_perturbations`.
    {ax}
    omega1 : float, optional
        Nominal omega_1 [rad/s]; if given, a right-hand axis shows the real part in 1/s.

    Returns
    -------
    {returns_ax}
    """
    from matplotlib.figure import Figure

    if not all(hasattr(result, a) for a in ("deltas", "max_real", "param")):
        raise ParameterError(f"result must be a RobustnessResult, got {type(result).__name__}.")
    if ax is None:
        fig = Figure(figsize=(7.0, 4.6), layout="constrained")
        ax = fig.add_subplot()
    d, mr, pc = result.deltas, result.max_real, result.paper_condition
    if pc is not None and pc.any():
        ax.fill_between(d, 0, 1, where=pc, step="mid", color="tab:green", alpha=0.18, linewidth=0,
                        transform=ax.get_xaxis_transform(), label="eq. (34) holds")
    ax.axhline(0.0, color="0.3", linewidth=0.8)
    ax.plot(d, mr, color="tab:blue", linewidth=1.6, label=r"max Re $\lambda$ (eigenvalues)")
    for c, side in ((result.lower, "lower"), (result.upper, "upper")):
        if c is None:
            continue
        label = f"critical {side}: $\\delta$ = {c.delta:.4f} ({c.crossing}"
        label += f", {c.frequency_rad_s:.3g} rad/s)" if c.crossing == "hopf" else ")"
        ax.plot([c.delta], [0.0], marker="o", markersize=8, color="tab:red", linestyle="none", label=label)
        ax.axvline(c.delta, color="tab:red", linewidth=0.8, linestyle="--")
    ax.set_xlabel(f"relative change of {result.param}, $\\delta = \\Delta p/p_0$ [-]")
    ax.set_ylabel(r"largest real part, max Re $\lambda/\omega_1$ [-]")
    ax.set_xlim(d[0], d[-1])
    ax.set_title(f"Fixed-gain closed loop under a change of {result.param}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize="small")
    if omega1 is not None:
        sec = ax.secondary_yaxis("right", functions=(lambda v: v * omega1, lambda v: v / omega1))
        sec.set_ylabel(r"max Re $\lambda$ [1/s]")
    return ax
