"""Device parameters of the rotating microbeam, in SI units.

:class:`Device` is the frozen description of the hub-beam system of section 2
of the paper (Figure 1): an Euler–Bernoulli microbeam of rectangular section
clamped to a hub of inertia ``J_h``. :data:`TABLE1` is the device of Table 1.

The paper gives no material length scale and no Poisson ratio; both are
exposed here with the defaults ``l = 0`` (classical elasticity) and
``nu = 0.27`` (a common value for silicon dioxide, used only by the theories
that need it).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from microbeam.errors import ParameterError

__all__ = ["PARAMETER_NAMES", "TABLE1", "Device"]

#: Relative-perturbation names accepted by :meth:`Device.perturbed` (robustness analysis).
PARAMETER_NAMES: tuple[str, ...] = (
    "length",
    "width",
    "thickness",
    "youngs_modulus",
    "density",
    "hub_inertia",
    "length_scale",
    "l0",
    "l1",
    "l2",
)

_UNITS = {
    "length": "m",
    "width": "m",
    "thickness": "m",
    "youngs_modulus": "Pa",
    "density": "kg/m^3",
    "hub_inertia": "kg*m^2",
    "length_scale": "m",
    "l0": "m",
    "l1": "m",
    "l2": "m",
    "poisson_ratio": "1",
}


@dataclass(frozen=True)
class Device:
    """Physical description of the hub–microbeam device (SI units).

    Parameters
    ----------
    length : float
        Beam length L [m] (Table 1: 500 um).
    width : float
        Beam width b [m] (Table 1: 30 um).
    thickness : float
        Beam thickness h [m] (Table 1: 3 um).
    youngs_modulus : float
        Young's modulus E [Pa] (Table 1: 107 GPa).
    density : float
        Mass density rho [kg/m^3] (Table 1: 2330).
    hub_inertia : float
        Hub moment of inertia J_h [kg m^2] (Table 1: 2.6e-5 kg um^2 = 2.6e-17 kg m^2).
    length_scale : float
        Material length scale l [m] of eq. (1) (``paper`` theory) and of the
        modified couple stress theory. Default 0 (classical).
    l0, l1, l2 : float
        The three length scales [m] of the strain gradient theory of Lam et al.
        (2003). Default 0.
    poisson_ratio : float
        Poisson ratio nu [-], used for the shear modulus mu = E / (2 (1 + nu)) of
        the couple-stress and strain-gradient theories. Must lie in (-1, 0.5).

    Raises
    ------
    ParameterError
        If a value is not finite, not positive (lengths, moduli, density, hub
        inertia), negative (length scales) or outside (-1, 0.5) (Poisson ratio).
    """

    length: float = 500e-6
    width: float = 30e-6
    thickness: float = 3e-6
    youngs_modulus: float = 107e9
    density: float = 2330.0
    hub_inertia: float = 2.6e-17
    length_scale: float = 0.0
    l0: float = 0.0
    l1: float = 0.0
    l2: float = 0.0
    poisson_ratio: float = 0.27

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
                raise ParameterError(
                    f"Device.{f.name} = {value!r} is not a real number; "
                    f"give it as a float in {_UNITS[f.name]}."
                )
            if not math.isfinite(value):
                raise ParameterError(
                    f"Device.{f.name} = {value!r} is not finite; give a finite value in "
                    f"{_UNITS[f.name]}."
                )
            object.__setattr__(self, f.name, float(value))
        for name in ("length", "width", "thickness", "youngs_modulus", "density", "hub_inertia"):
            value = getattr(self, name)
            if value <= 0.0:
                raise ParameterError(
                    f"Device.{name} = {value!r} {_UNITS[name]} must be positive; "
                    f"give a value > 0."
                )
        for name in ("length_scale", "l0", "l1", "l2"):
            value = getattr(self, name)
            if value < 0.0:
                raise ParameterError(
                    f"Device.{name} = {value!r} m is a material length scale and must be >= 0."
                )
        if not -1.0 < self.poisson_ratio < 0.5:
            raise ParameterError(
                f"Device.poisson_ratio = {self.poisson_ratio!r} must lie in (-1, 0.5) for an "
                f"isotropic material."
            )

    # Derived section and material properties -------------------------------------------------
    @property
    def area(self) -> float:
        """Cross-section area A = b h [m^2]."""
        return self.width * self.thickness

    @property
    def second_moment(self) -> float:
        """Second moment of area I = b h^3 / 12 [m^4]."""
        return self.width * self.thickness**3 / 12.0

    @property
    def shear_modulus(self) -> float:
        """Shear modulus mu = E / (2 (1 + nu)) [Pa]."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def mass_per_length(self) -> float:
        """Mass per unit length rho A [kg/m]."""
        return self.density * self.area

    @property
    def beam_mass(self) -> float:
        """Beam mass rho A L [kg]."""
        return self.mass_per_length * self.length

    @property
    def hub_inertia_ratio(self) -> float:
        """Nondimensional hub inertia J = J_h / (rho A L^3) [-] (frequency equation of DESIGN.md)."""
        return self.hub_inertia / (self.mass_per_length * self.length**3)

    @property
    def clamped_frequency_scale(self) -> float:
        """sqrt(E I / (rho A L^4)) [rad/s]: omega_n = (beta_n L)^2 times this (classical beam)."""
        return math.sqrt(
            self.youngs_modulus * self.second_moment / (self.mass_per_length * self.length**4)
        )

    # Construction helpers --------------------------------------------------------------------
    def replace(self, **changes: Any) -> Device:
        """Return a copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            Field names and new SI values.

        Returns
        -------
        Device
            The new device.
        """
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise ParameterError(
                f"Unknown device field(s) {unknown}; valid fields are "
                f"{[f.name for f in fields(self)]}."
            )
        return replace(self, **changes)

    def perturbed(self, name: str, delta: float) -> Device:
        """Return the device with one parameter changed relatively: p = p0 (1 + delta).

        This is the structured uncertainty of eq. (28) for one physical
        parameter (section 5 uses the beam length: l = l_bar + l_tilde with
        l_tilde = delta * L).

        Parameters
        ----------
        name : str
            One of :data:`PARAMETER_NAMES`.
        delta : float
            Relative change [-]; must be > -1.

        Returns
        -------
        Device
            The perturbed device.
        """
        if name not in PARAMETER_NAMES:
            raise ParameterError(
                f"Unknown parameter {name!r}; valid names are {', '.join(PARAMETER_NAMES)}."
            )
        if not math.isfinite(delta) or delta <= -1.0:
            raise ParameterError(
                f"Relative change delta = {delta!r} for {name!r} must be finite and > -1 "
                f"(p = p0 (1 + delta) must stay positive)."
            )
        return self.replace(**{name: getattr(self, name) * (1.0 + delta)})

    def to_dict(self) -> dict[str, float]:
        """Return the fields as a plain dict of SI floats (for JSON and dataset attributes)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @staticmethod
    def units() -> dict[str, str]:
        """Return the SI unit of every field (for tables and documentation)."""
        return dict(_UNITS)


#: The device of Table 1 of the paper (SiO2 microbeam), with l = 0 and nu = 0.27.
TABLE1 = Device()
