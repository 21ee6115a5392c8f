"""python-control doors of a loop: the controller as a system, the loop transfer, scaled systems.

* :func:`controller_statespace`: the linearised controller as a static-gain ``StateSpace`` whose
  inputs are the outputs of :func:`~microbeam.export.doors.plant_statespace` and whose output is
  the *negated* torque, in the sign convention of ``control.feedback`` (negative feedback,
  ``u = r - C y``)::

      cl = control.feedback(plant_statespace(plant), controller_statespace(plant, controller))

  is the linearised closed loop, its input the hub torque added to the controller's
  (``tau = r + K x``), its poles those of :func:`microbeam.closed_loop.linearize`.
* :func:`loop_transfer`: the loop transfer at the plant input, ``L(s) = -K (sI - A)^-1 B``
  (the loop broken at the torque), SISO; ``control.feedback(L)`` has the closed-loop poles and
  ``control.stability_margins(L)`` gives the gain and phase margins at the plant input.
* :func:`nondimensional_statespace`: any of these continuous systems in the plant's
  nondimensional units (:class:`~microbeam.scaling.Scales`: time 1/omega_1, deflections h,
  angle h/L, torque E0 L/h); the SI matrices span some 28 decades, these are O(1).

The linearised law is exact, not fitted: ``K`` is :func:`~microbeam.export.doors.feedback_gain`.
"""

from __future__ import annotations

import numpy as np

from microbeam.closed_loop import Controller, linearize
from microbeam.errors import ParameterError
from microbeam.export.doors import feedback_gain, plant_statespace
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant
from microbeam.scaling import Scales

__all__ = ["controller_statespace", "loop_transfer", "nondimensional_statespace", "signal_scale"]


def controller_statespace(plant: Plant | HubBeamModel, controller: Controller):
    """The linearised controller as a python-control system for ``control.feedback`` (SI).

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant: the law is linearised about its set point (the controller may be designed on
        another model).
    controller : Controller
        Any controller of :mod:`microbeam.control`.

    Returns
    -------
    control.StateSpace
        Static gain ``D = -[K, 0]``: inputs the states and ``tip`` (the outputs of
        :func:`~microbeam.export.doors.plant_statespace`, ``tip`` with gain 0), output ``minus_tau``
        [N m], the negated torque ``-K x`` (``feedback`` subtracts it).
    """
    import control

    p = as_plant(plant)
    k = feedback_gain(linearize(p, controller))
    ps = plant_statespace(p)
    d = -np.hstack([k, np.zeros((1, ps.noutputs - k.shape[1]))])
    return control.ss(np.zeros((0, 0)), np.zeros((0, ps.noutputs)), np.zeros((1, 0)), d,
                      inputs=list(ps.output_labels), outputs=["minus_tau"], name="controller")


def loop_transfer(plant: Plant | HubBeamModel, controller: Controller):
    """The loop transfer at the plant input, ``L(s) = -K (sI - A)^-1 B`` (SI, SISO).

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant.
    controller : Controller
        The controller, linearised about the plant's set point.

    Returns
    -------
    control.StateSpace
        Input ``tau`` [N m] (the torque into the plant), output ``minus_tau`` [N m] (the negated
        torque the controller returns). ``control.feedback(L)`` has the closed-loop poles;
        ``control.stability_margins(L)`` the margins at the plant input.
    """
    import control

    p = as_plant(plant)
    ps = plant_statespace(p)
    lt = control.series(ps, controller_statespace(p, controller))  # the controller is static
    return control.ss(lt.A, lt.B, lt.C, lt.D, states=list(ps.state_labels), inputs=["tau"],
                      outputs=["minus_tau"], name="loop_transfer")


def signal_scale(name: str, scales: Scales) -> float:
    """The SI value of one nondimensional unit of a signal (``q_1``, ``qdot_theta``, ``tau``, ``tip``).

    Parameters
    ----------
    name : str
        A state, input or output name of the systems of :mod:`microbeam.export`.
    scales : Scales
        The plant's scales.

    Returns
    -------
    float
        h [m], h/L [rad], their rates per 1/omega_1, or the torque unit E0 L/h [N m].
    """
    t = float(scales.time)
    if name in ("tau", "tau_d", "minus_tau"):
        return float(scales.torque)
    if name == "tip":
        return float(scales.length)
    base = float(scales.angle) if name.endswith("theta") else float(scales.length)
    if name.startswith("qdot_"):
        return base / t
    if name.startswith("q_"):
        return base
    raise ParameterError(f"No scale for signal {name!r}: expected q_r, qdot_r, q_theta, qdot_theta, "
                         "tau, tau_d, minus_tau or tip.")


def nondimensional_statespace(sys, plant: Plant | HubBeamModel):
    """A continuous system of :mod:`microbeam.export` in the plant's nondimensional units.

    With ``x = T x~``, ``u = U u~``, ``y = Y y~`` (diagonal SI values of one unit,
    :func:`signal_scale`) and time ``t = t0 t~`` (t0 = 1/omega_1):
    ``A~ = t0 T^-1 A T``, ``B~ = t0 T^-1 B U``, ``C~ = Y^-1 C T``, ``D~ = Y^-1 D U``.

    Parameters
    ----------
    sys : control.StateSpace
        A continuous-time system with the package's signal names (plant, closed loop, controller,
        loop transfer).
    plant : Plant or HubBeamModel
        The plant whose scales are used (:meth:`microbeam.scaling.Scales.from_model`).

    Returns
    -------
    control.StateSpace
        The scaled system, same names, name suffixed ``_nondim``; its poles are the SI poles
        times t0.
    """
    import control

    if not control.isctime(sys, strict=True) and sys.nstates:
        raise ParameterError("nondimensional_statespace scales continuous-time systems; a sampled loop's "
                             "state is already nondimensional (digital_statespace).")
    p = as_plant(plant)
    if p.batch_shape != ():
        raise ParameterError(f"nondimensional_statespace needs one plant, got a batch of shape "
                             f"{p.batch_shape}.")
    scales = Scales.from_model(p.model)
    t0 = float(scales.time)

    def diag(labels) -> np.ndarray:
        return np.array([signal_scale(s, scales) for s in labels])

    tx, tu, ty = diag(sys.state_labels), diag(sys.input_labels), diag(sys.output_labels)
    a = t0 * np.asarray(sys.A) * tx[None, :] / tx[:, None] if sys.nstates else np.asarray(sys.A)
    b = t0 * np.asarray(sys.B) * tu[None, :] / tx[:, None] if sys.nstates else np.asarray(sys.B)
    c = np.asarray(sys.C) * tx[None, :] / ty[:, None] if sys.nstates else np.asarray(sys.C)
    d = np.asarray(sys.D) * tu[None, :] / ty[:, None]
    return control.ss(a, b, c, d, states=list(sys.state_labels), inputs=list(sys.input_labels),
                      outputs=list(sys.output_labels), name=f"{sys.name}_nondim")
