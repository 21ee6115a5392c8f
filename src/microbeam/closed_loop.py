"""Plant + controller -> nondimensional closed-loop system and its linearisation.

A controller designed on one model acts on a (possibly different) plant
through its :class:`~microbeam.feedback.FeedbackLaw`. The closed loop

    M_p q'' + g_p(q) = W tau(q, q'),   W = (0, ..., 0, 1),

is written in the nondimensional variables of :class:`~microbeam.scaling.Scales`
as the polynomial system the compiled integrators run, and linearised about
the set point for eigenvalue analysis (the robustness analysis of eqs. 27–34
compares it with the paper's sufficient condition).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from microbeam.errors import ParameterError
from microbeam.feedback import FeedbackLaw
from microbeam.model import HubBeamModel
from microbeam.plant import Plant
from microbeam.scaling import Scales

__all__ = ["Controller", "LinearClosedLoop", "NondimSystem", "linearize", "nondim_system"]


class Controller(Protocol):
    """What every controller of :mod:`microbeam.control` provides."""

    name: str
    model: HubBeamModel

    def feedback_law(self, n_plant_modes: int = 1) -> FeedbackLaw:  # pragma: no cover
        """The law on a plant with ``n_plant_modes`` modes.

        Parameters
        ----------
        n_plant_modes : int
            Modes of the plant.
        """

    def tau(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:  # pragma: no cover
        """Torque [N m] in design coordinates.

        Parameters
        ----------
        q, qdot : array_like
            Design coordinates and velocities.
        """

    def energy(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:  # pragma: no cover
        """Lyapunov-like energy [J] in design coordinates.

        Parameters
        ----------
        q, qdot : array_like
            Design coordinates and velocities.
        """

    def energy_gradient(self, q: np.ndarray, qdot: np.ndarray) -> tuple:  # pragma: no cover
        """Gradient of :meth:`energy` with respect to ``(q, qdot)``.

        Parameters
        ----------
        q, qdot : array_like
            Design coordinates and velocities.
        """

    def describe(self) -> dict:  # pragma: no cover
        """JSON-friendly description."""


def as_plant(plant: Plant | HubBeamModel) -> Plant:
    """Accept a :class:`Plant` or a bare model (taken as a nominal plant)."""
    if isinstance(plant, Plant):
        return plant
    if isinstance(plant, HubBeamModel):
        return Plant.from_model(plant)
    raise ParameterError(
        f"plant must be a microbeam.Plant or HubBeamModel, got {type(plant).__name__}; "
        f"build one with Plant.from_device(device, n_modes=...)."
    )


@dataclass(frozen=True, eq=False)
class NondimSystem:
    """Nondimensional arrays of the closed loop (argument order of the compiled kernels).

    ``v' = Minv (b tau - K q - C(q,q,q))``, ``tau = kq.(q - qref) + kv.v + kc (cm.q)^3 + tau0``.
    """

    Minv: np.ndarray
    K: np.ndarray
    C: np.ndarray
    b: np.ndarray
    kq: np.ndarray
    kv: np.ndarray
    qref: np.ndarray
    cm: np.ndarray
    kc: float
    tau0: float
    scales: Scales

    @property
    def n_dof(self) -> int:
        """Coordinates n = N + 1."""
        return self.b.size

    def state_matrix(self) -> np.ndarray:
        """Linearisation about the set point q = qref, v = 0, nondimensional.

        Returns
        -------
        numpy.ndarray
            ``(2n, 2n)`` Jacobian of the right-hand side there.

        Raises
        ------
        ParameterError
            If the set point is not an equilibrium of the closed loop (then a
            linearisation about it says nothing about stability).
        """
        n, q = self.n_dof, self.qref
        s = float(self.cm @ q)
        cubic = np.einsum("rstu,s,t,u->r", self.C, q, q, q)
        residual = self.Minv @ (self.b * (self.kc * s**3 + self.tau0) - self.K @ q - cubic)
        if np.max(np.abs(residual)) > 1e-12 * (1.0 + np.max(np.abs(q))):
            raise ParameterError(
                f"The set point qref = {q.tolist()} is not an equilibrium of the closed loop "
                f"(acceleration {residual.tolist()} there); use a feedback law whose set point has "
                f"zero deflection and no net torque."
            )
        dcubic = 3.0 * np.einsum("rstu,t,u->rs", self.C, q, q)  # C symmetric
        kq = self.kq + 3.0 * self.kc * s**2 * self.cm
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = self.Minv @ (np.outer(self.b, kq) - self.K - dcubic)
        a[n:, n:] = self.Minv @ np.outer(self.b, self.kv)
        return a


def nondim_system(plant: Plant | HubBeamModel, law: FeedbackLaw) -> NondimSystem:
    """Write plant + feedback law in the integrators' nondimensional variables.

    Parameters
    ----------
    plant : Plant or HubBeamModel
        The plant (its own device, modes and theory).
    law : FeedbackLaw
        Feedback in the plant's SI coordinates.

    Returns
    -------
    NondimSystem
        Arrays in the units of :class:`~microbeam.scaling.Scales` of the plant.
    """
    model = as_plant(plant).model
    if law.n_dof != model.n_dof:
        raise ParameterError(
            f"The feedback law acts on {law.n_dof} coordinates but the plant has "
            f"{model.n_dof}; build it with controller.feedback_law({model.n_modes})."
        )
    sc = Scales.from_model(model)
    s = sc.coordinates
    n, N = model.n_dof, model.n_modes
    w1 = 1.0 / sc.time
    m_nd = w1**2 * (s[:, None] * model.mass_matrix * s[None, :]) / sc.energy
    k_nd = np.zeros((n, n))
    k_nd[:N, :N] = s[:N, None] * model.stiffness * s[None, :N] / sc.energy
    c_nd = np.zeros((n, n, n, n))
    sf = s[:N]
    c_nd[:N, :N, :N, :N] = (
        np.einsum("rstu,r,s,t,u->rstu", model.cubic_coefficients, sf, sf, sf, sf) / sc.energy
    )
    b = np.zeros(n)
    b[-1] = 1.0  # S W tau_ref / E0 = e_theta
    tq = sc.torque
    cm = law.cm * s
    return NondimSystem(
        Minv=np.linalg.inv(m_nd),
        K=k_nd,
        C=c_nd,
        b=b,
        kq=law.kq * s / tq,
        kv=law.kv * s * w1 / tq,
        qref=law.q_ref / s,
        cm=cm,
        kc=law.kc / tq,
        tau0=law.tau0 / tq,
        scales=sc,
    )


@dataclass(frozen=True, eq=False)
class LinearClosedLoop:
    """Linearised closed loop about the set point.

    Attributes
    ----------
    state_matrix : numpy.ndarray
        ``(2n, 2n)`` SI state matrix A of ``x' = A (x - x_ref)``, x = (q, qdot).
    eigenvalues : numpy.ndarray
        Eigenvalues of A [1/s], sorted by decreasing real part.
    state_matrix_nondim : numpy.ndarray
        The same in the plant's nondimensional units (time 1/omega_1).
    """

    state_matrix: np.ndarray
    eigenvalues: np.ndarray
    state_matrix_nondim: np.ndarray

    @property
    def max_real(self) -> float:
        """Largest real part of the eigenvalues [1/s] (< 0: asymptotically stable)."""
        return float(self.eigenvalues.real.max())


def linearize(plant: Plant | HubBeamModel, controller: Controller) -> LinearClosedLoop:
    """Linearise ``plant`` under ``controller`` (designed on a possibly different model).

    Parameters
    ----------
    plant : Plant or HubBeamModel
        The plant.
    controller : Controller
        Any controller of :mod:`microbeam.control`.

    Returns
    -------
    LinearClosedLoop
        The 2(N+1)-square state matrix and its eigenvalues.
    """
    p = as_plant(plant)
    sysnd = nondim_system(p, controller.feedback_law(p.n_modes))
    a_nd = sysnd.state_matrix()
    x = sysnd.scales.state
    w1 = 1.0 / sysnd.scales.time
    a_si = w1 * (x[:, None] * a_nd / x[None, :])
    ev = np.linalg.eigvals(a_nd) * w1
    ev = ev[np.lexsort((ev.imag, -ev.real))]
    return LinearClosedLoop(state_matrix=a_si, eigenvalues=ev, state_matrix_nondim=a_nd)
