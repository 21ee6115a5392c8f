"""Doors to other tools: python-control state-space objects and MATLAB ``.mat`` files.

* :func:`plant_statespace` (``statespace(plant)``): the open-loop plant of
  eq. (4) linearised about the set point q_f = 0,

      x' = A x + B tau,   x = (q_1..q_N, q_theta, qdot_1..qdot_N, qdot_theta),
      y = (x, w(L)),

  with input the hub torque tau [N m] and outputs the state and the tip deflection w(L) [m]
  (eq. 3). ``A`` is the linearisation of the package's one closed-loop assembly
  (:func:`microbeam.closed_loop.linearize`) under a law that applies no torque, and
  ``B = (0, M^-1 W)``, ``W = (0, ..., 0, 1)`` (eq. 5).
* :func:`closed_loop_statespace` (``statespace(linearize(plant, controller))``):
  the linearised closed loop ``x' = A_cl x + B tau_d`` with a disturbance torque tau_d [N m] added
  at the hub, and outputs the state, the tip deflection and the control torque
  ``tau = K x`` [N m]. ``K`` is exact: ``A_cl - A = B K`` (only the velocity rows differ, by
  multiples of ``M^-1 W``), so ``K = B^T (A_cl - A) / (B^T B)``.
* :func:`digital_statespace`: a sampled loop (:class:`~microbeam.implement.loop.DigitalLoop`) as a
  discrete-time system, ``dt`` the sample period.
* :func:`write_model_mat` (``microbeam model --mat FILE``): M, K, the quartic energy tensor Q
  and the cubic force tensor with their units (struct ``units``), the frequencies, the device
  with its units, and both state-space systems (default gains,
  :data:`~microbeam.control.gains.DEFAULT_GAINS`) in one ``.mat`` file (``scipy.io.savemat``),
  written atomically.

All matrices are in SI units (m, rad, s, kg, N m). The state names are those of the sweep
store's ``state_labels``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from microbeam import __version__
from microbeam.closed_loop import Controller, LinearClosedLoop, linearize
from microbeam.control.gains import DEFAULT_GAINS, Gains
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.errors import ConfigError, ParameterError
from microbeam.feedback import FeedbackLaw
from microbeam.io import atomic_path, to_jsonable
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import Device
from microbeam.model.plant import Plant, as_plant
from microbeam.model.spec import ModelSpec
from microbeam.sweep.outputs import state_labels

__all__ = ["MAT_UNITS", "SIGNAL_UNITS", "closed_loop_statespace", "digital_statespace", "feedback_gain",
           "mass_matrix_units", "model_mat_contents", "plant_input_matrix", "plant_statespace",
           "signal_unit", "statespace", "write_model_mat"]

#: Units of the signals of the state-space systems (``q_r`` and ``qdot_r`` are modal coordinates).
SIGNAL_UNITS = {"q_theta": "rad", "qdot_theta": "rad/s", "q_r": "m", "qdot_r": "m/s", "tau": "N m",
                "tau_d": "N m", "tip": "m"}

#: Units of the model arrays of the ``.mat`` file (modal coordinates q_r in m, the hub angle in rad):
#: K acts on q_f (N/m), U_4 = sum Q_rstu q_r q_s q_t q_u (J/m^4), C3 = 4 Q gives a force per m^3,
#: ``tip`` maps q_f [m] to w(L) [m]. M mixes units: see :func:`mass_matrix_units`.
MAT_UNITS = {"K": "N/m", "Dmodal": "N*s/m", "Q": "J/m^4", "C3": "N/m^3", "tip": "m/m",
             "frequencies_locked_rad_s": "rad/s", "frequencies_free_hub_rad_s": "rad/s"}


def mass_matrix_units(n_modes: int) -> np.ndarray:
    """Entry-wise units of the mass matrix M of eq. (4) in N modes.

    Parameters
    ----------
    n_modes : int
        N, the number of flexible modes.

    Returns
    -------
    numpy.ndarray
        ``(N+1, N+1)`` strings: ``kg`` (q_r q_s), ``kg m`` (q_r q_theta), ``kg m^2`` (J_0).
    """
    n = int(n_modes)
    if n < 1:
        raise ParameterError(f"n_modes must be >= 1, got {n_modes!r}.")
    out = np.full((n + 1, n + 1), "kg", dtype=object)
    out[:n, n] = out[n, :n] = "kg m"
    out[n, n] = "kg m^2"
    return out


def signal_unit(name: str) -> str:
    """The SI unit of a state, input or output name of :func:`plant_statespace` (:data:`SIGNAL_UNITS`).

    Parameters
    ----------
    name : str
        E.g. ``"q_2"``, ``"qdot_theta"``, ``"tau"``.

    Returns
    -------
    str
        The unit.
    """
    if name in SIGNAL_UNITS:
        return SIGNAL_UNITS[name]
    return SIGNAL_UNITS["qdot_r" if name.startswith("qdot_") else "q_r"]


@dataclass(frozen=True)
class _NoTorque:
    """A 'controller' that applies no torque: linearising under it gives the open-loop plant."""

    name: str = "open loop"
    model: Any = None

    def feedback_law(self, n_plant_modes: int = 1) -> FeedbackLaw:
        zero = np.zeros(n_plant_modes + 1)
        return FeedbackLaw(kq=zero, kv=zero, q_ref=zero, cm=zero)


def _one(plant: Plant, what: str) -> Plant:
    if plant.batch_shape != ():
        raise ParameterError(
            f"{what} needs one plant, got a batch of shape {plant.batch_shape}; select one with "
            f"plant.take([i]) on a one-dimensional batch, or build it from one device."
        )
    return plant


def plant_input_matrix(plant: Plant | HubBeamModel) -> np.ndarray:
    """The torque column ``B = (0, M^-1 W)`` of the linearised plant [SI state units / (N m s)].

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant.

    Returns
    -------
    numpy.ndarray
        ``(2n, 1)`` column, n = N + 1 coordinates.
    """
    p = _one(as_plant(plant), "plant_input_matrix")
    minv = np.linalg.inv(p.model.mass_matrix)
    return np.concatenate([np.zeros(p.model.n_dof), minv[:, -1]])[:, None]


def _tip_row(p: Plant) -> np.ndarray:
    return np.concatenate([np.asarray(p.model.tip, dtype=float), [0.0], np.zeros(p.model.n_dof)])[None, :]


def plant_statespace(plant: Plant | HubBeamModel):
    """The open-loop plant linearised about q_f = 0 as a python-control ``StateSpace`` (SI).

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant (its own device, N and theory).

    Returns
    -------
    control.StateSpace
        States ``q_1..q_N, q_theta, qdot_1..qdot_N, qdot_theta`` [m, rad, m/s, rad/s], input
        ``tau`` [N m], outputs the states and ``tip`` [m] (see the module docstring).
    """
    import control

    p = _one(as_plant(plant), "plant_statespace")
    a = linearize(p, _NoTorque()).state_matrix
    names = state_labels(p.n_modes)
    c = np.vstack([np.eye(a.shape[0]), _tip_row(p)])
    return control.ss(a, plant_input_matrix(p), c, np.zeros((c.shape[0], 1)), states=names,
                      inputs=["tau"], outputs=[*names, "tip"], name="plant")


def closed_loop_statespace(loop: LinearClosedLoop):
    """A linearised closed loop as a python-control ``StateSpace`` (SI; see the module docstring).

    Parameters
    ----------
    loop : LinearClosedLoop
        The result of :func:`microbeam.closed_loop.linearize` for one plant.

    Returns
    -------
    control.StateSpace
        States as :func:`plant_statespace`, input ``tau_d`` (hub disturbance torque [N m]),
        outputs the states, ``tip`` [m] and ``tau`` (the linearised control torque [N m]).
    """
    import control

    if loop.plant is None:
        raise ParameterError("This LinearClosedLoop carries no plant; build it with "
                             "microbeam.closed_loop.linearize(plant, controller).")
    p = _one(loop.plant, "closed_loop_statespace")
    a_cl = np.asarray(loop.state_matrix, dtype=float)
    b = plant_input_matrix(p)
    k = feedback_gain(loop)[0]
    names = state_labels(p.n_modes)
    c = np.vstack([np.eye(a_cl.shape[0]), _tip_row(p), k[None, :]])
    return control.ss(a_cl, b, c, np.zeros((c.shape[0], 1)), states=names, inputs=["tau_d"],
                      outputs=[*names, "tip", "tau"], name="closed_loop")


def feedback_gain(loop: LinearClosedLoop) -> np.ndarray:
    """The linearised control law ``tau = K x`` of a closed loop [N m per SI state unit].

    ``A_cl - A = B K`` exactly (the law changes only the velocity rows, by multiples of
    ``M^-1 W``, eq. 5), so ``K = B^T (A_cl - A) / (B^T B)``.

    Parameters
    ----------
    loop : LinearClosedLoop
        :func:`microbeam.closed_loop.linearize` of one plant.

    Returns
    -------
    numpy.ndarray
        ``(1, 2n)`` row K; the torque the controller adds for a state deviation x.
    """
    if loop.plant is None:
        raise ParameterError("This LinearClosedLoop carries no plant; build it with "
                             "microbeam.closed_loop.linearize(plant, controller).")
    p = _one(loop.plant, "feedback_gain")
    b = plant_input_matrix(p)[:, 0]
    a_cl = np.asarray(loop.state_matrix, dtype=float)
    return ((b @ (a_cl - linearize(p, _NoTorque()).state_matrix)) / (b @ b))[None, :]


def digital_statespace(loop):
    """A linearised sampled loop as a discrete-time python-control ``StateSpace``.

    ``z[k+1] = F z[k] + G nu[k]``, ``dt`` the sample period T = 1/f_s [s]; the inputs are the
    noise samples of :attr:`~microbeam.implement.loop.DigitalLoop.noise_names` (SI: the sensors'
    units, ``dac`` and ``torque`` [N m]), the outputs the tip deflection ``tip`` [m] and the
    commanded torque ``tau`` [N m] at the samples. The loop state z (plant in its
    nondimensional units, observer, delay registers) is internal: its names are ``z_0..``.

    Parameters
    ----------
    loop : DigitalLoop
        :func:`microbeam.implement.digital_loop`.

    Returns
    -------
    control.StateSpace
        Discrete-time system, ``dt = loop.impl.period_s``; its poles are
        :attr:`~microbeam.implement.loop.DigitalLoop.eigenvalues`.
    """
    import control

    f = np.asarray(loop.f, dtype=float)
    c = np.vstack([np.asarray(loop.tip_row, dtype=float), np.asarray(loop.torque_row, dtype=float)])
    g = np.asarray(loop.g, dtype=float)
    return control.ss(f, g, c, np.zeros((2, g.shape[1])), dt=loop.impl.period_s,
                      states=[f"z_{i}" for i in range(f.shape[0])], inputs=list(loop.noise_names),
                      outputs=["tip", "tau"], name="digital_loop")


def statespace(obj: Plant | HubBeamModel | LinearClosedLoop):
    """A python-control ``StateSpace`` of a plant or of a linearised closed loop (SI).

    Parameters
    ----------
    obj : Plant, HubBeamModel, LinearClosedLoop or DigitalLoop
        A plant (or bare model): :func:`plant_statespace`, the open loop of eq. (4) linearised
        about q_f = 0, input the hub torque [N m]; a linearised loop
        (:func:`microbeam.closed_loop.linearize`): :func:`closed_loop_statespace`, input a
        disturbance torque [N m]; a sampled loop (:func:`microbeam.implement.digital_loop`):
        :func:`digital_statespace`, discrete time. The controller alone and the loop transfer
        are :func:`microbeam.export.loops.controller_statespace` and
        :func:`~microbeam.export.loops.loop_transfer`.

    Returns
    -------
    control.StateSpace
        The system, with named states, inputs and outputs (:data:`SIGNAL_UNITS`).
    """
    if isinstance(obj, LinearClosedLoop):
        return closed_loop_statespace(obj)
    if hasattr(obj, "noise_names") and hasattr(obj, "f") and hasattr(obj, "impl"):  # a DigitalLoop
        return digital_statespace(obj)
    if not isinstance(obj, Plant | HubBeamModel):
        raise ParameterError(f"statespace takes a Plant, HubBeamModel, LinearClosedLoop or DigitalLoop, "
                             f"got {type(obj).__name__}.")
    return plant_statespace(obj)


def _ss_struct(sys) -> dict[str, Any]:
    def cell(labels) -> np.ndarray:
        return np.array(list(labels), dtype=object)

    out = {"A": np.asarray(sys.A), "B": np.asarray(sys.B), "C": np.asarray(sys.C), "D": np.asarray(sys.D)}
    for kind, labels in (("state", sys.state_labels), ("input", sys.input_labels),
                         ("output", sys.output_labels)):
        out[f"{kind}_names"] = cell(labels)
        out[f"{kind}_units"] = cell(signal_unit(s) for s in labels)
    return out


def model_mat_contents(model: HubBeamModel, *, controller: Controller | None = None,
                       gains: Gains = DEFAULT_GAINS) -> dict[str, Any]:
    """What :func:`write_model_mat` writes, as a dict of arrays and structs (SI).

    Parameters
    ----------
    model : HubBeamModel
        The model (any N): the plant of the state-space systems.
    controller : Controller, optional
        The controller of the closed loop; default the controlled Lagrangian with ``gains``
        designed on the one-mode model of the same device and theory (eqs. 5-20).
    gains : Gains
        Normalised gains of the default controller.

    Returns
    -------
    dict
        ``M``, ``K``, ``Dmodal`` (modal damping matrix, zeros when undamped), ``Q`` (quartic energy
        tensor), ``C3`` (cubic force tensor), ``tip``,
        frequencies [rad/s], ``units`` (a struct: the unit of each of them, M entry-wise,
        :data:`MAT_UNITS`), ``device`` and ``device_units``, ``plant`` and ``closed_loop``
        (structs ``A, B, C, D``, signal names and units), ``controller`` and ``microbeam_version``.
    """
    if not isinstance(model, HubBeamModel):
        raise ParameterError(f"model must be a HubBeamModel, got {type(model).__name__}.")
    if controller is None:
        design = (model if model.n_modes == 1 else
                  HubBeamModel.from_device(model.device, ModelSpec(1, model.theory)))
        controller = design_controlled_lagrangian(design, gains)
    summary = model.summary()
    plant = Plant.from_model(model)
    out: dict[str, Any] = {
        "M": np.asarray(model.mass_matrix), "K": np.asarray(model.stiffness),
        "Dmodal": np.asarray(model.damping), "Q": np.asarray(model.quartic),
        "C3": np.asarray(model.cubic_coefficients), "tip": np.asarray(model.tip),
        "frequencies_locked_rad_s": np.asarray(summary["frequencies_locked_rad_s"]),
        "frequencies_free_hub_rad_s": np.asarray(summary["frequencies_free_hub_rad_s"]),
        "units": {"M": mass_matrix_units(model.n_modes), **MAT_UNITS},
        "n_modes": model.n_modes, "theory": str(model.theory),
        "device": model.device.to_dict(), "device_units": Device.units(),
        "equations": "M q'' + [K q_f + Dmodal q_f' + C3(q_f,q_f,q_f); 0] = [0; tau], U = 1/2 q_f' K q_f + "
                     "sum Q_rstu q_r q_s q_t q_u, C3 = 4 Q (eq. 4 in N modes); x = (q, qdot)",
        "plant": _ss_struct(plant_statespace(plant)),
        "closed_loop": _ss_struct(closed_loop_statespace(linearize(plant, controller))),
        "controller": {"name": controller.name,
                       "description": json.dumps(to_jsonable(controller.describe()))},
        "microbeam_version": __version__,
    }
    if model.n_modes == 1:
        out["K1"], out["K2"] = model.K1, model.K2
    return out


def write_model_mat(path: str | os.PathLike, model: HubBeamModel, *, controller: Controller | None = None,
                    gains: Gains = DEFAULT_GAINS) -> dict[str, Any]:
    """Write :func:`model_mat_contents` to a MATLAB ``.mat`` file (v5, compressed, atomically).

    Parameters
    ----------
    path : str or PathLike
        Destination (``.mat``).
    model : HubBeamModel
        The model (see :func:`model_mat_contents`).
    controller : Controller, optional
        Controller of the closed loop (default: the controlled Lagrangian with ``gains``).
    gains : Gains
        Normalised gains of the default controller.

    Returns
    -------
    dict
        What was written. In MATLAB: ``s = load('model.mat'); s.M, s.closed_loop.A``, or
        ``ss(s.plant.A, s.plant.B, s.plant.C, s.plant.D)``.

    Raises
    ------
    ParameterError
        If ``path`` does not end in ``.mat``.
    ConfigError
        If the file cannot be written.
    """
    from scipy.io import savemat

    if not str(path).lower().endswith(".mat"):
        raise ParameterError(f"MATLAB file {str(path)!r} must end in .mat; e.g. --mat model.mat.")
    contents = model_mat_contents(model, controller=controller, gains=gains)
    try:
        with atomic_path(path) as tmp:
            savemat(tmp, contents, appendmat=False, do_compression=True, oned_as="column")
    except OSError as exc:
        raise ConfigError(f"Cannot write {str(path)!r}: {exc.strerror or exc}; "
                          "choose a writable path.") from None
    return contents
