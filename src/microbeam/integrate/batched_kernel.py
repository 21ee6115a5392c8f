"""Compiled lane-batched adaptive Runge–Kutta kernel: many trajectories, lane-innermost, with refill.

The trajectories are split into *tasks* (contiguous ranges) that the front end runs on a
pool of threads (the kernel releases the GIL; a thread takes the next task when it is
done, so the load balances itself). A task keeps ``L`` lanes (slots) busy: every
array is laid out lane-innermost (``(..., L)``) so that the stage sums, the right-hand
side (:mod:`microbeam.integrate.lanes_rhs`) and the error norms vectorise over the lanes,
while each lane keeps its own time, step size, error history, status and summaries. When a
lane stops, its results are written and the next trajectory of the task is loaded into the
slot, so lanes that need fewer steps do not leave their slot idle while the slowest one
finishes (heterogeneous sweeps). A lane takes exactly the steps of the scalar kernel
(:func:`~microbeam.integrate.scalar_kernel.rk_core`): the same method data, arithmetic,
controller, initial step (computed lane by lane with the scalar functions) and summaries.

This module is longer than the package's ~400-line rule on purpose: the task loop is one
compiled function whose stages share their scratch arrays, and splitting it further would
cost speed (calls across compiled functions with long argument lists) or clarity. The
Python front end is :func:`microbeam.integrate.integrate_batch`. Everything is
nondimensional.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from microbeam.integrate.kernel_rhs import marker_bits, rhs_v_cold, scratch_size
from microbeam.integrate.lanes_rhs import TWO_ROWS, lane_pack, load_two, rhs_lanes, rhs_scratch
from microbeam.integrate.scalar_kernel import auto_initial_step
from microbeam.integrate.stepsize import accept_factor, reject_factor

__all__ = ["batch_task", "combine_stages", "stage_inputs"]

RUNNING = -3  # microbeam.integrate.status.RUNNING
FREE = -4  # a slot without a trajectory


@njit(cache=True, error_model="numpy")
def _nonzero_columns(src, lo, hi):  # pragma: no cover - compiled
    """Indices of the columns of ``src`` (B or 1, size) nonzero in some row of ``lo .. hi``."""
    size = src.shape[1]
    keep = np.zeros(size, dtype=np.bool_)
    r0, r1 = (0, 1) if src.shape[0] == 1 else (lo, hi)
    for r in range(r0, r1):
        for i in range(size):
            if src[r, i] != 0.0:
                keep[i] = True
    return np.flatnonzero(keep)


@njit(cache=True, error_model="numpy")
def _load_column(dst, l, src, g, cols):  # pragma: no cover - compiled
    """``dst[:, l] = src[g or 0, cols]`` (all columns when ``cols`` is empty and sizes agree)."""
    r = 0 if src.shape[0] == 1 else g
    if cols.shape[0] == 0 and dst.shape[0] == src.shape[1]:
        for i in range(dst.shape[0]):
            dst[i, l] = src[r, i]
    else:
        for p in range(cols.shape[0]):
            dst[p, l] = src[r, cols[p]]


@njit(cache=True, error_model="numpy")
def stage_inputs(A, s, KS, Y, HS, INP):  # pragma: no cover - compiled
    """``INP = Y + HS * sum_{j<s} A[s, j] KS[j]`` over all lanes (zero coefficients skipped)."""
    m, L = Y.shape
    for i in range(m):
        c0 = A[s, 0]
        for l in range(L):
            INP[i, l] = c0 * KS[0, i, l]
        for j in range(1, s):
            a = A[s, j]
            if a != 0.0:
                for l in range(L):
                    INP[i, l] += a * KS[j, i, l]
        for l in range(L):
            INP[i, l] = Y[i, l] + HS[l] * INP[i, l]


@njit(cache=True, error_model="numpy")
def combine_stages(E, KS, i, ns, OUT):  # pragma: no cover - compiled
    """``OUT[i] = sum_{j <= ns} E[j] KS[j, i]`` over all lanes (row ``i`` of an error estimate)."""
    L = OUT.shape[1]
    for l in range(L):
        OUT[i, l] = E[0] * KS[0, i, l]
    for j in range(1, ns + 1):
        ej = E[j]
        for l in range(L):
            OUT[i, l] += ej * KS[j, i, l]


@njit(cache=True, error_model="numpy", nogil=True)
def batch_task(v, lo, hi, L, y0, t_end, band, t_coarse, scal, ctrl, tab, P2, O):  # pragma: no cover
    """Trajectories ``lo .. hi - 1`` in ``L`` slots with the right-hand-side form ``v`` (module docstring).

    ``v`` is the marker of :data:`~microbeam.integrate.lanes_rhs.KINDS`; ``scal = (rtol, atol,
    max_steps, bound)``; ``tab`` the method's arrays; ``P2`` the packed rows; ``O`` the output
    arrays (per trajectory) and coarse states.
    """
    A, Cn, E, E2, Pd, ti = tab
    ns = ti[0]
    nd = ti[1]
    two = ti[2] != 0
    order = float(ti[3])
    fac = ti[4:]
    rtol, atol, bound = scal[0], scal[1], scal[3]
    max_steps = int(scal[2])
    o_coarse = O[12]
    m = y0.shape[1]
    n = m // 2
    nc = t_coarse.shape[0]
    npow = Pd.shape[1]
    ints = P2[0]
    given = ints[4] != 0  # a prescribed hub: its angle and rate are inputs, not bounded
    none = np.empty(0, dtype=np.int64)

    # ---- lane parameters (columns reloaded at each refill); stiffness and cubic entries zero
    # in every trajectory of the task are skipped, the cubic matrix is stored once when shared
    nzk = _nonzero_columns(P2[2], lo, hi)
    Mi = np.empty((n * n, L))
    Kl = np.empty((nzk.shape[0], L))
    lin = np.empty((6 * n + 2, L))
    cshared = P2[4].shape[0] == 1
    nzc = none if cshared else _nonzero_columns(P2[4], lo, hi)
    cv = np.empty((1, P2[4].shape[1])) if cshared else np.empty((nzc.shape[0], L))
    if cshared:
        for p in range(P2[4].shape[1]):
            cv[0, p] = P2[4][0, p]
    two_form = marker_bits(v) == 8
    LP = np.empty((TWO_ROWS if two_form else 0, L))
    LD = (Mi, Kl, nzk, lin, cv, cshared, P2[5], P2[6], nzc, LP)

    # ---- lane state
    Y = np.empty((m, L))
    Ytmp = np.empty((m, L))
    Ynew = np.empty((m, L))
    KS = np.empty((nd, m, L))
    TAU, F, PR, W = rhs_scratch(n, L, P2)
    TAUN = np.empty(L)
    S5 = np.empty(L)
    S3 = np.empty(L)
    T = np.zeros(L)
    TS = np.zeros(L)
    TE = np.empty(L)
    H = np.zeros(L)
    HS = np.zeros(L)
    LAST = np.zeros(L, dtype=np.bool_)
    ST = np.full(L, FREE, dtype=np.int64)
    RUN = np.zeros(L, dtype=np.bool_)
    NEED = np.zeros(L, dtype=np.bool_)
    EP = np.empty(L)
    REJ = np.zeros(L, dtype=np.bool_)
    NACC = np.zeros(L, dtype=np.int64)
    NREJ = np.zeros(L, dtype=np.int64)
    NFEV = np.zeros(L, dtype=np.int64)
    CI = np.zeros(L, dtype=np.int64)
    G = np.zeros(L, dtype=np.int64)
    Q0P = np.zeros(L)
    TIPP = np.zeros(L)
    TAUP = np.zeros(L)
    SET = np.zeros(L)
    BAND = np.zeros(L)
    Q = np.empty((m, npow))
    yl = np.empty(m)
    ol = np.empty(m)
    f1 = np.empty(m)
    yt = np.empty(m)
    w = np.empty(scratch_size(ints[0], ints[2]))
    hub = n - 1
    nxt = lo

    while True:
        # ---- refill free slots; a trajectory may stop at once (then the slot stays free)
        for l in range(L):
            while ST[l] == FREE and nxt < hi:
                g = nxt
                nxt += 1
                G[l] = g
                _load_column(Mi, l, P2[1], g, none)
                _load_column(Kl, l, P2[2], g, nzk)
                _load_column(lin, l, P2[3], g, none)
                if not cshared:
                    _load_column(cv, l, P2[4], g, nzc)
                if two_form:
                    load_two(LP, l, P2, g)
                Pl = lane_pack(P2, g)
                for i in range(m):
                    yl[i] = y0[g, i]
                    Y[i, l] = yl[i]
                tau = rhs_v_cold(v, 0.0, yl, ol, Pl, w)
                T[l] = 0.0
                TE[l] = t_end[g]
                BAND[l] = band[g]
                NACC[l] = 0
                NREJ[l] = 0
                NFEV[l] = 1
                EP[l] = ctrl[6]
                REJ[l] = False
                CI[l] = 0
                ymax = 0.0
                tipv = 0.0
                finite = True
                for i in range(m):
                    KS[0, i, l] = ol[i]
                    if not (given and (i == n - 1 or i == m - 1)):
                        ymax = max(ymax, abs(yl[i]))
                    if not math.isfinite(ol[i]):
                        finite = False
                for i in range(n):
                    tipv += lin[5 * n + i, l] * yl[i]
                Q0P[l] = abs(yl[0])
                TIPP[l] = abs(tipv)
                TAUP[l] = abs(tau)
                SET[l] = 0.0
                while CI[l] < nc and t_coarse[CI[l]] <= 0.0:
                    for i in range(m):
                        o_coarse[g, CI[l], i] = yl[i]
                    CI[l] += 1
                ST[l] = RUNNING
                if ymax > bound:
                    ST[l] = 1
                if not finite:
                    ST[l] = 4
                if ST[l] == RUNNING:
                    H[l] = auto_initial_step(v, yl, ol, f1, yt, Pl, w, TE[l], rtol, atol, order)
                    NFEV[l] += 1
                    if not math.isfinite(H[l]):
                        ST[l] = 4
                if ST[l] != RUNNING:
                    _finish(l, G, ST, T, Y, lin, n, Q0P, TIPP, TAUP, SET, NACC, NREJ, NFEV, O)
                    ST[l] = FREE
        n_run = 0
        # ---- step sizes; a lane out of steps or under the step floor stops here
        for l in range(L):
            HS[l] = 0.0
            RUN[l] = False
            if ST[l] != RUNNING:
                continue
            if NACC[l] + NREJ[l] >= max_steps:
                ST[l] = 2
            elif H[l] < ctrl[7] * max(1.0, abs(T[l])):
                ST[l] = 3
            if ST[l] != RUNNING:
                _finish(l, G, ST, T, Y, lin, n, Q0P, TIPP, TAUP, SET, NACC, NREJ, NFEV, O)
                ST[l] = FREE
                continue
            RUN[l] = True
            n_run += 1
            if T[l] + ctrl[8] * H[l] >= TE[l]:
                HS[l] = TE[l] - T[l]
                LAST[l] = True
            else:
                HS[l] = H[l]
                LAST[l] = False
        if n_run == 0:
            if nxt >= hi:
                break
            continue

        # ---- stages 1 .. ns (the last one is the FSAL stage at y_new)
        for s in range(1, ns + 1):
            inp = Ynew if s == ns else Ytmp
            stage_inputs(A, s, KS, Y, HS, inp)
            for l in range(L):
                TS[l] = T[l] + Cn[s] * HS[l]
            rhs_lanes(v, TS, inp, KS[s], LD, P2, G, RUN, TAU, F, PR, W, yl, ol, w)
        for l in range(L):
            TAUN[l] = TAU[l]
            S5[l] = 0.0
            S3[l] = 0.0
        # ---- error norms, vectorised; a non-finite y_new or f(y_new) makes the sum NaN
        for i in range(m):
            combine_stages(E, KS, i, ns, Ytmp)
            if two:
                for l in range(L):
                    sc = atol + rtol * max(abs(Y[i, l]), abs(Ynew[i, l]))
                    r = Ytmp[i, l] / sc
                    S5[l] += r * r + (Ynew[i, l] * 0.0 + KS[ns, i, l] * 0.0)
                combine_stages(E2, KS, i, ns, Ytmp)
                for l in range(L):
                    sc = atol + rtol * max(abs(Y[i, l]), abs(Ynew[i, l]))
                    r = Ytmp[i, l] / sc
                    S3[l] += r * r
            else:
                for l in range(L):
                    sc = atol + rtol * max(abs(Y[i, l]), abs(Ynew[i, l]))
                    r = (Ytmp[i, l] * HS[l]) / sc
                    S5[l] += r * r + (Ynew[i, l] * 0.0 + KS[ns, i, l] * 0.0)
        any_need = False
        for l in range(L):
            if two:
                s5 = S5[l]
                s3 = S3[l]
                S5[l] = 0.0 if s5 == 0.0 and s3 == 0.0 else abs(HS[l]) * s5 / math.sqrt((s5 + 0.01 * s3) * m)
            else:
                S5[l] = math.sqrt(S5[l] / m)
            t_new = TE[l] if LAST[l] else T[l] + HS[l]
            NEED[l] = RUN[l] and S5[l] <= 1.0 and CI[l] < nc and t_coarse[CI[l]] < t_new
            any_need = any_need or NEED[l]
        if any_need:  # the extra stages of the continuous extension (DOP853), all lanes at once
            for s in range(ns + 1, nd):
                stage_inputs(A, s, KS, Y, HS, Ytmp)
                for l in range(L):
                    TS[l] = T[l] + Cn[s] * HS[l]
                rhs_lanes(v, TS, Ytmp, KS[s], LD, P2, G, NEED, TAU, F, PR, W, yl, ol, w)

        # ---- accept or reject, lane by lane
        for l in range(L):
            if not RUN[l]:
                continue
            g = G[l]
            hs = HS[l]
            NFEV[l] += ns
            err = S5[l]
            if not math.isfinite(err):
                ST[l] = 4
                _finish(l, G, ST, T, Y, lin, n, Q0P, TIPP, TAUP, SET, NACC, NREJ, NFEV, O)
                ST[l] = FREE
                continue
            if err <= 1.0:
                t = T[l]
                t_new = TE[l] if LAST[l] else t + hs
                if NEED[l]:
                    NFEV[l] += nd - ns - 1
                    for i in range(m):
                        for p in range(npow):
                            acc = 0.0
                            for j in range(nd):
                                acc += KS[j, i, l] * Pd[j, p]
                            Q[i, p] = acc
                while CI[l] < nc and t_coarse[CI[l]] <= t_new:
                    ts = t_coarse[CI[l]]
                    if ts >= t_new:
                        for i in range(m):
                            o_coarse[g, CI[l], i] = Ynew[i, l]
                    else:
                        x = (ts - t) / hs
                        for i in range(m):
                            val = 0.0
                            for p in range(npow - 1, -1, -1):
                                val = (val + Q[i, p]) * (x if fac[p] == 0 else 1.0 - x)
                            o_coarse[g, CI[l], i] = Y[i, l] + hs * val
                    CI[l] += 1
                ymax = 0.0
                for i in range(m):
                    Y[i, l] = Ynew[i, l]
                    KS[0, i, l] = KS[ns, i, l]
                    if not (given and (i == n - 1 or i == m - 1)):
                        ymax = max(ymax, abs(Ynew[i, l]))
                T[l] = t_new
                NACC[l] += 1
                tipv = 0.0
                for i in range(n):
                    tipv += lin[5 * n + i, l] * Y[i, l]
                Q0P[l] = max(Q0P[l], abs(Y[0, l]))
                TIPP[l] = max(TIPP[l], abs(tipv))
                TAUP[l] = max(TAUP[l], abs(TAUN[l]))
                if abs(Y[hub, l] - lin[4 * n - 1, l]) > BAND[l]:
                    SET[l] = t_new
                if ymax > bound:
                    ST[l] = 1
                elif LAST[l]:
                    ST[l] = 0
                else:
                    H[l] = H[l] * accept_factor(err, EP[l], REJ[l], ctrl)
                    EP[l] = max(err, ctrl[6])
                    REJ[l] = False
                if ST[l] != RUNNING:
                    _finish(l, G, ST, T, Y, lin, n, Q0P, TIPP, TAUP, SET, NACC, NREJ, NFEV, O)
                    ST[l] = FREE
            else:
                H[l] = H[l] * reject_factor(err, ctrl)
                REJ[l] = True
                NREJ[l] += 1


@njit(cache=True, error_model="numpy")
def _finish(l, G, ST, T, Y, lin, n, Q0P, TIPP, TAUP, SET, NACC, NREJ, NFEV, O):  # pragma: no cover
    """Write the results of the trajectory in slot ``l``."""
    o_status, o_t, o_y, o_q0f, o_q0p, o_tipf, o_tipp, o_taup, o_settle, o_nacc, o_nrej, o_nfev, _ = O
    g = G[l]
    o_status[g] = ST[l]
    o_t[g] = T[l]
    tipv = 0.0
    for i in range(n):
        tipv += lin[5 * n + i, l] * Y[i, l]
    for i in range(2 * n):
        o_y[g, i] = Y[i, l]
    o_q0f[g] = abs(Y[0, l])
    o_tipf[g] = abs(tipv)
    o_q0p[g] = Q0P[l]
    o_tipp[g] = TIPP[l]
    o_taup[g] = TAUP[l]
    o_settle[g] = SET[l]
    o_nacc[g] = NACC[l]
    o_nrej[g] = NREJ[l]
    o_nfev[g] = NFEV[l]
