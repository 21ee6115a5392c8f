"""Baseline controllers a reviewer would compare the controlled Lagrangian with: hub PD and LQR.

Both have the interface of :class:`~microbeam.control.lagrangian.ControlledLagrangian`
(``tau``, ``energy``, ``feedback_law``, ``describe``), so any of them can be
simulated, linearised and swept on any plant.

* :func:`design_pd`: collocated PD on the hub angle,
  ``tau = -kp (q_theta - theta_d) - kd qdot_theta``, with
  ``kp = kpbar m22 omega_1^2`` and ``kd = kdbar m22 omega_1``. Its Lyapunov
  function is ``V = T + U + kp (q_theta - theta_d)^2 / 2`` (eqs. 1–2), with
  ``dV/dt = -kd qdot_theta^2``. It equals the CL law with abar = (1, 1, 1),
  epsbar = kpbar, omegabar = kdbar.
* :func:`design_lqr`: infinite-horizon LQR on the model linearised about the
  set point, computed with ``python-control`` in the nondimensional variables
  of :class:`~microbeam.scaling.Scales` (cost ``int x~^T Q x~ + r tau~^2 ds``);
  its Lyapunov function is the cost-to-go ``x~^T P x~`` (in units of E0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.feedback import FeedbackLaw, embed_coordinates
from microbeam.model.assembly import HubBeamModel
from microbeam.model.kinetics import kinetic_energy_at, kinetic_energy_gradient
from microbeam.scaling import Scales

__all__ = ["LQR", "PD", "LinearBaseline", "design_lqr", "design_pd"]


def _check_model(model: HubBeamModel, what: str) -> None:
    if not isinstance(model, HubBeamModel):
        raise ParameterError(
            f"{what} needs a HubBeamModel, got {type(model).__name__}; build one with "
            f"HubBeamModel.from_device(device, n_modes=...)."
        )


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value):
        raise ParameterError(f"{name} = {value!r} must be finite.")
    return value


class LinearBaseline:
    """Shared parts of the linear state-feedback designs: the law, its torque and the error state.

    A subclass defines ``_design_gains() -> (kq, kv)`` in design coordinates (SI) and has the
    attributes ``model`` (the design model) and ``target_angle`` [rad].
    """

    model: HubBeamModel
    target_angle: float
    # subclasses define _design_gains() -> (kq, kv) in design coordinates

    def feedback_law(self, n_plant_modes: int | None = None) -> FeedbackLaw:
        """The law on a plant with ``n_plant_modes`` modes (eq. 15 form: ``tau = kq.(q - q_ref) + kv.qdot``).

        Parameters
        ----------
        n_plant_modes : int, optional
            Modes of the plant (default: the design model's); the law reads the design coordinates.

        Returns
        -------
        FeedbackLaw
            The law in plant coordinates.
        """
        n_plant_modes = self.model.n_modes if n_plant_modes is None else n_plant_modes
        p = embed_coordinates(self.model.n_modes, n_plant_modes)
        kq, kv = self._design_gains()
        q_ref = np.zeros(self.model.n_dof)
        q_ref[-1] = self.target_angle
        return FeedbackLaw(kq=kq @ p, kv=kv @ p, q_ref=q_ref @ p, cm=np.zeros(p.shape[1]))

    def tau(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Hub torque [N m] in design coordinates.

        Parameters
        ----------
        q, qdot : numpy.ndarray
            ``(..., N+1)`` design coordinates [m, rad] and velocities.

        Returns
        -------
        numpy.ndarray
            The torque.
        """
        return self.feedback_law().torque(q, qdot)

    def _error_state(self, q: np.ndarray, qdot: np.ndarray) -> tuple[Scales, np.ndarray]:
        """Scales and the nondimensional error state x~ = (q - q_ref, qdot) / units."""
        sc = Scales.from_model(self.model)
        q = np.array(q, dtype=float)
        q[..., -1] -= self.target_angle
        return sc, sc.to_nondim(np.concatenate([q, np.asarray(qdot, dtype=float)], axis=-1))


@dataclass(frozen=True)
class PD(LinearBaseline):
    """Collocated PD on the hub angle (see the module docstring).

    Attributes
    ----------
    model : HubBeamModel
        Design model.
    kp : float
        Proportional gain [N m/rad].
    kd : float
        Derivative gain [N m s/rad].
    target_angle : float
        Set point [rad].
    """

    model: HubBeamModel
    kp: float
    kd: float
    target_angle: float = 0.0
    name: str = field(default="pd", init=False)

    def _design_gains(self) -> tuple[np.ndarray, np.ndarray]:
        kq = np.zeros(self.model.n_dof)
        kv = np.zeros(self.model.n_dof)
        kq[-1], kv[-1] = -self.kp, -self.kd
        return kq, kv

    @filldoc
    def energy(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Lyapunov function ``T + U + kp (q_theta - theta_d)^2 / 2`` [J] (eqs. 1-2).

        ``T = 1/2 qdot.M(q) qdot`` of the design model's kinetics (eq. 2's constant ``M`` for
        ``paper``; the configuration-dependent ``M(q)`` of ``conventional`` and ``full``), so on a
        ``full`` model ``T + U`` is the energy the plant conserves without torque.

        {section_state_model}

        Returns
        -------
        numpy.ndarray
            The energy.
        """
        q = np.asarray(q, dtype=float)
        e = q[..., -1] - self.target_angle
        kinetic = kinetic_energy_at(self.model.inertia, q, qdot)  # M(q) of the model's kinetics
        return kinetic + self.model.potential_energy(q) + 0.5 * self.kp * e**2

    @filldoc
    def energy_gradient(self, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gradient of :meth:`energy`: ``(g(q) + dT/dq + kp e_theta, M(q) qdot)``.

        {section_state_model}

        {section_returns_gradient}
        """
        q = np.asarray(q, dtype=float)
        tq, tv = kinetic_energy_gradient(self.model.inertia, q, qdot)
        gq = self.model.elastic_force(q) + tq
        gq[..., -1] += self.kp * (q[..., -1] - self.target_angle)
        return gq, tv

    def describe(self) -> dict:
        """JSON-friendly description."""
        m22, w1 = self.model.mass_matrix[-1, -1], self.model.omega1
        return {
            "controller": "pd",
            "gains": {"kpbar": self.kp / (m22 * w1**2), "kdbar": self.kd / (m22 * w1)},
            "gains_si": {"kp": self.kp, "kd": self.kd},
            "target_angle_rad": self.target_angle,
        }


def design_pd(
    model: HubBeamModel, kpbar: float = 1.0, kdbar: float = 0.2, *, target_angle: float = 0.0
) -> PD:
    """Design the collocated hub PD baseline.

    Parameters
    ----------
    model : HubBeamModel
        Design model (any N).
    kpbar : float
        ``kp / (m22 omega_1^2)`` [-], > 0.
    kdbar : float
        ``kd / (m22 omega_1)`` [-], >= 0.
    target_angle : float
        Set point theta_d [rad].

    Returns
    -------
    PD
        The controller.
    """
    _check_model(model, "design_pd")
    kpbar, kdbar = _finite("kpbar", kpbar), _finite("kdbar", kdbar)
    if kpbar <= 0:
        raise ParameterError(f"kpbar = {kpbar!r} must be > 0 for a stable hub PD.")
    if kdbar < 0:
        raise ParameterError(f"kdbar = {kdbar!r} must be >= 0 (negative damping destabilises).")
    m22, w1 = model.mass_matrix[-1, -1], model.omega1
    return PD(model=model, kp=kpbar * m22 * w1**2, kd=kdbar * m22 * w1,
              target_angle=_finite("target_angle", target_angle))


@dataclass(frozen=True, eq=False)
class LQR(LinearBaseline):
    """Linear-quadratic regulator on the linearised design model (see the module docstring).

    Attributes
    ----------
    model : HubBeamModel
        Design model.
    gain_nondim : numpy.ndarray
        ``(2n,)`` nondimensional gain K~ with ``tau~ = -K~ x~``.
    riccati : numpy.ndarray
        ``(2n, 2n)`` solution P of the algebraic Riccati equation (nondimensional).
    state_weights : numpy.ndarray
        Diagonal of Q (nondimensional state).
    input_weight : float
        r (nondimensional torque).
    target_angle : float
        Set point [rad].
    """

    model: HubBeamModel
    gain_nondim: np.ndarray
    riccati: np.ndarray
    state_weights: np.ndarray
    input_weight: float
    target_angle: float = 0.0
    name: str = field(default="lqr", init=False)

    def _design_gains(self) -> tuple[np.ndarray, np.ndarray]:
        sc = Scales.from_model(self.model)
        k_si = -sc.torque * self.gain_nondim / sc.state
        n = self.model.n_dof
        return k_si[:n], k_si[n:]

    @filldoc
    def energy(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Cost-to-go ``x~^T P x~ E0`` [J] (a Lyapunov function of the linear closed loop).

        {section_state_model}

        Returns
        -------
        numpy.ndarray
            The cost-to-go.
        """
        sc, y = self._error_state(q, qdot)
        return sc.energy * np.einsum("...i,ij,...j->...", y, self.riccati, y)

    @filldoc
    def energy_gradient(self, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gradient of :meth:`energy` with respect to ``(q, qdot)`` (SI).

        {section_state_model}

        {section_returns_gradient}
        """
        sc, y = self._error_state(q, qdot)
        g = 2.0 * sc.energy * (y @ self.riccati) / sc.state
        n = self.model.n_dof
        return g[..., :n], g[..., n:]

    def describe(self) -> dict:
        """JSON-friendly description."""
        kq, kv = self._design_gains()
        return {
            "controller": "lqr",
            "gains": {"state_weights": self.state_weights.tolist(), "input_weight": self.input_weight,
                      "gain_nondim": self.gain_nondim.tolist()},
            "gains_si": {"kq": kq.tolist(), "kv": kv.tolist()},
            "target_angle_rad": self.target_angle,
        }


def design_lqr(
    model: HubBeamModel,
    *,
    state_weights: np.ndarray | None = None,
    input_weight: float = 1.0,
    target_angle: float = 0.0,
) -> LQR:
    """Design an LQR baseline with ``python-control`` on the linearised model.

    Parameters
    ----------
    model : HubBeamModel
        Design model (any N).
    state_weights : array_like, optional
        Diagonal of Q for the nondimensional state ``(q~, q~')`` (units of
        :class:`~microbeam.scaling.Scales`); default all ones.
    input_weight : float, optional
        Weight r > 0 on the nondimensional torque.
    target_angle : float, optional
        Set point [rad].

    Returns
    -------
    LQR
        The controller.
    """
    import control as ct

    _check_model(model, "design_lqr")
    n = model.n_dof
    q = np.ones(2 * n) if state_weights is None else np.array(state_weights, dtype=float).reshape(-1)
    if q.shape != (2 * n,):
        raise ParameterError(
            f"state_weights has {q.size} entries; expected {2 * n} (positions then velocities "
            f"of the {n} coordinates)."
        )
    if not np.all(np.isfinite(q)) or np.any(q < 0) or not np.any(q > 0):
        raise ParameterError(
            f"state_weights = {q.tolist()} must be finite, >= 0 and not all zero (Q >= 0)."
        )
    r = _finite("input_weight", input_weight)
    if r <= 0:
        raise ParameterError(f"input_weight = {r!r} must be > 0 (R > 0).")
    from microbeam.closed_loop import nondim_system

    zero = FeedbackLaw(kq=np.zeros(n), kv=np.zeros(n), q_ref=np.zeros(n), cm=np.zeros(n))
    open_loop = nondim_system(model, zero).system
    a = open_loop.state_matrix()
    b = np.concatenate([np.zeros(n), open_loop.Minv @ open_loop.b])[:, None]
    k, p, _ = ct.lqr(a, b, np.diag(q), np.array([[r]]))
    return LQR(
        model=model,
        gain_nondim=np.asarray(k, dtype=float).reshape(-1),
        riccati=np.asarray(p, dtype=float),
        state_weights=q,
        input_weight=r,
        target_angle=_finite("target_angle", target_angle),
    )
