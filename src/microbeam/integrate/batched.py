"""Lane-batched compiled DOPRI5 engine: many independent trajectories at once.

Each lane is one :class:`~microbeam.integrate.system.PolySystem` with its own initial
state and end time. Lanes are processed in chunks of ``chunk`` lanes, the chunks in
parallel (``numba.prange``). Inside a chunk all arrays are laid out lane-innermost
(shape ``(..., chunk)``) so that the loops over lanes vectorise; each lane keeps its own
time, step size, error history and status and takes exactly the steps of
:func:`~microbeam.integrate.dopri5.integrate_dopri5` (same arithmetic, same controller,
same initial step), and the chunk loops until every lane has stopped.

No trajectory is stored: the engine returns per-lane summaries computed on the fly at the
accepted steps (final state, peaks of ``|q_0|``, ``|tip @ q|`` and ``|tau|``, settling
time of the hub angle) and, optionally, the states resampled on a shared coarse grid by
dense output. Working memory is ``O(n**4 * chunk)`` per thread plus ``O(n)`` per lane for
the results, so ``B = 1e5`` lanes need a few tens of MB (plus ``B * len(t_coarse) * 2n * 8``
bytes for the coarse trajectories, if requested).

Everything is nondimensional.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike

from microbeam.errors import ParameterError
from microbeam.integrate.dopri5 import (
    _RUNNING,
    ERR_PREV_FLOOR,
    STRETCH,
    UNDERFLOW,
    Status,
    _accept_factor,
    _check_limits,
    _check_times,
    _check_tolerances,
    _final_h,
    _initial_h,
    _reject_factor,
    status_message,
)
from microbeam.integrate.system import PolySystem
from microbeam.integrate.tableau import A as _A
from microbeam.integrate.tableau import B as _B
from microbeam.integrate.tableau import E as _E
from microbeam.integrate.tableau import P as _P

__all__ = ["BatchSummary", "BatchedPolySystem", "integrate_batch"]

_FIELDS = ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm", "kc", "tau0", "tip")


# ----------------------------------------------------------------------------------------
# parameters
# ----------------------------------------------------------------------------------------


def _lane_shapes(n: int) -> dict[str, tuple[int, ...]]:
    return {
        "Minv": (n, n),
        "K": (n, n),
        "C": (n, n, n, n),
        "b": (n,),
        "kq": (n,),
        "kv": (n,),
        "qref": (n,),
        "cm": (n,),
        "kc": (),
        "tau0": (),
        "tip": (n,),
    }


@dataclass(frozen=True, eq=False)
class BatchedPolySystem:
    """Parameters of ``B`` closed loops stacked along a leading batch axis.

    Each field has the shape of the :class:`PolySystem` field with a leading axis of
    length ``B`` (``kc`` and ``tau0`` become ``(B,)``). A field may also be given without
    the batch axis (or with a batch axis of length 1): it is then shared by all lanes and
    stored as a zero-stride broadcast view, which costs no memory. ``B`` is the common
    batch length of the batched fields. All values are nondimensional and stored as
    read-only float64 views; C-contiguous float64 inputs are not copied (so that large
    sweeps do not double their memory), hence do not modify them afterwards.

    Parameters
    ----------
    Minv, K : array_like, shape (B, n, n) or (n, n)
        Inverse mass and stiffness matrices.
    C : array_like, shape (B, n, n, n, n) or (n, n, n, n)
        Cubic stiffness tensors.
    b, kq, kv, qref, cm : array_like, shape (B, n) or (n,)
        Input vectors, gains, reference configurations and cubic-feedback combinations.
    kc, tau0 : array_like, shape (B,) or scalar
        Cubic feedback gains and torque offsets.
    tip : array_like, shape (B, n) or (n,)
        Tip-deflection row: tip deflection ``= tip @ q``.

    Raises
    ------
    ParameterError
        If the shapes are inconsistent or an entry is not finite.
    """

    Minv: np.ndarray
    K: np.ndarray
    C: np.ndarray
    b: np.ndarray
    kq: np.ndarray
    kv: np.ndarray
    qref: np.ndarray
    cm: np.ndarray
    kc: np.ndarray
    tau0: np.ndarray
    tip: np.ndarray

    def __post_init__(self) -> None:
        minv = np.asarray(self.Minv)
        if minv.ndim not in (2, 3) or minv.shape[-1] != minv.shape[-2] or minv.shape[-1] < 1:
            raise ParameterError(
                f"Minv has shape {minv.shape} but (B, n, n) or (n, n) with n >= 1 is "
                "required; pass the stacked inverse mass matrices."
            )
        n = minv.shape[-1]
        shapes = _lane_shapes(n)
        arrays: dict[str, np.ndarray] = {}
        sizes: set[int] = set()
        for name in _FIELDS:
            try:
                arr = np.asarray(getattr(self, name), dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"{name} cannot be converted to a float64 array; pass numbers.") from exc
            lane = shapes[name]
            if arr.shape == lane:
                arr = arr[np.newaxis]
            elif arr.ndim != len(lane) + 1 or arr.shape[1:] != lane or arr.shape[0] < 1:
                raise ParameterError(
                    f"{name} has shape {arr.shape} but (B, *{lane}) or {lane} is required "
                    f"for n = {n} coordinates; pass one {lane} entry per lane or a shared one."
                )
            if not np.all(np.isfinite(arr)):
                lane_idx = int(np.argwhere(~np.isfinite(arr))[0][0])
                raise ParameterError(
                    f"{name} contains a non-finite entry in lane {lane_idx}; every "
                    "parameter must be finite, so replace NaN/inf by a finite value."
                )
            if arr.shape[0] > 1:
                sizes.add(arr.shape[0])
            arrays[name] = arr
        if len(sizes) > 1:
            detail = ", ".join(f"{k}: {v.shape[0]}" for k, v in arrays.items())
            raise ParameterError(
                f"the batched fields have different batch lengths ({detail}); give every "
                "batched field the same leading length B (or no batch axis to share it)."
            )
        batch = sizes.pop() if sizes else 1
        for name, arr in arrays.items():
            if arr.shape[0] == batch:
                out = np.ascontiguousarray(arr).view()
                out.setflags(write=False)
            else:
                out = np.broadcast_to(np.ascontiguousarray(arr), (batch, *arr.shape[1:]))
            object.__setattr__(self, name, out)

    @property
    def batch_size(self) -> int:
        """Number of lanes ``B``."""
        return int(self.Minv.shape[0])

    @property
    def n(self) -> int:
        """Number of generalised coordinates ``n``."""
        return int(self.Minv.shape[-1])

    @property
    def n_states(self) -> int:
        """State size ``2n``."""
        return 2 * self.n

    def __len__(self) -> int:
        return self.batch_size

    def lane(self, i: int) -> PolySystem:
        """The :class:`PolySystem` of lane ``i`` (``tip`` is dropped).

        Parameters
        ----------
        i : int
            Lane index.

        Returns
        -------
        PolySystem
            That lane's closed loop.
        """
        return PolySystem(*(getattr(self, f)[i] for f in _FIELDS[:8]), float(self.kc[i]), float(self.tau0[i]))

    @classmethod
    def from_systems(
        cls, systems: list[PolySystem] | tuple[PolySystem, ...], tip: ArrayLike
    ) -> BatchedPolySystem:
        """Stack single systems into a batch.

        Parameters
        ----------
        systems : sequence of PolySystem
            Lanes, all with the same ``n``.
        tip : array_like, shape (B, n) or (n,)
            Tip-deflection rows.

        Returns
        -------
        BatchedPolySystem
        """
        if len(systems) == 0:
            raise ParameterError("systems is empty; pass at least one PolySystem.")
        ns = {s.n for s in systems}
        if len(ns) != 1:
            raise ParameterError(
                f"the systems have different sizes n = {sorted(ns)}; stack only systems "
                "with the same number of coordinates."
            )
        stacked = [np.stack([s.params()[k] for s in systems]) for k in range(8)]
        kc = np.array([s.kc for s in systems])
        tau0 = np.array([s.tau0 for s in systems])
        return cls(*stacked, kc, tau0, tip)

    def _compact(self) -> tuple[np.ndarray, ...]:
        """Fields as read-only C-contiguous 2-D arrays ``(B or 1, size)`` for the kernel."""
        out = []
        for name in _FIELDS:
            arr = getattr(self, name)
            if arr.shape[0] > 1 and arr.strides[0] == 0:
                arr = arr[:1]
            flat = np.ascontiguousarray(arr).reshape(arr.shape[0], -1)
            if flat.flags.writeable:
                flat = flat.view()
                flat.setflags(write=False)
            out.append(flat)
        return tuple(out)


# ----------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BatchSummary:
    """Per-lane summaries of :func:`integrate_batch` (all nondimensional).

    Attributes
    ----------
    t_end : ndarray, shape (B,)
        Requested end times.
    status : ndarray of int8, shape (B,)
        :class:`~microbeam.integrate.dopri5.Status` code per lane.
    t_final : ndarray, shape (B,)
        Time of the last accepted step.
    y_final : ndarray, shape (B, 2n)
        State at ``t_final``.
    q0_final, q0_peak : ndarray, shape (B,)
        ``|q_0|`` (first flexible coordinate) at ``t_final`` and its maximum over the
        accepted steps (initial state included).
    tip_final, tip_peak : ndarray, shape (B,)
        ``|tip @ q|`` at ``t_final`` and its maximum over the accepted steps.
    tau_peak : ndarray, shape (B,)
        Maximum of ``|tau|`` over the accepted steps (initial state included).
    settling_time : ndarray, shape (B,)
        Last accepted-step time at which ``|q_{n-1} - qref_{n-1}| > band`` (0 if never).
    n_accepted, n_rejected, n_fev : ndarray of int64, shape (B,)
        Step and right-hand-side counters.
    t_coarse : ndarray, shape (k,) or None
        The coarse grid, if one was requested.
    y_coarse : ndarray, shape (B, k, 2n) or None
        States on ``t_coarse`` (dense output); NaN after a lane stopped.
    max_steps : int
        Step budget per lane of the run.
    bound : float
        Divergence bound of the run.
    """

    t_end: np.ndarray
    status: np.ndarray
    t_final: np.ndarray
    y_final: np.ndarray
    q0_final: np.ndarray
    q0_peak: np.ndarray
    tip_final: np.ndarray
    tip_peak: np.ndarray
    tau_peak: np.ndarray
    settling_time: np.ndarray
    n_accepted: np.ndarray
    n_rejected: np.ndarray
    n_fev: np.ndarray
    t_coarse: np.ndarray | None = None
    y_coarse: np.ndarray | None = None
    max_steps: int = 1_000_000
    bound: float = 1e6

    @property
    def success(self) -> np.ndarray:
        """Boolean mask of the lanes that reached ``t_end``."""
        return self.status == Status.SUCCESS

    def counts(self) -> dict[Status, int]:
        """Number of lanes per outcome code."""
        return {s: int(np.count_nonzero(self.status == s)) for s in Status}

    def message(self, i: int) -> str:
        """The sentence of :class:`~microbeam.integrate.dopri5.EngineResult` for lane ``i``.

        Parameters
        ----------
        i : int
            Lane index.

        Returns
        -------
        str
            What happened in that lane and what to do about it.
        """
        return status_message(
            Status(int(self.status[i])),
            float(self.t_final[i]),
            float(self.t_end[i]),
            n_accepted=int(self.n_accepted[i]),
            max_steps=self.max_steps,
            bound=self.bound,
            ymax=float(np.abs(self.y_final[i]).max()),
        )


# ----------------------------------------------------------------------------------------
# compiled kernel
# ----------------------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def _gather(src, lo, L):  # pragma: no cover - compiled
    """Rows ``lo .. lo+L`` of ``src`` (B or 1, size), transposed to (size, L)."""
    size = src.shape[1]
    out = np.empty((size, L))
    shared = src.shape[0] == 1
    for l in range(L):
        r = 0 if shared else lo + l
        for i in range(size):
            out[i, l] = src[r, i]
    return out


@njit(cache=True, error_model="numpy")
def _gather_nonzero(C2, lo, L):  # pragma: no cover - compiled
    """Coefficients (cubic tensor or stiffness) of lanes ``lo .. lo+L`` nonzero in some lane.

    Returns the flattened indices ``((j*n + s)*n + t)*n + u`` (ascending) and the
    coefficients, shape (nnz, L). Skipping a term that is zero in every lane leaves the
    result unchanged (the scalar :func:`~microbeam.integrate.system.rhs` skips zeros too).
    """
    size = C2.shape[1]
    shared = C2.shape[0] == 1
    keep = np.zeros(size, dtype=np.bool_)
    for l in range(L):
        r = 0 if shared else lo + l
        for i in range(size):
            if C2[r, i] != 0.0:
                keep[i] = True
    nnz = 0
    for i in range(size):
        if keep[i]:
            nnz += 1
    idx = np.empty(nnz, dtype=np.int64)
    k = 0
    for i in range(size):
        if keep[i]:
            idx[k] = i
            k += 1
    out = np.empty((nnz, L))
    for l in range(L):
        r = 0 if shared else lo + l
        for p in range(nnz):
            out[p, l] = C2[r, idx[p]]
    return idx, out


@njit(cache=True, error_model="numpy")
def _rhs_lanes(Y, OUT, Mi, Kl, nzk, Cl, nz, bl, kql, kvl, qrefl, cml, kcl, tau0l, TAU, F, W):
    """Lane-innermost right-hand side; same arithmetic per lane as ``system.rhs``.

    ``Y, OUT``: (2n, L); ``Mi``: (n*n, L); ``Kl``: (nnz_K, L) with flattened indices
    ``nzk`` (``j*n + k``); ``Cl``: (nnz, L) with flattened indices ``nz``; vectors (n, L);
    ``kcl, tau0l``: (L,). ``TAU`` (L,) receives the torque; ``F`` (n, L) and ``W`` (L,) are
    scratch. Terms whose coefficient is zero in every lane of the chunk are skipped.
    """  # pragma: no cover - compiled
    m, L = Y.shape
    n = m // 2
    for l in range(L):
        TAU[l] = tau0l[l]
    for i in range(n):
        for l in range(L):
            TAU[l] += kql[i, l] * (Y[i, l] - qrefl[i, l]) + kvl[i, l] * Y[n + i, l]
    for l in range(L):
        W[l] = cml[0, l] * Y[0, l]
    for i in range(1, n):
        for l in range(L):
            W[l] += cml[i, l] * Y[i, l]
    for l in range(L):
        s = W[l]
        TAU[l] += kcl[l] * (s * s * s)
    for j in range(n):
        for l in range(L):
            F[j, l] = bl[j, l] * TAU[l]
    for p in range(nzk.shape[0]):  # stiffness entries that are nonzero in some lane, ascending
        j = nzk[p] // n
        k = nzk[p] % n
        for l in range(L):
            F[j, l] -= Kl[p, l] * Y[k, l]
    for p in range(nz.shape[0]):
        flat = nz[p]
        u = flat % n
        t = (flat // n) % n
        s = (flat // (n * n)) % n
        j = flat // (n * n * n)
        for l in range(L):
            F[j, l] -= Cl[p, l] * (Y[s, l] * Y[t, l]) * Y[u, l]
    for i in range(n):
        for l in range(L):
            OUT[i, l] = Y[n + i, l]
    for r in range(n):
        for l in range(L):
            OUT[n + r, l] = Mi[r * n, l] * F[0, l]
    for j in range(1, n):
        for r in range(n):
            for l in range(L):
                OUT[n + r, l] += Mi[r * n + j, l] * F[j, l]


@njit(cache=True, error_model="numpy")
def _run_chunk(
    lo,
    L,
    y0,
    t_end,
    band,
    t_coarse,
    rtol,
    atol,
    max_steps,
    bound,
    Minv2,
    K2,
    C2,
    b2,
    kq2,
    kv2,
    qref2,
    cm2,
    kc2,
    tau02,
    tip2,
    o_status,
    o_t,
    o_y,
    o_q0f,
    o_q0p,
    o_tipf,
    o_tipp,
    o_taup,
    o_settle,
    o_nacc,
    o_nrej,
    o_nfev,
    o_coarse,
):  # pragma: no cover - compiled
    m = y0.shape[1]
    n = m // 2
    nc = t_coarse.shape[0]

    # ---- gather the lane parameters, lane innermost
    Mi = _gather(Minv2, lo, L)
    nzk, Kl = _gather_nonzero(K2, lo, L)
    nz, Cl = _gather_nonzero(C2, lo, L)
    bl = _gather(b2, lo, L)
    kql = _gather(kq2, lo, L)
    kvl = _gather(kv2, lo, L)
    qrefl = _gather(qref2, lo, L)
    cml = _gather(cm2, lo, L)
    tipl = _gather(tip2, lo, L)
    kcl = _gather(kc2, lo, L)[0]
    tau0l = _gather(tau02, lo, L)[0]

    # ---- lane state
    Y = np.empty((m, L))
    Ytmp = np.empty((m, L))
    Ynew = np.empty((m, L))
    ERR = np.empty((m, L))
    KS = np.empty((7, m, L))
    TAU = np.empty(L)
    SS = np.empty(L)
    F = np.empty((n, L))
    W = np.empty(L)
    T = np.zeros(L)
    TE = np.empty(L)
    H = np.zeros(L)
    HS = np.zeros(L)
    LAST = np.zeros(L, dtype=np.bool_)
    ST = np.empty(L, dtype=np.int64)
    EP = np.empty(L)
    REJ = np.zeros(L, dtype=np.bool_)
    NACC = np.zeros(L, dtype=np.int64)
    NREJ = np.zeros(L, dtype=np.int64)
    NFEV = np.zeros(L, dtype=np.int64)
    CI = np.zeros(L, dtype=np.int64)
    Q0P = np.zeros(L)
    TIPP = np.zeros(L)
    TAUP = np.zeros(L)
    SET = np.zeros(L)
    Q = np.empty((m, 4))
    hub = n - 1

    for i in range(m):
        for l in range(L):
            Y[i, l] = y0[lo + l, i]
    for l in range(L):
        TE[l] = t_end[lo + l]
        ST[l] = _RUNNING
        EP[l] = ERR_PREV_FLOOR

    _rhs_lanes(Y, KS[0], Mi, Kl, nzk, Cl, nz, bl, kql, kvl, qrefl, cml, kcl, tau0l, TAU, F, W)
    for l in range(L):
        g = lo + l
        NFEV[l] = 1
        ymax = 0.0
        finite = True
        tipv = 0.0
        for i in range(m):
            ymax = max(ymax, abs(Y[i, l]))
            if not np.isfinite(KS[0, i, l]):
                finite = False
        for i in range(n):
            tipv += tipl[i, l] * Y[i, l]
        Q0P[l] = abs(Y[0, l])
        TIPP[l] = abs(tipv)
        TAUP[l] = abs(TAU[l])
        while CI[l] < nc and t_coarse[CI[l]] <= 0.0:
            for i in range(m):
                o_coarse[g, CI[l], i] = Y[i, l]
            CI[l] += 1
        if not finite:
            ST[l] = 4
        elif ymax > bound:
            ST[l] = 1

    # ---- initial step (Hairer), lane by lane with the scalar engine's arithmetic
    for l in range(L):
        if ST[l] != _RUNNING:
            H[l] = 0.0
            continue
        s0 = 0.0
        s1 = 0.0
        for i in range(m):
            sc = atol + abs(Y[i, l]) * rtol
            s0 += (Y[i, l] / sc) * (Y[i, l] / sc)
            s1 += (KS[0, i, l] / sc) * (KS[0, i, l] / sc)
        d0 = math.sqrt(s0 / m)
        d1 = math.sqrt(s1 / m)
        H[l] = _initial_h(d0, d1, TE[l])
    for i in range(m):
        for l in range(L):
            Ytmp[i, l] = Y[i, l] + H[l] * KS[0, i, l]
    _rhs_lanes(Ytmp, KS[1], Mi, Kl, nzk, Cl, nz, bl, kql, kvl, qrefl, cml, kcl, tau0l, TAU, F, W)
    for l in range(L):
        if ST[l] != _RUNNING:
            continue
        NFEV[l] += 1
        s1 = 0.0
        s2 = 0.0
        for i in range(m):
            sc = atol + abs(Y[i, l]) * rtol
            s1 += (KS[0, i, l] / sc) * (KS[0, i, l] / sc)
            dd = (KS[1, i, l] - KS[0, i, l]) / sc
            s2 += dd * dd
        d1 = math.sqrt(s1 / m)
        h0 = H[l]
        d2 = math.sqrt(s2 / m) / h0
        H[l] = _final_h(h0, d1, d2, TE[l])
        if not np.isfinite(H[l]):
            ST[l] = 4

    n_run = 0
    for l in range(L):
        if ST[l] == _RUNNING:
            n_run += 1

    # ---- main loop: every running lane attempts one step per sweep
    while n_run > 0:
        for l in range(L):
            HS[l] = 0.0
            if ST[l] != _RUNNING:
                continue
            if NACC[l] + NREJ[l] >= max_steps:
                ST[l] = 2
                n_run -= 1
                continue
            h = H[l]
            t = T[l]
            if h < UNDERFLOW * max(1.0, abs(t)):
                ST[l] = 3
                n_run -= 1
                continue
            if t + STRETCH * h >= TE[l]:
                HS[l] = TE[l] - t
                LAST[l] = True
            else:
                HS[l] = h
                LAST[l] = False
        if n_run == 0:
            break

        # stages 1..5 and the FSAL stage 6 at y_new; one call site of the lane rhs
        for s in range(1, 7):
            inp = Ynew if s == 6 else Ytmp
            ns = s if s < 6 else 6
            for i in range(m):
                c0 = _A[s, 0] if s < 6 else _B[0]
                for l in range(L):
                    inp[i, l] = c0 * KS[0, i, l]
                for j in range(1, ns):
                    a = _A[s, j] if s < 6 else _B[j]
                    for l in range(L):
                        inp[i, l] += a * KS[j, i, l]
                for l in range(L):
                    inp[i, l] = Y[i, l] + HS[l] * inp[i, l]
            _rhs_lanes(inp, KS[s], Mi, Kl, nzk, Cl, nz, bl, kql, kvl, qrefl, cml, kcl, tau0l, TAU, F, W)
        for i in range(m):
            e0 = _E[0]
            for l in range(L):
                ERR[i, l] = e0 * KS[0, i, l]
            for j in range(1, 7):
                ej = _E[j]
                for l in range(L):
                    ERR[i, l] += ej * KS[j, i, l]

        # scaled error norm of every lane, vectorised over the lanes; a non-finite
        # y_new or f(y_new) makes the sum NaN (x * 0 is NaN for x = inf or NaN, else +-0)
        for l in range(L):
            SS[l] = 0.0
        for i in range(m):
            for l in range(L):
                e = ERR[i, l] * HS[l]
                sc = atol + rtol * max(abs(Y[i, l]), abs(Ynew[i, l]))
                rr = e / sc
                SS[l] += rr * rr + (Ynew[i, l] * 0.0 + KS[6, i, l] * 0.0)
        for l in range(L):
            SS[l] = math.sqrt(SS[l] / m)

        for l in range(L):
            if ST[l] != _RUNNING:
                continue
            g = lo + l
            hs = HS[l]
            NFEV[l] += 6
            err = SS[l]
            if not np.isfinite(err):
                ST[l] = 4
                n_run -= 1
                continue
            if err <= 1.0:
                t = T[l]
                t_new = TE[l] if LAST[l] else t + hs
                if CI[l] < nc and t_coarse[CI[l]] <= t_new:
                    for i in range(m):
                        for k in range(4):
                            acc = 0.0
                            for j in range(7):
                                acc += KS[j, i, l] * _P[j, k]
                            Q[i, k] = acc
                    while CI[l] < nc and t_coarse[CI[l]] <= t_new:
                        ts = t_coarse[CI[l]]
                        if ts >= t_new:
                            for i in range(m):
                                o_coarse[g, CI[l], i] = Ynew[i, l]
                        else:
                            x = (ts - t) / hs
                            for i in range(m):
                                val = 0.0
                                xp = x
                                for k in range(4):
                                    val += Q[i, k] * xp
                                    xp *= x
                                o_coarse[g, CI[l], i] = Y[i, l] + hs * val
                        CI[l] += 1
                ymax = 0.0
                for i in range(m):
                    Y[i, l] = Ynew[i, l]
                    KS[0, i, l] = KS[6, i, l]
                    ymax = max(ymax, abs(Ynew[i, l]))
                T[l] = t_new
                NACC[l] += 1
                tipv = 0.0
                for i in range(n):
                    tipv += tipl[i, l] * Y[i, l]
                Q0P[l] = max(Q0P[l], abs(Y[0, l]))
                TIPP[l] = max(TIPP[l], abs(tipv))
                TAUP[l] = max(TAUP[l], abs(TAU[l]))
                if abs(Y[hub, l] - qrefl[hub, l]) > band[g]:
                    SET[l] = t_new
                if ymax > bound:
                    ST[l] = 1
                    n_run -= 1
                elif LAST[l]:
                    ST[l] = 0
                    n_run -= 1
                else:
                    H[l] = H[l] * _accept_factor(err, EP[l], REJ[l])
                    EP[l] = max(err, ERR_PREV_FLOOR)
                    REJ[l] = False
            else:
                H[l] = H[l] * _reject_factor(err)
                REJ[l] = True
                NREJ[l] += 1

    # ---- write the lane results
    for l in range(L):
        g = lo + l
        o_status[g] = ST[l]
        o_t[g] = T[l]
        tipv = 0.0
        for i in range(n):
            tipv += tipl[i, l] * Y[i, l]
        for i in range(m):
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


@njit(parallel=True, cache=True, error_model="numpy")
def _batch_kernel(
    chunk,
    y0,
    t_end,
    band,
    t_coarse,
    rtol,
    atol,
    max_steps,
    bound,
    Minv2,
    K2,
    C2,
    b2,
    kq2,
    kv2,
    qref2,
    cm2,
    kc2,
    tau02,
    tip2,
    o_status,
    o_t,
    o_y,
    o_q0f,
    o_q0p,
    o_tipf,
    o_tipp,
    o_taup,
    o_settle,
    o_nacc,
    o_nrej,
    o_nfev,
    o_coarse,
):  # pragma: no cover - compiled
    n_lanes = y0.shape[0]
    n_chunks = (n_lanes + chunk - 1) // chunk
    for c in prange(n_chunks):
        lo = c * chunk
        L = min(chunk, n_lanes - lo)
        _run_chunk(
            lo,
            L,
            y0,
            t_end,
            band,
            t_coarse,
            rtol,
            atol,
            max_steps,
            bound,
            Minv2,
            K2,
            C2,
            b2,
            kq2,
            kv2,
            qref2,
            cm2,
            kc2,
            tau02,
            tip2,
            o_status,
            o_t,
            o_y,
            o_q0f,
            o_q0p,
            o_tipf,
            o_tipp,
            o_taup,
            o_settle,
            o_nacc,
            o_nrej,
            o_nfev,
            o_coarse,
        )


# ----------------------------------------------------------------------------------------
# Python front end
# ----------------------------------------------------------------------------------------


def _per_lane(name: str, value: ArrayLike, batch: int, rule: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(batch, float(arr))
    if arr.shape != (batch,):
        raise ParameterError(
            f"{name} has shape {arr.shape} but a scalar or shape ({batch},) is required "
            f"for B = {batch} lanes; pass one value or one per lane."
        )
    bad = ~((arr > 0.0) & np.isfinite(arr))
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ParameterError(f"{name}[{k}] = {float(arr[k])!r} {rule}; pass finite positive values.")
    return np.array(arr, dtype=np.float64, order="C", copy=True)


def integrate_batch(
    systems: BatchedPolySystem,
    y0: ArrayLike,
    t_end: ArrayLike,
    *,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    band: ArrayLike = 1e-3,
    t_coarse: ArrayLike | None = None,
    chunk: int = 128,
    max_steps: int = 1_000_000,
    bound: float = 1e6,
) -> BatchSummary:
    """Integrate ``B`` independent trajectories and return per-lane summaries.

    Per lane the steps are those of
    :func:`~microbeam.integrate.dopri5.integrate_dopri5` with the same tolerances and
    automatic initial step.

    Parameters
    ----------
    systems : BatchedPolySystem
        The ``B`` closed loops.
    y0 : array_like, shape (B, 2n) or (2n,)
        Initial states ``[q, v]`` at ``s = 0`` (a single state is shared by all lanes).
    t_end : array_like, shape (B,) or scalar
        End times ``> 0`` (nondimensional).
    rtol : float, optional
        Relative tolerance, within ``[1e-14, 1e-1]``.
    atol : float, optional
        Absolute tolerance, ``> 0``.
    band : array_like, shape (B,) or scalar, optional
        Settling band ``> 0`` on ``|q_{n-1} - qref_{n-1}|`` (hub angle, nondimensional).
    t_coarse : array_like, shape (k,), optional
        Sorted grid within ``[0, max(t_end)]`` on which all lanes are resampled by dense
        output; points after a lane stopped (or after its ``t_end``) are NaN.
    chunk : int, optional
        Lanes per work item of the parallel loop (``>= 1``; need not divide ``B``).
    max_steps : int, optional
        Budget of step attempts per lane.
    bound : float, optional
        Divergence bound on ``max |y_i|`` per lane (``np.inf`` disables the test).

    Returns
    -------
    BatchSummary
        The per-lane summaries. A lane that fails has its own status code and does not
        affect the others; the function does not raise on failed lanes.

    Raises
    ------
    ParameterError
        If an argument is invalid.
    """
    if not isinstance(systems, BatchedPolySystem):
        raise ParameterError(
            f"systems must be a BatchedPolySystem, got {type(systems).__name__}; build one "
            "with BatchedPolySystem(...) or BatchedPolySystem.from_systems(...)."
        )
    batch = systems.batch_size
    m = systems.n_states
    y0_arr = np.asarray(y0, dtype=np.float64)
    if batch == 1:  # one system shared by every lane: the lanes are those of y0 or t_end
        if y0_arr.ndim == 2:
            batch = y0_arr.shape[0]
        elif np.ndim(t_end) == 1:
            batch = int(np.shape(t_end)[0])
    if y0_arr.shape == (m,):
        y0_arr = np.broadcast_to(y0_arr, (batch, m))
    if y0_arr.shape != (batch, m):
        raise ParameterError(
            f"y0 has shape {y0_arr.shape} but ({batch}, {m}) is required (B lanes of 2n "
            f"states); pass one initial state [q, v] per lane, or one shared state of "
            f"length {m}."
        )
    y0_arr = np.array(y0_arr, dtype=np.float64, order="C", copy=True)
    if not np.all(np.isfinite(y0_arr)):
        k = int(np.argwhere(~np.isfinite(y0_arr))[0][0])
        raise ParameterError(f"y0 contains a non-finite entry in lane {k}; pass finite initial states.")
    t_end_arr = _per_lane("t_end", t_end, batch, "must be finite and > 0")
    band_arr = _per_lane("band", band, batch, "must be finite and > 0")
    rtol_f, atol_f = _check_tolerances(rtol, atol)
    max_steps_i, bound_f = _check_limits(max_steps, bound)
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise ParameterError(f"chunk = {chunk!r} must be an integer >= 1; pass e.g. 128.")
    if t_coarse is None:
        tc = np.empty(0)
        coarse = np.empty((1, 0, m))
    else:
        tc = _check_times("t_coarse", t_coarse, float(t_end_arr.max()), "max(t_end)")
        coarse = np.full((batch, tc.size, m), np.nan)

    o_status = np.empty(batch, dtype=np.int64)
    o_t = np.empty(batch)
    o_y = np.empty((batch, m))
    o_q0f = np.empty(batch)
    o_q0p = np.empty(batch)
    o_tipf = np.empty(batch)
    o_tipp = np.empty(batch)
    o_taup = np.empty(batch)
    o_settle = np.empty(batch)
    o_nacc = np.empty(batch, dtype=np.int64)
    o_nrej = np.empty(batch, dtype=np.int64)
    o_nfev = np.empty(batch, dtype=np.int64)

    old_chunksize = numba.get_parallel_chunksize()
    numba.set_parallel_chunksize(1)  # dynamic scheduling: lanes differ in cost
    try:
        _batch_kernel(
            int(chunk),
            y0_arr,
            t_end_arr,
            band_arr,
            tc,
            rtol_f,
            atol_f,
            max_steps_i,
            bound_f,
            *systems._compact(),
            o_status,
            o_t,
            o_y,
            o_q0f,
            o_q0p,
            o_tipf,
            o_tipp,
            o_taup,
            o_settle,
            o_nacc,
            o_nrej,
            o_nfev,
            coarse,
        )
    finally:
        numba.set_parallel_chunksize(old_chunksize)

    return BatchSummary(
        t_end=t_end_arr,
        status=o_status.astype(np.int8),
        t_final=o_t,
        y_final=o_y,
        q0_final=o_q0f,
        q0_peak=o_q0p,
        tip_final=o_tipf,
        tip_peak=o_tipp,
        tau_peak=o_taup,
        settling_time=o_settle,
        n_accepted=o_nacc,
        n_rejected=o_nrej,
        n_fev=o_nfev,
        t_coarse=None if t_coarse is None else tc,
        y_coarse=None if t_coarse is None else coarse,
        max_steps=max_steps_i,
        bound=bound_f,
    )
