"""Controlled Lagrangian for the N-mode model of eq. (4) (docs/nmode.md; eqs. 5-20 for N modes).

For ``M q'' + [K q_f + 4 Q(q_f, q_f, q_f); 0] = [0; tau]`` with N flexible modes:

* kinetic shaping: the constant ``M-hat^-1`` of :mod:`microbeam.control.nmode.gainset` (the only
  constant family that solves the potential matching condition, eq. 9, for a dense quartic
  tensor Q; docs/nmode.md, Theorems 1-2); eq. (8) holds since ``C = 0``;
* potential shaping (eq. 11 for N modes): ``U-hat = U_f(q_f) / kappa + F(s)`` with
  ``s = theta - theta_d - eta m^T q_f``, ``eta = (sigma + beta) / kappa`` and ``F = eps s^2 / 2``
  (eq. 20);
* the control (eqs. 13-15): ``tau = -k_g u^T g_f(q_f) - gamma F'(s) - (omega / gamma) s'`` with
  ``k_g = 1 + sigma delta / kappa``, ``Delta = kappa beta - sigma (sigma + beta) rho``,
  ``gamma = delta Delta / kappa``; ``u^T g_f`` is the root bending moment plus its cubic part;
* ``W-hat = M-hat M^-1 W = (-eta m, 1) / gamma`` (eq. 12) and, along the matched closed loop,
  ``dE-hat/dt = -omega (W-hat^T q')^2 = -(omega / gamma^2) s'^2`` (eq. 16).

For N = 1 this is exactly the paper's law (:class:`~microbeam.control.ControlledLagrangian`,
gains mapped by :meth:`NModeGains.from_paper`). The controller has the interface of
:class:`~microbeam.control.ControlledLagrangian` and may be a batch (array gains).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from microbeam.batch import Batched, column
from microbeam.control.lagrangian import ShapedEnergyLaw
from microbeam.control.nmode.conditions import check_nmode_gains
from microbeam.control.nmode.gainset import (
    CouplingConstants,
    NModeGains,
    NModeGainsSI,
    ShapingConstants,
    coupling_constants,
    shaped_inverse_mass,
    shaped_mass,
    shaping_constants,
)
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.feedback import FeedbackLaw, embed_coordinates
from microbeam.model.assembly import HubBeamModel

__all__ = ["NModeControlledLagrangian", "design_nmode_controlled_lagrangian"]


def _hcat(flex: np.ndarray, hub: np.ndarray) -> np.ndarray:
    """``(..., N)`` and ``(..., 1)`` joined into ``(..., N+1)``, leading axes broadcast."""
    lead = np.broadcast_shapes(flex.shape[:-1], hub.shape[:-1])
    return np.concatenate(
        [np.broadcast_to(flex, (*lead, flex.shape[-1])), np.broadcast_to(hub, (*lead, hub.shape[-1]))],
        axis=-1,
    )


@dataclass(frozen=True)
class NModeControlledLagrangian(ShapedEnergyLaw, Batched):
    """A controlled-Lagrangian controller designed on an N-mode model (docs/nmode.md).

    Build it with :func:`design_nmode_controlled_lagrangian`. Coordinates are the design
    model's ``q = (q_1, ..., q_N, q_theta)`` [m, rad]; every method accepts arrays with a
    trailing axis of length N + 1 (broadcast with the controller's batch). The energies,
    their gradient and rate and ``u_es`` (eqs. 13, 16-18) are those of
    :class:`~microbeam.control.lagrangian.ShapedEnergyLaw`.

    Attributes
    ----------
    model : HubBeamModel
        The design model (N modes).
    gains : NModeGains
        Normalised gains.
    gains_si : NModeGainsSI
        The same gains in SI.
    target_angle : float
        Hub set point theta_d [rad].
    """

    model: HubBeamModel
    gains: NModeGains
    gains_si: NModeGainsSI
    target_angle: float = 0.0
    name: str = field(default="nmode", init=False)

    # Derived constants (docs/nmode.md, section 4) ---------------------------------------------
    @property
    def constants(self) -> CouplingConstants:
        """``m, m_theta, u, rho, delta`` of the design model."""
        return coupling_constants(self.model)

    @property
    def shaping(self) -> ShapingConstants:
        """``eta, Delta, gamma, k_g`` of the design (:func:`shaping_constants`; docs/nmode.md section 4)."""
        return shaping_constants(self.model, self.gains_si)

    @property
    def minv_hat(self) -> np.ndarray:
        """``M-hat^-1`` of eq. (10) for N modes (:func:`shaped_inverse_mass`)."""
        return shaped_inverse_mass(self.model, self.gains_si)

    @property
    def m_hat(self) -> np.ndarray:
        """The shaped mass matrix ``M-hat`` [kg, kg m, kg m^2] (:func:`shaped_mass`)."""
        return shaped_mass(self.model, self.gains_si)

    @property
    def w_hat(self) -> np.ndarray:
        """Shaped control bundle ``W-hat = M-hat M^-1 W = (-eta m, 1) / gamma`` (eq. 12)."""
        cc = self.constants
        sh = self.shaping
        return _hcat(-column(sh.eta) * cc.m, np.ones((*np.shape(sh.eta), 1))) / column(sh.gamma)

    def _coords(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape[-1] != self.model.n_dof:
            raise ParameterError(
                f"q has {x.shape[-1]} entries in its last axis; the controller works on the "
                f"{self.model.n_dof} design coordinates (q_1..q_{self.model.n_modes}, q_theta)."
            )
        return x

    def _err(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = self._coords(q)
        moment = np.sum(self.constants.m * q[..., :-1], axis=-1)  # m^T q_f
        return q, q[..., -1] - self.target_angle - self.shaping.eta * moment

    # Energies (eqs. 17-20 for N modes) ----------------------------------------------------------
    @filldoc
    def shaped_potential(self, q: np.ndarray) -> np.ndarray:
        """Shaped potential ``U-hat = U_f(q_f) / kappa + eps s^2 / 2`` [J] (eq. 19, N modes).

        {section_q_model}

        Returns
        -------
        numpy.ndarray
            U-hat, shape ``(...)``.
        """
        q, s = self._err(q)
        return self.model.potential_energy(q) / self.gains_si.kappa + 0.5 * self.gains_si.eps * s**2

    @filldoc
    def potential_gradient(self, q: np.ndarray) -> np.ndarray:
        """``g-hat = dU-hat/dq = (g_f / kappa - eps s eta m, eps s)`` [N, N m].

        {section_q_model}

        Returns
        -------
        numpy.ndarray
            The gradient, shape ``(..., N+1)``.
        """
        q, s = self._err(q)
        g = self.gains_si
        es = column(g.eps * s)
        gf = (
            self.model.elastic_force(q)[..., :-1] / column(g.kappa)
            - es * column(self.shaping.eta) * self.constants.m
        )
        return _hcat(gf, es)

    def describe(self) -> dict:
        """JSON-friendly description (normalised, plant-form and SI gains, set point)."""
        return {
            "controller": "nmode-controlled-lagrangian",
            "n_design_modes": self.model.n_modes,
            "gains": self.gains.to_dict(),
            "plant_form": self.gains.plant_form(self.model),
            "gains_si": self.gains_si.to_dict(),
            "target_angle_rad": self.target_angle,
        }

    # Control law (eqs. 13-15 for N modes) ------------------------------------------------------
    @filldoc
    def matching_residual(self, q: np.ndarray) -> np.ndarray:
        """``W-perp [g - M M-hat^-1 g-hat]`` of eqs. (7)/(9) [N]: vanishes by construction.

        {section_q_model}

        Returns
        -------
        numpy.ndarray
            The N residuals, shape ``(..., N)``.
        """
        return self.u_es(q)[..., :-1]

    @filldoc
    def tau(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Hub torque ``tau = -k_g u^T g_f(q_f) - gamma eps s - (omega / gamma) s'`` [N m] (eq. 15).

        {section_state_model}

        Returns
        -------
        numpy.ndarray
            The torque, shape ``(...)``.
        """
        q, s = self._err(q)
        qdot = self._coords(qdot)
        cc, g = self.constants, self.gains_si
        sdot = qdot[..., -1] - self.shaping.eta * np.sum(cc.m * qdot[..., :-1], axis=-1)
        root = np.sum(cc.u * self.model.elastic_force(q)[..., :-1], axis=-1)
        return -self.shaping.k_g * root - self.shaping.gamma * g.eps * s - g.omega / self.shaping.gamma * sdot

    def feedback_law(self, n_plant_modes: int | None = None) -> FeedbackLaw:
        """The law of :meth:`tau` as a :class:`FeedbackLaw` on a plant with ``n_plant_modes`` modes.

        The controller measures the plant's first N modal coordinates and the hub angle (a
        modal filter, :func:`microbeam.feedback.embed_coordinates`). The cubic part of
        ``u^T g_f`` is a general cubic form (``FeedbackLaw.kcubic``).

        Parameters
        ----------
        n_plant_modes : int, optional
            Modes of the plant (>= N; default N).

        Returns
        -------
        FeedbackLaw
            Exactly the same torque as :meth:`tau` on the measured coordinates.
        """
        n_d = self.model.n_modes
        p = embed_coordinates(n_d, n_d if n_plant_modes is None else n_plant_modes)
        cc, g = self.constants, self.gains_si
        ks, ds = column(self.shaping.gamma * g.eps), column(g.omega / self.shaping.gamma)
        eta_m = column(self.shaping.eta) * cc.m
        ku = np.einsum("...rs,...s->...r", self.model.stiffness, cc.u)
        kq = _hcat(-column(self.shaping.k_g) * ku + ks * eta_m, -ks)
        kv = _hcat(ds * eta_m, -ds)
        cub = -column(self.shaping.k_g)[..., None, None] * np.einsum("...r,...rstu->...stu", cc.u,
                                                                   self.model.cubic_coefficients)
        n_p = p.shape[1]
        kcubic = np.zeros((*cub.shape[:-3], n_p, n_p, n_p))
        kcubic[..., :n_d, :n_d, :n_d] = cub
        q_ref = np.zeros(n_d + 1)
        q_ref[-1] = self.target_angle
        return FeedbackLaw(kq=kq @ p, kv=kv @ p, q_ref=q_ref @ p, cm=np.zeros(n_p), kcubic=kcubic)


def design_nmode_controlled_lagrangian(
    model: HubBeamModel,
    gains: NModeGains,
    *,
    target_angle: float = 0.0,
    check: bool = True,
) -> NModeControlledLagrangian:
    """Design the N-mode controlled-Lagrangian regulator (docs/nmode.md) on an N-mode model.

    Parameters
    ----------
    model : HubBeamModel
        Design model (any N >= 1; a batch broadcasts with the gains).
    gains : NModeGains
        Normalised gains (possibly a batch).
    target_angle : float, optional
        Hub set point theta_d [rad] (eq. 5).
    check : bool, optional
        Refuse gains that violate the N-mode conditions of eq. (26) (``eps, kappa, beta,
        Delta > 0``; default). ``False`` designs anyway.

    Returns
    -------
    NModeControlledLagrangian
        The immutable controller.

    Raises
    ------
    GainConditionError
        If ``check`` and a condition fails (the message names it, its value and the fix).
    ParameterError
        If ``model`` or ``gains`` have the wrong type, the model's mass matrix is not constant
        (kinetics other than ``paper``), the target is not finite, or ``kappa = 0`` or
        ``Delta = 0`` (the law is undefined there).
    """
    if not isinstance(model, HubBeamModel):
        raise ParameterError(
            f"design_nmode_controlled_lagrangian needs a HubBeamModel, got {type(model).__name__}; "
            f"build one with HubBeamModel.from_device(device, n_modes=N)."
        )
    if not isinstance(gains, NModeGains):
        raise ParameterError(
            f"gains must be a microbeam.control.NModeGains, got {type(gains).__name__}; e.g. "
            f"NModeGains(kappabar=1, sigmabar=2, betabar=7, epsbar=2, omegabar=200)."
        )
    kinetics = getattr(model, "kinetics", "paper")
    if kinetics != "paper":
        raise ParameterError(f"The N-mode CL needs the constant mass matrix of eq. (2), but the design model "
                             f"has kinetics {kinetics!r}; design on HubBeamModel.from_device(..., "
                             f"kinetics='paper').")
    target_angle = float(target_angle)
    if not np.isfinite(target_angle):
        raise ParameterError(f"target_angle = {target_angle!r} must be finite (radians).")
    if check:
        check_nmode_gains(model, gains).raise_if_invalid()
    ctrl = NModeControlledLagrangian(
        model=model, gains=gains, gains_si=gains.to_si(model), target_angle=target_angle
    )
    if np.any(np.asarray(ctrl.gains_si.kappa) == 0) or np.any(np.asarray(ctrl.shaping.Delta) == 0):
        raise ParameterError(
            "kappa = 0 or Delta = kappa beta - sigma (sigma + beta) rho = 0: M-hat is singular and the "
            "N-mode law is undefined; choose kappabar > 0 and betabar > 0 with gammabar > 0."
        )
    return ctrl
