"""Device parameters of the rotating microbeam, in SI units.

:class:`Device` is the frozen description of the hub-beam system of section 2
of the paper (Figure 1): an Euler–Bernoulli microbeam of rectangular section
clamped to a hub of inertia ``J_h``. :data:`TABLE1` is the device of Table 1.

The paper gives no material length scale and no Poisson ratio; both are
exposed here with the defaults ``l = 0`` (classical elasticity) and
``nu = 0.27`` (a common value for silicon dioxide, used only by the theories
that need it).

Every field may also be a numpy array: a :class:`Device` then describes a *batch* of
devices (all fields broadcast together, :attr:`Device.batch_shape`), and the whole
physics path (:meth:`microbeam.model.assembly.HubBeamModel.from_device`, the gains, the
certificate, the closed loop) carries that batch axis. A scalar device is the same code
at batch shape ``()``. :meth:`Device.with_changes` builds every perturbed device of the
package (eq. 28: ``p = p0 (1 + delta)``), and :func:`check_relative_change` is the one
place where a relative change is validated (ranges of changes:
:func:`microbeam.robustness.ranges.check_delta_range`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from microbeam.batch import Batched
from microbeam.errors import ParameterError, check_field_names

__all__ = ["PARAMETER_NAMES", "TABLE1", "Device", "check_relative_change"]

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
    "hub_radius",
    "tip_mass",
    "damping_ratio",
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
    "hub_radius": "m",
    "tip_mass": "kg",
    "damping_ratio": "1",
}


@dataclass(frozen=True, eq=False)
class Device(Batched):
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
    hub_radius : float
        Radius r_h [m] of the hub at which the beam is clamped (the beam's root is at
        distance r_h from the rotation axis). Default 0 (the paper's eq. 2).
    tip_mass : float
        Point mass m_t [kg] at the free end x = L (a gripper, a probe). Default 0.
    damping_ratio : float
        Modal damping ratio zeta [-] of every beam mode, ``0 <= zeta < 1`` (a quality factor
        Q = 1 / (2 zeta)). Default 0: undamped, the paper's model (eq. 4); the damping matrix is
        :attr:`microbeam.model.assembly.HubBeamModel.damping`.

    Raises
    ------
    ParameterError
        If a value is not finite, not positive (lengths, moduli, density, hub
        inertia), negative (length scales), outside (-1, 0.5) (Poisson ratio) or outside
        [0, 1) (damping ratio).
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
    hub_radius: float = 0.0
    tip_mass: float = 0.0
    damping_ratio: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _field_value(f.name, getattr(self, f.name)))
        try:
            self.batch_shape  # noqa: B018 - the fields must broadcast together
        except ValueError:
            shapes = {f.name: np.shape(getattr(self, f.name)) for f in fields(self)}
            raise ParameterError(
                f"Device fields have shapes {shapes} that do not broadcast together; give every "
                "array field the same batch shape (or a scalar)."
            ) from None
        for name in ("length", "width", "thickness", "youngs_modulus", "density", "hub_inertia"):
            bad = _first(getattr(self, name), lambda v: v <= 0.0)
            if bad is not None:
                raise ParameterError(
                    f"Device.{name} = {bad!r} {_UNITS[name]} must be positive; give a value > 0."
                )
        for name in ("length_scale", "l0", "l1", "l2"):
            bad = _first(getattr(self, name), lambda v: v < 0.0)
            if bad is not None:
                raise ParameterError(
                    f"Device.{name} = {bad!r} m is a material length scale and must be >= 0."
                )
        for name, what in (("hub_radius", "a radius"), ("tip_mass", "a mass")):
            bad = _first(getattr(self, name), lambda v: v < 0.0)
            if bad is not None:
                raise ParameterError(
                    f"Device.{name} = {bad!r} {_UNITS[name]} is {what} and must be >= 0 (0: none)."
                )
        bad = _first(self.damping_ratio, lambda v: not 0.0 <= v < 1.0)
        if bad is not None:
            raise ParameterError(
                f"Device.damping_ratio = {bad!r} must lie in [0, 1) (0: undamped; Q = 1/(2 zeta), "
                "e.g. 5e-4 for Q = 1000)."
            )
        bad = _first(self.poisson_ratio, lambda v: not -1.0 < v < 0.5)
        if bad is not None:
            raise ParameterError(
                f"Device.poisson_ratio = {bad!r} must lie in (-1, 0.5) for an isotropic material."
            )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Device):
            return NotImplemented
        return all(np.array_equal(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))

    def __hash__(self) -> int:
        if self.batch_shape:
            raise TypeError("a batched Device is not hashable")
        return hash(tuple(getattr(self, f.name) for f in fields(self)))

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
        """Nondimensional hub inertia J = J_h / (rho A L^3) [-] (free-hub equation, docs/model.md)."""
        return self.hub_inertia / (self.mass_per_length * self.length**3)

    @property
    def clamped_frequency_scale(self) -> float:
        """sqrt(E I / (rho A L^4)) [rad/s]: omega_n = (beta_n L)^2 times this (classical beam)."""
        return np.sqrt(self.youngs_modulus * self.second_moment / (self.mass_per_length * self.length**4))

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
        check_field_names(changes, [f.name for f in fields(self)], "device")
        return replace(self, **changes)

    def perturbed(self, name: str, delta: float) -> Device:
        """Return the device with one parameter changed relatively: p = p0 (1 + delta).

        This is the structured uncertainty of eq. (28) for one physical parameter
        (section 5 uses the beam length: l = l_bar + l_tilde with l_tilde = delta * L);
        the same as ``with_changes({name: delta})``.

        Parameters
        ----------
        name : str
            One of :data:`PARAMETER_NAMES`.
        delta : float or array_like
            Relative change [-]; must be > -1.

        Returns
        -------
        Device
            The perturbed device.
        """
        return self.with_changes({name: delta})

    def with_changes(self, changes: Mapping[str, ArrayLike]) -> Device:
        """Return the device with several parameters changed relatively (eq. 28).

        Each change is relative to *this* device's value: ``p = p0 (1 + delta)``. A change
        given as an array makes the result a batch of devices (:attr:`batch_shape`).

        Parameters
        ----------
        changes : mapping of str to float or array_like
            Parameter name (:data:`PARAMETER_NAMES`) -> relative change [-], each > -1.

        Returns
        -------
        Device
            The changed device (``self`` when ``changes`` is empty).
        """
        if not changes:
            return self
        new = {}
        for name, delta in changes.items():
            d = check_relative_change(name, delta)
            if name == "damping_ratio" and np.any(np.asarray(self.damping_ratio) == 0.0):
                raise ParameterError(
                    "A relative change of damping_ratio needs a damped device, but this one is "
                    "undamped (damping_ratio = 0); set damping_ratio or quality_factor in [device] first."
                )
            new[name] = getattr(self, name) * (1.0 + d)
        return self.replace(**new)

    def broadcast_to(self, shape: tuple[int, ...]) -> Device:
        """The same device(s) with every field broadcast to the batch shape ``shape``.

        Parameters
        ----------
        shape : tuple of int
            Batch shape (must be compatible with :attr:`batch_shape`).

        Returns
        -------
        Device
            The broadcast batch.
        """
        return self.replace(**{f.name: np.array(np.broadcast_to(getattr(self, f.name), shape))
                               for f in fields(self)})

    def to_dict(self) -> dict[str, Any]:
        """Return the fields as a plain dict of SI floats (lists for a batch), for JSON and attributes."""
        return {f.name: (v.tolist() if isinstance(v, np.ndarray) else v)
                for f in fields(self) for v in [getattr(self, f.name)]}

    @staticmethod
    def units() -> dict[str, str]:
        """Return the SI unit of every field (for tables and documentation)."""
        return dict(_UNITS)


def _field_value(name: str, value: Any) -> float | np.ndarray:
    """A field as a float, or as a read-only float64 array (a batch), checked finite and real.

    A ball (a python-flint ``arb``, or a :class:`microbeam.certify.dual.Dual` carrying its
    derivatives: an interval of devices) is kept as it is once checked finite: the model's
    assembly encloses every device in it.
    """
    unit = _UNITS[name]
    if hasattr(value, "is_finite") and hasattr(value, "mid"):
        if not value.is_finite():
            raise ParameterError(f"Device.{name} = {value!r} is not finite; give a finite ball in {unit}.")
        return value
    if isinstance(value, np.ndarray) and value.ndim > 0:
        if value.dtype.kind not in "iuf":
            raise ParameterError(
                f"Device.{name} is an array of dtype {value.dtype}; give real numbers in {unit}."
            )
        arr = np.array(value, dtype=np.float64)
        bad = _first(arr, lambda v: not math.isfinite(v))
        if bad is not None:
            raise ParameterError(f"Device.{name} = {bad!r} is not finite; give a finite value in {unit}.")
        arr.setflags(write=False)
        return arr
    if isinstance(value, np.ndarray):
        value = value.item()
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ParameterError(f"Device.{name} = {value!r} is not a real number; give it as a float in {unit}.")
    if not math.isfinite(value):
        raise ParameterError(f"Device.{name} = {value!r} is not finite; give a finite value in {unit}.")
    return float(value)


def _first(value: float | np.ndarray, bad) -> float | None:
    """The first entry of ``value`` for which ``bad`` holds (None if none)."""
    for v in np.ravel(value):
        if bad(float(v)):
            return float(v)
    return None


def check_relative_change(name: str, delta: ArrayLike) -> float | np.ndarray:
    """Validate a relative change ``delta`` of the device parameter ``name`` (eq. 28).

    This is the one place where a relative change is checked: the parameter must be one
    of :data:`PARAMETER_NAMES` and ``p = p0 (1 + delta)`` must stay positive.

    Parameters
    ----------
    name : str
        Parameter name.
    delta : float or array_like
        Relative change(s) [-].

    Returns
    -------
    float or numpy.ndarray
        The change(s) as float / float64 array.

    Raises
    ------
    ParameterError
        Unknown name, or a change that is not finite or is <= -1.
    """
    if name not in PARAMETER_NAMES:
        raise ParameterError(f"Unknown parameter {name!r}; valid names are {', '.join(PARAMETER_NAMES)}.")
    d = np.asarray(delta, dtype=float)
    bad = _first(d, lambda v: not (math.isfinite(v) and v > -1.0))
    if bad is not None:
        raise ParameterError(
            f"Relative change delta = {bad!r} for {name!r} must be finite and > -1 "
            f"(p = p0 (1 + delta) must stay positive)."
        )
    return float(d) if d.ndim == 0 else d


#: The device of Table 1 of the paper (SiO2 microbeam), with l = 0 and nu = 0.27.
TABLE1 = Device()
