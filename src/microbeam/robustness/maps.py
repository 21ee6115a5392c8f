"""Stability maps over controller gains (section 4, eqs. 26–34; Figure 4).

:func:`stability_map` repeats the critical-perturbation analysis of
:func:`microbeam.robustness.critical_perturbations` over a 2-D grid of the
normalised controlled-Lagrangian gains (any two of abar1, abar2, abar3, epsbar,
omegabar; docs/gains.md). Gains that violate eq. (26) are not designed: their cells
are NaN and ``valid_gains`` is False there (the conditions are evaluated for the whole
grid at once).

The perturbed plants of the delta grid do not depend on the gains: they are derived
once, as one batch, and linearised under every gain point in one batched eigenvalue
call (:func:`microbeam.closed_loop.linearize`); the sign changes are then refined with
Brent's method exactly as in ``critical_perturbations``. The drawing is
:func:`microbeam.figures.plot_stability_map`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from microbeam.closed_loop import linearize
from microbeam.control.certificate import check_gains
from microbeam.control.gains import GAIN_NAMES, Gains
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import check_uncertain_parameter
from microbeam.progress import progress_bar
from microbeam.robustness.critical import nearest_crossings, perturbed_plant
from microbeam.robustness.ranges import check_delta_range
from microbeam.sizing import check_memory

if TYPE_CHECKING:  # xarray loads when a dataset is built
    import xarray as xr

__all__ = ["stability_map"]


def _check_axes(
    axes: Sequence[str], values: Sequence[np.ndarray]
) -> tuple[tuple[str, str], list[np.ndarray]]:
    if len(axes) != 2 or len(values) != 2:
        raise ParameterError(
            f"axes = {tuple(axes)!r} and values must both have two entries (a 2-D map), "
            f"e.g. axes=('abar2', 'abar3'), values=(np.linspace(1.5, 1.95, 10), np.linspace(0.8, 1.2, 9))."
        )
    for a in axes:
        if a not in GAIN_NAMES:
            raise ParameterError(f"Unknown gain axis {a!r}; valid axes are {', '.join(GAIN_NAMES)}.")
    if axes[0] == axes[1]:
        raise ParameterError(f"axes = {tuple(axes)!r} repeat one gain; choose two different gains.")
    arrs = []
    for a, v in zip(axes, values, strict=True):
        arr = np.asarray(v, dtype=float).reshape(-1)
        if arr.size == 0 or not np.all(np.isfinite(arr)):
            raise ParameterError(f"values for {a!r} must be a non-empty array of finite numbers; got {v!r}.")
        arrs.append(arr)
    return (axes[0], axes[1]), arrs


@filldoc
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
    {param_name}
    axes : tuple of str
        Two of :data:`~microbeam.control.gains.GAIN_NAMES`.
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
    {progress}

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
    # per map point: five float and two text results, two flags, the gain grids and the gains batch
    check_memory(float(v0.size) * float(v1.size) * 200.0,
                 f"the stability map ({v0.size} x {v1.size} gains)", "use fewer gain values (--x/--y counts)")
    check_uncertain_parameter(name, model)
    lo, hi = check_delta_range(delta_range)
    if n_grid < 5:
        raise ParameterError(f"n_grid = {n_grid!r} must be >= 5 grid points in delta; use e.g. 101.")
    n_plant = model.n_modes if n_modes is None else int(n_modes)
    deltas = np.union1d(np.linspace(lo, hi, int(n_grid)), [0.0])
    i0 = int(np.searchsorted(deltas, 0.0))
    plants = perturbed_plant(model, name, deltas, n_plant)  # one batch: the plants do not depend on the gains

    shape = (v0.size, v1.size)
    crit = {k: np.full(shape, np.nan) for k in ("lo", "hi", "flo", "fhi", "nom")}
    kind = {k: np.full(shape, "", dtype="<U10") for k in ("lo", "hi")}
    valid = np.zeros(shape, dtype=bool)
    nominal_stable = np.zeros(shape, dtype=bool)
    grid0, grid1 = np.meshgrid(v0, v1, indexing="ij")
    all_gains = base_gains.with_gain(ax0, grid0.ravel()).with_gain(ax1, grid1.ravel())
    valid[:] = np.reshape(check_gains(model, all_gains).valid, shape)
    with progress_bar(progress, v0.size * v1.size, f"stability map ({name})") as advance:
        for i, a in enumerate(v0):
            for j, b in enumerate(v1):
                if valid[i, j]:
                    ctrl = design_controlled_lagrangian(model, base_gains.with_gain(ax0, a).with_gain(ax1, b))
                    mr = linearize(plants, ctrl).eigenvalues[:, 0].real / abs(model.omega1)
                    ok, lower, upper = nearest_crossings(model, ctrl, name, deltas, mr, xtol, n_plant)
                    crit["nom"][i, j], nominal_stable[i, j] = float(mr[i0]), ok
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
        "crossing_lower": (dims, kind["lo"], {**units, "long_name": "crossing kind below 0: hopf, divergence "
                                              "or ''"}),
        "crossing_upper": (dims, kind["hi"], {**units, "long_name": "crossing kind above 0: hopf, divergence "
                                              "or ''"}),
        "frequency_lower_rad_s": (dims, crit["flo"], {"units": "rad/s", "long_name": "frequency of the "
                                                      "crossing below 0"}),
        "frequency_upper_rad_s": (dims, crit["fhi"], {"units": "rad/s", "long_name": "frequency of the "
                                                      "crossing above 0"}),
        "valid_gains": (dims, valid, {**units, "long_name": "gains satisfy eq. (26)"}),
        "nominal_stable": (dims, nominal_stable, {**units, "long_name": "nominal closed loop asymptotically "
                                                  "stable"}),
        "nominal_max_real": (dims, crit["nom"], {**units, "long_name": "largest real part / omega_1 at "
                                                 "delta = 0"}),
    }
    import xarray as xr

    return xr.Dataset(
        data,
        coords={ax0: (ax0, v0, {"units": "1", "long_name": f"normalised gain {ax0}"}),
                ax1: (ax1, v1, {"units": "1", "long_name": f"normalised gain {ax1}"})},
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
