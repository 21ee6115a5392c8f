"""Stability map of the sampled loop over sample rate and computation delay, as a dataset.

:func:`rate_map` evaluates ``rho(F)`` (:func:`~microbeam.implement.rates.spectral_radii`) on a
grid of rates and delays (in seconds or in samples) and, for each delay, the minimum stable rate
(:func:`~microbeam.implement.rates.min_sample_rate`); the figure is
:func:`microbeam.figures.digital.plot_rate_map`.
"""

from __future__ import annotations

import json
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from microbeam.closed_loop import Controller
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.implement.continuous import delay_margin, linear_loop
from microbeam.implement.implementation import Implementation
from microbeam.implement.rates import min_sample_rate, spectral_radii
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant
from microbeam.progress import progress_bar

if TYPE_CHECKING:  # xarray loads when the map is built
    import xarray as xr

__all__ = ["rate_map"]


@filldoc
def rate_map(
    plant: Plant | HubBeamModel,
    controller: Controller,
    impl: Implementation,
    rates: ArrayLike,
    delays: ArrayLike,
    *,
    delay_unit: str = "s",
    with_min_rate: bool = True,
    progress: bool = False,
) -> xr.Dataset:
    """Spectral radius of the sampled loop over a grid of sample rates and computation delays.

    Parameters
    ----------
    {plant_digital}
    {controller_any}
    impl : Implementation
        Observer, sensors, noise model (rate and delay are the grid's).
    rates : array_like
        Sample rates [Hz] (> 0).
    delays : array_like
        Delays (>= 0), in seconds (``delay_unit="s"``) or samples (``"samples"``).
    delay_unit : str
        ``"s"`` or ``"samples"``.
    with_min_rate : bool
        Also compute f* for each delay (:func:`min_sample_rate`).
    progress : bool
        Show a rich progress bar on stderr.

    Returns
    -------
    xarray.Dataset
        ``spectral_radius``, ``decay_rate`` [1/s] and ``stable`` over ``(sample_rate, delay)``;
        ``min_sample_rate`` [Hz] over ``delay`` (NaN: none); attributes: the implementation,
        plant, controller and the delay margin.
    """
    if delay_unit not in ("s", "samples"):
        raise ParameterError(f"delay_unit = {delay_unit!r} must be 's' or 'samples'.")
    rates = np.asarray(rates, dtype=float).ravel()
    delays = np.asarray(delays, dtype=float).ravel()
    for name, v in (("rates", rates), ("delays", delays)):
        if v.size == 0 or not np.all(np.isfinite(v)) or np.any(v < 0) or (name == "rates" and np.any(v == 0)):
            raise ParameterError(
                f"{name} = {v.tolist()} must be a non-empty list of finite numbers "
                f"{'> 0 Hz' if name == 'rates' else '>= 0'}."
            )
    p = as_plant(plant)
    key = "delay_seconds" if delay_unit == "s" else "delay_samples"
    rho = np.empty((rates.size, delays.size))
    f_min = np.full(delays.size, np.nan)
    with progress_bar(progress, delays.size, "stability map (delays)") as advance:
        for j, dl in enumerate(delays):
            at = replace(impl, **{"delay_seconds": None, "delay_samples": None, key: float(dl)})
            rho[:, j] = spectral_radii(p, controller, at, rates)
            if with_min_rate:
                mr = min_sample_rate(p, controller, at.with_rate(float(rates[0])))
                f_min[j] = np.nan if mr.rate_hz is None else mr.rate_hz
            advance(1)
    dm = delay_margin(linear_loop(p, controller))
    with np.errstate(divide="ignore"):
        decay = rates[:, None] * np.log(rho)
    dims = ("sample_rate", "delay")
    delay_attrs = (
        {"units": "s", "long_name": "computation delay tau_d"}
        if delay_unit == "s"
        else {"units": "1", "long_name": "computation delay in samples D"}
    )
    import xarray as xr

    return xr.Dataset(
        {
            "spectral_radius": (
                dims,
                rho,
                {"units": "1", "long_name": "spectral radius of the sampled loop"},
            ),
            "decay_rate": (dims, decay, {"units": "1/s", "long_name": "f_s ln rho (< 0: decays)"}),
            "stable": (dims, rho < 1.0, {"units": "1", "long_name": "rho < 1 (asymptotically stable)"}),
            "min_sample_rate": (
                "delay",
                f_min,
                {"units": "Hz", "long_name": "minimum stable rate f* (NaN: none)"},
            ),
        },
        coords={
            "sample_rate": ("sample_rate", rates, {"units": "Hz", "long_name": "sample rate f_s"}),
            "delay": ("delay", delays, delay_attrs),
        },
        attrs={
            "title": "microbeam sampled-data stability map",
            "delay_unit": delay_unit,
            "implementation": json.dumps(
                {k: v for k, v in impl.to_dict().items() if not k.startswith(("sample_rate", "delay"))}
            ),
            "plant": json.dumps(p.describe()),
            "controller": controller.describe()["controller"]
            if hasattr(controller, "describe")
            else controller.name,
            **{k: v for k, v in dm.to_dict().items()},
        },
    )
