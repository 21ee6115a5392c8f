"""The GPU engine: :func:`integrate_gpu`, one trajectory per CUDA thread (numba.cuda).

Each thread runs the scalar engine's stepping loop
(:func:`~microbeam.integrate.scalar_kernel.rk_core`, the same method data, right-hand side
:func:`~microbeam.integrate.kernel_rhs.rhs_v`, controller and summaries) on its own lane of
a batched :class:`~microbeam.integrate.system.PolySystem`, with its work arrays in
thread-local memory, so a lane gives the scalar engine's steps and the batched engine's
:class:`~microbeam.integrate.batched.BatchSummary` (statuses, peaks, settling time, coarse
states). The kernel is built for the sizes of a problem (local arrays need them at
compile time) and kept for the process.

Requirements: the ``gpu`` extra (``pip install -e .[gpu]``: numba's CUDA target and the
CUDA runtime libraries) and an NVIDIA GPU; with ``NUMBA_ENABLE_CUDASIM=1`` the same code
runs on numba's CUDA simulator (pure Python, slow: for tests only). Everything is
nondimensional.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import cuda, float64, int64
from numpy.typing import ArrayLike

from microbeam.errors import ParameterError
from microbeam.integrate.batched import BatchOutputs, BatchSummary, check_lane_inputs
from microbeam.integrate.kernel_rhs import scratch_size
from microbeam.integrate.lanes_rhs import lane_pack
from microbeam.integrate.options import SolverOptions
from microbeam.integrate.rk_codegen import METHOD_MARKERS
from microbeam.integrate.rk_methods import RK_METHODS
from microbeam.integrate.scalar import variant
from microbeam.integrate.scalar_kernel import rk_core
from microbeam.integrate.system import PolySystem

__all__ = ["gpu_available", "integrate_gpu"]

#: Threads per block of the kernel.
THREADS_PER_BLOCK = 64


def gpu_available() -> bool:
    """Whether a CUDA GPU (or numba's CUDA simulator) can run :func:`integrate_gpu`."""
    try:
        return bool(cuda.is_available())
    except Exception:  # a missing driver or toolkit raises various errors
        return False


@lru_cache(maxsize=16)
def _kernel(m: int, nd: int, npow: int, nw: int):
    """The CUDA kernel for ``m`` states, ``nd`` stages, ``npow`` dense powers, ``nw`` scratch entries."""

    @cuda.jit
    def kernel(mk, v, y0, t_end, band, t_coarse, scal, ctrl, A, C, E, E2, Pd, ti, p0, p1, p2, p3, p4, p5, p6,
               p7, p8, o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11, o_coarse):  # pragma: no cover
        tab = (A, C, E, E2, Pd, ti)  # flat arguments (tuples of arrays are rebuilt on the device)
        P2 = (p0, p1, p2, p3, p4, p5, p6, p7, p8)
        i = cuda.grid(1)
        if i >= y0.shape[0]:
            return
        ks = cuda.local.array((nd, m), float64)
        y = cuda.local.array(m, float64)
        ytmp = cuda.local.array(m, float64)
        ynew = cuda.local.array(m, float64)
        qd = cuda.local.array((m, npow), float64)
        w = cuda.local.array(nw, float64)
        sc = cuda.local.array(7, float64)
        summ = cuda.local.array(4, float64)
        cnt = cuda.local.array(3, int64)
        for k in range(4):
            sc[k] = scal[k]
        sc[4] = 0.0
        sc[5] = 0.0
        sc[6] = band[i]
        status, _, t = rk_core(mk, v, y0[i], t_end[i], t_coarse, sc, ctrl, tab, lane_pack(P2, i), ks, y, ytmp,
                               ynew, qd, w, o_coarse[i], summ, cnt)
        o_status, o_t, o_y, o_q0f, o_q0p, o_tipf, o_tipp, o_taup, o_settle, o_nacc, o_nrej, o_nfev = (
            o0, o1, o2, o3, o4, o5, o6, o7, o8, o9, o10, o11)
        lin = p3[0 if p3.shape[0] == 1 else i]
        n = m // 2
        tipv = 0.0
        for k in range(n):
            tipv += lin[5 * n + k] * y[k]
        for k in range(m):
            o_y[i, k] = y[k]
        o_status[i] = status
        o_t[i] = t
        o_q0f[i] = abs(y[0])
        o_tipf[i] = abs(tipv)
        o_q0p[i] = summ[0]
        o_tipp[i] = summ[1]
        o_taup[i] = summ[2]
        o_settle[i] = summ[3]
        o_nacc[i] = cnt[0]
        o_nrej[i] = cnt[1]
        o_nfev[i] = cnt[2]

    return kernel


def integrate_gpu(
    systems: PolySystem,
    y0: ArrayLike,
    t_end: ArrayLike,
    *,
    options: SolverOptions | None = None,
    method: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int | None = None,
    bound: float | None = None,
    band: ArrayLike = 1e-3,
    t_coarse: ArrayLike | None = None,
) -> BatchSummary:
    """Integrate ``B`` trajectories on the GPU, one per thread (see the module docstring).

    The arguments and the result are those of :func:`~microbeam.integrate.integrate_batch`
    (without ``chunk`` and ``kernel``); per lane the steps are those of
    :func:`~microbeam.integrate.integrate_rk`.

    Parameters
    ----------
    systems : PolySystem
        The ``B`` closed loops (batched, or one shared by every lane).
    y0 : array_like, shape (B, 2n) or (2n,)
        Initial states (nondimensional).
    t_end : array_like, shape (B,) or scalar
        End times ``> 0`` (nondimensional).
    options : SolverOptions, optional
        Method (a compiled one), tolerances, step budget, divergence bound and controller.
    method, rtol, atol, max_steps, bound : optional
        Overrides of ``options``.
    band : array_like, shape (B,) or scalar, optional
        Settling band on the hub angle (nondimensional).
    t_coarse : array_like, shape (k,), optional
        Shared grid of coarse states (dense output); NaN after a lane stopped.

    Returns
    -------
    BatchSummary
        Per-lane summaries.

    Raises
    ------
    ParameterError
        If an argument is invalid, or no CUDA device (nor the simulator) is available.
    """
    if not gpu_available():
        raise ParameterError(
            "no CUDA GPU is available (numba.cuda.is_available() is False); install the gpu extra "
            "(pip install -e .[gpu]) on a machine with an NVIDIA GPU, or set NUMBA_ENABLE_CUDASIM=1 to "
            "run the simulator (slow), or use the CPU engine (--device cpu)."
        )
    opts, y0_arr, t_end_arr, band_arr, tc, coarse = check_lane_inputs(
        systems, y0, t_end, band, t_coarse, options=options, method=method, rtol=rtol, atol=atol,
        max_steps=max_steps, bound=bound)
    batch, m = y0_arr.shape
    rk = RK_METHODS[opts.method]
    tab = rk.kernel_tableau()
    packed = systems.packed
    out = BatchOutputs.empty(batch, m)
    if coarse.shape[0] != batch:
        coarse = np.full((batch, 0, m), np.nan)
    kernel = _kernel(m, rk.n_dense_stages, rk.P.shape[1], int(scratch_size(m // 2, packed[0][2])))
    to = cuda.to_device
    d_out = tuple(to(a) for a in out.arrays())
    d_coarse = to(coarse)
    scal = opts.kernel_scalars()
    blocks = -(-batch // THREADS_PER_BLOCK)
    kernel[blocks, THREADS_PER_BLOCK](
        METHOD_MARKERS[opts.method], variant(systems), to(y0_arr), to(t_end_arr), to(band_arr), to(tc),
        to(scal),
        to(opts.step_controller.as_array()), *(to(np.ascontiguousarray(a)) for a in tab),
        *(to(np.ascontiguousarray(a)) for a in packed), *d_out, d_coarse)
    cuda.synchronize()
    host = BatchOutputs(*(d.copy_to_host() for d in d_out))
    y_coarse = d_coarse.copy_to_host() if t_coarse is not None else None
    return host.summary(t_end_arr, tc if t_coarse is not None else None, y_coarse, opts)
