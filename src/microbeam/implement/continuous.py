"""The continuous linearised loop a sampled-data analysis starts from (eqs. 4 and 15, linearised).

A plant under a controller of :mod:`microbeam.control` is linearised about its set point by the
package's one path: :func:`microbeam.closed_loop.nondim_system` and
:meth:`microbeam.integrate.PolySystem.state_matrix`. A digital implementation holds the torque
between samples, so it needs the loop split into the plant and the law,

    x' = A x + B u,    u = K x,    A + B K = the closed-loop state matrix,

with ``x = (q_1..q_N, q_theta, qdot_1..qdot_N, qdot_theta)`` measured from the set point and
``u`` the hub torque. ``A`` is the state matrix of the same plant under a law without feedback
(its constant torque is the law's torque at the set point, so the set point stays an
equilibrium), ``B = (0, M^-1 W)`` is the torque column of that system, and ``K`` follows from
``A_cl - A = B K`` exactly (the rows of ``A_cl - A`` are all multiples of ``M^-1 W``). Every
matrix is in the nondimensional units of the plant's :class:`~microbeam.scaling.Scales`
(time ``1/omega_1``, deflection ``h``, angle ``h/L``, torque ``E0 L / h``): the SI entries span
1e-17 to 1e17, so exponentials and Riccati equations are computed there.

:func:`delay_margin` gives the largest pure delay the continuous loop tolerates, which explains
the minimum sample rates of :mod:`microbeam.implement.rates`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from microbeam.closed_loop import Controller, nondim_system
from microbeam.control.frequency import frequency_grid
from microbeam.errors import ParameterError
from microbeam.feedback import FeedbackLaw
from microbeam.integrate import PolySystem
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant
from microbeam.roots import brentq
from microbeam.scaling import Scales

__all__ = ["DelayMargin", "LinearLoop", "delay_margin", "design_loop", "feedback_row", "linear_loop"]


@dataclass(frozen=True, eq=False)
class LinearLoop:
    """Continuous linearised plant ``x' = A x + B u`` and law ``u = K x`` (nondimensional).

    Attributes
    ----------
    a : numpy.ndarray
        ``(2n, 2n)`` open-loop state matrix (units: 1 / time unit).
    b : numpy.ndarray
        ``(2n,)`` torque column (state units per torque unit and time unit).
    k : numpy.ndarray
        ``(2n,)`` linearised feedback gain (torque units per state unit).
    scales : Scales
        The units of the matrices: the plant's reference scales.
    law_system : PolySystem
        The nonlinear closed loop the law was taken from (its ``kq, kv, qref, cm, kc, tau0``
        are the law in these units; a general cubic feedback sits in the hub row of its ``C``).
    plant_system : PolySystem
        The nonlinear plant alone (no feedback, the set-point torque held): what the hybrid
        simulation integrates between samples.
    n_modes : int
        Flexible modes N of the plant (``n = N + 1`` coordinates).
    """

    a: np.ndarray
    b: np.ndarray
    k: np.ndarray
    scales: Scales
    law_system: PolySystem
    plant_system: PolySystem
    n_modes: int

    @property
    def n_states(self) -> int:
        """Size ``2n`` of the state."""
        return int(self.a.shape[-1])

    @property
    def closed(self) -> np.ndarray:
        """Closed-loop state matrix ``A + B K`` (nondimensional)."""
        return self.a + self.b[:, None] * self.k[None, :]

    @property
    def time_unit(self) -> float:
        """Time unit ``1/omega_1`` of the plant [s]."""
        return float(self.scales.time)

    @property
    def torque_unit(self) -> float:
        """Torque unit ``E0 L / h`` [N m]."""
        return float(self.scales.torque)

    @property
    def state_unit(self) -> np.ndarray:
        """``(2n,)`` units of the state entries [m, rad, m/s, rad/s]."""
        return np.asarray(self.scales.state, dtype=float)

    @property
    def eigenvalues(self) -> np.ndarray:
        """Continuous closed-loop eigenvalues [1/s], sorted by decreasing real part."""
        ev = np.linalg.eigvals(self.closed) / self.time_unit
        return ev[np.lexsort((ev.imag, -ev.real))]

    @property
    def open_loop_eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the plant alone [1/s] (two at 0: the free hub)."""
        return np.linalg.eigvals(self.a) / self.time_unit


def linear_loop(plant: Plant | HubBeamModel, controller: Controller) -> LinearLoop:
    """Split the linearised closed loop of ``plant`` under ``controller`` into plant and law.

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant (not a batch); its own device, modes and theory.
    controller : Controller
        Any controller of :mod:`microbeam.control` (``feedback_law`` of eq. 15 for the CL).

    Returns
    -------
    LinearLoop
        ``A, B, K`` in the plant's nondimensional units, with ``A + B K`` equal to
        :meth:`~microbeam.integrate.PolySystem.state_matrix` of the closed loop.
    """
    p = as_plant(plant)
    if p.batch_shape:
        raise ParameterError(
            f"plant is a batch of {p.batch_shape} plants; a digital implementation is analysed "
            "one plant at a time (loop over the batch)."
        )
    law = controller.feedback_law(p.n_modes)
    loop = nondim_system(p, law)
    n = loop.system.n
    at_set_point = law.torque(law.q_ref, np.zeros_like(law.q_ref))  # held torque of the open loop
    zero = np.zeros_like(law.kq)
    open_law = FeedbackLaw(kq=zero, kv=zero, q_ref=law.q_ref, cm=law.cm, kc=0.0, tau0=at_set_point)
    plant_system = nondim_system(p, open_law).system
    a_open = plant_system.state_matrix()
    a_closed = loop.system.state_matrix()
    beta = np.asarray(loop.system.Minv) @ np.asarray(loop.system.b)  # M^-1 W in these units
    b = np.concatenate([np.zeros(n), beta])
    k = feedback_row(a_open, a_closed, beta)
    return LinearLoop(
        a=a_open,
        b=b,
        k=k,
        scales=loop.scales,
        law_system=loop.system,
        plant_system=plant_system,
        n_modes=p.n_modes,
    )


