"""Prescribed hub motion: :class:`HubProfile` (nondimensional angle, rate and acceleration).

Under a prescribed motion the hub row of the equations of motion is not integrated: the
hub angle and rate follow the profile, the flexible rows solve
``M_ff q_f'' = f_f - M_tf theta''`` and the engines report the hub torque the motion
needs (:func:`microbeam.integrate.rhs.rhs_full_np`). Kinds, with ``W`` the first parameter
and ``T`` the second (nondimensional time and angle units of :class:`microbeam.scaling.Scales`):

* ``"constant-rate"`` (code 1): ``theta = W t``;
* ``"spin-up"`` (code 2): ``theta' = W/T (t - T/(2 pi) sin(2 pi t/T))`` for ``t < T``, then ``W``
  (``theta`` its integral from 0, ``theta'' = W/T (1 - cos(2 pi t/T))`` then 0);
* ``"slew"`` (code 3): rest-to-rest by ``W``: ``theta = W (t/T - sin(2 pi t/T)/(2 pi))`` for
  ``t < T``, then ``W``;
* a user callable ``t -> (theta, theta', theta'')`` (code -1), for the scipy methods only.

The formulas are written once, in :func:`microbeam.integrate.kernel_rhs.hub_motion`, which the
compiled engines compile and :meth:`HubProfile.motion` (the scipy methods, the references)
calls as plain Python.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from microbeam.errors import ParameterError
from microbeam.integrate.kernel_rhs import hub_motion

__all__ = ["PROFILE_KINDS", "HubProfile", "bounded_states"]

#: Profile kinds by name -> the integer code the kernels use.
PROFILE_KINDS: dict[str, int] = {"constant-rate": 1, "spin-up": 2, "slew": 3, "callable": -1}


@dataclass(frozen=True, eq=False)
class HubProfile:
    """A prescribed hub motion (see the module docstring).

    Parameters
    ----------
    kind : str
        One of :data:`PROFILE_KINDS`.
    params : array_like, shape (2,) or (B, 2)
        ``(W, T)``: the rate, final rate or slew angle and the duration (``T`` unused by
        ``"constant-rate"``); a batch gives one row per lane.
    func : callable, optional
        For ``kind="callable"``: ``func(t) -> (theta, theta_dot, theta_ddot)``.
    """

    kind: str
    params: Any = (0.0, 1.0)
    func: Callable[[float], tuple[float, float, float]] | None = None

    def __post_init__(self) -> None:
        if self.kind not in PROFILE_KINDS:
            raise ParameterError(
                f"Unknown hub profile kind {self.kind!r}; valid kinds are {', '.join(PROFILE_KINDS)}."
            )
        if self.kind == "callable":
            if not callable(self.func):
                raise ParameterError(
                    "HubProfile(kind='callable') needs func(t) -> (theta, theta_dot, theta_ddot); "
                    "pass func=..."
                )
            object.__setattr__(self, "params", np.zeros(2))
            return
        p = np.array(self.params, dtype=np.float64)
        if p.shape[-1:] != (2,) or p.ndim not in (1, 2) or not np.all(np.isfinite(p)):
            raise ParameterError(
                f"HubProfile params have shape {p.shape} but (2,) or (B, 2) finite values (W, T) are "
                "required; pass e.g. params=(1.0, 20.0)."
            )
        if self.kind != "constant-rate" and np.any(p[..., 1] <= 0.0):
            raise ParameterError(
                f"HubProfile {self.kind!r} needs a duration T > 0 (params[..., 1]); got {p[..., 1].tolist()}."
            )
        p.setflags(write=False)
        object.__setattr__(self, "params", p)

    @classmethod
    def constant_rate(cls, omega: ArrayLike) -> HubProfile:
        """``theta = omega t``.

        Parameters
        ----------
        omega : float or array_like
            Nondimensional rate (one per lane for a batch).
        """
        w = np.asarray(omega, dtype=float)
        return cls("constant-rate", np.stack([w, np.ones_like(w)], axis=-1))

    @classmethod
    def spin_up(cls, omega: ArrayLike, duration: ArrayLike) -> HubProfile:
        """Smooth spin-up to ``omega`` over ``duration``.

        Parameters
        ----------
        omega, duration : float or array_like
            Final rate and duration (nondimensional).
        """
        return cls("spin-up", np.stack(np.broadcast_arrays(np.asarray(omega, float), duration), axis=-1))

    @classmethod
    def slew(cls, angle: ArrayLike, duration: ArrayLike) -> HubProfile:
        """Rest-to-rest slew by ``angle`` over ``duration``.

        Parameters
        ----------
        angle, duration : float or array_like
            Slew angle and duration (nondimensional).
        """
        return cls("slew", np.stack(np.broadcast_arrays(np.asarray(angle, float), duration), axis=-1))

    @classmethod
    def from_callable(cls, func: Callable[[float], tuple[float, float, float]]) -> HubProfile:
        """A user profile (scipy methods only).

        Parameters
        ----------
        func : callable
            ``func(t) -> (theta, theta_dot, theta_ddot)`` at nondimensional time ``t``.
        """
        return cls("callable", func=func)

    @property
    def code(self) -> int:
        """The integer code of the kernels (-1 for a callable)."""
        return PROFILE_KINDS[self.kind]

    @property
    def compiled(self) -> bool:
        """Whether the compiled engines can evaluate it (every kind but a callable)."""
        return self.kind != "callable"

    def lane(self, i: int) -> HubProfile:
        """The profile of lane ``i`` of a batch (itself when shared).

        Parameters
        ----------
        i : int
            Lane index.
        """
        if self.kind == "callable" or np.ndim(self.params) == 1:
            return self
        return HubProfile(self.kind, self.params[i], self.func)

    def take(self, index: np.ndarray) -> HubProfile:
        """The lanes ``index`` of a batch (itself when shared).

        Parameters
        ----------
        index : numpy.ndarray
            Lane indices.
        """
        if self.kind == "callable" or np.ndim(self.params) == 1:
            return self
        return HubProfile(self.kind, self.params[np.asarray(index, dtype=np.int64)], self.func)

    def motion(self, t: float) -> tuple[float, float, float]:
        """``(theta, theta_dot, theta_ddot)`` at nondimensional time ``t``.

        Parameters
        ----------
        t : float
            Nondimensional time.

        Returns
        -------
        tuple of float
            Angle, rate and acceleration (nondimensional).
        """
        if self.kind == "callable":
            th, thd, thdd = self.func(t)
            return float(th), float(thd), float(thdd)
        if np.ndim(self.params) != 1:
            raise ParameterError("motion() needs one profile; take a lane with profile.lane(i).")
        th, thd, thdd = hub_motion(self.code, self.params, float(t))  # the compiled kernels' formulas
        return float(th), float(thd), float(thdd)


def bounded_states(n: int, profile: HubProfile | None) -> np.ndarray:
    """``(2n,)`` mask of the states the divergence bound applies to.

    Every state but the angle and rate of a prescribed hub: they are inputs, and a spinning hub's
    angle grows without bound by design (the compiled engines skip the same two entries).

    Parameters
    ----------
    n : int
        Coordinates (modes + hub).
    profile : HubProfile or None
        The system's prescribed hub motion.

    Returns
    -------
    numpy.ndarray
        Boolean mask over ``[q, v]``.
    """
    mask = np.ones(2 * n, dtype=bool)
    mask[[n - 1, 2 * n - 1]] = profile is None
    return mask
