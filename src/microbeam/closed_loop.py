"""Plant + controller -> nondimensional closed-loop system and its linearisation.

A controller designed on one model acts on a (possibly different) plant
through its :class:`~microbeam.feedback.FeedbackLaw`. The closed loop

    M_p q'' + g_p(q) = W tau(q, q'),   W = (0, ..., 0, 1),

is written in the nondimensional variables of :class:`~microbeam.scaling.Scales`
as the polynomial system the compiled integrators run
(:class:`~microbeam.integrate.PolySystem`), and linearised about the set point for
eigenvalue analysis (the robustness analysis of eqs. 27–34 compares it with the paper's
sufficient condition). Both work on one plant or on a batch of plants and laws.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from microbeam.batch import inverse, real_array, scalar_or_array
from microbeam.errors import ParameterError
from microbeam.feedback import FeedbackLaw
from microbeam.integrate import PolySystem
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant
from microbeam.scaling import Scales

__all__ = [
    "ClosedLoop",
    "Controller",
    "LinearClosedLoop",
    "check_design_pair",
    "linearize",
    "loop_arrays",
    "nondim_inertia",
    "nondim_system",
]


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


def check_design_pair(model: HubBeamModel, controller: Controller) -> None:
    """Refuse a nominal model that is not the one the controller was designed on.

    Parameters
    ----------
    model : HubBeamModel
        The nominal model perturbations are relative to.
    controller : Controller
        The controller.

    Raises
    ------
    ParameterError
        If the controller's design model differs in device, N or theory.
    """
    cm = getattr(controller, "model", None)
    if cm is None or cm is model:
        return
    if (cm.device, cm.n_modes, cm.theory) != (model.device, model.n_modes, model.theory):
        raise ParameterError(
            "The nominal model differs from the model the controller was designed on "
            f"(device/N/theory: {model.n_modes} mode(s), {model.theory!r} vs {cm.n_modes}, {cm.theory!r}"
            f"{'' if cm.device == model.device else ', devices differ'}); pass controller.model as the "
            "nominal model: perturbations are relative to the design model."
        )


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """A plant under a feedback law, written in the engines' nondimensional variables.

    Attributes
    ----------
    plant : Plant
        The plant (its own device, modes and theory; possibly a batch).
    law : FeedbackLaw
        The feedback in the plant's SI coordinates.
    system : PolySystem
        ``v' = Minv (b tau - K q - D v - C(q,q,q))`` with ``tau = kq.(q - qref) + kv.v + kc (cm.q)^3
        + tau0``, in the units of :attr:`scales` (batched like the plant and the law). A general
        cubic feedback ``law.kcubic`` is carried in the hub row of ``C`` (``C[theta] = -kcubic``,
        exact because ``b = e_theta``), so the engines' own torque output omits it; the SI
        torque of :meth:`FeedbackLaw.torque` includes it.
    scales : Scales
        The plant's reference scales.
    """

    plant: Plant
    law: FeedbackLaw
    system: PolySystem
    scales: Scales


def nondim_system(plant: Plant | HubBeamModel, law: FeedbackLaw) -> ClosedLoop:
    """Write plant + feedback law in the integrators' nondimensional variables.

    The one assembly of the closed loop: single runs, sweeps, Monte Carlo, maps and the
    critical-perturbation search all call it (a batch of plants and/or laws gives a
    batched :class:`~microbeam.integrate.PolySystem`).

    Parameters
    ----------
    plant : Plant or HubBeamModel
        The plant (its own device, modes and theory).
    law : FeedbackLaw
        Feedback in the plant's SI coordinates.

    Returns
    -------
    ClosedLoop
        The system in the units of :class:`~microbeam.scaling.Scales` of the plant.
    """
    p = as_plant(plant)
    model = p.model
    if law.n_dof != model.n_dof:
        raise ParameterError(
            f"The feedback law acts on {law.n_dof} coordinates but the plant has "
            f"{model.n_dof}; build it with controller.feedback_law({model.n_modes})."
        )
    sc = Scales.from_model(model)
    w1 = 1.0 / np.asarray(sc.time, dtype=float)
    arrays = loop_arrays(model, law, sc.coordinates, w1, np.asarray(sc.energy, dtype=float),
                         np.asarray(sc.torque, dtype=float))
    system = PolySystem(**arrays, tip=np.append(model.tip, 0.0), **nondim_inertia(model, sc))
    return ClosedLoop(plant=p, law=law, system=system, scales=sc)


def loop_arrays(model: HubBeamModel, law: FeedbackLaw, s: Any, w1: Any, e0: Any, tq: Any) -> dict[str, Any]:
    """The constant-mass arrays of :class:`~microbeam.integrate.PolySystem` in given units.

    The one assembly of plant + law (eqs. 4 and 15) behind :func:`nondim_system`, which passes the
    plant's :class:`~microbeam.scaling.Scales`. Written once for floats and for object arrays of
    arb balls (:mod:`microbeam.certify` passes a model whose matrices enclose a box of devices,
    with unit scales, so that :func:`microbeam.integrate.linear.state_matrix` gives the SI matrix).

    Parameters
    ----------
    model : HubBeamModel
        The plant model (float or ball matrices).
    law : FeedbackLaw
        Feedback in the plant's SI coordinates.
    s : array_like
        ``(..., N+1)`` coordinate units [m, ..., m, rad].
    w1 : array_like
        Frequency unit [rad/s] (1 / time unit).
    e0 : array_like
        Energy unit [J].
    tq : array_like
        Torque unit [N m].

    Returns
    -------
    dict
        ``Minv, K, C, b, D, kq, kv, qref, cm, kc, tau0`` in those units; ``D`` (the modal damping
        ``-D v`` on the flexible rows, :attr:`~microbeam.model.assembly.HubBeamModel.damping`) is None
        for an undamped plant.
    """
    s, w1, e0, tq = (real_array(x) for x in (s, w1, e0, tq))
    N = model.n_modes
    m_nd = (w1**2 / e0)[..., None, None] * (s[..., :, None] * model.mass_matrix * s[..., None, :])
    sf = s[..., :N]
    k_nd = np.zeros(m_nd.shape, dtype=m_nd.dtype)
    k_nd[..., :N, :N] = sf[..., :, None] * model.stiffness * sf[..., None, :] / e0[..., None, None]
    c_nd = np.zeros((*m_nd.shape, m_nd.shape[-1], m_nd.shape[-1]), dtype=m_nd.dtype)
    c_nd[..., :N, :N, :N, :N] = (
        np.einsum("...rstu,...r,...s,...t,...u->...rstu", model.cubic_coefficients, sf, sf, sf, sf)
        / e0[..., None, None, None, None]
    )
    b = np.zeros(model.n_dof)
    b[-1] = 1.0  # S W tau_ref / E0 = e_theta
    if law.kcubic is not None:  # a general cubic feedback enters the hub row (b = e_theta) as -C[theta]
        kc3 = np.einsum("...rst,...r,...s,...t->...rst", law.kcubic, s, s, s) / tq[..., None, None, None]
        c_nd = np.array(np.broadcast_to(c_nd, (*np.broadcast_shapes(c_nd.shape[:-4], kc3.shape[:-3]),
                                               *c_nd.shape[-4:])))
        c_nd[..., -1, :, :, :] -= kc3
    d_nd = None
    if model.damped:  # D~ = S D S omega_1 / E0 (force / velocity units); undamped: no field at all
        batch = np.broadcast_shapes(m_nd.shape[:-2], model.damping.shape[:-2], (w1 / e0).shape)
        d_nd = np.zeros((*batch, *m_nd.shape[-2:]), dtype=np.result_type(m_nd, model.damping))
        d_nd[..., :N, :N] = sf[..., :, None] * model.damping * sf[..., None, :] * (w1 / e0)[..., None, None]
    return {
        "Minv": inverse(m_nd), "K": k_nd, "C": c_nd, "b": b, "D": d_nd,
        "kq": law.kq * s / tq[..., None], "kv": law.kv * s * (w1 / tq)[..., None],
        "qref": law.q_ref / s, "cm": law.cm * s, "kc": law.kc / tq, "tau0": law.tau0 / tq,
    }


def nondim_inertia(model: HubBeamModel, scales: Scales) -> dict[str, Any]:
    """The configuration-dependent kinetic tensors in the engines' variables (empty for ``paper``).

    With the coordinate units S = (h, ..., h, h/L), time 1/omega_1 and energy E0, the kinetic
    energy ``T = 1/2 qdot.M(q) qdot`` becomes ``T/E0 = 1/2 q~'.M~(q~) q~'`` with
    ``M~(q~) = omega_1^2 / E0 S M(S q~) S``: each tensor of :class:`microbeam.model.kinetics.InertiaTerms`
    scales by ``omega_1^2 / E0`` times the units of the indices it carries (``M0`` by ``h^2``,
    ``mb`` by ``h a``, ``J0`` by ``a^2``, ``Ct`` by ``h^3 a``, ``Et`` by ``h^4``, ``Kc`` by
    ``a^2 h^2``, ``Z`` by ``a^2 h^4``, ``a = h/L``). The centrifugal term ``alpha q.M0 q`` of ``Mtt``
    scales by ``a^2 h^2`` while ``M0`` itself scales by ``h^2``: it enters the same places as
    ``-beta q.Kc q``, so it is folded into ``Kc~ = beta Kc~ - alpha a^2 M0~`` and the engines run
    every configuration-dependent kinetics with the switches ``(alpha, beta) = (0, 1)`` (``Ct``,
    ``Et``, ``Z`` weighted by beta).

    Parameters
    ----------
    model : HubBeamModel
        The plant model.
    scales : Scales
        Its reference scales.

    Returns
    -------
    dict
        The optional :class:`~microbeam.integrate.PolySystem` fields (``M0``, ``mb``, ``J0``, ``Kc``,
        ``Ct``, ``Et``, ``Z``, ``alpha``, ``beta``); empty when the mass matrix is constant.
    """
    t = model.inertia
    if t is None or t.constant_mass:
        return {}
    w1 = 1.0 / np.asarray(scales.time, dtype=float)
    base = w1**2 / np.asarray(scales.energy, dtype=float)
    h, a = np.asarray(scales.length, dtype=float), np.asarray(scales.angle, dtype=float)

    def unit(x: np.ndarray, factor: np.ndarray, ndim: int) -> np.ndarray:
        return x * np.asarray(factor).reshape(np.shape(factor) + (1,) * ndim)

    m0 = unit(t.M0, base * h**2, 2)
    kc = t.beta * unit(t.Kc, base * a**2 * h**2, 2) - t.alpha * unit(m0, a**2, 2)
    return {
        "M0": m0, "mb": unit(t.mb, base * h * a, 1), "J0": base * a**2 * t.J0, "Kc": kc,
        "Ct": t.beta * unit(t.Ct, base * h**3 * a, 3), "Et": t.beta * unit(t.Et, base * h**4, 4),
        "Z": t.beta * unit(t.Z, base * a**2 * h**4, 4), "alpha": 0, "beta": 1,
    }


@dataclass(frozen=True, eq=False)
class LinearClosedLoop:
    """Linearised closed loop about the set point (arrays over the batch for a batch of plants).

    Attributes
    ----------
    state_matrix : numpy.ndarray
        ``(..., 2n, 2n)`` SI state matrix A of ``x' = A (x - x_ref)``, x = (q, qdot).
    eigenvalues : numpy.ndarray
        ``(..., 2n)`` eigenvalues of A [1/s], sorted by decreasing real part.
    state_matrix_nondim : numpy.ndarray
        The same in the plant's nondimensional units (time 1/omega_1).
    plant : Plant or None
        The plant that was linearised.
    """

    state_matrix: np.ndarray
    eigenvalues: np.ndarray
    state_matrix_nondim: np.ndarray
    plant: Plant | None = None

    @property
    def max_real(self) -> Any:
        """Largest real part of the eigenvalues [1/s] (< 0: asymptotically stable)."""
        return scalar_or_array(self.eigenvalues.real.max(axis=-1))


def linearize(plant: Plant | HubBeamModel, controller: Controller) -> LinearClosedLoop:
    """Linearise ``plant`` under ``controller`` (designed on a possibly different model).

    Parameters
    ----------
    plant : Plant or HubBeamModel
        The plant, or a batch of plants (e.g. one per perturbation).
    controller : Controller
        Any controller of :mod:`microbeam.control`.

    Returns
    -------
    LinearClosedLoop
        The 2(N+1)-square state matrix (per plant) and its eigenvalues.
    """
    p = as_plant(plant)
    loop = nondim_system(p, controller.feedback_law(p.n_modes))
    a_nd = loop.system.state_matrix()
    x = loop.scales.state
    w1 = 1.0 / np.asarray(loop.scales.time, dtype=float)
    a_si = w1[..., None, None] * (x[..., :, None] * a_nd / x[..., None, :])
    ev = np.linalg.eigvals(a_nd) * w1[..., None]
    order = np.lexsort((ev.imag, -ev.real), axis=-1)
    ev = np.take_along_axis(ev, order, axis=-1)
    return LinearClosedLoop(state_matrix=a_si, eigenvalues=ev, state_matrix_nondim=a_nd, plant=p)
