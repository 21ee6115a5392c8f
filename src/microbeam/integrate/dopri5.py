"""Compiled Dormand–Prince 5(4) engine for one trajectory of a :class:`PolySystem`.

The method is the one of :class:`scipy.integrate.RK45` (same tableau, FSAL, same
error norm and automatic initial step), with two differences in the step-size control:

* a PI controller (Gustafsson; Hairer & Wanner, Sec. IV.2) replaces the I controller
  after accepted steps: ``factor = SAFETY * err**(-ALPHA) * err_prev**BETA`` with
  ``ALPHA = 0.17``, ``BETA = 0.04`` (Hairer and Wanner's DOPRI5 code), ``err_prev`` the norm
  of the last accepted step
  (floored at ``1e-4``, and ``1e-4`` before the first step, as in Hairer's DOPRI5),
  clipped to ``[MIN_FACTOR, MAX_FACTOR] = [0.2, 10]`` and to ``<= 1`` right after a
  rejection; after a rejection ``factor = max(MIN_FACTOR, SAFETY * err**(-1/5))``;
* a step that would end within ``1 %`` of ``t_end`` is stretched to land exactly on
  ``t_end`` (Hairer's rule), so that no tiny last step is taken.

Everything is nondimensional (time ``s`` of the model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from microbeam.errors import IntegrationError, ParameterError
from microbeam.integrate.system import PolySystem, rhs
from microbeam.integrate.tableau import A as _A
from microbeam.integrate.tableau import B as _B
from microbeam.integrate.tableau import E as _E
from microbeam.integrate.tableau import P as _P

__all__ = [
    "ALPHA",
    "BETA",
    "MAX_FACTOR",
    "MIN_FACTOR",
    "SAFETY",
    "EngineResult",
    "Status",
    "integrate_dopri5",
]

#: Safety factor of the step-size controller.
SAFETY = 0.9
#: Smallest step-size factor of one control action.
MIN_FACTOR = 0.2
#: Largest step-size factor of one control action.
MAX_FACTOR = 10.0
#: Exponent of the current error in the PI controller (Hairer's DOPRI5: ``0.2 - 0.75 BETA``).
ALPHA = 0.17
#: Exponent of the previous error in the PI controller (Hairer's DOPRI5 default, 0.04).
BETA = 0.04
#: Floor of the remembered error norm (and its value before the first step).
ERR_PREV_FLOOR = 1e-4
#: Relative step size below which the integration stops with STEP_UNDERFLOW.
UNDERFLOW = 1e-14
#: A step ending within ``(STRETCH - 1) * h`` of ``t_end`` is stretched to ``t_end``.
STRETCH = 1.01

_RUNNING = -1


class Status(IntEnum):
    """Outcome of an integration (also the per-lane code of the batched engine)."""

    SUCCESS = 0
    """``t_end`` was reached."""
    DIVERGED = 1
    """``max |y_i|`` exceeded ``bound`` after an accepted step."""
    MAX_STEPS = 2
    """``max_steps`` step attempts were made before ``t_end``."""
    STEP_UNDERFLOW = 3
    """The step size fell below ``1e-14 * max(1, |t|)``."""
    NONFINITE = 4
    """A NaN or inf appeared in the state, its derivative or the error estimate."""


_STATUSES = tuple(Status)

# ----------------------------------------------------------------------------------------
# compiled helpers shared with the batched engine
# ----------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def _accept_factor(err, err_prev, rejected_before):  # pragma: no cover - compiled
    """Step-size factor after an accepted step (PI controller)."""
    if err == 0.0:
        factor = MAX_FACTOR
    else:
        # = SAFETY * err**(-ALPHA) * err_prev**BETA with one exp and two logs (cheaper than two pows)
        factor = SAFETY * math.exp(BETA * math.log(err_prev) - ALPHA * math.log(err))
        factor = min(MAX_FACTOR, max(MIN_FACTOR, factor))
    if rejected_before:
        factor = min(1.0, factor)
    return factor


@njit(cache=True, error_model="numpy")
def _reject_factor(err):  # pragma: no cover - compiled
    """Step-size factor after a rejected step (I controller)."""
    return max(MIN_FACTOR, SAFETY * err ** (-0.2))


@njit(cache=True, error_model="numpy")
def _initial_h(d0, d1, t_end):  # pragma: no cover - compiled
    """First trial step of Hairer's algorithm (``h0`` of scipy's select_initial_step)."""
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    return min(h0, t_end)


@njit(cache=True, error_model="numpy")
def _final_h(h0, d1, d2, t_end):  # pragma: no cover - compiled
    """Initial step of Hairer's algorithm from the two derivative estimates."""
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 5.0)
    return min(100.0 * h0, h1, t_end)


