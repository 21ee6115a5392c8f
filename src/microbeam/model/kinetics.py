"""Kinetic energy of the rotating beam: the paper's eq. (2), the conventional model and full kinematics.

The beam is clamped at radius r_h to a hub turning by theta; in the rotating frame a point at
arc length x sits at ``(r_h + x + u) e1 + w e2``. Three kinetics are offered
(docs/theory/kinematics.md derives them):

``paper``
    Eq. (2): ``T = 1/2 rhoA int (w_t + (r_h + x) theta_t)^2 + 1/2 J_h theta_t^2`` (+ the tip mass):
    a constant mass matrix, no centrifugal or Coriolis effect.
``conventional``
    ``paper`` + ``1/2 rhoA theta_t^2 int w^2``: the "prematurely linearised" model of the
    flexible-multibody literature (Kane, Ryan & Banerjee 1987). It softens the beam by
    ``theta_t^2`` and loses stability at the critical speed theta_t = omega_1.
``full``
    The inextensible beam: the foreshortening ``u = -1/2 int_0^x w'^2 - 1/8 int_0^x w'^4``
    (to the order that gives cubic equations of motion) brings centrifugal stiffening, Coriolis
    and gyroscopic coupling and a configuration-dependent mass matrix.

With the modal expansion ``w = sum phi_r(x/L) q_r`` (eq. 3) every kinetics is one set of
tensors (:class:`InertiaTerms`), assembled from the modal integrals of
:mod:`microbeam.model.integrals`; with ``(alpha, beta)`` = (0, 0), (1, 0), (1, 1) for the three
kinetics the kinetic energy is

    T = 1/2 Mtt(q) theta_t^2 + theta_t Mtf(q).q_t + 1/2 q_t.Mff(q) q_t,
    Mff = M0 + beta Et(q, ., q, .),    Mtf = mb + beta Y(q),
    Mtt = J0 + alpha q.M0 q + beta (-q.Kc q + Z(q, q, q, q)).

Every array carries the device's batch axes (one physics path).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from microbeam.batch import Batched, bordered, real_array
from microbeam.docstrings import filldoc
from microbeam.model.integrals import ModalIntegrals, frozen, modal_integrals, symmetrize4
from microbeam.model.params import Device
from microbeam.model.spec import Kinetics

__all__ = [
    "KINETICS",
    "InertiaTerms",
    "angular_momentum",
    "inertia_terms",
    "kinetic_energy_at",
    "kinetic_energy_gradient",
    "mass_matrix_at",
    "stiffness_at_rate",
]

#: :class:`~microbeam.model.spec.Kinetics` -> (alpha, beta): the weights of the centrifugal term and of
#: the foreshortening.
KINETICS: dict[Kinetics, tuple[float, float]] = {
    Kinetics.PAPER: (0.0, 0.0),
    Kinetics.CONVENTIONAL: (1.0, 0.0),
    Kinetics.FULL: (1.0, 1.0),
}


@dataclass(frozen=True, eq=False)
class InertiaTerms(Batched):
    """The tensors of the kinetic energy (module docstring), SI units, with the device's batch axes.

    Attributes
    ----------
    kinetics : Kinetics
        The kinetics they describe.
    alpha, beta : float
        Weights of the centrifugal term and of the foreshortening (0 or 1).
    M0 : numpy.ndarray
        ``(..., N, N)`` flexible mass ``rhoA L int phi_r phi_s + m_t phi_r(1) phi_s(1)`` [kg].
    mb : numpy.ndarray
        ``(..., N)`` hub-beam coupling ``rhoA L int (r_h + x) phi_r / L + m_t (r_h + L) phi_r(1)`` [kg m].
    J0 : float or numpy.ndarray
        Hub inertia of the undeformed system ``J_h + rhoA int (r_h + x)^2 + m_t (r_h + L)^2`` [kg m^2].
    Kc : numpy.ndarray
        ``(..., N, N)`` centrifugal stiffening ``rhoA int (r_h + ...) phi' phi'`` [kg]: ``theta_t^2 Kc``
        stiffens the beam.
    Ct : numpy.ndarray
        ``(..., N, N, N)`` Coriolis tensor (foreshortening against transverse motion) [kg/m].
    Et : numpy.ndarray
        ``(..., N, N, N, N)`` longitudinal inertia of the foreshortening [kg/m^2].
    Z : numpy.ndarray
        ``(..., N, N, N, N)`` quartic centrifugal term, fully symmetric [kg/m^2].
    """

    kinetics: Kinetics
    alpha: float
    beta: float
    M0: np.ndarray = field(repr=False)
    mb: np.ndarray = field(repr=False)
    J0: Any = field(repr=False)
    Kc: np.ndarray = field(repr=False)
    Ct: np.ndarray = field(repr=False)
    Et: np.ndarray = field(repr=False)
    Z: np.ndarray = field(repr=False)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        """The device batch shape (``()`` for one device)."""
        return tuple(self.M0.shape[:-2])

    @property
    def constant_mass(self) -> bool:
        """Whether the mass matrix is constant (``paper`` kinetics)."""
        return self.alpha == 0.0 and self.beta == 0.0


def inertia_terms(device: Device, n_modes: int, kinetics: Kinetics | str = Kinetics.PAPER, *,
                  integrals: ModalIntegrals | None = None) -> InertiaTerms:
    """Assemble the kinetic-energy tensors of a device (or a batch of devices) for N modes.

    Parameters
    ----------
    device : Device
        The device (SI); ``hub_radius`` and ``tip_mass`` enter here.
    n_modes : int
        Number of assumed modes N (eq. 3).
    kinetics : Kinetics or str
        ``"paper"`` (eq. 2), ``"conventional"`` or ``"full"``.
    integrals : ModalIntegrals, optional
        The modal integrals of another basis (default those of the N clamped-free modes).

    Returns
    -------
    InertiaTerms
        The tensors (module docstring); with ``hub_radius = tip_mass = 0`` and ``paper``
        kinetics ``[[M0, mb], [mb, J0]]`` is the constant mass matrix of eq. (4).
    """
    kinetics = Kinetics.parse(kinetics)
    alpha, beta = KINETICS[kinetics]
    ints = modal_integrals(n_modes) if integrals is None else integrals
    bs = device.batch_shape

    def col(x: Any, ndim: int) -> np.ndarray:
        return np.broadcast_to(real_array(x), bs).reshape(bs + (1,) * ndim)

    L, rho_a, rh, mt = device.length, device.mass_per_length, device.hub_radius, device.tip_mass
    p = ints.tip
    outer = np.multiply.outer
    M0 = col(rho_a * L, 2) * ints.phi_phi + col(mt, 2) * outer(p, p)
    tip_arm = mt * (rh + L)  # tip mass times its distance from the axis [kg m]
    mb = (col(rho_a * L * rh, 1) * ints.phi_int + col(rho_a * L**2, 1) * ints.xi_phi
          + col(tip_arm, 1) * p)
    J0 = device.hub_inertia + rho_a * (rh**2 * L + rh * L**2 + L**3 / 3.0) + mt * (rh + L) ** 2
    Kc = (col(rho_a * rh, 2) * ints.cf_radius + col(rho_a * L, 2) * ints.cf_length
          + col(tip_arm / L, 2) * ints.dd)
    Ct = col(rho_a, 3) * ints.coriolis + col(mt / L, 3) * outer(p, ints.dd)
    Et = col(rho_a / L, 4) * ints.foreshortening + col(mt / L**2, 4) * outer(ints.dd, ints.dd)
    kc4 = (col(rho_a * rh, 4) * ints.cf4_radius + col(rho_a * L, 4) * ints.cf4_length
           + col(tip_arm / L, 4) * ints.q1111)
    Z = symmetrize4(Et) / 4.0 - kc4 / col(4.0 * L**2, 4)
    return InertiaTerms(
        kinetics=kinetics, alpha=alpha, beta=beta, M0=frozen(0.5 * (M0 + np.swapaxes(M0, -1, -2))),
        mb=frozen(mb), J0=J0 if bs else real_array(J0).item(),
        Kc=frozen(0.5 * (Kc + np.swapaxes(Kc, -1, -2))),
        Ct=frozen(Ct), Et=frozen(Et), Z=frozen(Z),
    )


def _mass_blocks(terms: InertiaTerms, qf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Mff, Mtf, Mtt)`` of the mass matrix at the modal coordinates ``qf`` (module docstring)."""
    ein = np.einsum
    ct = terms.Ct
    y = ein("...rsv,...r,...s->...v", ct, qf, qf) - 0.5 * ein("...vrs,...r,...s->...v", ct, qf, qf)
    mff = terms.M0 + terms.beta * ein("...vrts,...r,...s->...vt", terms.Et, qf, qf)
    mtf = terms.mb + terms.beta * y
    mtt = (terms.J0 + terms.alpha * ein("...r,...rs,...s->...", qf, terms.M0, qf)
           + terms.beta * (-ein("...r,...rs,...s->...", qf, terms.Kc, qf)
                           + ein("...rstu,...r,...s,...t,...u->...", terms.Z, qf, qf, qf, qf)))
    return mff, mtf, mtt


