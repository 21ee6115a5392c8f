"""The common form of every feedback law of the package, in plant coordinates (SI).

Every controller of :mod:`microbeam.control` (controlled Lagrangian, PD, LQR)
reduces on a given plant to

    tau = kq . (q - q_ref) + kv . qdot + kc (cm . q)^3 + kcubic(q, q, q) + tau0,

a linear state feedback plus the cubic term of the shaped potential (eq. 19), and, for the
N-mode controlled Lagrangian (:mod:`microbeam.control.nmode.law`), an optional general cubic
form ``kcubic(q, q, q) = sum kcubic[r, s, t] q_r q_s q_t`` (the root-moment feedback
``u^T g_f(q_f)``, docs/nmode.md). The integrators compile the first form; a general cubic
term is folded into the hub row of the closed loop's cubic tensor by
:func:`microbeam.closed_loop.nondim_system`, so any controller runs on any plant. The
gains may carry leading batch axes (a batch of controllers), which broadcast with the
states and with a batch of plants.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from microbeam.errors import ParameterError

__all__ = ["FeedbackLaw", "embed_coordinates"]


def _vec(name: str, value, n: int) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim == 0 or a.shape[-1] != n:
        raise ParameterError(f"FeedbackLaw.{name} has shape {a.shape}; expected ({n},) or (..., {n}).")
    if not np.all(np.isfinite(a)):
        raise ParameterError(f"FeedbackLaw.{name} = {a!r} has non-finite entries.")
    a.setflags(write=False)
    return a


def _dot(x: np.ndarray, k: np.ndarray) -> np.ndarray:
    """``sum_i x[..., i] k[..., i]``: a matrix-vector product for one law, broadcast for a batch."""
    return x @ k if k.ndim == 1 else np.einsum("...i,...i->...", x, k)


@dataclass(frozen=True, eq=False)
class FeedbackLaw:
    """Polynomial state feedback in plant coordinates (SI).

    Attributes
    ----------
    kq : numpy.ndarray
        ``(..., n)`` position gains [N m/m, N m/rad].
    kv : numpy.ndarray
        ``(..., n)`` velocity gains [N m s/m, N m s/rad].
    q_ref : numpy.ndarray
        ``(..., n)`` set point [m, rad] (zero deflection, target hub angle).
    cm : numpy.ndarray
        ``(..., n)`` selector of the coordinate in the cubic term [-].
    kc : float or numpy.ndarray
        Cubic gain [N m / m^3].
    tau0 : float or numpy.ndarray
        Constant torque [N m].
    kcubic : numpy.ndarray or None
        ``(..., n, n, n)`` symmetric general cubic form in ``q`` [N m / m^3]; None (default)
        when the law has none.
    """

    kq: np.ndarray
    kv: np.ndarray
    q_ref: np.ndarray
    cm: np.ndarray
    kc: Any = 0.0
    tau0: Any = 0.0
    kcubic: Any = None

    def __post_init__(self) -> None:
        n = np.shape(self.kq)[-1] if np.ndim(self.kq) else np.size(self.kq)
        for name in ("kq", "kv", "q_ref", "cm"):
            object.__setattr__(self, name, _vec(name, getattr(self, name), n))
        for name in ("kc", "tau0"):
            v = np.array(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(v)):
                raise ParameterError(f"FeedbackLaw.{name} = {getattr(self, name)!r} is not finite.")
            if v.ndim:
                v.setflags(write=False)
            object.__setattr__(self, name, float(v) if v.ndim == 0 else v)
        if self.kcubic is not None:
            kc3 = np.array(self.kcubic, dtype=float)
            if kc3.ndim < 3 or kc3.shape[-3:] != (n, n, n):
                raise ParameterError(
                    f"FeedbackLaw.kcubic has shape {kc3.shape}; expected ({n}, {n}, {n}) or "
                    f"(..., {n}, {n}, {n})."
                )
            if not np.all(np.isfinite(kc3)):
                raise ParameterError("FeedbackLaw.kcubic has non-finite entries; give finite coefficients.")
            kc3.setflags(write=False)
            object.__setattr__(self, "kcubic", kc3)

    @property
    def n_dof(self) -> int:
        """Number of plant coordinates."""
        return int(self.kq.shape[-1])

    def torque(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Hub torque tau [N m] at states ``(..., n)`` (vectorised).

        Parameters
        ----------
        q : array_like
            ``(..., n)`` plant coordinates [m, rad].
        qdot : array_like
            ``(..., n)`` velocities.

        Returns
        -------
        numpy.ndarray
            The torque, shape ``(...)``.
        """
        q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        tau = (_dot(q - self.q_ref, self.kq) + _dot(qdot, self.kv)
               + self.kc * _dot(q, self.cm) ** 3 + self.tau0)
        if self.kcubic is not None:
            tau = tau + np.einsum("...rst,...r,...s,...t->...", self.kcubic, q, q, q)
        return tau


def embed_coordinates(n_design_modes: int, n_plant_modes: int) -> np.ndarray:
    """Matrix mapping plant coordinates to the coordinates a controller was designed on.

    The controller measures the first ``n_design_modes`` modal coordinates of
    the plant (a modal filter) and the hub angle; higher plant modes are not
    seen (spillover).

    Parameters
    ----------
    n_design_modes : int
        Modes of the design model.
    n_plant_modes : int
        Modes of the plant, >= ``n_design_modes``.

    Returns
    -------
    numpy.ndarray
        ``(n_design_modes + 1, n_plant_modes + 1)`` selection matrix P with
        ``q_design = P q_plant``.
    """
    if n_plant_modes < n_design_modes:
        raise ParameterError(
            f"The plant has {n_plant_modes} mode(s) but the controller was designed on "
            f"{n_design_modes}; simulate a plant with at least {n_design_modes} modes."
        )
    p = np.zeros((n_design_modes + 1, n_plant_modes + 1))
    p[:n_design_modes, :n_design_modes] = np.eye(n_design_modes)
    p[-1, -1] = 1.0
    return p
