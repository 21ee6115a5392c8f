"""One trajectory with a compiled engine: :func:`integrate_rk` (any compiled method), :class:`EngineResult`.

:func:`integrate_dopri5` and :func:`integrate_dop853` are :func:`integrate_rk` with the method
fixed. The kernel is :mod:`microbeam.integrate.scalar_kernel`; the methods are data
(:data:`~microbeam.integrate.rk_methods.RK_METHODS`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from microbeam.errors import IntegrationError, ParameterError
from microbeam.integrate.kernel_rhs import VARIANTS
from microbeam.integrate.options import SolverOptions, check_t_end, check_times
from microbeam.integrate.profile import bounded_states
from microbeam.integrate.rk_codegen import METHOD_MARKERS
from microbeam.integrate.rk_methods import RK_METHODS
from microbeam.integrate.scalar_kernel import eval_states, scalar_kernel
from microbeam.integrate.status import Status
from microbeam.integrate.system import PolySystem
from microbeam.integrate.system_pack import KernelSystem

__all__ = ["EngineResult", "integrate_dop853", "integrate_dopri5", "integrate_rk", "single_pack",
           "state_derivatives", "variant"]


@dataclass(frozen=True, eq=False)
class EngineResult:
    """Result of :func:`integrate_dopri5`.

    Attributes
    ----------
    t_save : ndarray, shape (m,)
        Requested output times (nondimensional).
    y_save : ndarray, shape (m, 2n)
        States at ``t_save`` (dense output); rows ``n_valid:`` are NaN.
    status : Status
        Outcome code.
    message : str
        A sentence saying what happened and what to do about it.
    n_valid : int
        Number of filled rows of ``y_save`` (all of them when ``status`` is SUCCESS).
    t_final : float
        Time of the last accepted step (``t_end`` on success).
    y_final : ndarray, shape (2n,)
        State at ``t_final``.
    n_accepted, n_rejected : int
        Numbers of accepted and rejected steps.
    n_fev : int
        Number of right-hand-side evaluations.
    peaks : ndarray, shape (4,), optional
        The compiled engines' summaries over the accepted steps: peaks of ``|q_0|``,
        ``|tip @ q|`` and ``|tau|``, and the last time ``|q_{n-1} - qref_{n-1}| > band``.
    """

    t_save: np.ndarray
    y_save: np.ndarray
    status: Status
    message: str
    n_valid: int
    t_final: float
    y_final: np.ndarray
    n_accepted: int
    n_rejected: int
    n_fev: int
    peaks: np.ndarray | None = None

    @property
    def success(self) -> bool:
        """Whether ``t_end`` was reached."""
        return self.status == Status.SUCCESS

    def raise_for_status(self) -> EngineResult:
        """Return ``self`` on success, raise :class:`IntegrationError` otherwise.

        Returns
        -------
        EngineResult
            ``self``.

        Raises
        ------
        IntegrationError
            With :attr:`message`, when :attr:`status` is not SUCCESS.
        """
        if self.status != Status.SUCCESS:
            raise IntegrationError(self.message)
        return self


def check_initial_states(y0: ArrayLike, batch: int | None, m: int) -> np.ndarray:
    """Validate initial states: one state of length ``m``, or ``(batch, m)`` (``batch`` given).

    Parameters
    ----------
    y0 : array_like
        Initial state(s) ``[q, v]``.
    batch : int or None
        Number of lanes (None: one trajectory).
    m : int
        State size ``2n``.

    Returns
    -------
    numpy.ndarray
        A C-contiguous float64 copy, ``(m,)`` or ``(batch, m)``.
    """
    arr = np.array(y0, dtype=np.float64, ndmin=1)
    if batch is None:
        if arr.shape != (m,):
            raise ParameterError(
                f"y0 has shape {arr.shape} but the system has 2n = {m} states; pass the "
                f"initial state [q, v] as a vector of length {m}."
            )
        if not np.isfinite(arr).all():
            raise ParameterError(
                f"y0 = {arr.tolist()} contains non-finite entries; pass a finite initial state."
            )
        return arr
    if arr.shape == (m,):
        arr = np.broadcast_to(arr, (batch, m))
    if arr.shape != (batch, m):
        raise ParameterError(
            f"y0 has shape {arr.shape} but ({batch}, {m}) is required (B lanes of 2n "
            f"states); pass one initial state [q, v] per lane, or one shared state of length {m}."
        )
    arr = np.array(arr, dtype=np.float64, order="C", copy=True)
    if not np.all(np.isfinite(arr)):
        k = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise ParameterError(f"y0 contains a non-finite entry in lane {k}; pass finite initial states.")
    return arr


def single_pack(system: PolySystem) -> KernelSystem:
    """The packed arrays of an unbatched system as 1-D rows (the scalar and GPU kernels' ``P``).

    Parameters
    ----------
    system : PolySystem
        One system.

    Returns
    -------
    KernelSystem
        ``(ints, Minv, K, lin, cmat, monos, pairs, inert, prof)`` (1-D arrays).
    """
    return KernelSystem(*(a[0] if a.ndim == 2 else a for a in system.packed))


def variant(system: PolySystem) -> np.integer:
    """The right-hand-side variant marker of the scalar and GPU kernels for ``system``.

    Parameters
    ----------
    system : PolySystem
        The system.

    Returns
    -------
    numpy.integer
        :data:`~microbeam.integrate.kernel_rhs.VARIANTS` ``"two"`` (constant mass, one mode, undamped),
        ``"lanes"`` (constant mass) or ``"any"``.
    """
    if not system.constant_mass:
        return VARIANTS["any"]
    return VARIANTS["two"] if system.n == 2 and system.D is None else VARIANTS["lanes"]


def state_derivatives(system: PolySystem, t: ArrayLike, Y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``y' = f(t, y)`` and the torque at many states of one system (compiled; numpy for a callable profile).

    Parameters
    ----------
    system : PolySystem
        One system.
    t : array_like, shape (k,)
        Nondimensional times.
    Y : array_like, shape (k, 2n)
        States ``[q, v]``.

    Returns
    -------
    ydot : numpy.ndarray
        ``(k, 2n)`` derivatives with respect to nondimensional time.
    tau : numpy.ndarray
        ``(k,)`` torques (feedback, or the one a prescribed hub motion needs).
    """
    Y = np.ascontiguousarray(Y, dtype=np.float64)
    t = np.ascontiguousarray(np.broadcast_to(np.asarray(t, dtype=np.float64), Y.shape[:1]))
    ydot = np.empty_like(Y)
    tau = np.empty(Y.shape[0])
    if system.profile is not None and not system.profile.compiled:
        from microbeam.integrate.rhs import rhs_full_np

        for k in range(Y.shape[0]):
            ydot[k], tau[k] = rhs_full_np(float(t[k]), Y[k], system)
        return ydot, tau
    eval_states(variant(system), t, Y, *single_pack(system), ydot, tau)
    return ydot, tau


def integrate_rk(
    system: PolySystem,
    y0: ArrayLike,
    t_end: float,
    t_save: ArrayLike | None = None,
    *,
    method: str | None = None,
    options: SolverOptions | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int | None = None,
    bound: float | None = None,
    h0: float = 0.0,
    fixed_step: float = 0.0,
    band: float = 1e-3,
) -> EngineResult:
    """Integrate one trajectory of ``system`` from ``s = 0`` to ``t_end`` with a compiled method.

    Parameters
    ----------
    system : PolySystem
        The closed loop (unbatched).
    y0 : array_like, shape (2n,)
        Initial state ``[q, v]`` at ``s = 0`` (nondimensional).
    t_end : float
        End time ``> 0`` (nondimensional).
    t_save : array_like, shape (m,), optional
        Sorted output times within ``[0, t_end]``; ``t_save[0]`` may be 0. Default ``[t_end]``.
    method : str, optional
        A compiled method (``"dopri5"``, ``"dop853"``); default ``options.method``.
    options : SolverOptions, optional
        Tolerances, step budget, divergence bound and step-size controller; default
        :data:`~microbeam.integrate.options.DEFAULT_OPTIONS`.
    rtol, atol, max_steps, bound : optional
        Overrides of ``options`` (see :class:`~microbeam.integrate.options.SolverOptions`).
    h0 : float, optional
        First trial step (nondimensional time); 0 selects it automatically (Hairer).
    fixed_step : float, optional
        If ``> 0``, take fixed steps of this size without error control (the last one
        ends on ``t_end``); used to measure the order of convergence.
    band : float, optional
        Settling band of :attr:`EngineResult.peaks` on the hub angle (nondimensional).

    Returns
    -------
    EngineResult
        Saved states, final state, counters and the outcome. The function does not raise
        on an unsuccessful outcome; call :meth:`EngineResult.raise_for_status` for that.

    Raises
    ------
    ParameterError
        If an argument is invalid (the message names the value, the rule and the fix).
    """
    if not isinstance(system, PolySystem):
        raise ParameterError(
            f"system must be a PolySystem, got {type(system).__name__}; build one with "
            "PolySystem(Minv, K, C, b, kq, kv, qref, cm, kc, tau0)."
        )
    if system.batch_shape:
        raise ParameterError(
            f"integrate_rk integrates one trajectory but the system is a batch of "
            f"{system.batch_size}; use integrate_batch, or system.lane(i)."
        )
    opts = SolverOptions.resolve(options, method=method, rtol=rtol, atol=atol, max_steps=max_steps,
                                 bound=bound)
    if not opts.compiled:
        raise ParameterError(
            f"method {opts.method!r} is not a compiled method; pass one of {', '.join(RK_METHODS)}, or use "
            "microbeam.integrate.run_method for the scipy methods."
        )
    m = system.n_states
    y0_arr = check_initial_states(y0, None, m)
    t_end_f = check_t_end(t_end)
    t_save_arr = check_times("t_save", [t_end_f] if t_save is None else t_save, t_end_f, "t_end")
    h0_f = float(h0)
    if not (h0_f >= 0.0 and math.isfinite(h0_f)):
        raise ParameterError(f"h0 = {h0!r} must be finite and >= 0; pass 0 for the automatic initial step.")
    fixed_f = float(fixed_step)
    if not (fixed_f >= 0.0 and math.isfinite(fixed_f)):
        raise ParameterError(
            f"fixed_step = {fixed_step!r} must be finite and >= 0; pass 0 for adaptive steps."
        )
    band_f = float(band)
    if not (band_f > 0.0 and math.isfinite(band_f)):
        raise ParameterError(f"band = {band!r} must be finite and > 0; pass e.g. 1e-3.")
    y_save = np.full((t_save_arr.size, m), np.nan)
    y_final = np.empty(m)
    peaks = np.empty(4)
    cnt = np.empty(3, dtype=np.int64)
    scal = opts.kernel_scalars(h0_f, fixed_f, band_f)
    code, n_valid, t_final = scalar_kernel(
        METHOD_MARKERS[opts.method], variant(system), y0_arr, t_end_f, t_save_arr, scal,
        opts.step_controller.as_array(),
        *RK_METHODS[opts.method].kernel_tableau(), *single_pack(system), y_save, y_final, peaks, cnt,
    )
    n_acc, n_rej, n_fev = (int(c) for c in cnt)
    status = Status(int(code))
    message = status.message(
        t_final, t_end_f, n_accepted=n_acc, max_steps=opts.max_steps, bound=opts.bound,
        ymax=float(np.abs(y_final[bounded_states(system.n, system.profile)]).max()),
        initial=bool(n_acc == 0 and status is Status.DIVERGED),
    )
    return EngineResult(
        t_save=t_save_arr, y_save=y_save, status=status, message=message, n_valid=int(n_valid),
        t_final=float(t_final), y_final=y_final, n_accepted=n_acc, n_rejected=n_rej, n_fev=n_fev, peaks=peaks,
    )


def integrate_dopri5(system: PolySystem, y0: ArrayLike, t_end: float, t_save: ArrayLike | None = None,
                     **kwargs) -> EngineResult:
    """:func:`integrate_rk` with Dormand–Prince 5(4) (scipy's RK45 tableau).

    Parameters
    ----------
    system, y0, t_end, t_save : see integrate_rk
        The system, initial state, end time and output times (nondimensional).
    **kwargs
        The keyword options of :func:`integrate_rk` (without ``method``).

    Returns
    -------
    EngineResult
        The outcome.
    """
    return integrate_rk(system, y0, t_end, t_save, method="dopri5", **kwargs)


def integrate_dop853(system: PolySystem, y0: ArrayLike, t_end: float, t_save: ArrayLike | None = None,
                     **kwargs) -> EngineResult:
    """:func:`integrate_rk` with Dormand–Prince 8(5,3) (scipy's DOP853 tableau).

    Parameters
    ----------
    system, y0, t_end, t_save : see integrate_rk
        The system, initial state, end time and output times (nondimensional).
    **kwargs
        The keyword options of :func:`integrate_rk` (without ``method``).

    Returns
    -------
    EngineResult
        The outcome.
    """
    return integrate_rk(system, y0, t_end, t_save, method="dop853", **kwargs)
