"""The linearised closed loop over a box of devices, in ball arithmetic (eqs. 4, 15, 28).

A box ``{delta : |delta_i - m_i| <= r_i}`` of relative changes ``p_i = p0_i (1 + delta_i)`` becomes
a :class:`~microbeam.model.params.Device` whose uncertain fields are balls; the package's one
device-to-model assembly (:meth:`microbeam.model.assembly.HubBeamModel.from_device`), plant + law
assembly (:func:`microbeam.closed_loop.loop_arrays`) and linearisation
(:func:`microbeam.integrate.linear.state_matrix`) run on them unchanged and return a matrix of balls
that contains the closed-loop matrix of every device of the box.

* The modal integrals (Gauss-Legendre quadrature, :mod:`microbeam.model.integrals`) enter as balls
  whose radius :data:`INTEGRAL_REL_ERROR` bounds their quadrature and rounding error (a stated
  bound, checked in the tests against a quadrature of twice the order).
* The units are powers of two near the plant's :class:`~microbeam.scaling.Scales`, with the torque
  unit ``E0 / angle``: the scaled matrix is then *exactly* ``T D^-1 A D`` (``D`` the state units,
  ``T`` the time unit), so it has the eigenvalues of the SI matrix times ``T`` and its entries are
  of order one, which keeps the balls of the characteristic polynomial tight.
* The feedback law is the controller's own law on the nominal plant's modes; its gains are exact
  floating-point numbers (the certificate is for the law as implemented).
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass, fields, replace
from typing import Any

import flint
import numpy as np

from microbeam.certify.dual import variable
from microbeam.closed_loop import Controller, loop_arrays
from microbeam.feedback import FeedbackLaw
from microbeam.integrate.linear import state_matrix
from microbeam.model.assembly import HubBeamModel
from microbeam.model.integrals import ModalIntegrals
from microbeam.model.plant import Plant
from microbeam.model.theories import basis_integrals
from microbeam.scaling import Scales

__all__ = ["INTEGRAL_REL_ERROR", "BoxLoop", "ball_integrals", "box_device"]

#: Relative bound on the error of each modal integral (quadrature and rounding) [-], applied as
#: ``|I| * INTEGRAL_REL_ERROR + INTEGRAL_ABS_ERROR`` (the measured discrepancy is below 1e-13).
INTEGRAL_REL_ERROR = 1e-11
#: Absolute floor of that bound (integrals of order one; zero entries by symmetry included) [-].
INTEGRAL_ABS_ERROR = 1e-13


def _pow2(x: Any) -> float:
    return 2.0 ** round(math.log2(abs(float(x))))


def ball_integrals(ints: ModalIntegrals) -> ModalIntegrals:
    """The modal integrals as balls whose radii bound their quadrature and rounding error.

    Parameters
    ----------
    ints : ModalIntegrals
        Float integrals (:func:`microbeam.model.integrals.modal_integrals`).

    Returns
    -------
    ModalIntegrals
        The same, as read-only object arrays of arb balls.
    """
    def ball(a: np.ndarray) -> np.ndarray:
        out = np.array([flint.arb(float(x), abs(float(x)) * INTEGRAL_REL_ERROR + INTEGRAL_ABS_ERROR)
                        for x in np.ravel(a)], dtype=object).reshape(np.shape(a))
        out.setflags(write=False)
        return out

    return replace(ints, **{f.name: ball(getattr(ints, f.name)) for f in fields(ints)})


def box_device(plant: Plant, names: tuple[str, ...], centre: tuple[float, ...], half: tuple[float, ...],
               *, derivatives: bool) -> Any:
    """The plant's device with ``names`` changed to balls over a box of relative changes (eq. 28).

    Parameters
    ----------
    plant : Plant
        The nominal plant.
    names : tuple of str
        Uncertain parameters.
    centre, half : tuple of float
        Box centre ``m_i`` and half-widths ``r_i`` [-] (``r_i = 0``: the point ``m``).
    derivatives : bool
        Carry the derivatives with respect to each ``delta_i`` (:class:`~microbeam.certify.dual.Dual`).

    Returns
    -------
    Device
        Fields ``p0_i (1 + [m_i - r_i, m_i + r_i])`` as arb balls (or Duals).
    """
    d0 = plant.device
    new = {}
    for i, (name, m, r) in enumerate(zip(names, centre, half, strict=True)):
        p0 = float(getattr(d0, name))
        new[name] = (variable(p0, i, centre, half) if derivatives
                     else flint.arb(p0) * (1 + flint.arb(m, r)))
    return d0.replace(**new)


@dataclass(frozen=True, eq=False)
class BoxLoop:
    """A plant under a fixed law, ready to be enclosed over boxes of relative parameter changes.

    Attributes
    ----------
    plant : Plant
        The nominal plant (its device, modes, theory and kinetics).
    law : FeedbackLaw
        The controller's law on the plant's modes (SI, exact floats).
    names : tuple of str
        Uncertain parameters.
    units : tuple
        Powers of two ``(s, w1, e0, tq)`` near the nominal plant's scales.
    integrals : ModalIntegrals
        The basis integrals as balls (:func:`ball_integrals`).
    """

    plant: Plant
    law: FeedbackLaw
    names: tuple[str, ...]
    units: tuple
    integrals: ModalIntegrals

    @classmethod
    def build(cls, plant: Plant, controller: Controller, names: tuple[str, ...]) -> BoxLoop:
        """Prepare the loop of ``plant`` under ``controller``.

        Parameters
        ----------
        plant : Plant
            The nominal plant (one, not a batch).
        controller : Controller
            Any controller of :mod:`microbeam.control`.
        names : tuple of str
            Uncertain parameters.

        Returns
        -------
        BoxLoop
            The prepared loop.
        """
        model = plant.model
        sc = Scales.from_model(model)
        s = np.array([_pow2(x) for x in sc.coordinates])
        e0 = _pow2(sc.energy)
        units = (s, _pow2(1.0 / sc.time), e0, e0 / s[-1])  # tq = E0 / angle: b = e_theta exactly
        ints = ball_integrals(basis_integrals(model.device, model.n_modes, model.theory, model.clamp))
        return cls(plant=plant, law=controller.feedback_law(plant.n_modes), names=tuple(names),
                   units=units, integrals=ints)

    @property
    def time_unit(self) -> float:
        """The time unit T [s] of the scaled matrices (a power of two)."""
        return 1.0 / self.units[1]

    def model(self, centre: tuple, half: tuple, *, derivatives: bool) -> HubBeamModel:
        """The model over a box (ball matrices), by the package's one assembly.

        Parameters
        ----------
        centre, half : tuple of float
            Box centre and half-widths [-].
        derivatives : bool
            Carry derivative enclosures (:class:`~microbeam.certify.dual.Dual`).

        Returns
        -------
        HubBeamModel
            Mass, stiffness and cubic tensors as object arrays of balls.
        """
        m = self.plant.model
        dev = box_device(self.plant, self.names, centre, half, derivatives=derivatives)
        return HubBeamModel.from_device(dev, m.n_modes, m.theory, kinetics=m.kinetics,
                                        nonlinearity=m.nonlinearity, clamp=m.clamp, integrals=self.integrals)

    def _state(self, model: HubBeamModel, law: FeedbackLaw) -> np.ndarray:
        arrays = loop_arrays(model, law, *self.units)
        return state_matrix(types.SimpleNamespace(n=model.n_dof, **arrays))

    def closed(self, centre: tuple, half: tuple, *, derivatives: bool = False) -> np.ndarray:
        """Scaled closed-loop matrix ``T D^-1 A D`` enclosed over a box.

        Parameters
        ----------
        centre, half : tuple of float
            Box centre and half-widths [-].
        derivatives : bool
            Carry derivative enclosures.

        Returns
        -------
        numpy.ndarray
            ``(2n, 2n)`` object array of balls (or Duals).
        """
        return self._state(self.model(centre, half, derivatives=derivatives), self.law)

    def split(self, centre: tuple, half: tuple, *, derivatives: bool = False
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Open-loop matrix, torque column and gain ``A, B, K`` (``A + B K`` closed) over a box.

        The open loop is the plant under the law without feedback (as
        :func:`microbeam.implement.continuous.linear_loop`); ``B = (0, M^-1 W)`` in the scaled
        units and ``K`` the law's linear gains in them (exact floats times powers of two).

        Parameters
        ----------
        centre, half : tuple of float
            Box centre and half-widths [-].
        derivatives : bool
            Carry derivative enclosures.

        Returns
        -------
        tuple of numpy.ndarray
            ``A (2n, 2n)`` and ``B (2n,)`` as balls, ``K (2n,)`` floats.
        """
        law = self.law
        model = self.model(centre, half, derivatives=derivatives)
        zero = np.zeros_like(law.kq)
        tau0 = law.torque(law.q_ref, np.zeros_like(law.q_ref))
        open_law = FeedbackLaw(kq=zero, kv=zero, q_ref=law.q_ref, cm=law.cm, kc=0.0, tau0=tau0)
        arrays = loop_arrays(model, law, *self.units)
        a = state_matrix(types.SimpleNamespace(n=model.n_dof, **loop_arrays(model, open_law, *self.units)))
        n = model.n_dof
        b = np.concatenate([np.zeros(n, dtype=object), arrays["Minv"] @ arrays["b"]])
        k = np.concatenate([arrays["kq"], arrays["kv"]])
        return a, b, k
