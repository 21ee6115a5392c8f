"""Plausibility of physical inputs beyond finiteness (issue 24): refused before any work.

The model is an Euler-Bernoulli (or size-dependent) beam, eq. (1) of the paper, on a rigid hub.
It has no meaning for

* a dimension below :data:`MIN_DIMENSION_M` (0.1 nm, about an atom's diameter): the continuum
  model of the beam does not hold there (``length = "1e-30 m"`` gave omega_1 = 2e58 rad/s);
* a width or thickness not smaller than the length: not a beam (``thickness = "1 m"`` on a
  500 um beam);
* a hub rate whose tip speed Omega (r_hub + L) reaches the speed of sound sqrt(E / rho) of the
  beam's material: no rotating beam reaches it (it would be torn apart well before), and the
  model's small-strain kinematics exclude it (``--hub-rate 1e12`` was a tip faster than light).

Each check raises :class:`~microbeam.errors.ParameterError` naming the key or flag the user
wrote, the value, the limit and the fix.
"""

from __future__ import annotations

import math

from microbeam.errors import ParameterError
from microbeam.model.params import TABLE1 as _TABLE1
from microbeam.model.params import Device

__all__ = ["MIN_DIMENSION_M", "check_hub_rate", "check_plausible_device", "sound_speed"]

#: Smallest plausible beam dimension [m] (an atom's diameter).
MIN_DIMENSION_M = 1e-10


def sound_speed(device: Device) -> float:
    """Longitudinal speed of sound in the beam's material, sqrt(E / rho) [m/s].

    Parameters
    ----------
    device : Device
        The device (SI).

    Returns
    -------
    float
        The speed [m/s].
    """
    return math.sqrt(device.youngs_modulus / device.density)


def check_plausible_device(device: Device, prefix: str = "device.") -> None:
    """Refuse dimensions below an atom and a width or thickness not below the length.

    Parameters
    ----------
    device : Device
        The device (SI, finite and positive already).
    prefix : str, optional
        How the user named the keys (``"device."`` for a scenario file).

    Raises
    ------
    ParameterError
        If a dimension is implausible.
    """
    for key in ("length", "width", "thickness"):
        value = getattr(device, key)
        if value < MIN_DIMENSION_M:
            raise ParameterError(
                f"{prefix}{key} = {value:g} m is below {MIN_DIMENSION_M:g} m (an atom): the beam model "
                f"does not hold there; give the {key} in metres, e.g. '{getattr(_TABLE1, key) * 1e6:g} um'."
            )
    for key in ("width", "thickness"):
        value = getattr(device, key)
        if value >= device.length:
            raise ParameterError(
                f"{prefix}{key} = {value:g} m is not smaller than {prefix}length = {device.length:g} m, so "
                f"the device is not a beam (eq. 1 needs a slender beam); check the units of both."
            )


def check_hub_rate(device: Device, hub_rate: float, flag: str = "--hub-rate") -> None:
    """Refuse a hub rate whose tip speed reaches the speed of sound in the beam.

    Parameters
    ----------
    device : Device
        The device (SI).
    hub_rate : float
        Omega [rad/s].
    flag : str, optional
        The flag or key the user wrote.

    Raises
    ------
    ParameterError
        If the rate is not finite or the tip speed |Omega| (r_hub + L) >= sqrt(E / rho).
    """
    if not math.isfinite(hub_rate):
        raise ParameterError(f"{flag} {hub_rate!r} must be a finite hub rate [rad/s], e.g. {flag} 3e4.")
    c = sound_speed(device)
    radius = device.hub_radius + device.length
    limit = c / radius
    if abs(hub_rate) >= limit:
        raise ParameterError(
            f"{flag} {hub_rate:g} rad/s moves the beam tip at {abs(hub_rate) * radius:.3g} m/s, at or above "
            f"the speed of sound in its material ({c:.4g} m/s); give a rate below {limit:.3g} rad/s."
        )