# ----------------------------------------------------------------------------------------
# scalar kernel
# ----------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def _dopri5_kernel(
    y0,
    t_end,
    t_save,
    rtol,
    atol,
    max_steps,
    bound,
    h_init,
    fixed_step,
    Minv,
    K,
    C,
    b,
    kq,
    kv,
    qref,
    cm,
    kc,
    tau0,
    y_save,
    y_final,
):  # pragma: no cover - compiled
    m = y0.shape[0]
    ns = t_save.shape[0]
    ks = np.empty((7, m))
    y = y0.copy()
    ytmp = np.empty(m)
    ynew = np.empty(m)
    q = np.empty((m, 4))
    fixed = fixed_step > 0.0

    t = 0.0
    n_acc = 0
    n_rej = 0
    n_fev = 0
    idx = 0
    while idx < ns and t_save[idx] <= 0.0:
        for i in range(m):
            y_save[idx, i] = y[i]
        idx += 1

    status = _RUNNING
    ymax = 0.0
    for i in range(m):
        ymax = max(ymax, abs(y[i]))
    if ymax > bound:
        status = 1  # DIVERGED
    rhs(y, ks[0], Minv, K, C, b, kq, kv, qref, cm, kc, tau0)
    n_fev += 1
    for i in range(m):
        if not np.isfinite(ks[0, i]):
            status = 4  # NONFINITE

    h = 0.0
    if status == _RUNNING:
        if fixed:
            h = fixed_step
        elif h_init > 0.0:
            h = min(h_init, t_end)
        else:
            # Hairer's initial step (scipy's select_initial_step, order 4).
            s0 = 0.0
            s1 = 0.0
            for i in range(m):
                sc = atol + abs(y[i]) * rtol
                s0 += (y[i] / sc) * (y[i] / sc)
                s1 += (ks[0, i] / sc) * (ks[0, i] / sc)
            d0 = math.sqrt(s0 / m)
            d1 = math.sqrt(s1 / m)
            h0 = _initial_h(d0, d1, t_end)
            for i in range(m):
                ytmp[i] = y[i] + h0 * ks[0, i]
            rhs(ytmp, ks[1], Minv, K, C, b, kq, kv, qref, cm, kc, tau0)
            n_fev += 1
            s2 = 0.0
            for i in range(m):
                sc = atol + abs(y[i]) * rtol
                dd = (ks[1, i] - ks[0, i]) / sc
                s2 += dd * dd
            d2 = math.sqrt(s2 / m) / h0
            h = _final_h(h0, d1, d2, t_end)
            if not np.isfinite(h):
                status = 4

    err_prev = ERR_PREV_FLOOR
    rejected = False
    while status == _RUNNING:
        if n_acc + n_rej >= max_steps:
            status = 2  # MAX_STEPS
            break
        last = False
        if fixed:
            t_new = (n_acc + 1) * fixed_step
            if t_new >= t_end - 1e-10 * fixed_step:
                t_new = t_end
                last = True
            hs = t_new - t
        else:
            if h < UNDERFLOW * max(1.0, abs(t)):
                status = 3  # STEP_UNDERFLOW
                break
            if t + STRETCH * h >= t_end:
                t_new = t_end
                hs = t_end - t
                last = True
            else:
                t_new = t + h
                hs = h

        # stages 1..5
        for s in range(1, 6):
            for i in range(m):
                acc = 0.0
                for j in range(s):
                    acc += _A[s, j] * ks[j, i]
                ytmp[i] = y[i] + hs * acc
            rhs(ytmp, ks[s], Minv, K, C, b, kq, kv, qref, cm, kc, tau0)
        for i in range(m):
            acc = 0.0
            for j in range(6):
                acc += _B[j] * ks[j, i]
            ynew[i] = y[i] + hs * acc
        rhs(ynew, ks[6], Minv, K, C, b, kq, kv, qref, cm, kc, tau0)
        n_fev += 6

        ssum = 0.0
        finite = True
        for i in range(m):
            acc = 0.0
            for j in range(7):
                acc += _E[j] * ks[j, i]
            e = acc * hs
            sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
            r = e / sc
            ssum += r * r
            if not (np.isfinite(ynew[i]) and np.isfinite(ks[6, i])):
                finite = False
        err = 0.0 if fixed else math.sqrt(ssum / m)
        if not (finite and np.isfinite(err)):
            status = 4  # NONFINITE: keep the last accepted state
            break

        if err <= 1.0:
            # dense output for the save points inside (t, t_new]
            if idx < ns and t_save[idx] <= t_new:
                for i in range(m):
                    for k in range(4):
                        acc = 0.0
                        for j in range(7):
                            acc += ks[j, i] * _P[j, k]
                        q[i, k] = acc
                while idx < ns and t_save[idx] <= t_new:
                    ts = t_save[idx]
                    if ts >= t_new:
                        for i in range(m):
                            y_save[idx, i] = ynew[i]
                    else:
                        x = (ts - t) / hs
                        for i in range(m):
                            val = 0.0
                            xp = x
                            for k in range(4):
                                val += q[i, k] * xp
                                xp *= x
                            y_save[idx, i] = y[i] + hs * val
                    idx += 1
            ymax = 0.0
            for i in range(m):
                y[i] = ynew[i]
                ks[0, i] = ks[6, i]
                ymax = max(ymax, abs(ynew[i]))
            t = t_new
            n_acc += 1
            if ymax > bound:
                status = 1  # DIVERGED
            elif last:
                status = 0  # SUCCESS
            elif not fixed:
                h = h * _accept_factor(err, err_prev, rejected)
                err_prev = max(err, ERR_PREV_FLOOR)
                rejected = False
        else:
            h = h * _reject_factor(err)
            rejected = True
            n_rej += 1

    for i in range(m):
        y_final[i] = y[i]
    return status, idx, t, n_acc, n_rej, n_fev