@filldoc
def mass_matrix_at(terms: InertiaTerms, q: np.ndarray) -> np.ndarray:
    """The configuration-dependent mass matrix M(q) of the kinetic energy (module docstring).

    Parameters
    ----------
    {inertia_terms}
    q : array_like
        ``(..., N+1)`` coordinates (q_1..q_N [m], q_theta [rad]); M does not depend on q_theta.

    Returns
    -------
    numpy.ndarray
        ``(..., N+1, N+1)`` M(q) [kg, kg m, kg m^2]; ``M(0) = [[M0, mb], [mb, J0]]``.
    """
    qf = np.asarray(q, dtype=float)[..., :-1]
    return bordered(*_mass_blocks(terms, qf))


@filldoc
def kinetic_energy_at(terms: InertiaTerms, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Kinetic energy ``T = 1/2 qdot.M(q) qdot`` of the chosen kinetics [J] (eq. 2 for ``paper``).

    {section_state_terms}

    Returns
    -------
    numpy.ndarray
        T, shape ``(...)``.
    """
    qdot = np.asarray(qdot, dtype=float)
    return 0.5 * np.einsum("...i,...ij,...j->...", qdot, mass_matrix_at(terms, q), qdot)


@filldoc
def kinetic_energy_gradient(terms: InertiaTerms, q: np.ndarray,
                            qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradient of :func:`kinetic_energy_at`: ``(dT/dq, dT/dqdot) = (1/2 qdot.dM/dq qdot, M(q) qdot)``.

    ``dT/dq`` is the complex-step derivative of the one formula of ``M(q)`` (its blocks are
    polynomials of degree 4 in ``q_f``, so the step ``i h`` with ``h`` 1e-30 of the deflection
    scale is exact to round-off); ``dT/dq_theta = 0`` (theta is cyclic), and for the ``paper``
    kinetics (constant M) ``dT/dq = 0`` exactly.

    {section_state_terms}

    Returns
    -------
    tuple of numpy.ndarray
        ``dT/dq`` [N] (per coordinate: N for q_f, N m for q_theta) and ``dT/dqdot`` [kg m/s, kg m^2/s],
        each of shape ``(..., N + 1)``.
    """
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    momentum = np.einsum("...ij,...j->...i", mass_matrix_at(terms, q), qdot)
    grad_q = np.zeros(np.broadcast_shapes(q.shape, qdot.shape))
    if terms.constant_mass:
        return grad_q, momentum
    qf = q[..., :-1]
    h = 1e-30 * max(float(np.max(np.abs(qf), initial=0.0)), 1e-12)
    for k in range(qf.shape[-1]):
        shifted = qf.astype(complex)
        shifted[..., k] += 1j * h
        m = bordered(*_mass_blocks(terms, shifted))
        grad_q[..., k] = 0.5 * np.einsum("...i,...ij,...j->...", qdot, m, qdot).imag / h
    return grad_q, momentum


@filldoc
def angular_momentum(terms: InertiaTerms, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Angular momentum about the hub axis, ``H = dT/d theta_t = Mtt(q) theta_t + Mtf(q).q_t`` [kg m^2/s].

    Conserved when the hub is free and no torque acts (theta is cyclic).

    {section_state_terms}

    Returns
    -------
    numpy.ndarray
        H, shape ``(...)``.
    """
    m = mass_matrix_at(terms, q)
    return np.einsum("...j,...j->...", m[..., -1, :], np.asarray(qdot, dtype=float))


@filldoc
def stiffness_at_rate(terms: InertiaTerms, stiffness: np.ndarray, hub_rate: float) -> np.ndarray:
    """Effective stiffness of the beam on a hub turning at the constant rate Omega [N/m].

    ``K + Omega^2 (beta Kc - alpha M0)``: centrifugal stiffening (``full``) and the in-plane
    softening ``-Omega^2 M0`` of the transverse inertia (``conventional`` keeps only the latter).

    Parameters
    ----------
    {inertia_terms}
    stiffness : numpy.ndarray
        ``(..., N, N)`` elastic stiffness K [N/m].
    hub_rate : float
        Omega [rad/s].

    Returns
    -------
    numpy.ndarray
        ``(..., N, N)`` K_eff.
    """
    return stiffness + hub_rate**2 * (terms.beta * terms.Kc - terms.alpha * terms.M0)
