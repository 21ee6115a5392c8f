"""Rayleigh–Ritz model of the hub–microbeam system (eqs. 1–4, generalised to N modes).

With ``w(x, t) = sum_r phi_r(x/L) q_r(t)`` (eq. 3) and the generalised
coordinates ``q = (q_1, ..., q_N, q_theta)``, the kinetic energy of eq. (2)
gives a *constant* mass matrix

    M_rs = rho A L delta_rs,           M_r,theta = rho A L^2 int_0^1 xi phi_r dxi,
    M_theta,theta = J_h + rho A L^3 / 3,

and the potential energy of eq. (1) (or another theory, :mod:`microbeam.theories`)
gives ``U = 1/2 q_f^T K q_f + sum Q_rstu q_r q_s q_t q_u`` with a symmetric
4-index tensor Q. The equations of motion are

    M q'' + [K q_f + 4 Q(q_f, q_f, q_f); 0] = [0; tau],

which for N = 1 is eq. (4) with ``K1 = K_11`` and ``K2 = -4 Q_1111`` (the
stretching energy is positive, so the force hardens and K2 < 0 in eq. (4)'s
sign convention ``K1 q_f - K2 q_f^3``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.linalg
from scipy.optimize import brentq

from microbeam.errors import ParameterError
from microbeam.modes import _check_n_modes, gauss_legendre_grid, mode_shapes
from microbeam.params import TABLE1, Device
from microbeam.theories import check_theory, energy_coefficients

__all__ = ["HubBeamModel", "free_hub_betas"]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _symmetrize4(t: np.ndarray) -> np.ndarray:
    """Average a 4-index tensor over the 24 permutations of its indices."""
    return sum(np.transpose(t, p) for p in itertools.permutations(range(4))) / 24.0


@dataclass(frozen=True, eq=False)
class ModalIntegrals:
    """Nondimensional modal integrals over xi in [0, 1] (computed once per N).

    Attributes
    ----------
    phi_phi, xi_phi, d2d2, d3d3, d2d4 : numpy.ndarray
        ``int phi_r phi_s``, ``int xi phi_r``, ``int phi_r'' phi_s''``,
        ``int phi_r''' phi_s'''`` and the symmetrised ``int phi_r'' phi_s''''``.
    q1111, q1122, q1113 : numpy.ndarray
        Fully symmetrised ``int phi_r' phi_s' phi_t' phi_u'``,
        ``int phi_r' phi_s' phi_t'' phi_u''`` and ``int phi_r' phi_s' phi_t' phi_u'''``.
    tip : numpy.ndarray
        ``phi_r(1)``, the tip value of each mode.
    """

    phi_phi: np.ndarray
    xi_phi: np.ndarray
    d2d2: np.ndarray
    d3d3: np.ndarray
    d2d4: np.ndarray
    q1111: np.ndarray
    q1122: np.ndarray
    q1113: np.ndarray
    tip: np.ndarray

    @classmethod
    def compute(cls, n_modes: int) -> ModalIntegrals:
        """Evaluate every integral by composite Gauss–Legendre quadrature.

        Parameters
        ----------
        n_modes : int
            Number of modes N.

        Returns
        -------
        ModalIntegrals
            The integrals (read-only arrays).
        """
        x, w = gauss_legendre_grid(n_modes)
        d = mode_shapes(n_modes, x)
        p0, p1, p2, p3, p4 = d

        def two(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return (a * w) @ b.T

        def four(a, b, c, e) -> np.ndarray:
            return _symmetrize4(np.einsum("rj,sj,tj,uj,j->rstu", a, b, c, e, w, optimize=True))

        d2d4 = two(p2, p4)
        return cls(
            phi_phi=_frozen(two(p0, p0)),
            xi_phi=_frozen(p0 @ (x * w)),
            d2d2=_frozen(two(p2, p2)),
            d3d3=_frozen(two(p3, p3)),
            d2d4=_frozen(0.5 * (d2d4 + d2d4.T)),
            q1111=_frozen(four(p1, p1, p1, p1)),
            q1122=_frozen(four(p1, p1, p2, p2)),
            q1113=_frozen(four(p1, p1, p1, p3)),
            tip=_frozen(mode_shapes(n_modes, np.array([1.0]), 0)[0, :, 0]),
        )


_INTEGRALS: dict[int, ModalIntegrals] = {}


def modal_integrals(n_modes: int) -> ModalIntegrals:
    """Cached :meth:`ModalIntegrals.compute` (the integrals depend on N only)."""
    n_modes = _check_n_modes(n_modes)
    if n_modes not in _INTEGRALS:
        _INTEGRALS[n_modes] = ModalIntegrals.compute(n_modes)
    return _INTEGRALS[n_modes]


@dataclass(frozen=True, eq=False)
class HubBeamModel:
    """Rayleigh–Ritz model of eq. (4) with N clamped-free modes plus the hub angle.

    Build it with :meth:`from_device`. Coordinates are ordered
    ``q = (q_1, ..., q_N, q_theta)``: modal deflections [m] then hub angle [rad].

    Attributes
    ----------
    device : Device
        The device the model was derived from.
    n_modes : int
        Number of flexible modes N.
    theory : str
        Potential-energy formulation (:data:`microbeam.theories.THEORIES`).
    mass_matrix : numpy.ndarray
        ``(N+1, N+1)`` constant mass matrix M of eq. (4) [kg, kg m, kg m^2].
    stiffness : numpy.ndarray
        ``(N, N)`` linear modal stiffness K [N/m].
    quartic : numpy.ndarray
        ``(N, N, N, N)`` symmetric tensor Q [N/m^3] with ``U4 = Q q q q q``.
    tip : numpy.ndarray
        ``(N,)`` mode tip values phi_r(1): tip deflection ``w(L) = tip @ q_f`` [m].
    """

    device: Device
    n_modes: int
    theory: str
    mass_matrix: np.ndarray = field(repr=False)
    stiffness: np.ndarray = field(repr=False)
    quartic: np.ndarray = field(repr=False)
    tip: np.ndarray = field(repr=False)

    @classmethod
    def from_device(
        cls, device: Device = TABLE1, n_modes: int = 1, theory: str = "paper"
    ) -> HubBeamModel:
        """Assemble the model of eqs. (1)–(4) for a device.

        Parameters
        ----------
        device : Device, optional
            Device parameters (SI); default :data:`microbeam.params.TABLE1`.
        n_modes : int, optional
            Number of clamped-free assumed modes N (eq. 3); default 1 (the paper).
        theory : str, optional
            Potential-energy formulation; default ``"paper"`` (eq. 1 as written).

        Returns
        -------
        HubBeamModel
            The frozen model.
        """
        if not isinstance(device, Device):
            raise ParameterError(
                f"device must be a microbeam.Device, got {type(device).__name__}; "
                f"build one with Device(length=..., ...) or load_config(...)."
            )
        n_modes = _check_n_modes(n_modes)
        check_theory(theory)
        ints = modal_integrals(n_modes)
        c = energy_coefficients(device, theory)
        L, rho_a = device.length, device.mass_per_length
        n = n_modes + 1
        m = np.empty((n, n))
        m[:-1, :-1] = rho_a * L * ints.phi_phi
        m[:-1, -1] = m[-1, :-1] = rho_a * L**2 * ints.xi_phi
        m[-1, -1] = device.hub_inertia + rho_a * L**3 / 3.0
        k = (c.c22 * ints.d2d2 + (c.c33 * ints.d3d3 + c.c24 * ints.d2d4) / L**2) / L**3
        q = (c.d1111 * ints.q1111 + (c.d1122 * ints.q1122 + c.d1113 * ints.q1113) / L**2) / L**3
        return cls(
            device=device,
            n_modes=n_modes,
            theory=theory,
            mass_matrix=_frozen(0.5 * (m + m.T)),
            stiffness=_frozen(0.5 * (k + k.T)),
            quartic=_frozen(q),
            tip=ints.tip,
        )

    # ----------------------------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates N + 1."""
        return self.n_modes + 1

    @property
    def K1(self) -> float:
        """Linear stiffness K1 of eq. (4) [N/m] (N = 1 only)."""
        self._require_one_mode("K1")
        return float(self.stiffness[0, 0])

    @property
    def K2(self) -> float:
        """Cubic stiffness K2 of eq. (4) [N/m^3], sign convention ``K1 q - K2 q^3`` (N = 1 only).

        Negative for a hardening beam (positive stretching energy).
        """
        self._require_one_mode("K2")
        return float(-4.0 * self.quartic[0, 0, 0, 0])

    def _require_one_mode(self, what: str) -> None:
        if self.n_modes != 1:
            raise ParameterError(
                f"{what} is defined for the one-mode model of eq. (4); this model has "
                f"n_modes = {self.n_modes}. Use .stiffness and .quartic, or n_modes=1."
            )

    @cached_property
    def cubic_coefficients(self) -> np.ndarray:
        """``(N, N, N, N)`` tensor C = 4 Q: the cubic elastic force is ``C(q, q, q)`` [N/m^3]."""
        return _frozen(4.0 * self.quartic)

    # Energies and forces ---------------------------------------------------------------------
    def _split(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape[-1] != self.n_dof:
            raise ParameterError(
                f"q has {q.shape[-1]} entries in its last axis but the model has "
                f"n_dof = {self.n_dof} (N = {self.n_modes} modes plus the hub angle)."
            )
        return q[..., :-1]

    def elastic_force(self, q: np.ndarray) -> np.ndarray:
        """Generalised elastic force ``g(q) = dU/dq`` of eq. (4) [N, N m].

        Parameters
        ----------
        q : array_like
            ``(..., N+1)`` generalised coordinates [m, rad].

        Returns
        -------
        numpy.ndarray
            ``(..., N+1)``: ``K q_f + 4 Q(q_f, q_f, q_f)`` and 0 for the hub.
        """
        qf = self._split(q)
        g = np.zeros(np.shape(q))
        g[..., :-1] = qf @ self.stiffness + np.einsum(
            "rstu,...s,...t,...u->...r", self.cubic_coefficients, qf, qf, qf
        )
        return g

    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        """Potential energy U of eq. (1) in modal coordinates [J].

        Parameters
        ----------
        q : array_like
            ``(..., N+1)`` generalised coordinates.

        Returns
        -------
        numpy.ndarray
            ``1/2 q_f^T K q_f + Q q_f q_f q_f q_f``.
        """
        qf = self._split(q)
        quad = 0.5 * np.einsum("...r,rs,...s->...", qf, self.stiffness, qf)
        quart = np.einsum("rstu,...r,...s,...t,...u->...", self.quartic, qf, qf, qf, qf)
        return quad + quart

    def kinetic_energy(self, qdot: np.ndarray) -> np.ndarray:
        """Kinetic energy T of eq. (2), ``1/2 qdot^T M qdot`` [J].

        Parameters
        ----------
        qdot : array_like
            ``(..., N+1)`` generalised velocities [m/s, rad/s].

        Returns
        -------
        numpy.ndarray
            The kinetic energy.
        """
        qdot = np.asarray(qdot, dtype=float)
        self._split(qdot)
        return 0.5 * np.einsum("...i,ij,...j->...", qdot, self.mass_matrix, qdot)

    def tip_deflection(self, q: np.ndarray) -> np.ndarray:
        """Tip deflection w(L) = sum_r phi_r(L) q_r relative to the hub frame [m] (eq. 3).

        Parameters
        ----------
        q : array_like
            ``(..., N+1)`` generalised coordinates.

        Returns
        -------
        numpy.ndarray
            The tip deflection.
        """
        return self._split(q) @ self.tip

    # Frequencies -----------------------------------------------------------------------------
    @cached_property
    def frequencies_locked(self) -> np.ndarray:
        """Natural frequencies with the hub locked (clamped-free beam) [rad/s], ascending.

        Eigenvalues of ``K v = omega^2 M_ff v`` (linearised eq. 4 with q_theta = 0).
        For the classical theory they equal ``(beta_r L)^2 sqrt(EI / (rho A L^4))``.
        Negative eigenvalues (an indefinite ``paper`` stiffness) appear as ``-sqrt(|lambda|)``.
        """
        lam = scipy.linalg.eigh(self.stiffness, self.mass_matrix[:-1, :-1], eigvals_only=True)
        return _frozen(np.sign(lam) * np.sqrt(np.abs(lam)))

    @cached_property
    def frequencies_free_hub(self) -> np.ndarray:
        """Flexible natural frequencies with the hub free (inertia J_h, no torque) [rad/s].

        The N nonzero eigenvalues of ``[[K, 0], [0, 0]] v = omega^2 M v``. With no
        torque the hub row of eq. (4) gives ``qddot_theta = -M_theta,f qddot_f / M_theta,theta``;
        eliminating it leaves ``K v = omega^2 (M_ff - M_f,theta M_theta,f / M_theta,theta) v``,
        whose eigenvalues are exactly those N (the rigid-body mode omega = 0 is removed
        by construction, not by picking the eigenvalue nearest 0). Rayleigh–Ritz bounds:
        they converge from above to :func:`free_hub_betas` as N grows.
        """
        m = self.mass_matrix
        m_cond = m[:-1, :-1] - np.outer(m[:-1, -1], m[-1, :-1]) / m[-1, -1]
        lam = scipy.linalg.eigh(self.stiffness, 0.5 * (m_cond + m_cond.T), eigvals_only=True)
        return _frozen(np.sign(lam) * np.sqrt(np.abs(lam)))

    @property
    def omega1(self) -> float:
        """First locked-hub natural frequency omega_1 [rad/s] (the time scale of the package)."""
        return float(self.frequencies_locked[0])

    def with_device(self, device: Device) -> HubBeamModel:
        """Re-derive the model (same N and theory) for another device, e.g. a perturbed plant.

        Parameters
        ----------
        device : Device
            The new device.

        Returns
        -------
        HubBeamModel
            The re-derived model.
        """
        return HubBeamModel.from_device(device, self.n_modes, self.theory)

    def summary(self) -> dict:
        """Plain-dict summary of the model (SI) used by the CLI's ``--json`` output."""
        out = {
            "device": self.device.to_dict(),
            "theory": self.theory,
            "n_modes": self.n_modes,
            "mass_matrix": self.mass_matrix.tolist(),
            "stiffness": self.stiffness.tolist(),
            "cubic": self.cubic_coefficients.tolist(),
            "quartic_energy": self.quartic.tolist(),
            "frequencies_locked_rad_s": self.frequencies_locked.tolist(),
            "frequencies_locked_hz": (self.frequencies_locked / (2 * math.pi)).tolist(),
            "frequencies_free_hub_rad_s": self.frequencies_free_hub.tolist(),
            "frequencies_free_hub_hz": (self.frequencies_free_hub / (2 * math.pi)).tolist(),
        }
        if self.n_modes == 1:
            out["K1"] = self.K1
            out["K2"] = self.K2
        return out


def free_hub_betas(hub_inertia_ratio: float, n_roots: int) -> np.ndarray:
    """Exact beta L of the Euler–Bernoulli beam driven by a free hub (DESIGN.md reference).

    Roots of ``J x^3 (1 + cos x cosh x) + sin x cosh x - cos x sinh x = 0`` with
    ``J = J_h / (rho A L^3)``, solved in the scaled form (divided by cosh x).
    ``J = 0`` gives the pinned-free roots ``tan x = tanh x``; ``J -> inf`` the
    clamped-free roots.

    Parameters
    ----------
    hub_inertia_ratio : float
        J = J_h / (rho A L^3) [-], >= 0.
    n_roots : int
        Number of positive roots.

    Returns
    -------
    numpy.ndarray
        ``(n_roots,)`` beta_r L; the frequencies are ``(beta L)^2 sqrt(EI/(rho A L^4))``.
    """
    if not math.isfinite(hub_inertia_ratio) or hub_inertia_ratio < 0:
        raise ParameterError(f"hub_inertia_ratio = {hub_inertia_ratio!r} must be finite and >= 0.")
    if isinstance(n_roots, bool) or not isinstance(n_roots, int | np.integer) or n_roots < 1:
        raise ParameterError(f"n_roots = {n_roots!r} must be a positive integer.")
    J = hub_inertia_ratio

    def f(x: float) -> float:
        sech = 2.0 * math.exp(-x) / (1.0 + math.exp(-2.0 * x))  # 1/cosh x without overflow
        return J * x**3 * (sech + math.cos(x)) + math.sin(x) - math.cos(x) * math.tanh(x)

    roots: list[float] = []
    grid = np.linspace(1e-3, (n_roots + 2) * math.pi, 400 * (n_roots + 2))
    vals = np.array([f(x) for x in grid])
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:], strict=True):
        if fa == 0.0 or fa * fb < 0:
            roots.append(brentq(f, a, b, xtol=1e-14) if fa != 0 else a)
            if len(roots) == n_roots:
                break
    return np.array(roots)
