"""What a digital implementation measures: the outputs and their rows on the coordinates of eq. (3).

The paper's law (eq. 15) uses the full state ``(q_f, qdot_f, q_theta, qdot_theta)``. A built
device reads a few outputs, each a linear function of the coordinates of eq. (3):

* ``hub`` - the hub angle ``q_theta`` [rad] (capacitive rotary comb or optical lever on the hub);
* ``tip`` - the tip deflection ``w(L) = sum_r phi_r(1) q_r`` [m] (optical lever at the tip);
* ``root-strain`` - the surface strain at the root, ``eps = (h/2) w''(0) = (h/2) sum_r phi_r''(0)
  q_r / L^2`` [-] (a piezoresistive gauge), with ``phi_r''`` from :func:`microbeam.model.modes.mode_shapes`.

A hub-angle sensor is required by any observer: ``q_theta`` and ``qdot_theta`` do not enter the
beam equation, so from beam sensors alone the rigid-body mode is unobservable. Noise levels and
converter resolutions are in :mod:`microbeam.implement.noisespec`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.modes import mode_shapes

__all__ = ["SENSORS", "Sensor", "check_sensors", "output_rows"]


@dataclass(frozen=True)
class Sensor:
    """One measured output.

    Attributes
    ----------
    name : str
        Key used on the command line and in results.
    long_name : str
        What it measures.
    unit : str
        Unit of the output.
    noise_asd : float
        Default noise density [unit/sqrt(Hz)].
    full_range : float
        Default converter range ``+-full_range`` [unit].
    """

    name: str
    long_name: str
    unit: str
    noise_asd: float
    full_range: float

    def row(self, model: HubBeamModel) -> np.ndarray:
        """Coefficients ``c`` of the output ``y = c . q`` on the coordinates (q_1..q_N, q_theta).

        Parameters
        ----------
        model : HubBeamModel
            One (unbatched) model: the plant measured, or the observer's design model.

        Returns
        -------
        numpy.ndarray
            ``(N+1,)`` [unit/m, unit/rad].
        """
        n = model.n_modes
        c = np.zeros(n + 1)
        if self.name == "hub":
            c[-1] = 1.0
        elif self.name == "tip":
            c[:n] = model.tip
        else:  # root strain (h/2) w''(0), phi'' from the mode shapes at xi = 0
            length, h = float(model.device.length), float(model.device.thickness)
            c[:n] = 0.5 * h * mode_shapes(n, [0.0], 2)[2, :, 0] / length**2
        return c


#: The outputs a controller can read, by name.
SENSORS: dict[str, Sensor] = {
    "hub": Sensor("hub", "hub angle q_theta", "rad", 1e-7, 1e-2),
    "tip": Sensor("tip", "tip deflection w(L)", "m", 1e-13, 1e-6),
    "root-strain": Sensor("root-strain", "root surface strain (h/2) w''(0)", "1", 5e-10, 1e-4),
}


def check_sensors(names: str | Sequence[str]) -> tuple[str, ...]:
    """Validate a list of sensor names (a string ``"hub,tip"`` or a sequence).

    Parameters
    ----------
    names : str or sequence of str
        Sensor names of :data:`SENSORS`.

    Returns
    -------
    tuple of str
        The names, in the order given.
    """
    if isinstance(names, str):
        names = [s.strip() for s in names.split(",") if s.strip()]
    names = tuple(names)
    for s in names:
        if s not in SENSORS:
            raise ParameterError(
                f"Unknown sensor {s!r}; the sensors are {', '.join(SENSORS)} (e.g. sensors 'hub,tip')."
            )
    if len(set(names)) != len(names):
        raise ParameterError(f"sensors {','.join(names)!r} names a sensor twice; list each once.")
    return names


def output_rows(model: HubBeamModel, names: str | Sequence[str]) -> np.ndarray:
    """Rows of the measured outputs on the coordinates of a model (SI).

    Parameters
    ----------
    model : HubBeamModel
        One (unbatched) model.
    names : sequence of str
        Sensor names (:data:`SENSORS`).

    Returns
    -------
    numpy.ndarray
        ``(n_y, N+1)``: ``y = C q`` [rad, m, 1].
    """
    return np.array([SENSORS[s].row(model) for s in check_sensors(names)]).reshape(-1, model.n_dof)
