"""Stability maps over controller gains, and the robustness plots (section 4, eqs. 26–34; Figure 4).

:func:`stability_map` repeats the critical-perturbation analysis of
:func:`microbeam.robustness.critical_perturbations` over a 2-D grid of the
normalised controlled-Lagrangian gains (any two of abar1, abar2, abar3, epsbar,
omegabar; DESIGN.md normalisation). Gains that violate eq. (26) are not designed:
their cells are NaN and ``valid_gains`` is False there.

For speed the perturbed plants of the delta grid are derived once per map (they do
not depend on the gains) and linearised for every gain point in one batched
eigenvalue call (:func:`microbeam.montecarlo.batch_eigenvalues`); the sign changes
are then refined with Brent's method exactly as in ``critical_perturbations``.

:func:`plot_stability_map` and :func:`plot_robustness` draw the results with
matplotlib (object-oriented API only, so they work with the Agg backend).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence

import numpy as np
import xarray as xr

from microbeam.control.gains import Gains
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.control.stability import check_gains
from microbeam.errors import ParameterError
from microbeam.model import HubBeamModel
from microbeam.montecarlo import _Progress, batch_eigenvalues
from microbeam.robustness import (
    RobustnessResult,
    _check_param,
    critical_perturbations,
    nearest_crossings,
    perturbed_plant,
)

__all__ = ["GAIN_AXES", "plot_robustness", "plot_stability_map", "stability_map"]

#: Gain names a map can vary (normalised gains of :class:`microbeam.control.gains.Gains`).
GAIN_AXES: tuple[str, ...] = ("abar1", "abar2", "abar3", "epsbar", "omegabar")

_AXIS_LABELS = {
    "abar1": r"$\bar a_1 = a_1/(M^{-1})_{11}$ [-]",
    "abar2": r"$\bar a_2 = a_2/(M^{-1})_{12}$ [-]",
    "abar3": r"$\bar a_3 = a_3/(M^{-1})_{22}$ [-]",
    "epsbar": r"$\bar\varepsilon = \varepsilon/(m_{22}\omega_1^2)$ [-]",
    "omegabar": r"$\bar\omega = \omega/(m_{22}\omega_1)$ [-]",
}


def _with_gain(g: Gains, name: str, value: float) -> Gains:
    if name.startswith("abar"):
        abar = list(g.abar)
        abar[int(name[-1]) - 1] = float(value)
        return g.replace(abar=tuple(abar))
    return g.replace(**{name: float(value)})


def _check_axes(
    axes: Sequence[str], values: Sequence[np.ndarray]
) -> tuple[tuple[str, str], list[np.ndarray]]:
    if len(axes) != 2 or len(values) != 2:
        raise ParameterError(
            f"axes = {tuple(axes)!r} and values must both have two entries (a 2-D map), "
            f"e.g. axes=('abar2', 'abar3'), values=(np.linspace(1.5, 1.95, 10), np.linspace(0.8, 1.2, 9))."
        )
    for a in axes:
        if a not in GAIN_AXES:
            raise ParameterError(f"Unknown gain axis {a!r}; valid axes are {', '.join(GAIN_AXES)}.")
    if axes[0] == axes[1]:
        raise ParameterError(f"axes = {tuple(axes)!r} repeat one gain; choose two different gains.")
    arrs = []
    for a, v in zip(axes, values, strict=True):
        arr = np.asarray(v, dtype=float).reshape(-1)
        if arr.size == 0 or not np.all(np.isfinite(arr)):
            raise ParameterError(f"values for {a!r} must be a non-empty array of finite numbers; got {v!r}.")
        arrs.append(arr)
    return (axes[0], axes[1]), arrs


def _critical_on_grid(model, ctrl, name, deltas, plants, i0, xtol, n_modes):
    """Nearest sign changes of the largest real part around delta = 0 (as critical_perturbations)."""
    mr = batch_eigenvalues(plants, ctrl)[:, 0].real / abs(model.omega1)
    nominal_stable, lower, upper = nearest_crossings(model, ctrl, name, deltas, mr, xtol, n_modes)
    return float(mr[i0]), nominal_stable, lower, upper


def stability_map(
    model: HubBeamModel,
    base_gains: Gains,
    name: str = "length",
    axes: tuple[str, str] = ("abar2", "abar3"),
    values: tuple[Sequence[float], Sequence[float]] | None = None,
    *,
    delta_range: tuple[float, float] = (-0.5, 0.5),
    n_grid: int = 101,
    xtol: float = 1e-6,
    n_modes: int | None = None,
    progress: bool = False,
) -> xr.Dataset:
    """Critical perturbations of one parameter over a 2-D grid of controller gains.

    Parameters
    ----------
    model : HubBeamModel
        One-mode design model.
    base_gains : Gains
        Gains held fixed except for the two axes.
    name : str
        Perturbed parameter (:data:`microbeam.params.PARAMETER_NAMES`).
    axes : tuple of str
        Two of :data:`GAIN_AXES`.
    values : tuple of array_like
        Grid values of the two gains [-]; default ``abar2`` in [1.5, 1.95] and ``abar3``
        in [0.8, 1.2] (5 points each) for the default axes.
    delta_range : tuple of float
        ``(lo, hi)`` of the relative change, ``-1 < lo < 0 < hi``.
    n_grid : int
        Bracketing grid in delta (>= 5).
    xtol : float
        Absolute tolerance of the critical deltas.
    n_modes : int, optional
        Modes of the plant (the controller stays on the one-mode model).
    progress : bool
        Show a rich progress bar on stderr.

    Returns
    -------
    xarray.Dataset
        Dimensions = the two axes. Variables ``critical_lower``, ``critical_upper`` [-]
        (NaN: invalid gains, nominally unstable, or no crossing in range),
        ``crossing_lower``/``crossing_upper`` (``"hopf"``, ``"divergence"`` or ``""``),
        ``frequency_lower_rad_s``/``frequency_upper_rad_s`` [rad/s],
        ``valid_gains`` (eq. 26 holds), ``nominal_stable`` and ``nominal_max_real``
        (largest real part / omega_1 at delta = 0).
    """
    if not isinstance(base_gains, Gains):
        raise ParameterError(
            f"base_gains must be a microbeam.Gains, got {type(base_gains).__name__}; e.g. DEFAULT_GAINS."
        )
    if values is None:
        if tuple(axes) != ("abar2", "abar3"):
            raise ParameterError(f"values must be given for axes {tuple(axes)!r} (two arrays of gains).")
        values = (np.linspace(1.5, 1.95, 5), np.linspace(0.8, 1.2, 5))
    (ax0, ax1), (v0, v1) = _check_axes(axes, values)
    _check_param(name, model)
    lo, hi = (float(x) for x in delta_range)
    if not (-1 < lo < 0 < hi and math.isfinite(hi)):
        raise ParameterError(
            f"delta_range = {delta_range!r} must satisfy -1 < lo < 0 < hi (relative changes); "
            f"e.g. (-0.5, 0.5)."
        )
    if n_grid < 5:
        raise ParameterError(f"n_grid = {n_grid!r} must be >= 5 grid points in delta; use e.g. 101.")
    n_plant = model.n_modes if n_modes is None else int(n_modes)
    deltas = np.union1d(np.linspace(lo, hi, int(n_grid)), [0.0])
    i0 = int(np.searchsorted(deltas, 0.0))
    plants = [perturbed_plant(model, name, float(d), n_plant) for d in deltas]

    shape = (v0.size, v1.size)
    crit = {k: np.full(shape, np.nan) for k in ("lo", "hi", "flo", "fhi", "nom")}
    kind = {k: np.full(shape, "", dtype="<U10") for k in ("lo", "hi")}
    valid = np.zeros(shape, dtype=bool)
    nominal_stable = np.zeros(shape, dtype=bool)
    with _Progress(progress, v0.size * v1.size, f"stability map ({name})") as advance:
        for i, a in enumerate(v0):
            for j, b in enumerate(v1):
                gains = _with_gain(_with_gain(base_gains, ax0, a), ax1, b)
                valid[i, j] = check_gains(model, gains).valid
                if valid[i, j]:
                    ctrl = design_controlled_lagrangian(model, gains)
                    try:
                        nom, ok, lower, upper = _critical_on_grid(model, ctrl, name, deltas, plants, i0,
                                                                  xtol, n_plant)
                    except ValueError:  # a grid sign disagreed with the scalar path: use it throughout
                        r = critical_perturbations(model, ctrl, name, delta_range=(lo, hi), n_grid=n_grid,
                                                   xtol=xtol, n_modes=n_plant)
                        nom, ok, lower, upper = (float(r.max_real[i0]), r.nominal_stable, r.lower, r.upper)
                    crit["nom"][i, j], nominal_stable[i, j] = nom, ok
                    for side, c in (("lo", lower), ("hi", upper)):
                        if c is not None:
                            crit[side][i, j] = c.delta
                            crit["f" + side][i, j] = c.frequency_rad_s
                            kind[side][i, j] = c.crossing
                advance(1)
    dims = (ax0, ax1)
    units = {"units": "1"}
    data = {
        "critical_lower": (dims, crit["lo"], {**units, "long_name": f"critical relative change of {name} "
                                              "below 0 (NaN: none in range or invalid gains)"}),
        "critical_upper": (dims, crit["hi"], {**units, "long_name": f"critical relative change of {name} "
                                              "above 0 (NaN: none in range or invalid gains)"}),
        "crossing_lower": (dims, kind["lo"], {"long_name": "crossing kind below 0: hopf, divergence or ''"}),
        "crossing_upper": (dims, kind["hi"], {"long_name": "crossing kind above 0: hopf, divergence or ''"}),
        "frequency_lower_rad_s": (dims, crit["flo"], {"units": "rad/s"}),
        "frequency_upper_rad_s": (dims, crit["fhi"], {"units": "rad/s"}),
        "valid_gains": (dims, valid, {"long_name": "gains satisfy eq. (26)"}),
        "nominal_stable": (dims, nominal_stable, {"long_name": "nominal closed loop asymptotically stable"}),
        "nominal_max_real": (dims, crit["nom"], {**units, "long_name": "largest real part / omega_1 at "
                                                 "delta = 0"}),
    }
    return xr.Dataset(
        data,
        coords={ax0: (ax0, v0, {"units": "1"}), ax1: (ax1, v1, {"units": "1"})},
        attrs={
            "title": "microbeam stability map (critical perturbations over gains)",
            "param": name,
            "delta_lo": lo,
            "delta_hi": hi,
            "n_grid": int(n_grid),
            "xtol": float(xtol),
            "n_modes_plant": n_plant,
            "base_gains": json.dumps(base_gains.to_dict()),
            "omega1_rad_s": float(model.omega1),
            "theory": model.theory,
        },
    )


def _edges(v: np.ndarray) -> np.ndarray:
    if v.size == 1:
        w = 0.05 * abs(v[0]) or 0.5
        return np.array([v[0] - w, v[0] + w])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def plot_stability_map(ds: xr.Dataset, ax=None, which: str = "critical_lower"):
    """Draw a map from :func:`stability_map` as a colour plot with a labelled colour bar.

    Cells with gains that violate eq. (26) are grey and hatched; valid gains without a
    crossing in the delta range are white and dotted.

    Parameters
    ----------
    ds : xarray.Dataset
        Result of :func:`stability_map`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; default a new figure.
    which : str
        ``"critical_lower"`` (default) or ``"critical_upper"``.

    Returns
    -------
    matplotlib.axes.Axes
        The axes.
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


def plot_robustness(result: RobustnessResult, ax=None, *, omega1: float | None = None):
    """Largest closed-loop real part against the relative change, critical points marked.

    The grid points where the paper's condition, eq. (34), holds are shaded.

    Parameters
    ----------
    result : RobustnessResult
        From :func:`microbeam.robustness.critical_perturbations`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; default a new figure.
    omega1 : float, optional
        Nominal omega_1 [rad/s]; if given, a right-hand axis shows the real part in 1/s.

    Returns
    -------
    matplotlib.axes.Axes
        The axes.
    """
    from matplotlib.figure import Figure

    if not isinstance(result, RobustnessResult):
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

