"""Solver options: one object, one set of defaults, one validator (scipy's ``_ivp/common.py`` is the model).

Every entry point that integrates -- :func:`microbeam.simulate.simulate`, the engines
:func:`~microbeam.integrate.integrate_dopri5` and :func:`~microbeam.integrate.integrate_batch`,
sweeps, spillover runs -- takes a :class:`SolverOptions` (or keyword overrides of it)
and nothing else, so a tolerance, a step budget or a divergence bound means the same
everywhere. Tolerances and the bound are in the nondimensional units of
:class:`microbeam.scaling.Scales` (time ``1/omega_1``, deflection ``h``, angle ``h/L``).

The helpers :func:`check_t_end` and :func:`check_times` validate the time arguments of
both engines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from microbeam.errors import ParameterError
from microbeam.integrate.rk_methods import RK_METHODS
from microbeam.integrate.stepsize import PIController

__all__ = ["DEFAULT_METHOD", "DEFAULT_OPTIONS", "METHOD_NAMES", "SolverOptions", "check_t_end", "check_times"]

#: Integration methods, by name: the compiled engines (:data:`~microbeam.integrate.rk_methods.RK_METHODS`)
#: and the scipy references (:mod:`microbeam.integrate.methods` implements them).
METHOD_NAMES: tuple[str, ...] = (*RK_METHODS, "scipy-DOP853", "scipy-RK45", "scipy-Radau", "scipy-LSODA")
#: The method of :data:`DEFAULT_OPTIONS`: Dormand–Prince 8(5,3), chosen by measured work at the
#: default tolerances (rtol 1e-8, atol 1e-10): on the Fig. 3 closed loop it needs 1,358
#: right-hand-side evaluations where DOPRI5 needs 4,298, for a 2.2x smaller error, and at N = 8
#: modes as many evaluations (80,330 vs 78,260) for a 4.6x smaller error (docs/benchmarks.md).
DEFAULT_METHOD = "dop853"


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise ParameterError(f"{name} = {value!r} is a boolean; pass a number.")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number; pass a float.") from None


@dataclass(frozen=True)
class SolverOptions:
    """How to integrate (validated at construction; see the module docstring).

    Parameters
    ----------
    method : str
        One of :data:`METHOD_NAMES` (default :data:`DEFAULT_METHOD`): ``"dopri5"`` and
        ``"dop853"`` are compiled, the ``"scipy-*"`` ones step :mod:`scipy.integrate`.
    rtol : float
        Relative tolerance, within ``[1e-14, 1e-1]``.
    atol : float
        Absolute tolerance, ``> 0`` (nondimensional state units).
    max_steps : int
        Budget of step attempts (accepted plus rejected) per trajectory, ``>= 1``.
    bound : float
        Divergence bound: a run stops with ``DIVERGED`` after an accepted step with
        ``max |y_i| > bound`` (nondimensional; ``inf`` disables the test). The default 1e3
        is a deflection of 1000 thicknesses (6 beam lengths for Table 1), far outside
        the model's validity, so growth is reported before the cubic stiffness makes the
        equations stiff.
    controller : PIController, optional
        Step-size controller constants; None (default) takes the method's own
        (:attr:`step_controller`).
    """

    method: str = DEFAULT_METHOD
    rtol: float = 1e-8
    atol: float = 1e-10
    max_steps: int = 1_000_000
    bound: float = 1e3
    controller: PIController | None = None

    def __post_init__(self) -> None:
        if self.method not in METHOD_NAMES:
            raise ParameterError(
                f"Unknown method {self.method!r}; valid methods are {', '.join(METHOD_NAMES)}."
            )
        rtol, atol = _number("rtol", self.rtol), _number("atol", self.atol)
        if not 1e-14 <= rtol <= 1e-1:
            raise ParameterError(
                f"rtol = {self.rtol!r} is outside [1e-14, 1e-1]; pass a relative tolerance in that "
                "range (double precision cannot deliver less than 1e-14)."
            )
        if not (atol > 0.0 and math.isfinite(atol)):
            raise ParameterError(
                f"atol = {self.atol!r} must be finite and > 0; pass a positive absolute tolerance "
                "such as 1e-10 (nondimensional state units)."
            )
        ms = self.max_steps
        if isinstance(ms, bool) or not isinstance(ms, int | np.integer) or ms < 1:
            raise ParameterError(f"max_steps = {ms!r} must be an integer >= 1; pass e.g. 1_000_000.")
        bound = _number("bound", self.bound)
        if not bound > 0.0:
            raise ParameterError(
                f"bound = {self.bound!r} must be > 0 (it caps max |y_i| of the nondimensional "
                "state); pass e.g. 1e3, or inf to disable the divergence test."
            )
        if self.controller is not None and not isinstance(self.controller, PIController):
            raise ParameterError(
                f"controller = {self.controller!r} must be a PIController, e.g. PIController(beta=0.04)."
            )
        object.__setattr__(self, "rtol", rtol)
        object.__setattr__(self, "atol", atol)
        object.__setattr__(self, "max_steps", int(ms))
        object.__setattr__(self, "bound", bound)

    @property
    def compiled(self) -> bool:
        """Whether the method is one of the compiled engines."""
        return self.method in RK_METHODS

    def kernel_scalars(self, *extra: float) -> np.ndarray:
        """``[rtol, atol, max_steps, bound, *extra]``: the scalars the compiled kernels read.

        Parameters
        ----------
        *extra : float
            Kernel-specific scalars appended after the four options.

        Returns
        -------
        numpy.ndarray
            The float64 array passed to the scalar, batched and GPU kernels.
        """
        return np.array([self.rtol, self.atol, self.max_steps, self.bound, *extra], dtype=float)

    @property
    def step_controller(self) -> PIController:
        """The controller the engines use: :attr:`controller`, or the method's default."""
        if self.controller is not None:
            return self.controller
        return RK_METHODS[self.method].controller if self.compiled else PIController()

    def replace(self, **changes: Any) -> SolverOptions:
        """Copy with some options changed (validated again); ``None`` values are ignored.

        Parameters
        ----------
        **changes
            Option names and values.

        Returns
        -------
        SolverOptions
            The new options.
        """
        unknown = sorted(set(changes) - set(self.__dataclass_fields__))
        if unknown:
            raise ParameterError(
                f"Unknown solver option(s) {unknown}; valid options are "
                f"{', '.join(self.__dataclass_fields__)}."
            )
        given = {k: v for k, v in changes.items() if v is not None}
        return replace(self, **given) if given else self

    @classmethod
    def resolve(cls, options: SolverOptions | None = None, **overrides: Any) -> SolverOptions:
        """``options`` (default :data:`DEFAULT_OPTIONS`) with the non-``None`` ``overrides`` applied.

        Parameters
        ----------
        options : SolverOptions, optional
            Base options.
        **overrides
            Keyword overrides, e.g. ``rtol=1e-10``; ``None`` keeps the base value.

        Returns
        -------
        SolverOptions
            The resolved options.
        """
        if options is not None and not isinstance(options, SolverOptions):
            raise ParameterError(
                f"options must be a SolverOptions, got {type(options).__name__}; e.g. "
                "SolverOptions(rtol=1e-10)."
            )
        base = options or DEFAULT_OPTIONS
        given = tuple((k, type(v), v) for k, v in sorted(overrides.items()) if v is not None)
        if not given:
            return base
        try:
            return _resolved(base, given)  # the options are frozen: validate a combination once
        except TypeError:  # an unhashable override value: validate it every time
            return base.replace(**{k: v for k, _, v in given})

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict (dataset attributes, store metadata)."""
        return {"method": self.method, "rtol": self.rtol, "atol": self.atol,
                "max_steps": self.max_steps, "bound": self.bound,
                "controller": self.step_controller.to_dict()}


#: The defaults of every integration in the package.
DEFAULT_OPTIONS = SolverOptions()


@lru_cache(maxsize=256)
def _resolved(base: SolverOptions, given: tuple) -> SolverOptions:
    """``base`` with the ``(name, type, value)`` overrides ``given``, cached (front ends resolve the same
    options on every call; the type is in the key so that ``True`` is not taken for ``1``)."""
    return base.replace(**{k: v for k, _, v in given})


def check_t_end(t_end: Any, name: str = "t_end") -> float:
    """Validate an end time (finite and > 0).

    Parameters
    ----------
    t_end : float
        The end time.
    name : str
        Its name in messages.

    Returns
    -------
    float
        ``t_end`` as a float.
    """
    t = _number(name, t_end)
    if not (t > 0.0 and math.isfinite(t)):
        raise ParameterError(f"{name} = {t_end!r} must be finite and > 0; pass a positive end time.")
    return t


def check_times(name: str, times: ArrayLike, t_max: float, t_max_name: str) -> np.ndarray:
    """Validate a sorted 1-D grid of output times within ``[0, t_max]``.

    Parameters
    ----------
    name : str
        Name of the grid in messages.
    times : array_like
        The grid.
    t_max : float
        Largest allowed time.
    t_max_name : str
        Name of ``t_max`` in messages.

    Returns
    -------
    numpy.ndarray
        The grid as a float64 array.
    """
    arr = np.array(times, dtype=np.float64, ndmin=1)
    if arr.ndim != 1:
        raise ParameterError(
            f"{name} has shape {arr.shape} but a 1-D array of times is required; pass a flat sequence."
        )
    if not np.isfinite(arr).all():
        raise ParameterError(f"{name} contains non-finite times; pass finite times.")
    if arr.size > 1 and (arr[1:] < arr[:-1]).any():
        k = int(np.argmax(arr[1:] < arr[:-1]))
        raise ParameterError(
            f"{name} must be sorted in non-decreasing order (found {name}[{k + 1}] = "
            f"{arr[k + 1]:g} < {name}[{k}] = {arr[k]:g}); sort it with np.sort."
        )
    if arr.size and (arr[0] < 0.0 or arr[-1] > t_max):
        raise ParameterError(
            f"{name} must lie within [0, {t_max_name} = {t_max:g}] (found values from "
            f"{arr[0]:g} to {arr[-1]:g}); drop the points outside or change {t_max_name}."
        )
    return arr
