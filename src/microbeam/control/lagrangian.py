"""Controlled-Lagrangian design for set-point regulation of the hub angle (eqs. 5–20).

For the one-mode model ``M q'' + [K1 q_f - K2 q_f^3, 0] = [0, tau]`` (eq. 4)
in the error coordinates ``q~ = q - q_d`` with ``q_d = (0, theta_d)`` (eq. 5):

* kinetic shaping: a constant ``M-hat^-1 = [[a1, a2], [a2, a3]]`` (eq. 10)
  solves the kinetic matching condition (eq. 8) since ``C = 0``;
* the first matching condition (eq. 6) gives ``W-hat = M-hat M^-1 W`` (eq. 12);
* the potential matching condition (eq. 9) has the general solution (eq. 11)
  ``U-hat = (K1 q_f^2 / 2 - K2 q_f^4 / 4) / D + F(s)`` with
  ``D = m11 a1 + m12 a2`` and ``s = q~_theta - c q_f``, ``c = (m11 a2 + m12 a3) / D``;
  the choice ``F = eps s^2 / 2`` (eq. 20) gives eq. (19);
* the control is ``tau = u_es + u_diss`` with ``u_es`` of eq. (13) (its first
  row vanishes by matching) and ``u_diss = -omega W-hat^T q'`` (eq. 14), eq. (15).

Along the matched closed loop the shaped energy ``E-hat = T-hat + U-hat``
(eqs. 17–19) obeys ``dE-hat/dt = -omega (W-hat^T q')^2`` (eq. 16).

A batch of design models and/or gains gives a batch of controllers: every property is
then an array over the batch and every method broadcasts (the sweeps and maps use this).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from microbeam.batch import Batched, scalar_or_array
from microbeam.control.certificate import check_gains, degenerate_designs
from microbeam.control.gains import Gains, GainsSI, require_one_mode
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.feedback import FeedbackLaw, embed_coordinates
from microbeam.model.assembly import HubBeamModel

__all__ = ["ControlledLagrangian", "ShapedEnergyLaw", "design_controlled_lagrangian"]


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _row_times(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``v^T M`` over the last axes, ``(..., n) x (..., n, n) -> (..., n)`` (one BLAS call for one M)."""
    return v @ m if m.ndim == 2 else (v[..., None, :] @ m)[..., 0, :]


