"""Compiled adaptive Runge–Kutta kernel for one trajectory of a packed system (any :class:`RKMethod`).

:func:`rk_core` is the stepping loop of every method of
:data:`~microbeam.integrate.rk_methods.RK_METHODS` (Dormand–Prince 5(4) and 8(5,3); the stage
sums, error norm and dense coefficients are generated from the method's tableau with the
coefficients as literals, :mod:`microbeam.integrate.rk_codegen`): FSAL stages, the error norm
of scipy's ``RK45``/``DOP853`` (one or two estimators), Hairer's automatic initial step, the PI
step-size control of :class:`~microbeam.integrate.stepsize.PIController`, Hairer's stretching
of a step that would end within 1 % of ``t_end``, dense output at the requested times (the
extra stages of DOP853 are evaluated only in steps that contain one) and the summaries of
the batched engine (peaks of ``|q_0|``, ``|tip @ q|`` and ``|tau|`` over the accepted steps,
settling time of the hub angle). It allocates nothing, so the CUDA kernel
(:mod:`microbeam.integrate.gpu`) runs the same function, one trajectory per thread, with
its work arrays in thread-local memory; :func:`scalar_kernel` is the CPU entry point (the
Python front end is :func:`microbeam.integrate.integrate_rk`).

The outcome codes are those of :class:`~microbeam.integrate.status.Status`. Everything is
nondimensional.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.extending import register_jitable

from microbeam.integrate.kernel_rhs import rhs_v, rhs_v_cold, scratch_size
from microbeam.integrate.rk_codegen import rk_dense, rk_dense_eval, rk_error, rk_extra, rk_stages
from microbeam.integrate.stepsize import accept_factor, initial_step, initial_step_trial, reject_factor

#: The CPU entry points; rk_core and auto_initial_step are compiled building blocks (imported by
#: name by the batched and GPU kernels).
__all__ = ["eval_states", "scalar_kernel"]

RUNNING = -3  # Status code of a run still going (microbeam.integrate.status.RUNNING)


@register_jitable
def auto_initial_step(v, y, f0, f1, ytmp, P, w, t_end, rtol, atol, order):  # pragma: no cover - compiled
    """Hairer's automatic initial step (scipy's ``select_initial_step``); one evaluation into ``f1``."""
    m = y.shape[0]
    s0 = 0.0
    s1 = 0.0
    for i in range(m):
        sc = atol + abs(y[i]) * rtol
        s0 += (y[i] / sc) * (y[i] / sc)
        s1 += (f0[i] / sc) * (f0[i] / sc)
    d0 = math.sqrt(s0 / m)
    d1 = math.sqrt(s1 / m)
    h0 = initial_step_trial(d0, d1, t_end)
    for i in range(m):
        ytmp[i] = y[i] + h0 * f0[i]
    rhs_v_cold(v, h0, ytmp, f1, P, w)
    s2 = 0.0
    for i in range(m):
        sc = atol + abs(y[i]) * rtol
        dd = (f1[i] - f0[i]) / sc
        s2 += dd * dd
    d2 = math.sqrt(s2 / m) / h0
    return initial_step(h0, d1, d2, t_end, order)


@register_jitable
def rk_core(mk, v, y0, t_end, t_save, scal, ctrl, tab, P, ks, y, ytmp, ynew, qd, w, y_save, summ, cnt
            ):  # pragma: no cover - compiled
    """One trajectory (module docstring); returns ``(status, n_saved, t_final)``.

    ``mk`` is the method's marker (:data:`~microbeam.integrate.rk_codegen.METHOD_MARKERS`: the
    stage sums, error norm and dense coefficients generated from ``tab``), ``v`` the
    right-hand-side variant marker (:data:`~microbeam.integrate.kernel_rhs.VARIANTS`);
    ``scal = (rtol, atol, max_steps, bound, h_init, fixed_step, band)``; ``tab`` from
    :meth:`~microbeam.integrate.rk_methods.RKMethod.kernel_tableau`; ``P`` the packed
    system; ``ks`` ``(n_dense_stages, m)``, ``y``, ``ytmp``, ``ynew`` ``(m,)``, ``qd``
    ``(m, n_pow)`` and ``w`` (rhs scratch) are work arrays; ``y_save`` ``(len(t_save), m)``
    receives the dense output; ``summ`` (4,) the peaks of ``|q_0|``, ``|tip.q|``, ``|tau|``
    and the settling time; ``cnt`` (3,) int64 the accepted, rejected steps and evaluations.
    """
    ti = tab[5]
    ns = ti[0]
    rtol, atol, bound, h_init, fixed_step, band = scal[0], scal[1], scal[3], scal[4], scal[5], scal[6]
    max_steps = int(scal[2])
    m = y0.shape[0]
    n = m // 2
    lin = P[3]
    nsave = t_save.shape[0]
    fixed = fixed_step > 0.0
    given = P[0][4] != 0  # a prescribed hub: its angle and rate are inputs, not bounded
    for i in range(m):
        y[i] = y0[i]
    t = 0.0
    n_acc = 0
    n_rej = 0
    n_fev = 0
    idx = 0
    while idx < nsave and t_save[idx] <= 0.0:
        for i in range(m):
            y_save[idx, i] = y[i]
        idx += 1
    status = RUNNING
    ymax = 0.0
    tipv = 0.0
    for i in range(m):
        if not (given and (i == n - 1 or i == m - 1)):
            ymax = max(ymax, abs(y[i]))
    for i in range(n):
        tipv += lin[5 * n + i] * y[i]
    if ymax > bound:
        status = 1  # DIVERGED
    tau = rhs_v_cold(v, 0.0, y, ks[0], P, w)
    n_fev += 1
    summ[0] = abs(y[0])
    summ[1] = abs(tipv)
    summ[2] = abs(tau)
    summ[3] = 0.0
    for i in range(m):
        if not math.isfinite(ks[0, i]):
            status = 4  # NONFINITE
    h = 0.0
    if status == RUNNING:
        if fixed:
            h = fixed_step
        elif h_init > 0.0:
            h = min(h_init, t_end)
        else:
            h = auto_initial_step(v, y, ks[0], ks[1], ytmp, P, w, t_end, rtol, atol, float(ti[3]))
            n_fev += 1
            if not math.isfinite(h):
                status = 4
    err_prev = ctrl[6]
    rejected = False
    while status == RUNNING:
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
            if h < ctrl[7] * max(1.0, abs(t)):
                status = 3  # STEP_UNDERFLOW
                break
            if t + ctrl[8] * h >= t_end:
                t_new = t_end
                hs = t_end - t
                last = True
            else:
                t_new = t + h
                hs = h
        # the stages (the last one is the FSAL stage at y_new) and the error norm: generated code
        tau_new = rk_stages(mk, v, t, hs, y, ks, ytmp, ynew, P, w, m)
        n_fev += ns
        err, finite = rk_error(mk, ks, y, ynew, hs, atol, rtol, m)
        if fixed:
            err = 0.0
        if not (finite and math.isfinite(err)):
            status = 4  # NONFINITE: keep the last accepted state
            break
        if err <= 1.0:
            if idx < nsave and t_save[idx] < t_new:  # an output inside the step: continuous extension
                rk_extra(mk, v, t, hs, y, ks, ytmp, P, w, m)  # its extra stages (DOP853)
                n_fev += ti[1] - ns - 1
                rk_dense(mk, ks, qd, m)
            while idx < nsave and t_save[idx] <= t_new:
                ts = t_save[idx]
                if ts >= t_new:
                    for i in range(m):
                        y_save[idx, i] = ynew[i]
                else:
                    rk_dense_eval(mk, qd, y, hs, (ts - t) / hs, y_save[idx], m)
                idx += 1
            ymax = 0.0
            tipv = 0.0
            for i in range(m):
                y[i] = ynew[i]
                ks[0, i] = ks[ns, i]
                if not (given and (i == n - 1 or i == m - 1)):
                    ymax = max(ymax, abs(ynew[i]))
            for i in range(n):
                tipv += lin[5 * n + i] * y[i]
            t = t_new
            n_acc += 1
            summ[0] = max(summ[0], abs(y[0]))
            summ[1] = max(summ[1], abs(tipv))
            summ[2] = max(summ[2], abs(tau_new))
            if abs(y[n - 1] - lin[4 * n - 1]) > band:
                summ[3] = t_new
            if ymax > bound:
                status = 1  # DIVERGED
            elif last:
                status = 0  # SUCCESS
            elif not fixed:
                h = h * accept_factor(err, err_prev, rejected, ctrl)
                err_prev = max(err, ctrl[6])
                rejected = False
        else:
            h = h * reject_factor(err, ctrl)
            rejected = True
            n_rej += 1
    cnt[0] = n_acc
    cnt[1] = n_rej
    cnt[2] = n_fev
    return status, idx, t


@njit(cache=True, error_model="numpy", nogil=True)
def scalar_kernel(mk, v, y0, t_end, t_save, scal, ctrl, A, C, E, E2, Pd, ti, p0, p1, p2, p3, p4, p5, p6, p7,
                  p8, y_save, y_final, summ, cnt):  # pragma: no cover - compiled
    """CPU entry point of :func:`rk_core`: allocates the work arrays, returns ``(status, n_saved, t)``.

    The method's arrays and the packed system come flat (numba's dispatch of tuples of arrays
    costs more than a short integration) and are tupled here.
    """
    tab = (A, C, E, E2, Pd, ti)
    P = (p0, p1, p2, p3, p4, p5, p6, p7, p8)
    m = y0.shape[0]
    ks = np.empty((tab[5][1], m))
    y = np.empty(m)
    ytmp = np.empty(m)
    ynew = np.empty(m)
    qd = np.empty((m, tab[4].shape[1]))
    w = np.empty(scratch_size(P[0][0], P[0][2]))
    status, idx, t = rk_core(mk, v, y0, t_end, t_save, scal, ctrl, tab, P, ks, y, ytmp, ynew, qd, w, y_save,
                             summ, cnt)
    for i in range(m):
        y_final[i] = y[i]
    return status, idx, t


@njit(cache=True, error_model="numpy")
def eval_states(v, t, Y, p0, p1, p2, p3, p4, p5, p6, p7, p8, ydot, tau):  # pragma: no cover - compiled
    """``ydot[k] = f(t[k], Y[k])`` and the torques ``tau[k]`` of many states of one packed system."""
    P = (p0, p1, p2, p3, p4, p5, p6, p7, p8)
    w = np.empty(scratch_size(P[0][0], P[0][2]))
    for k in range(Y.shape[0]):
        tau[k] = rhs_v(v, t[k], Y[k], ydot[k], P, w)
