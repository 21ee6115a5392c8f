"""Nondimensionalisation used inside the integrators and root finders (docs/architecture.md, "Units").

SI coefficients of the model span 1e-17 (m22) to 1e12 (cubic stiffness). The
integrators work on

* time in units of ``1/omega_1`` (first locked-hub frequency of the plant),
* modal deflections in units of the thickness ``h`` (nonlinearity is O(1) there),
* the hub angle in units of ``h / L`` (the rotation that moves the tip by h),
* energy in units of ``E0 = rho A L omega_1^2 h^2`` and torque in ``E0 L / h``,

so that the nondimensional mass and stiffness matrices are O(1) (for Table 1:
M~ = [[1, 0.569], [0.569, 1.325]], K~_11 = 1). Tolerances of the integrators
are stated in these units. For a batch of models every scale is an array over the
batch (:attr:`HubBeamModel.batch_shape`) and the conversions broadcast.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from microbeam.model.assembly import HubBeamModel

__all__ = ["Scales"]


@dataclass(frozen=True)
class Scales:
    """Reference scales of one plant (SI).

    Attributes
    ----------
    n_modes : int
        Number of flexible modes.
    length : float or numpy.ndarray
        Deflection unit h [m].
    angle : float or numpy.ndarray
        Angle unit h / L [rad].
    time : float or numpy.ndarray
        Time unit 1 / omega_1 [s].
    energy : float or numpy.ndarray
        Energy unit E0 = rho A L omega_1^2 h^2 [J].
    """

    n_modes: int
    length: Any
    angle: Any
    time: Any
    energy: Any

    @classmethod
    def from_model(cls, model: HubBeamModel) -> Scales:
        """Scales of a model (plant), see the module docstring.

        Parameters
        ----------
        model : HubBeamModel
            The plant model.

        Returns
        -------
        Scales
            Its reference scales.
        """
        d = model.device
        w1 = np.abs(model.omega1)
        bs = model.batch_shape

        def batch(x):
            return np.broadcast_to(x, bs).copy() if bs else float(x)

        return cls(
            n_modes=model.n_modes,
            length=batch(d.thickness),
            angle=batch(d.thickness / d.length),
            time=batch(1.0 / w1),
            energy=batch(d.beam_mass * w1**2 * d.thickness**2),
        )

    @property
    def torque(self) -> float:
        """Torque unit E0 / angle [N m]."""
        return self.energy / self.angle

    @property
    def coordinates(self) -> np.ndarray:
        """``(..., N+1)`` coordinate units S = (h, ..., h, h/L)."""
        h, a = np.asarray(self.length, dtype=float), np.asarray(self.angle, dtype=float)
        shape = np.broadcast_shapes(h.shape, a.shape)
        out = np.empty((*shape, self.n_modes + 1))
        out[..., :-1] = h[..., None]
        out[..., -1] = a
        return out

    @property
    def state(self) -> np.ndarray:
        """``(..., 2(N+1))`` state units: coordinates, then velocities (coordinate / time)."""
        s = self.coordinates
        return np.concatenate([s, s / np.asarray(self.time, dtype=float)[..., None]], axis=-1)

    def to_nondim(self, x: np.ndarray) -> np.ndarray:
        """SI state(s) to nondimensional.

        Parameters
        ----------
        x : array_like
            ``(..., 2n)`` SI states.

        Returns
        -------
        numpy.ndarray
            Nondimensional states.
        """
        return np.asarray(x, dtype=float) / self.state

    def to_si(self, y: np.ndarray) -> np.ndarray:
        """Nondimensional state(s) to SI.

        Parameters
        ----------
        y : array_like
            ``(..., 2n)`` nondimensional states.

        Returns
        -------
        numpy.ndarray
            SI states.
        """
        return np.asarray(y, dtype=float) * self.state

    def hessian_scaling(self, model: HubBeamModel) -> np.ndarray:
        """Diagonal T such that ``T H T`` is the nondimensional Hessian of an SI energy H.

        Parameters
        ----------
        model : HubBeamModel
            The model whose state units apply.

        Returns
        -------
        numpy.ndarray
            ``(2n, 2n)`` diagonal matrix.
        """
        d = self.state / np.sqrt(np.asarray(self.energy, dtype=float))[..., None]
        return d[..., :, None] * np.eye(d.shape[-1])
