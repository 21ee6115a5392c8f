"""Nondimensionalisation used inside the integrators and root finders (DESIGN.md, "Units and scaling").

SI coefficients of the model span 1e-17 (m22) to 1e12 (cubic stiffness). The
integrators work on

* time in units of ``1/omega_1`` (first locked-hub frequency of the plant),
* modal deflections in units of the thickness ``h`` (nonlinearity is O(1) there),
* the hub angle in units of ``h / L`` (the rotation that moves the tip by h),
* energy in units of ``E0 = rho A L omega_1^2 h^2`` and torque in ``E0 L / h``,

so that the nondimensional mass and stiffness matrices are O(1) (for Table 1:
M~ = [[1, 0.569], [0.569, 1.325]], K~_11 = 1). Tolerances of the integrators
are stated in these units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from microbeam.model import HubBeamModel

__all__ = ["Scales"]


@dataclass(frozen=True)
class Scales:
    """Reference scales of one plant (SI).

    Attributes
    ----------
    n_modes : int
        Number of flexible modes.
    length : float
        Deflection unit h [m].
    angle : float
        Angle unit h / L [rad].
    time : float
        Time unit 1 / omega_1 [s].
    energy : float
        Energy unit E0 = rho A L omega_1^2 h^2 [J].
    """

    n_modes: int
    length: float
    angle: float
    time: float
    energy: float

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
        w1 = abs(model.omega1)
        return cls(
            n_modes=model.n_modes,
            length=d.thickness,
            angle=d.thickness / d.length,
            time=1.0 / w1,
            energy=d.beam_mass * w1**2 * d.thickness**2,
        )

    @property
    def torque(self) -> float:
        """Torque unit E0 / angle [N m]."""
        return self.energy / self.angle

    @property
    def coordinates(self) -> np.ndarray:
        """``(N+1,)`` coordinate units S = (h, ..., h, h/L)."""
        return np.array([self.length] * self.n_modes + [self.angle])

    @property
    def state(self) -> np.ndarray:
        """``(2(N+1),)`` state units: coordinates, then velocities (coordinate / time)."""
        s = self.coordinates
        return np.concatenate([s, s / self.time])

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
        return np.diag(self.state / np.sqrt(self.energy))
