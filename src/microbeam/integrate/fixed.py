"""Lane-batched fixed-step Runge–Kutta 4: :func:`integrate_fixed` (for sweeps that ask for it).

Every lane takes ``ceil(t_end / h)`` equal classic RK4 steps (the tableau
:data:`~microbeam.integrate.rk_methods.RK4`, its stages through the stage loop of the batched
engine) with ``h = 2 pi / (k omega_max)``:
``k`` steps per period of the fastest mode of the lane's linear part (``omega_max`` = the
largest ``|lambda|`` of the state matrix of ``K``, ``b kq`` and ``b kv``, at least 1).
No error control: the error is set by ``k`` (4th order: it falls by 16 when ``k`` doubles)
and is measured against the adaptive engines in the tests and in ``benchmarks/``. The
lanes are laid out lane-innermost and use the right-hand sides of the batched engine
(:mod:`microbeam.integrate.lanes_rhs`), whose passes over the lanes are what vectorise. The
summaries are those of :class:`~microbeam.integrate.batched.BatchSummary` (sampled at the
steps); statuses ``SUCCESS``, ``DIVERGED`` and ``NONFINITE``. Everything is nondimensional.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from microbeam.errors import ParameterError
from microbeam.integrate.batched import BatchOutputs, BatchSummary, check_lane_inputs, kernel_form, run_tasks
from microbeam.integrate.batched_kernel import stage_inputs
from microbeam.integrate.kernel_rhs import marker_bits, scratch_size
from microbeam.integrate.lanes_rhs import TWO_ROWS, load_two, rhs_lanes, rhs_scratch
from microbeam.integrate.options import SolverOptions
from microbeam.integrate.rk_methods import RK4
from microbeam.integrate.system import PolySystem

__all__ = ["fastest_frequency", "integrate_fixed"]


def fastest_frequency(systems: PolySystem) -> np.ndarray:
    """Largest ``|lambda|`` of the linear part of every lane (at least 1), ``(B,)``.

    Parameters
    ----------
    systems : PolySystem
        Constant-mass lanes.

    Returns
    -------
    numpy.ndarray
        Nondimensional angular frequencies.
    """
    n = systems.n
    Minv, K, b = (np.asarray(getattr(systems, k)) for k in ("Minv", "K", "b"))
    kq, kv = np.asarray(systems.kq), np.asarray(systems.kv)
    shape = (*np.broadcast_shapes(Minv.shape[:-2], K.shape[:-2], kq.shape[:-1]), 2 * n, 2 * n)
    a = np.zeros(shape)  # the linear part about q = 0 (no equilibrium needed: only its frequencies)
    a[..., :n, n:] = np.eye(n)
    a[..., n:, :n] = Minv @ (b[..., :, None] * kq[..., None, :] - K)
    a[..., n:, n:] = Minv @ (b[..., :, None] * kv[..., None, :])
    return np.maximum(1.0, np.max(np.abs(np.linalg.eigvals(a)), axis=-1)).reshape(-1)


@njit(cache=True, error_model="numpy")
def _column(dst, l, src, g):  # pragma: no cover - compiled
    r = 0 if src.shape[0] == 1 else g
    for i in range(src.shape[1]):
        dst[i, l] = src[r, i]


@njit(cache=True, error_model="numpy", nogil=True)
def fixed_task(v, A, Cn, lo, hi, H, NS, y0, band, bound, P2, O):  # pragma: no cover - compiled
    """The tableau ``A``, ``Cn`` (:class:`~microbeam.integrate.rk_methods.FixedRK`) over trajectories
    ``lo .. hi - 1`` (all lanes at once), ``NS`` steps of ``H`` each."""
    L = hi - lo
    m = y0.shape[1]
    n = m // 2
    nk = P2[2].shape[1]  # n*n, or 2*n*n with the damping
    nzk = np.flatnonzero(np.ones(nk, dtype=np.bool_))
    Mi = np.empty((n * n, L))
    Kl = np.empty((nk, L))
    lin = np.empty((6 * n + 2, L))
    nnz = P2[4].shape[1]
    cshared = P2[4].shape[0] == 1
    nzc = np.flatnonzero(np.ones(nnz, dtype=np.bool_))
    cv = np.empty((1, nnz)) if cshared else np.empty((nnz, L))
    two = marker_bits(v) == 8
    LP = np.empty((TWO_ROWS if two else 0, L))
    for l in range(L):
        g = lo + l
        _column(Mi, l, P2[1], g)
        _column(Kl, l, P2[2], g)
        _column(lin, l, P2[3], g)
        if two:
            load_two(LP, l, P2, g)
        if not cshared:
            for i in range(nnz):
                cv[i, l] = P2[4][g, i]
    if cshared:
        for i in range(nnz):
            cv[0, i] = P2[4][0, i]
    LD = (Mi, Kl, nzk, lin, cv, cshared, P2[5], P2[6], nzc, LP)
    Y = np.empty((m, L))
    Yt = np.empty((m, L))
    ns = A.shape[0] - 1
    KS = np.empty((ns, m, L))
    TAU, F, PR, W = rhs_scratch(n, L, P2)
    T = np.zeros(L)
    TS = np.zeros(L)
    HL = np.empty(L)
    RUN = np.ones(L, dtype=np.bool_)
    G = np.arange(lo, hi)
    yl = np.empty(m)
    ol = np.empty(m)
    w = np.empty(scratch_size(P2[0][0], P2[0][2]))
    given = P2[0][4] != 0  # a prescribed hub: its angle and rate are inputs, not bounded
    o_status, o_t, o_y, o_q0f, o_q0p, o_tipf, o_tipp, o_taup, o_settle, o_nacc, o_nrej, o_nfev = O
    for l in range(L):
        HL[l] = H[lo + l]
        for i in range(m):
            Y[i, l] = y0[lo + l, i]
        o_status[lo + l] = -3
        o_q0p[lo + l] = abs(Y[0, l])
        o_tipp[lo + l] = 0.0
        o_taup[lo + l] = 0.0
        o_settle[lo + l] = 0.0
        o_nacc[lo + l] = 0
        o_nrej[lo + l] = 0
        o_nfev[lo + l] = 0
    nmax = 0
    for l in range(L):
        nmax = max(nmax, NS[lo + l])
    for step in range(nmax):
        for s in range(ns):  # the stages of the tableau (row ns: the update)
            inp = Y
            if s > 0:
                stage_inputs(A, s, KS, Y, HL, Yt)
                inp = Yt
            for l in range(L):
                TS[l] = T[l] + Cn[s] * HL[l]
            rhs_lanes(v, TS, inp, KS[s], LD, P2, G, RUN, TAU, F, PR, W, yl, ol, w)
            if step == 0 and s == 0:
                for l in range(L):
                    o_taup[lo + l] = abs(TAU[l])
        stage_inputs(A, ns, KS, Y, HL, Yt)
        for i in range(m):
            for l in range(L):
                Y[i, l] = Yt[i, l]
        for l in range(L):
            g = lo + l
            if not RUN[l]:
                continue
            T[l] = (step + 1) * HL[l]
            o_nacc[g] += 1
            o_nfev[g] += ns
            ymax = 0.0
            finite = True
            tipv = 0.0
            for i in range(m):
                if not (given and (i == n - 1 or i == m - 1)):
                    ymax = max(ymax, abs(Y[i, l]))
                finite = finite and math.isfinite(Y[i, l])
            for i in range(n):
                tipv += lin[5 * n + i, l] * Y[i, l]
            o_q0p[g] = max(o_q0p[g], abs(Y[0, l]))
            o_tipp[g] = max(o_tipp[g], abs(tipv))
            o_taup[g] = max(o_taup[g], abs(TAU[l]))
            if abs(Y[n - 1, l] - lin[4 * n - 1, l]) > band[g]:
                o_settle[g] = T[l]
            if not finite:
                o_status[g] = 4
            elif ymax > bound:
                o_status[g] = 1
            elif o_nacc[g] == NS[g]:
                o_status[g] = 0
            if o_status[g] != -3:
                RUN[l] = False
                o_t[g] = T[l]
                for i in range(m):
                    o_y[g, i] = Y[i, l]
                o_q0f[g] = abs(Y[0, l])
                o_tipf[g] = abs(tipv)


def integrate_fixed(
    systems: PolySystem,
    y0: ArrayLike,
    t_end: ArrayLike,
    *,
    steps_per_period: float = 40.0,
    options: SolverOptions | None = None,
    bound: float | None = None,
    band: ArrayLike = 1e-3,
    chunk: int = 256,
) -> BatchSummary:
    """Integrate ``B`` trajectories with fixed RK4 steps (module docstring); per-lane summaries.

    Parameters
    ----------
    systems : PolySystem
        The lanes (constant mass; a configuration-dependent mass matrix or a prescribed hub
        motion runs lane by lane).
    y0 : array_like, shape (B, 2n) or (2n,)
        Initial states (nondimensional).
    t_end : array_like, shape (B,) or scalar
        End times ``> 0`` (nondimensional).
    steps_per_period : float, optional
        Steps per period of the fastest mode (``>= 4``).
    options : SolverOptions, optional
        Its ``bound`` is used (tolerances do not apply).
    bound : float, optional
        Override of the divergence bound.
    band : array_like, optional
        Settling band on the hub angle (nondimensional).
    chunk : int, optional
        Lanes per work item.

    Returns
    -------
    BatchSummary
        Per-lane summaries (``n_rejected`` is 0).
    """
    if isinstance(steps_per_period, bool) or not (
            isinstance(steps_per_period, int | float) and math.isfinite(steps_per_period)
            and steps_per_period >= 4):
        raise ParameterError(
            f"steps_per_period = {steps_per_period!r} must be a number >= 4 (RK4 is unstable beyond "
            "2.8 / omega_max); pass e.g. 40."
        )
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise ParameterError(f"chunk = {chunk!r} must be an integer >= 1; pass e.g. 256.")
    opts, y0_arr, t_end_arr, band_arr, _, _ = check_lane_inputs(
        systems, y0, t_end, band, None, options=options, bound=bound)
    batch, m = y0_arr.shape
    form = kernel_form(systems)
    w_max = fastest_frequency(systems) if systems.constant_mass else np.ones(1)
    h_target = 2.0 * np.pi / (steps_per_period * np.broadcast_to(w_max, (batch,)))
    n_steps = np.maximum(1, np.ceil(t_end_arr / h_target)).astype(np.int64)
    h = t_end_arr / n_steps
    packed = systems.packed
    out = BatchOutputs.empty(batch, m)
    run_tasks(lambda lo, hi: fixed_task(form, RK4.A, RK4.C, lo, hi, h, n_steps, y0_arr, band_arr, opts.bound,
                                        packed, out.arrays()), batch, int(chunk))
    return out.summary(t_end_arr, None, None, opts)