class ShapedEnergyLaw:
    """What a controlled-Lagrangian controller computes the same way for any mode count N.

    With a constant ``M-hat`` (eq. 10), the shaped kinetic energy (eq. 18), the shaped energy
    and its gradient (eq. 17), the energy-shaping control (eq. 13) and the energy rate along
    the matched closed loop (eq. 16) follow from ``M-hat``, ``W-hat`` (eq. 12) and the shaped
    potential alone. The controllers (:class:`ControlledLagrangian`,
    :class:`~microbeam.control.nmode.law.NModeControlledLagrangian`) derive from it and provide
    ``model``, ``gains_si`` (with ``omega``), ``m_hat``, ``minv_hat``, ``w_hat``,
    ``shaped_potential``, ``potential_gradient`` and ``_coords`` (coordinates or velocities as
    a float array, its last axis checked where the controller checks it).
    """

    @filldoc
    def shaped_kinetic(self, qdot: np.ndarray) -> np.ndarray:
        """Shaped kinetic energy ``T-hat = 1/2 qdot^T M-hat qdot`` [J] (eq. 18).

        {section_qdot_model}

        Returns
        -------
        numpy.ndarray
            T-hat, shape ``(...)``.
        """
        qdot = self._coords(qdot)
        return 0.5 * np.einsum("...i,...i->...", _row_times(qdot, self.m_hat), qdot)

    @filldoc
    def energy(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Shaped energy ``E-hat = T-hat + U-hat`` [J] (eq. 17): the Lyapunov function.

        {section_state_model}

        Returns
        -------
        numpy.ndarray
            E-hat, shape ``(...)``.
        """
        return self.shaped_kinetic(qdot) + self.shaped_potential(q)

    @filldoc
    def energy_gradient(self, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gradient of E-hat (eq. 17): ``(dE/dq, dE/dqdot) = (g-hat, M-hat qdot)``.

        {section_state_model}

        Returns
        -------
        tuple of numpy.ndarray
            ``(dE/dq, dE/dqdot)``, each ``(..., N+1)``.
        """
        qdot = self._coords(qdot)
        return self.potential_gradient(q), _row_times(qdot, self.m_hat)

    @filldoc
    def energy_rate(self, qdot: np.ndarray) -> np.ndarray:
        """Predicted dE-hat/dt on the matched closed loop, ``-omega (W-hat^T qdot)^2`` (eq. 16) [W].

        {section_qdot_model}

        Returns
        -------
        numpy.ndarray
            The rate, shape ``(...)``.
        """
        return -self.gains_si.omega * np.sum(self._coords(qdot) * self.w_hat, axis=-1) ** 2

    @filldoc
    def u_es(self, q: np.ndarray) -> np.ndarray:
        """Energy-shaping control vector ``g - M M-hat^-1 g-hat`` of eq. (13), shape ``(..., N+1)``.

        Its first N entries are the matching residual of eq. (9) (zero to round-off); the
        last is the energy-shaping torque.

        {section_q_model}

        Returns
        -------
        numpy.ndarray
            ``(..., N+1)`` [N, N m].
        """
        g = self.model.elastic_force(self._coords(q))
        mm = self.model.mass_matrix @ self.minv_hat
        return g - np.einsum("...ij,...j->...i", mm, self.potential_gradient(q))


@filldoc
@dataclass(frozen=True)
class ControlledLagrangian(ShapedEnergyLaw, Batched):
    """A controlled-Lagrangian controller designed on a one-mode model (eqs. 5–20).

    Build it with :func:`design_controlled_lagrangian`. Coordinates are the
    design model's ``q = (q_f, q_theta)`` [m, rad] (N = 1 in the shapes of the methods of
    :class:`ShapedEnergyLaw`); every method accepts arrays with a trailing axis of length 2
    (broadcast with the controller's batch).

    Attributes
    ----------
    model : HubBeamModel
        The design model.
    {gains}
    gains_si : GainsSI
        The same gains in SI.
    target_angle : float
        Hub set point theta_d [rad].
    """

    model: HubBeamModel
    gains: Gains
    gains_si: GainsSI
    target_angle: float = 0.0
    name: str = field(default="cl", init=False)

    # Derived constants (computed once per controller: the object is frozen) ------------------
    @cached_property
    def minv_hat(self) -> np.ndarray:
        """``M-hat^-1 = [[a1, a2], [a2, a3]]`` of eq. (10)."""
        g = self.gains_si
        a1, a2, a3 = np.broadcast_arrays(g.a1, g.a2, g.a3)
        return _frozen(np.stack([np.stack([a1, a2], -1), np.stack([a2, a3], -1)], -2))

    @cached_property
    def m_hat(self) -> np.ndarray:
        """The shaped mass matrix ``M-hat`` (inverse of eq. 10) [kg, kg m, kg m^2]."""
        return _frozen(np.linalg.inv(self.minv_hat))

    @cached_property
    def D(self) -> float:
        """``D = m11 a1 + m12 a2`` [-], the denominator of eqs. (11) and (19)."""
        m, g = self.model.mass_matrix, self.gains_si
        return scalar_or_array(m[..., 0, 0] * g.a1 + m[..., 0, 1] * g.a2)

    @cached_property
    def c(self) -> float:
        """``c = (m11 a2 + m12 a3) / D`` [rad/m]: the argument of F in eq. (11) is ``q_theta - c q_f``."""
        m, g = self.model.mass_matrix, self.gains_si
        return scalar_or_array((m[..., 0, 0] * g.a2 + m[..., 0, 1] * g.a3) / self.D)

    @cached_property
    def w_hat(self) -> np.ndarray:
        """Shaped control bundle ``W-hat = M-hat M^-1 W = (P_qf, P_qtheta)`` of eq. (12)."""
        minv_w = np.linalg.solve(self.model.mass_matrix, np.array([0.0, 1.0]))
        return _frozen(np.einsum("...ij,...j->...i", self.m_hat, minv_w))

    def _coords(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float)

    def _err(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = self._coords(q)
        if q.shape[-1] != 2:
            raise ParameterError(
                f"q has {q.shape[-1]} entries in its last axis; the controller works on the "
                f"design coordinates (q_f, q_theta)."
            )
        qf = q[..., 0]
        s = q[..., 1] - self.target_angle - self.c * qf
        return qf, s

    # Energies (eqs. 17-19) ----------------------------------------------------------------
    @filldoc
    def shaped_potential(self, q: np.ndarray) -> np.ndarray:
        """Shaped potential U-hat of eq. (19) [J] (error coordinates of eq. 5).

        {section_q_design}

        Returns
        -------
        numpy.ndarray
            U-hat, shape ``(...)``.
        """
        qf, s = self._err(q)
        k1, k2 = self.model.K1, self.model.K2
        return (0.5 * k1 * qf**2 - 0.25 * k2 * qf**4) / self.D + 0.5 * self.gains_si.eps * s**2

    @filldoc
    def potential_gradient(self, q: np.ndarray) -> np.ndarray:
        """g-hat = dU-hat/dq of eq. (19) [N, N m], shape ``(..., 2)``.

        {section_q_design}

        Returns
        -------
        numpy.ndarray
            The gradient, shape ``(..., 2)``.
        """
        qf, s = self._err(q)
        k1, k2, eps = self.model.K1, self.model.K2, self.gains_si.eps
        df = (k1 * qf - k2 * qf**3) / self.D - eps * self.c * s
        return np.stack(np.broadcast_arrays(df, eps * s), axis=-1)

    def describe(self) -> dict:
        """JSON-friendly description (normalised and SI gains, set point)."""
        return {
            "controller": "controlled-lagrangian",
            "gains": self.gains.to_dict(),
            "gains_si": self.gains_si.to_dict(),
            "target_angle_rad": self.target_angle,
        }

    # Control law (eqs. 13-15) --------------------------------------------------------------
    @filldoc
    def matching_residual(self, q: np.ndarray) -> np.ndarray:
        """``W-perp [g - M M-hat^-1 g-hat]`` of eqs. (7)/(9) [N]: vanishes by construction.

        {section_q_design}

        Returns
        -------
        numpy.ndarray
            The residual, shape ``(...)``.
        """
        return self.u_es(q)[..., 0]

    def tau(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Hub torque of eq. (15), ``tau = u_es + u_diss`` [N m].

        Parameters
        ----------
        q : array_like
            ``(..., 2)`` coordinates (q_f [m], q_theta [rad]).
        qdot : array_like
            ``(..., 2)`` velocities.

        Returns
        -------
        numpy.ndarray
            The torque, shape ``(...)``.
        """
        u_diss = -self.gains_si.omega * np.sum(np.asarray(qdot, dtype=float) * self.w_hat, axis=-1)
        return self.u_es(q)[..., 1] + u_diss

    def feedback_law(self, n_plant_modes: int = 1) -> FeedbackLaw:
        """The law of eq. (15) written as a :class:`FeedbackLaw` on a plant with N modes.

        The controller measures the plant's first modal coordinate as q_f (a
        modal filter) and the hub angle; see :func:`microbeam.feedback.embed_coordinates`.

        Parameters
        ----------
        n_plant_modes : int
            Modes of the plant it acts on.

        Returns
        -------
        FeedbackLaw
            Exactly the same torque as :meth:`tau` on the measured coordinates.
        """
        m, g = self.model.mass_matrix, self.gains_si
        k1, k2 = self.model.K1, self.model.K2
        alpha = m[..., 0, 1] * g.a1 + m[..., 1, 1] * g.a2  # (M M-hat^-1)_21
        beta = m[..., 0, 1] * g.a2 + m[..., 1, 1] * g.a3  # (M M-hat^-1)_22
        k_s = g.eps * (alpha * self.c - beta)  # coefficient of s
        kq = np.stack(np.broadcast_arrays(-alpha * k1 / self.D - k_s * self.c, k_s), axis=-1)
        kv = -np.asarray(g.omega)[..., None] * self.w_hat
        p = embed_coordinates(1, n_plant_modes)
        return FeedbackLaw(
            kq=kq @ p,
            kv=kv @ p,
            q_ref=np.array([0.0, self.target_angle]) @ p,
            cm=np.array([1.0, 0.0]) @ p,
            kc=alpha * k2 / self.D,
        )


def design_controlled_lagrangian(
    model: HubBeamModel,
    gains: Gains,
    *,
    target_angle: float = 0.0,
    check: bool = True,
) -> ControlledLagrangian:
    """Design the controlled-Lagrangian regulator of eqs. (5)–(20) on a one-mode model.

    Parameters
    ----------
    model : HubBeamModel
        Design model (``n_modes = 1``).
    gains : Gains
        Normalised gains (abar of eq. 10, epsbar of eq. 20, omegabar of eq. 14).
    target_angle : float, optional
        Hub set point theta_d [rad] (eq. 5).
    check : bool, optional
        Refuse gains that violate eq. (26) (default). ``False`` designs anyway
        (an expert's choice: the shaped energy is then not a Lyapunov function).

    Returns
    -------
    ControlledLagrangian
        The immutable controller.

    Raises
    ------
    GainConditionError
        If ``check`` and a condition of eq. (26) fails; the message names the
        condition, its value and what to change.
    ParameterError
        If the model is not one-mode, ``gains`` is not :class:`Gains`, the
        target is not finite, or ``M-hat`` is singular (``a1 a3 = a2^2``) or
        ``D = 0``.
    """
    require_one_mode(model, "design_controlled_lagrangian")
    if not isinstance(gains, Gains):
        raise ParameterError(
            f"gains must be a microbeam.Gains, got {type(gains).__name__}; "
            f"e.g. Gains(abar=(1, 1, 1), epsbar=1, omegabar=0.2)."
        )
    target_angle = float(target_angle)
    if not np.isfinite(target_angle):
        raise ParameterError(f"target_angle = {target_angle!r} must be finite (radians).")
    if check:
        check_gains(model, gains).raise_if_invalid()
    si = gains.to_si(model)
    singular, no_d = degenerate_designs(model, si)
    if np.any(singular):
        det = np.asarray(si.a1 * si.a3 - si.a2**2)[np.asarray(singular)]
        raise ParameterError(
            f"M-hat^-1 = [[a1, a2], [a2, a3]] is singular (a1 a3 - a2^2 = {float(np.ravel(det)[0]):.3e}); "
            f"change abar so that abar1 abar3 != abar2^2 (M^-1)_12^2 / ((M^-1)_11 (M^-1)_22)."
        )
    if np.any(no_d):
        raise ParameterError(
            "D = m11 a1 + m12 a2 = 0: the shaped potential of eq. (11) is undefined; change abar1 "
            "or abar2."
        )
    return ControlledLagrangian(model=model, gains=gains, gains_si=si, target_angle=target_angle)