# ----------------------------------------------------------------------------------------
# Python front end
# ----------------------------------------------------------------------------------------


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

    @property
    def success(self) -> bool:
        """Whether ``t_end`` was reached."""
        return self.status == Status.SUCCESS

    def raise_for_status(self) -> EngineResult:
        """Return ``self`` on success, raise :class:`IntegrationError` otherwise.

        Raises
        ------
        IntegrationError
            With :attr:`message`, when :attr:`status` is not SUCCESS.
        """
        if self.status != Status.SUCCESS:
            raise IntegrationError(self.message)
        return self


def status_message(
    status: Status,
    t_final: float,
    t_end: float,
    *,
    n_accepted: int,
    max_steps: int,
    bound: float,
    ymax: float,
) -> str:
    """Human sentence for an outcome code (also used by the batched engine).

    Parameters
    ----------
    status : Status
        Outcome code.
    t_final, t_end : float
        Time reached and requested end time (nondimensional).
    n_accepted : int
        Accepted steps.
    max_steps : int
        Step budget of the run.
    bound : float
        Divergence bound on ``max |y_i|``.
    ymax : float
        ``max |y_i|`` of the final state.

    Returns
    -------
    str
        The message.
    """
    if status == Status.SUCCESS:
        return f"Integration reached t_end = {t_end:g} in {n_accepted} accepted steps."
    if status == Status.DIVERGED:
        return (
            f"The state diverged: max |y_i| = {ymax:.3g} exceeded bound = {bound:g} at "
            f"s = {t_final:.6g} (t_end = {t_end:g}); the closed loop is unstable for these "
            "parameters, so check the gains, or raise bound if such amplitudes are expected."
        )
    if status == Status.MAX_STEPS:
        return (
            f"The maximum number of steps ({max_steps}) was reached before t_end "
            f"(stopped at s = {t_final:.6g} of t_end = {t_end:g}); increase max_steps "
            "or loosen rtol."
        )
    if status == Status.STEP_UNDERFLOW:
        return (
            f"The step size fell below 1e-14 * max(1, |s|) at s = {t_final:.6g} "
            f"(t_end = {t_end:g}); the solution is nearly singular or too stiff for an "
            "explicit method there, so check the parameters, lower bound to stop "
            "a blow-up earlier, or loosen rtol/atol."
        )
    return (
        f"A non-finite value (NaN or inf) appeared at s = {t_final:.6g} (t_end = {t_end:g}); "
        "the state overflowed, so lower bound to catch the divergence earlier and check "
        "the parameters."
    )


def _check_tolerances(rtol: float, atol: float) -> tuple[float, float]:
    rtol_f = float(rtol)
    atol_f = float(atol)
    if not (1e-14 <= rtol_f <= 1e-1):
        raise ParameterError(
            f"rtol = {rtol!r} is outside [1e-14, 1e-1]; pass a relative tolerance in that "
            "range (double precision cannot deliver less than 1e-14)."
        )
    if not (atol_f > 0.0 and math.isfinite(atol_f)):
        raise ParameterError(
            f"atol = {atol!r} must be finite and > 0; pass a positive absolute tolerance such as 1e-12."
        )
    return rtol_f, atol_f


def _check_limits(max_steps: int, bound: float) -> tuple[int, float]:
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer):
        raise ParameterError(f"max_steps = {max_steps!r} must be an integer >= 1; pass e.g. 1_000_000.")
    if max_steps < 1:
        raise ParameterError(f"max_steps = {max_steps} must be >= 1; pass e.g. 1_000_000.")
    bound_f = float(bound)
    if not bound_f > 0.0:
        raise ParameterError(
            f"bound = {bound!r} must be > 0 (it caps max |y_i|); pass e.g. 1e6, or np.inf "
            "to disable the divergence test."
        )
    return int(max_steps), bound_f