def feedback_row(a_open: np.ndarray, a_closed: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """The gain row ``K`` with ``A_closed = A_open + B K`` (``B = (0, beta)``), stack-capable.

    The law enters the velocity rows only, as ``beta K`` (eq. 15 acts through the hub torque), so
    ``K = beta . (A_closed - A_open)[n:, :] / (beta . beta)`` exactly.

    Parameters
    ----------
    a_open : numpy.ndarray
        ``(..., 2n, 2n)`` open-loop state matrices.
    a_closed : numpy.ndarray
        ``(..., 2n, 2n)`` closed-loop state matrices (broadcast with ``a_open``).
    beta : numpy.ndarray
        ``(..., n)`` torque column of the velocity rows (``M^-1 W``).

    Returns
    -------
    numpy.ndarray
        ``(..., 2n)`` gain rows.
    """
    n = beta.shape[-1]
    diff = np.asarray(a_closed)[..., n:, :] - np.asarray(a_open)[..., n:, :]
    return np.einsum("...i,...ij->...j", beta, diff) / np.sum(beta * beta, axis=-1)[..., None]


def design_loop(controller: Controller) -> LinearLoop:
    """The linear loop of the model the controller was designed on (the observer's model).

    Parameters
    ----------
    controller : Controller
        Any controller of :mod:`microbeam.control`.

    Returns
    -------
    LinearLoop
        ``linear_loop(controller.model, controller)``.
    """
    return linear_loop(Plant.from_model(controller.model), controller)


@dataclass(frozen=True)
class DelayMargin:
    """Continuous-time delay margin of the loop ``u(t) = K x(t - tau)``.

    Attributes
    ----------
    delay_s : float
        Smallest destabilising delay tau* [s] (inf: none).
    crossover_rad_s : float
        Gain crossover where it occurs [rad/s].
    phase_margin_deg : float
        Phase margin there [deg].
    """

    delay_s: float
    crossover_rad_s: float
    phase_margin_deg: float

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "delay_margin_s": self.delay_s,
            "crossover_rad_s": self.crossover_rad_s,
            "phase_margin_deg": self.phase_margin_deg,
        }


def delay_margin(loop: LinearLoop, n_grid: int = 4000) -> DelayMargin:
    """Delay margin of the continuous loop: ``tau* = PM / omega_c`` minimised over the gain crossovers.

    The return ratio is ``L(s) = -K (sI - A)^-1 B``; a delay multiplies it by ``exp(-s tau)``, so
    the loop stays stable up to the smallest ``(arg L(j omega_c) + pi) / omega_c`` over the
    crossovers ``|L(j omega_c)| = 1`` (found on a log grid, refined by Brent's method).

    Parameters
    ----------
    loop : LinearLoop
        The continuous loop (:func:`~microbeam.implement.continuous.linear_loop`).
    n_grid : int
        Log-spaced frequencies from ``1e-4`` to ``50 max|lambda|`` (nondimensional), joined with
        :func:`~microbeam.control.frequency.frequency_grid` (points around every modal frequency).

    Returns
    -------
    DelayMargin
        tau* [s], the crossover [rad/s] and the phase margin [deg].
    """
    a, b, k = loop.a, loop.b, loop.k
    n = a.shape[0]
    w_max = 50.0 * float(np.max(np.abs(np.linalg.eigvals(loop.closed))))

    def ret(w):
        w = np.atleast_1d(np.asarray(w, dtype=float))
        sol = np.linalg.solve(
            1j * w[:, None, None] * np.eye(n) - a, np.broadcast_to(b, (w.size, n))[..., None]
        )
        return -(sol[..., 0] @ k)

    # a lightly damped higher mode can cross |L| = 1 in a window narrower than the log grid
    ws = np.union1d(np.geomspace(1e-4, w_max, n_grid), frequency_grid(a, b, k, sampled=False))
    logmag = np.log(np.abs(ret(ws)))
    best = (math.inf, math.nan, math.nan)
    for i in np.flatnonzero(np.sign(logmag[:-1]) != np.sign(logmag[1:])):
        wc = brentq(lambda w: float(np.log(np.abs(ret(w)[0]))), ws[i], ws[i + 1], xtol=1e-14 * ws[i + 1])
        pm = (float(np.angle(ret(wc)[0])) + math.pi) % (2 * math.pi)
        tau = pm / wc * loop.time_unit
        if tau < best[0]:
            best = (tau, wc / loop.time_unit, math.degrees(pm))
    return DelayMargin(*best)
