"""The vector field over a chunk of lanes, lane-innermost (the batched kernel's right-hand sides).

Three forms, chosen once per call of the batched engine (:data:`KINDS`):

* ``"lanes"`` -- constant mass, any ``n``: a short sequence of passes over the lane
  arrays, each vectorised over the lanes; the cubic matrix
  (:func:`~microbeam.integrate.system_pack.cubic_monomials`) is stored once when every lane
  shares it, else its entries nonzero in some lane per lane;
* ``"two"`` -- constant mass, undamped, ``n = 2`` (one mode, the paper's closed loop): one pass over
  the lanes with the unrolled :func:`~microbeam.integrate.kernel_rhs.rhs_two_point` (the
  scalar engine's one-mode form), the lane parameters in one lane-innermost array;
* ``"any"`` -- every other system (configuration-dependent mass matrix, prescribed hub
  motion): lane by lane with :func:`~microbeam.integrate.kernel_rhs.rhs_eval`.

Per lane the arithmetic is that of :func:`~microbeam.integrate.kernel_rhs.rhs_eval` (same
terms in the same order; a term whose coefficient is zero is skipped or adds a signed
zero), so the batched lanes equal the scalar engine's trajectories. Everything is
nondimensional.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import overload, register_jitable

from microbeam.integrate.kernel_rhs import VARIANTS, marker_bits, rhs_eval, rhs_two_point

__all__ = [
    "KINDS", "TWO_ROWS", "load_two", "rhs_lanes_any", "rhs_lanes_const", "rhs_lanes_two", "rhs_scratch",
]

#: Right-hand-side forms of the batched kernel -> their variant marker (compile-time choice).
KINDS = VARIANTS


#: Rows of the one-mode lane parameters (:func:`load_two`): Minv, K, the ``lin`` row, the cubic.
TWO_ROWS = 30


@register_jitable
def lane_pack(P2, g):  # pragma: no cover - compiled
    """The packed system of lane ``g`` from rows ``(B or 1, size)`` (shared rows: row 0)."""
    return (P2[0], P2[1][0 if P2[1].shape[0] == 1 else g], P2[2][0 if P2[2].shape[0] == 1 else g],
            P2[3][0 if P2[3].shape[0] == 1 else g], P2[4][0 if P2[4].shape[0] == 1 else g], P2[5], P2[6],
            P2[7][0 if P2[7].shape[0] == 1 else g], P2[8][0 if P2[8].shape[0] == 1 else g])


@njit(cache=True, error_model="numpy")
def load_two(LP, l, P2, g):  # pragma: no cover - compiled
    """Column ``l`` of the one-mode lane parameters ``LP`` (:data:`TWO_ROWS`, L) from trajectory ``g``."""
    o = 0
    for a, size in ((P2[1], 4), (P2[2], 4), (P2[3], 14), (P2[4], 8)):
        r = 0 if a.shape[0] == 1 else g
        for i in range(size):
            LP[o + i, l] = a[r, i]
        o += size


@njit(cache=True, error_model="numpy")
def rhs_lanes_const(Y, OUT, LD, TAU, F, PR, W):  # pragma: no cover - compiled
    """Constant-mass right-hand side of ``L`` lanes (``Y``, ``OUT`` (2n, L)); torques into ``TAU``.

    ``LD = (Mi (n*n, L), Kl (nnzK, L), nzk, lin (6n+2, L), cv, shared, monos, pairs, nzc)``: the
    stiffness entries ``nzk`` (``j*n + k``; ``n*n + j*n + k`` for the damping ``D[j, k]`` of a damped
    system) nonzero in some lane, the cubic matrix ``cv``
    ``(1, nmono*n)`` when ``shared`` (stored once) else its entries ``nzc`` nonzero in some
    lane, ``(len(nzc), L)``; ``F`` (n, L), ``PR`` (npair, L) and ``W`` (L,) are scratch.
    """
    Mi, Kl, nzk, lin, cv, shared, monos, pairs, nzc = LD
    m, L = Y.shape
    n = m // 2
    for l in range(L):
        TAU[l] = lin[6 * n + 1, l]
    for i in range(n):
        for l in range(L):
            TAU[l] += lin[n + i, l] * (Y[i, l] - lin[3 * n + i, l]) + lin[2 * n + i, l] * Y[n + i, l]
    for l in range(L):
        W[l] = 0.0
    for i in range(n):
        for l in range(L):
            W[l] += lin[4 * n + i, l] * Y[i, l]
    for l in range(L):
        s = W[l]
        TAU[l] += lin[6 * n, l] * (s * s * s)
    for k in range(pairs.shape[0] // 2):
        a = pairs[2 * k]
        b = pairs[2 * k + 1]
        for l in range(L):
            PR[k, l] = Y[a, l] * Y[b, l]
    for j in range(n):
        for l in range(L):
            F[j, l] = lin[j, l] * TAU[l]
    for p in range(nzk.shape[0]):  # [K, D] entries nonzero in some lane, ascending (j*n + k, then D)
        j = (nzk[p] // n) % n
        k = nzk[p] % n + n * (nzk[p] // (n * n))  # a damping entry multiplies the velocity
        for l in range(L):
            F[j, l] -= Kl[p, l] * Y[k, l]
    if shared:  # per row, the monomials in ascending order (those of the scalar form)
        for k in range(monos.shape[0] // 2):
            a = monos[2 * k]
            u = monos[2 * k + 1]
            for r in range(n):
                c = cv[0, k * n + r]
                if c != 0.0:
                    for l in range(L):
                        F[r, l] -= (c * PR[a, l]) * Y[u, l]
    else:
        for p in range(nzc.shape[0]):
            k = nzc[p] // n
            r = nzc[p] % n
            a = monos[2 * k]
            u = monos[2 * k + 1]
            for l in range(L):
                F[r, l] -= (cv[p, l] * PR[a, l]) * Y[u, l]
    for i in range(n):
        for l in range(L):
            OUT[i, l] = Y[n + i, l]
    for r in range(n):
        for l in range(L):
            OUT[n + r, l] = Mi[r * n, l] * F[0, l]
        for j in range(1, n):
            for l in range(L):
                OUT[n + r, l] += Mi[r * n + j, l] * F[j, l]


@njit(cache=True, error_model="numpy")
def rhs_lanes_two(Y, OUT, LP, TAU):  # pragma: no cover - compiled
    """``n = 2`` constant mass: :func:`~microbeam.integrate.kernel_rhs.rhs_two_point` lane by lane.

    ``LP`` (:data:`TWO_ROWS`, L) holds the lane parameters of :func:`load_two`; one pass over
    the lanes reads two arrays and writes two, so the lane loop vectorises.
    """
    for l in range(Y.shape[1]):
        v0 = Y[2, l]
        v1 = Y[3, l]
        a0, a1, tau = rhs_two_point(
            Y[0, l], Y[1, l], v0, v1, LP[0, l], LP[1, l], LP[2, l], LP[3, l], LP[4, l], LP[5, l], LP[6, l],
            LP[7, l], LP[8, l], LP[9, l], LP[10, l], LP[11, l], LP[12, l], LP[13, l], LP[14, l], LP[15, l],
            LP[16, l], LP[17, l], LP[20, l], LP[21, l], LP[22, l], LP[23, l], LP[24, l], LP[25, l], LP[26, l],
            LP[27, l], LP[28, l], LP[29, l])
        OUT[0, l] = v0
        OUT[1, l] = v1
        OUT[2, l] = a0
        OUT[3, l] = a1
        TAU[l] = tau


@njit(cache=True, error_model="numpy")
def rhs_lanes_any(T, Y, OUT, P2, G, RUN, TAU, yl, ol, w):  # pragma: no cover - compiled
    """Lane by lane with :func:`rhs_eval` at the lane times ``T`` (lanes with ``RUN`` false are skipped).

    ``G`` (L,) holds the global index of each lane's trajectory; ``yl``, ``ol`` (2n,) and
    ``w`` are scratch.
    """
    m, L = Y.shape
    for l in range(L):
        if not RUN[l]:
            continue
        for i in range(m):
            yl[i] = Y[i, l]
        TAU[l] = rhs_eval(T[l], yl, ol, lane_pack(P2, G[l]), w)
        for i in range(m):
            OUT[i, l] = ol[i]


@njit(cache=True, error_model="numpy")
def rhs_scratch(n, L, P2):  # pragma: no cover - compiled
    """The scratch ``(TAU, F, PR, W)`` of :func:`rhs_lanes` for ``n`` coordinates and ``L`` lanes."""
    return np.empty(L), np.empty((n, L)), np.empty((P2[6].shape[0] // 2, L)), np.empty(L)


def rhs_lanes(v, T, Y, OUT, LD, P2, G, RUN, TAU, F, PR, W, yl, ol, w):
    """The form of the marker ``v`` (:data:`KINDS`), chosen at compile time by its type.

    ``LD = (Mi, Kl, nzk, lin, cv, shared, monos, pairs, nzc, LP)``: the lane arrays of
    :func:`rhs_lanes_const` followed by the ``LP`` of :func:`rhs_lanes_two`.
    """
    bits = marker_bits(v)
    if bits == 8:
        rhs_lanes_two(Y, OUT, LD[9], TAU)
    elif bits == 16:
        rhs_lanes_const(Y, OUT, LD[:9], TAU, F, PR, W)
    else:
        rhs_lanes_any(T, Y, OUT, P2, G, RUN, TAU, yl, ol, w)


@overload(rhs_lanes)
def _rhs_lanes_typed(v, T, Y, OUT, LD, P2, G, RUN, TAU, F, PR, W, yl, ol, w):  # pragma: no cover
    bits = v.bitwidth if isinstance(v, types.Integer) else 64
    if bits == 8:
        def two(v, T, Y, OUT, LD, P2, G, RUN, TAU, F, PR, W, yl, ol, w):
            rhs_lanes_two(Y, OUT, LD[9], TAU)
        return two
    if bits == 16:
        def const(v, T, Y, OUT, LD, P2, G, RUN, TAU, F, PR, W, yl, ol, w):
            rhs_lanes_const(Y, OUT, LD[:9], TAU, F, PR, W)
        return const

    def general(v, T, Y, OUT, LD, P2, G, RUN, TAU, F, PR, W, yl, ol, w):
        rhs_lanes_any(T, Y, OUT, P2, G, RUN, TAU, yl, ol, w)
    return general
