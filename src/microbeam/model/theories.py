"""Potential-energy formulations of the microbeam (eq. 1 and its size-dependent relatives).

Every theory here is written as one energy density in the transverse
deflection w(x) of the beam,

    U = int_0^L [ 1/2 c22 w''^2 + 1/2 c33 w'''^2 + 1/2 c24 w'' w''''
                  + d1111 w'^4 + d1122 w'^2 w''^2 + d1113 w'^3 w''' ] dx,

so that the Rayleigh–Ritz assembly in :mod:`microbeam.model.assembly` is shared. The
theories differ only in the coefficients (SI units: c in N m^2 or N m^4,
d in N or N m^2):

``paper``
    Eq. (1) exactly as written, with its strain-gradient length scale l
    (``Device.length_scale``): c22 = EI, c24 = EI l^2, d1111 = EA/8,
    d1122 = d1113 = EA l^2 / 4. Note that for any w with w'(0) = 0 and
    w''(L) = 0 (every clamped-free mode) ``int w'^3 w''' = -3 int w'^2 w''^2``, so the
    l^2 part of the quartic energy is *negative* (softening); and
    ``int w'' w'''' = -int w'''^2 - w''(0) w'''(0)``: the negative ``-int w'''^2`` part
    makes the linear stiffness indefinite once l/L exceeds about ``1/(beta_N L)`` (the
    boundary term is positive for each mode and keeps N = 1 definite); see docs/model.md.
``classical``
    l = 0: c22 = EI, d1111 = EA/8 (von Karman mid-plane stretching).
``couple-stress``
    Modified couple stress theory (Yang et al. 2002; Park & Gao 2006):
    c22 = EI + mu A l^2 with mu = E / (2 (1 + nu)), d1111 = EA/8. Every natural
    frequency scales by ``sqrt(1 + 6 (l/h)^2 / (1 + nu))``.
``strain-gradient``
    Strain gradient theory of Lam et al. (2003) for an Euler–Bernoulli beam
    (Kong et al. 2009) with the three length scales l0, l1, l2:
    c22 = EI + mu A (2 l0^2 + 8/15 l1^2 + l2^2), c33 = mu I (2 l0^2 + 4/5 l1^2),
    and, for the mid-plane strain eps0 = w'^2 / 2 whose axial gradient is
    w' w'', d1111 = EA/8 and d1122 = mu A (2 l0^2 + 4/5 l1^2) / 2 (the Poisson effect
    on the mid-plane strain neglected). With l0 = l1 = 0 it reduces to couple-stress.

Boundary conditions implied by Rayleigh–Ritz
--------------------------------------------
Rayleigh–Ritz imposes exactly what the basis imposes (:mod:`microbeam.model.basis`). Every
clamped-free mode satisfies w(0) = w'(0) = 0 and w''(L) = w'''(L) = 0. In the energy
space of the strain-gradient beam (H^3, because of the c33 w'''^2 term) the conditions
w(0) = 0, w'(0) = 0 and w''(L) = 0 survive the limit N -> inf and w'''(L) = 0 does not: as
N grows the strain-gradient model converges to the beam with, at the clamp, w = w' = 0 and
the natural condition c33 w''' = 0 (zero higher-order moment; the curvature w''(0) is left
free), and at the tip w'' = 0 (inherited from the basis) together with c22 w'' - c33 w'''' = 0
(hence w'''' = 0) and c33 w''''' - c22 w''' = 0 (zero shear force). This is not quite the
natural free end of the energy (c33 w''' = 0, c22 w'' = c33 w'''' and c33 w''''' = c22 w''',
a small nonzero tip curvature); the frequency difference is about 2 (beta_n L)^4 / rho^5
with rho = L sqrt(c22/c33): below 1e-10 for Table 1 with l <= h (docs/theory/strain_gradient.md).
The higher-order clamp w''(0) = 0 attributed to Kong et al. (2009) is the ``clamp="kong"``
basis. For the classical and couple-stress theories (c33 = 0) the energy space is H^2 and
w''(L) = 0 is a genuine natural condition: the limit is the natural free end. For the
``paper`` theory the energy functional is used as written, boundary terms included; only for
the classical theory are the clamped-free modes the exact eigenfunctions of the locked-hub problem.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from microbeam.batch import real_array
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.basis import Basis, basis
from microbeam.model.integrals import ModalIntegrals, modal_integrals
from microbeam.model.params import Device
from microbeam.model.spec import Clamp, Nonlinearity, Theory

__all__ = [
    "LENGTH_SCALES",
    "THEORIES",
    "EnergyCoefficients",
    "basis_integrals",
    "basis_of",
    "basis_rho",
    "elastic_tensors",
    "energy_coefficients",
    "with_length_scale",
]


@dataclass(frozen=True)
class EnergyCoefficients:
    """Coefficients of the shared energy density (see the module docstring), SI units.

    Parameters
    ----------
    c22 : float
        Bending rigidity multiplying ``1/2 w''^2`` [N m^2].
    c33 : float
        Higher-order rigidity multiplying ``1/2 w'''^2`` [N m^4].
    c24 : float
        Coefficient of ``1/2 w'' w''''`` [N m^4] (eq. 1's ``EI l^2``).
    d1111 : float
        Coefficient of ``w'^4`` [N] (``EA/8`` for mid-plane stretching).
    d1122 : float
        Coefficient of ``w'^2 w''^2`` [N m^2].
    d1113 : float
        Coefficient of ``w'^3 w'''`` [N m^2].
    """

    c22: float
    c33: float = 0.0
    c24: float = 0.0
    d1111: float = 0.0
    d1122: float = 0.0
    d1113: float = 0.0


def _paper(d: Device) -> EnergyCoefficients:
    ei, ea, l2 = d.youngs_modulus * d.second_moment, d.youngs_modulus * d.area, d.length_scale**2
    return EnergyCoefficients(
        c22=ei, c24=ei * l2, d1111=ea / 8.0, d1122=ea * l2 / 4.0, d1113=ea * l2 / 4.0
    )


def _classical(d: Device) -> EnergyCoefficients:
    return EnergyCoefficients(
        c22=d.youngs_modulus * d.second_moment, d1111=d.youngs_modulus * d.area / 8.0
    )


def _couple_stress(d: Device) -> EnergyCoefficients:
    ei = d.youngs_modulus * d.second_moment
    return EnergyCoefficients(
        c22=ei + d.shear_modulus * d.area * d.length_scale**2,
        d1111=d.youngs_modulus * d.area / 8.0,
    )


def _strain_gradient(d: Device) -> EnergyCoefficients:
    mu, a, i = d.shear_modulus, d.area, d.second_moment
    bend = 2.0 * d.l0**2 + 8.0 / 15.0 * d.l1**2 + d.l2**2
    grad = 2.0 * d.l0**2 + 4.0 / 5.0 * d.l1**2
    return EnergyCoefficients(
        c22=d.youngs_modulus * i + mu * a * bend,
        c33=mu * i * grad,
        d1111=d.youngs_modulus * a / 8.0,
        d1122=0.5 * mu * a * grad,
    )


#: Registry of potential-energy formulations: :class:`~microbeam.model.spec.Theory` -> coefficient builder.
THEORIES: dict[Theory, Callable[[Device], EnergyCoefficients]] = {
    Theory.PAPER: _paper,
    Theory.CLASSICAL: _classical,
    Theory.COUPLE_STRESS: _couple_stress,
    Theory.STRAIN_GRADIENT: _strain_gradient,
}


#: The device length-scale fields each theory uses (the others do not enter its energy).
LENGTH_SCALES: dict[Theory, tuple[str, ...]] = {
    Theory.PAPER: ("length_scale",),
    Theory.CLASSICAL: (),
    Theory.COUPLE_STRESS: ("length_scale",),
    Theory.STRAIN_GRADIENT: ("l0", "l1", "l2"),
}




def energy_coefficients(
    device: Device, theory: str = "paper", nonlinearity: str = "stretching"
) -> EnergyCoefficients:
    """Energy-density coefficients of eq. (1) (or a related theory) for a device.

    Parameters
    ----------
    device : Device
        The device (SI).
    theory : str
        ``"paper"``, ``"classical"``, ``"couple-stress"`` or ``"strain-gradient"``.
    nonlinearity : str
        ``"stretching"`` keeps the theory's quartic terms (the mid-plane stretching of eq. 1 and
        its size-dependent parts); ``"inextensible"`` replaces them by the curvature nonlinearity
        ``d1122 = c22 / 2`` of an inextensible beam (the expansion of ``1/2 c22 kappa^2`` with
        ``kappa = w'' (1 + w'^2 / 2)``; the higher-order rigidities c33, c24 enter linearly only);
        ``"linear"`` drops every quartic term.

    Returns
    -------
    EnergyCoefficients
        The coefficients in SI units.
    """
    c = THEORIES[Theory.parse(theory)](device)
    nonlinearity = Nonlinearity.parse(nonlinearity)
    if nonlinearity == "inextensible":
        return EnergyCoefficients(c22=c.c22, c33=c.c33, c24=c.c24, d1122=0.5 * c.c22)
    if nonlinearity == "linear":
        return EnergyCoefficients(c22=c.c22, c33=c.c33, c24=c.c24)
    return c


def with_length_scale(device: Device, theory: str, length_scale: float) -> Device:
    """Set the material length scale(s) that ``theory`` uses to ``length_scale`` [m].

    ``paper`` and ``couple-stress`` use ``Device.length_scale``; ``strain-gradient``
    uses l0 = l1 = l2 = ``length_scale`` (the common single-scale assumption);
    ``classical`` ignores length scales and refuses a non-zero one.

    Parameters
    ----------
    device : Device
        Device to modify.
    theory : str
        Theory name.
    length_scale : float
        Length scale [m], >= 0.

    Returns
    -------
    Device
        The modified device.
    """
    theory = Theory.parse(theory)
    limit = _MAX_LENGTH_SCALE_RATIO * float(device.length)
    if not math.isfinite(length_scale) or length_scale > limit:
        raise ParameterError(
            f"length_scale = {length_scale!r} m is beyond {_MAX_LENGTH_SCALE_RATIO:g} times the beam length "
            f"({limit:g} m); a material length scale is of the order of the thickness (the paper: "
            f"17.6 um), so give it in metres, e.g. 1e-6."
        )
    if theory == "classical":
        if length_scale != 0.0:
            raise ParameterError(
                f"theory 'classical' has no length scale, but length_scale = {length_scale!r} "
                f"was given; choose 'paper', 'couple-stress' or 'strain-gradient'."
            )
        return device
    if theory == "strain-gradient":
        return device.replace(l0=length_scale, l1=length_scale, l2=length_scale)
    return device.replace(length_scale=length_scale)


#: A material length scale beyond this many beam lengths is refused (it overflowed at 1e308 m).
_MAX_LENGTH_SCALE_RATIO = 100.0


@filldoc
def elastic_tensors(
    device: Device, n_modes: int, theory: str, nonlinearity: str = "stretching", *,
    integrals: ModalIntegrals | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Rayleigh–Ritz stiffness of eq. (1) for a device or a batch of devices.

    Parameters
    ----------
    device : Device
        Device (SI), possibly batched (:attr:`Device.batch_shape`).
    {n_modes}
    theory : str
        Potential-energy formulation (:data:`microbeam.model.theories.THEORIES`).
    nonlinearity : str
        Geometric nonlinearity (:class:`microbeam.model.spec.Nonlinearity`).
    integrals : ModalIntegrals, optional
        The modal integrals of another basis (default the N clamped-free modes).

    Returns
    -------
    tuple of numpy.ndarray
        ``stiffness (..., N, N)`` [N/m] and the symmetric ``quartic (..., N, N, N, N)`` [N/m^3]
        (``U4 = Q q q q q``); ``...`` is the device's batch shape. The mass comes from the
        kinetic energy (:func:`microbeam.model.kinetics.inertia_terms`).
    """
    ints = modal_integrals(n_modes) if integrals is None else integrals
    c = energy_coefficients(device, theory, nonlinearity)
    bs = device.batch_shape

    def col(x: Any, ndim: int) -> np.ndarray:
        return np.broadcast_to(real_array(x), bs).reshape(bs + (1,) * ndim)

    L = device.length
    L2 = col(L, 2)
    k = (col(c.c22, 2) * ints.d2d2 + (col(c.c33, 2) * ints.d3d3 + col(c.c24, 2) * ints.d2d4) / L2**2) / L2**3
    L4 = col(L, 4)
    q = (col(c.d1111, 4) * ints.q1111
         + (col(c.d1122, 4) * ints.q1122 + col(c.d1113, 4) * ints.q1113) / L4**2) / L4**3
    return 0.5 * (k + np.swapaxes(k, -1, -2)), q


@filldoc
def basis_integrals(device: Device, n_modes: int, theory: str, clamp: str = "natural") -> ModalIntegrals:
    """The modal integrals of the basis a clamp condition asks for (:mod:`microbeam.model.basis`).

    Parameters
    ----------
    device : Device
        The device (SI); for ``clamp="kong"`` one device, whose ``rho = L sqrt(c22/c33)`` sets the basis.
    {n_modes}
    theory : str
        Potential-energy formulation (``"strain-gradient"`` for the Kong clamp).
    clamp : str
        ``"natural"`` or ``"kong"``.

    Returns
    -------
    ModalIntegrals
        The integrals.
    """
    return modal_integrals(n_modes, clamp, basis_rho(device, theory, clamp))


def basis_rho(device: Device, theory: str, clamp: str = "natural") -> float | None:
    """The boundary-layer parameter ``rho = L sqrt(c22/c33)`` of a clamp's basis (microbeam.model.basis).

    Parameters
    ----------
    device : Device
        The device (SI); for ``clamp="kong"`` one device.
    theory : str
        Potential-energy formulation (``"strain-gradient"`` for the Kong clamp).
    clamp : str
        ``"natural"`` (no parameter: None) or ``"kong"``.

    Returns
    -------
    float or None
        rho [-], or None for the ``natural`` basis.
    """
    if Clamp.parse(clamp) == "natural":
        return None
    c = energy_coefficients(device, theory)
    if device.batch_shape or not np.all(np.asarray(c.c33) > 0):
        raise ParameterError(
            f"clamp='kong' needs one device with a higher-order rigidity c33 > 0 (theory 'strain-gradient' "
            f"with l0 or l1 > 0); got theory {theory!r}, c33 = {c.c33!r}, batch shape {device.batch_shape}. "
            "Use clamp='natural', or build the models one device at a time."
        )
    return float(device.length * np.sqrt(c.c22 / c.c33))


def basis_of(device: Device, n_modes: int, theory: str, clamp: str = "natural") -> Basis:
    """The assumed-mode basis of a model (:func:`microbeam.model.basis.basis` with its clamp's rho).

    Parameters
    ----------
    device : Device
        The device (SI); for ``clamp="kong"`` one device.
    n_modes : int
        Number of assumed modes N.
    theory : str
        Potential-energy formulation.
    clamp : str
        ``"natural"`` or ``"kong"``.

    Returns
    -------
    Basis
        The basis sampled on its quadrature grid (the one the model's integrals are taken on).
    """
    return basis(n_modes, clamp, basis_rho(device, theory, clamp))