def _check_times(name: str, times: ArrayLike, t_max: float, t_max_name: str) -> np.ndarray:
    """Validate a sorted 1-D grid of output times within ``[0, t_max]``."""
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


def _check_t_end(t_end: float) -> float:
    try:
        t = float(t_end)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"t_end = {t_end!r} is not a number; pass a finite end time > 0.") from exc
    if not (t > 0.0 and math.isfinite(t)):
        raise ParameterError(
            f"t_end = {t_end!r} must be finite and > 0 (nondimensional end time); pass a positive end time."
        )
    return t


def integrate_dopri5(
    system: PolySystem,
    y0: ArrayLike,
    t_end: float,
    t_save: ArrayLike | None = None,
    *,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 1_000_000,
    bound: float = 1e6,
    h0: float = 0.0,
    fixed_step: float = 0.0,
) -> EngineResult:
    """Integrate one trajectory of ``system`` from ``s = 0`` to ``t_end`` (DOPRI5).

    Parameters
    ----------
    system : PolySystem
        The closed loop.
    y0 : array_like, shape (2n,)
        Initial state ``[q, v]`` at ``s = 0`` (nondimensional).
    t_end : float
        End time ``> 0`` (nondimensional).
    t_save : array_like, shape (m,), optional
        Sorted output times within ``[0, t_end]``; ``t_save[0]`` may be 0. Default
        ``[t_end]``.
    rtol : float, optional
        Relative tolerance, within ``[1e-14, 1e-1]``.
    atol : float, optional
        Absolute tolerance, ``> 0`` (same units as the state).
    max_steps : int, optional
        Budget of step attempts (accepted plus rejected).
    bound : float, optional
        Divergence bound: the run stops with DIVERGED after an accepted step with
        ``max |y_i| > bound``. ``np.inf`` disables the test.
    h0 : float, optional
        First trial step (nondimensional time); 0 selects it automatically (Hairer).
    fixed_step : float, optional
        If ``> 0``, take fixed steps of this size without error control (the last one
        ends on ``t_end``); used to measure the order of convergence.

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
    m = system.n_states
    y0_arr = np.array(y0, dtype=np.float64, ndmin=1)
    if y0_arr.shape != (m,):
        raise ParameterError(
            f"y0 has shape {y0_arr.shape} but the system has 2n = {m} states; pass the "
            f"initial state [q, v] as a vector of length {m}."
        )
    if not np.isfinite(y0_arr).all():
        raise ParameterError(
            f"y0 = {y0_arr.tolist()} contains non-finite entries; pass a finite initial state."
        )
    t_end_f = _check_t_end(t_end)
    t_save_arr = _check_times("t_save", [t_end_f] if t_save is None else t_save, t_end_f, "t_end")
    rtol_f, atol_f = _check_tolerances(rtol, atol)
    max_steps_i, bound_f = _check_limits(max_steps, bound)
    h0_f = float(h0)
    if not (h0_f >= 0.0 and math.isfinite(h0_f)):
        raise ParameterError(f"h0 = {h0!r} must be finite and >= 0; pass 0 for the automatic initial step.")
    fixed_f = float(fixed_step)
    if not (fixed_f >= 0.0 and math.isfinite(fixed_f)):
        raise ParameterError(
            f"fixed_step = {fixed_step!r} must be finite and >= 0; pass 0 for adaptive steps."
        )

    y_save = np.empty((t_save_arr.size, m))
    y_save.fill(np.nan)
    y_final = np.empty(m)
    code, n_valid, t_final, n_acc, n_rej, n_fev = _dopri5_kernel(
        y0_arr,
        t_end_f,
        t_save_arr,
        rtol_f,
        atol_f,
        max_steps_i,
        bound_f,
        h0_f,
        fixed_f,
        *system.params(),
        y_save,
        y_final,
    )
    status = _STATUSES[code]
    message = status_message(
        status,
        t_final,
        t_end_f,
        n_accepted=n_acc,
        max_steps=max_steps_i,
        bound=bound_f,
        ymax=float(np.abs(y_final).max()) if status == Status.DIVERGED else 0.0,
    )
    return EngineResult(
        t_save=t_save_arr,
        y_save=y_save,
        status=status,
        message=message,
        n_valid=int(n_valid),
        t_final=float(t_final),
        y_final=y_final,
        n_accepted=int(n_acc),
        n_rejected=int(n_rej),
        n_fev=int(n_fev),
    )
