"""The step-size controller of the adaptive engines, as an object (not module globals).

:class:`PIController` holds the constants of the proportional-integral step-size control
(Gustafsson; Hairer & Wanner, *Solving ODEs II*, Sec. IV.2) used by every adaptive
Runge–Kutta kernel of :mod:`microbeam.integrate`. The compiled kernels receive the
constants as one float64 array (:meth:`PIController.as_array`), so changing a constant
never needs a recompilation and no compiled file depends on a constant of another file.

After an accepted step with error norm ``err`` (previous accepted: ``err_prev``)::

    factor = safety * err**(-alpha) * err_prev**beta,  clipped to [min_factor, max_factor],
             and to <= 1 right after a rejection;

after a rejected step ``factor = max(min_factor, safety * err**(-1/(q+1)))`` with ``q`` the
order of the error estimator. ``err_prev`` is floored at ``err_prev_floor`` (and equals it
before the first step), as in Hairer's DOPRI5. A step that would end within
``(stretch - 1) h`` of ``t_end`` is stretched to land on it, and the run stops with
``STEP_UNDERFLOW`` when ``h < underflow * max(1, |t|)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np
from numba.extending import register_jitable

from microbeam.errors import ParameterError

__all__ = ["CONTROLLER_FIELDS", "PIController"]  # and the compiled actions accept_factor, ... below


@dataclass(frozen=True)
class PIController:
    """Constants of the PI step-size controller (see the module docstring).

    Parameters
    ----------
    safety : float
        Safety factor, in (0, 1].
    min_factor, max_factor : float
        Smallest and largest step-size factor of one control action (0 < min < 1 < max).
    alpha : float
        Exponent of the current error (Hairer's DOPRI5: ``0.2 - 0.75 beta`` = 0.17).
    beta : float
        Exponent of the previous error (Hairer's default 0.04; 0 gives an I controller).
    reject_exponent : float
        Exponent of the error after a rejection, ``1 / (q + 1)`` (q = 4 for DOPRI5).
    err_prev_floor : float
        Floor of the remembered error norm.
    underflow : float
        Relative step size below which a run stops with ``STEP_UNDERFLOW``.
    stretch : float
        A step ending within ``(stretch - 1) h`` of ``t_end`` is stretched to it (>= 1).
    """

    safety: float = 0.9
    min_factor: float = 0.2
    max_factor: float = 10.0
    alpha: float = 0.17
    beta: float = 0.04
    reject_exponent: float = 0.2
    err_prev_floor: float = 1e-4
    underflow: float = 1e-14
    stretch: float = 1.01

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ParameterError(f"PIController.{f.name} = {v!r} must be a finite number.")
            object.__setattr__(self, f.name, float(v))
        if not 0.0 < self.safety <= 1.0:
            raise ParameterError(f"PIController.safety = {self.safety!r} must lie in (0, 1], e.g. 0.9.")
        if not 0.0 < self.min_factor < 1.0 < self.max_factor:
            raise ParameterError(
                f"PIController needs 0 < min_factor < 1 < max_factor; got min_factor = "
                f"{self.min_factor!r}, max_factor = {self.max_factor!r} (e.g. 0.2 and 10)."
            )
        for name in ("alpha", "reject_exponent", "err_prev_floor", "underflow"):
            if getattr(self, name) <= 0.0:
                raise ParameterError(f"PIController.{name} = {getattr(self, name)!r} must be > 0.")
        if self.beta < 0.0:
            raise ParameterError(f"PIController.beta = {self.beta!r} must be >= 0 (0: I controller).")
        if self.stretch < 1.0:
            raise ParameterError(f"PIController.stretch = {self.stretch!r} must be >= 1 (1: no stretching).")

    def as_array(self) -> np.ndarray:
        """The constants in the order of :data:`CONTROLLER_FIELDS`, for the compiled kernels (read-only)."""
        return _as_array(self)

    def to_dict(self) -> dict[str, float]:
        """Plain dict of the constants (for dataset attributes)."""
        return {name: getattr(self, name) for name in CONTROLLER_FIELDS}


#: Field order of :meth:`PIController.as_array` (index 0 = safety, ...), read by the kernels.
CONTROLLER_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(PIController))


@lru_cache(maxsize=64)
def _as_array(c: PIController) -> np.ndarray:
    """:meth:`PIController.as_array`, built once per controller (controllers are frozen)."""
    out = np.array([getattr(c, name) for name in CONTROLLER_FIELDS], dtype=np.float64)
    out.setflags(write=False)
    return out


# ------------------------------------------------------------------------------------------
# the controller's actions, compiled into every adaptive kernel (CPU and CUDA); ``c`` = as_array()
# ------------------------------------------------------------------------------------------


@register_jitable
def accept_factor(err, err_prev, rejected_before, c):  # pragma: no cover - compiled
    """Step-size factor after an accepted step (PI controller); ``c`` = :meth:`PIController.as_array`."""
    if err == 0.0:
        factor = c[2]
    else:
        # = safety * err**(-alpha) * err_prev**beta with one exp and two logs (cheaper than two pows);
        # beta = 0 (DOP853's I controller) drops the term 0 * log(err_prev) = 0: the same bits
        lg = -c[3] * math.log(err)
        if c[4] != 0.0:
            lg = c[4] * math.log(err_prev) + lg
        factor = c[0] * math.exp(lg)
        factor = min(c[2], max(c[1], factor))
    if rejected_before:
        factor = min(1.0, factor)
    return factor


@register_jitable
def reject_factor(err, c):  # pragma: no cover - compiled
    """Step-size factor after a rejected step (I controller)."""
    return max(c[1], c[0] * err ** (-c[5]))


@register_jitable
def initial_step_trial(d0, d1, t_end):  # pragma: no cover - compiled
    """First trial step of Hairer's algorithm (``h0`` of scipy's ``select_initial_step``)."""
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    return min(h0, t_end)


@register_jitable
def initial_step(h0, d1, d2, t_end, order):  # pragma: no cover - compiled
    """Initial step of Hairer's algorithm from two derivative estimates (``order``: estimator's + 1)."""
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / order)
    return min(100.0 * h0, h1, t_end)
