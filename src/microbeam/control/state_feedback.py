"""A general static state feedback ``tau = kq.(q - q_ref) + kv.qdot`` (the robust design's law).

The package's controllers are static state feedback laws (eq. 15 linearised, LQR, PD). A design
found by a minimax search over the gains themselves (:mod:`microbeam.control.robust`) needs a
controller that carries arbitrary gains: :class:`StateFeedback`, with the interface of the other
baselines (``tau``, ``energy``, ``feedback_law``, ``describe``), so it is simulated, linearised,
sampled and certified on any plant by the same code as every other design. Its ``energy`` is the
quadratic Lyapunov function ``x~^T P x~ E0`` of the nominal design model's continuous closed loop
(``A^T P + P A = -I``, nondimensional units of :class:`~microbeam.scaling.Scales`); where that
loop is unstable ``P`` is not positive definite and the energy is only a quadratic form.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from microbeam.control.baselines import LinearBaseline
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel

__all__ = ["StateFeedback"]


@dataclass(frozen=True, eq=False)
class StateFeedback(LinearBaseline):
    """Static state feedback with given SI gains on the design model's coordinates.

    Attributes
    ----------
    model : HubBeamModel
        Design model (N modes and the hub: ``n = N + 1`` coordinates).
    kq : numpy.ndarray
        ``(n,)`` position gains [N m per unit of each coordinate: N m/m, N m/rad].
    kv : numpy.ndarray
        ``(n,)`` velocity gains [N m s per unit].
    label : str
        Name of the design (its ``name``).
    target_angle : float
        Set point [rad].
    """

    model: HubBeamModel
    kq: np.ndarray
    kv: np.ndarray
    label: str = "state-feedback"
    target_angle: float = 0.0
    name: str = field(default="state-feedback", init=False)

    def __post_init__(self) -> None:
        n = self.model.n_dof
        for key in ("kq", "kv"):
            v = np.array(getattr(self, key), dtype=float).reshape(-1)
            if v.shape != (n,) or not np.all(np.isfinite(v)):
                raise ParameterError(f"{key} = {v.tolist()} must be {n} finite gains (one per coordinate "
                                     f"of the {self.model.n_modes}-mode design model).")
            v.setflags(write=False)
            object.__setattr__(self, key, v)
        object.__setattr__(self, "name", str(self.label))

    def _design_gains(self) -> tuple[np.ndarray, np.ndarray]:
        return self.kq, self.kv

    @cached_property
    def _lyapunov(self) -> np.ndarray:
        from scipy.linalg import solve_continuous_lyapunov

        from microbeam.closed_loop import linearize
        from microbeam.model.plant import Plant

        a = np.asarray(linearize(Plant.from_model(self.model), self).state_matrix_nondim)
        return solve_continuous_lyapunov(a.T, -np.eye(a.shape[0]))

    @filldoc
    def energy(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Quadratic Lyapunov function ``x~^T P x~ E0`` [J] of the nominal closed loop (module docstring).

        {section_state_model}

        Returns
        -------
        numpy.ndarray
            The energy.
        """
        sc, y = self._error_state(q, qdot)
        p = self._lyapunov
        return sc.energy * np.einsum("...i,ij,...j->...", y, p, y)

    @filldoc
    def energy_gradient(self, q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gradient of :meth:`energy` with respect to ``(q, qdot)`` (SI).

        {section_state_model}

        {section_returns_gradient}
        """
        sc, y = self._error_state(q, qdot)
        p = self._lyapunov
        g = sc.energy * (y @ (p + p.T)) / sc.state
        n = self.model.n_dof
        return g[..., :n], g[..., n:]

    def describe(self) -> dict:
        """JSON-friendly description."""
        return {"controller": "state-feedback", "name": self.name,
                "gains_si": {"kq": self.kq.tolist(), "kv": self.kv.tolist()},
                "target_angle_rad": self.target_angle}
