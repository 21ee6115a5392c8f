"""The vector field as the compiled kernels evaluate it: one state, a packed system (nondimensional).

These ``register_jitable`` functions compile into every kernel that calls them (scalar,
lane-batched, hybrid, CUDA), so the engines share one definition of the physics; the one-mode
form is inlined in the stage loops, the others are called (:func:`_inline_unrolled`). They
allocate nothing (scratch comes in ``w``). A system is packed by
:func:`~microbeam.integrate.system_pack.pack_rows` into ``P = (ints, Minv, K, lin, cmat, monos,
pairs, inert, prof)`` (:class:`~microbeam.integrate.system_pack.KernelSystem`):

* ``ints`` = ``(n, nmono, npair, mass, profile_kind)``; ``Minv``, ``K`` flattened (damped: ``[K, D]``);
* ``lin`` = ``[b, kq, kv, qref, cm, tip]`` (``6n``) then ``kc, tau0``;
* the cubic force over its distinct monomials: ``cubic_r = sum_k cmat[k n + r] * (q_s q_t) * q_u``
  over the monomials ``monos[k] = (pair, u)`` with ``pairs[pair] = (s, t)``, ``s <= t <= u``
  in lexicographic order, the coefficient being the sum of ``C[r, s, t, u]`` over the
  distinct permutations (exact for any tensor ``C``; monomials zero everywhere dropped,
  :func:`~microbeam.integrate.system_pack.cubic_monomials`). The loop over the rows of a
  monomial is contiguous, so it vectorises, and each row accumulates its terms in the
  monomial order;
* ``inert`` = ``[M0, mb, J0, Kc, Ct, Et, Z, alpha, beta]`` flattened (N = n - 1 modes) and
  ``prof`` the parameters of a prescribed hub motion (:func:`hub_motion`).

Constant mass (``mass == 0``, no profile): ``v' = Minv (b tau - K q - D v - cubic(q))``, the cubic
over its monomials (the same to the bit as the dense loop over ``C`` for a tensor with one
permutation per monomial, e.g. one mode). For one undamped mode (``n = 2``) :func:`rhs_two_point` is
the same arithmetic unrolled, state in registers (the ``"two"`` variant of :data:`VARIANTS`; a test
checks it equals the general form to the bit). Otherwise the configuration-dependent mass matrix and
the inertial forces of :func:`microbeam.integrate.rhs.rhs_full_np` are added and ``M(q) a = f`` is
solved by Cholesky; under a prescribed hub motion only the flexible rows are solved and the return
value is the hub torque the motion needs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import overload, register_jitable

#: Public: the variant markers and the right-hand side; the other functions are compiled building
#: blocks of the kernels (imported by name, documented by their one-line docstrings).
__all__ = ["VARIANTS", "rhs_eval", "rhs_two_point"]

_TWO_PI = 2.0 * math.pi


@register_jitable
def inert_offsets(N):  # pragma: no cover - compiled
    """Offsets of ``M0, mb, J0, Kc, Ct, Et, Z, alpha`` (beta follows alpha) in ``inert``."""
    o_m0 = 0
    o_mb = o_m0 + N * N
    o_j0 = o_mb + N
    o_kc = o_j0 + 1
    o_ct = o_kc + N * N
    o_et = o_ct + N * N * N
    o_z = o_et + N * N * N * N
    o_al = o_z + N * N * N * N
    return o_m0, o_mb, o_j0, o_kc, o_ct, o_et, o_z, o_al


@register_jitable
def scratch_size(n, npair):  # pragma: no cover - compiled
    """Length of the scratch vector ``w`` that :func:`rhs_eval` needs."""
    return npair + n * n + 5 * n + 4


@register_jitable
def hub_motion(kind, prm, t):  # pragma: no cover - compiled
    """Prescribed hub angle, rate and acceleration at ``t`` (all nondimensional).

    ``kind`` 1: constant rate ``prm[0]``; 2: spin-up to ``prm[0]`` over ``prm[1]`` with
    ``theta_dot = W/T (t - T/(2 pi) sin(2 pi t/T))``; 3: rest-to-rest slew by ``prm[0]``
    over ``prm[1]``, ``theta = theta_f (t/T - sin(2 pi t/T)/(2 pi))``.
    """
    if kind == 1:
        return prm[0] * t, prm[0], 0.0
    w = prm[0]
    T = prm[1]
    if kind == 2:
        if t >= T:
            return w * (0.5 * T + (t - T)), w, 0.0
        ph = _TWO_PI * t / T
        r = T / _TWO_PI
        return w / T * (0.5 * t * t + r * r * (math.cos(ph) - 1.0)), w / T * (t - r * math.sin(ph)), \
            w / T * (1.0 - math.cos(ph))
    if t >= T:
        return w, 0.0, 0.0
    ph = _TWO_PI * t / T
    return w * (t / T - math.sin(ph) / _TWO_PI), w / T * (1.0 - math.cos(ph)), \
        w / T * (_TWO_PI / T) * math.sin(ph)


@register_jitable(inline="always")
def torque_lin(y, n, lin):  # pragma: no cover - compiled
    """Feedback torque ``kq.(q - qref) + kv.v + kc (cm.q)^3 + tau0`` (arithmetic of ``rhs.torque``)."""
    tau = lin[6 * n + 1]
    for i in range(n):
        tau += lin[n + i] * (y[i] - lin[3 * n + i]) + lin[2 * n + i] * y[n + i]
    s = 0.0
    for i in range(n):
        s += lin[4 * n + i] * y[i]
    tau += lin[6 * n] * (s * s * s)
    return tau


@register_jitable(inline="always")
def _forces(y, tau, P, w, o_f, o_p):  # pragma: no cover - compiled
    """``f = b tau - K q - D v - cubic(q)`` into ``w[o_f:o_f+n]`` (pair products in ``w[o_p:]``)."""
    ints, K, lin, cmat, monos, pairs = P[0], P[2], P[3], P[4], P[5], P[6]
    n = ints[0]
    for k in range(ints[2]):
        w[o_p + k] = y[pairs[2 * k]] * y[pairs[2 * k + 1]]
    for j in range(n):
        f = lin[j] * tau
        for k in range(n):
            f -= K[j * n + k] * y[k]
        for k in range(K.shape[0] // n - n):  # the damping [K, D]: n terms, none when undamped
            f -= K[n * n + j * n + k] * y[n + k]
        w[o_f + j] = f
    for k in range(ints[1]):
        a = w[o_p + monos[2 * k]]
        u = y[monos[2 * k + 1]]
        for r in range(n):
            w[o_f + r] -= (cmat[k * n + r] * a) * u


@register_jitable
def chol_solve(a, ld, k, x):  # pragma: no cover - compiled
    """Solve ``A z = x`` in place for the leading ``k x k`` block of the SPD ``a`` (row stride ``ld``).

    The lower triangle of ``a`` is overwritten with the Cholesky factor; a matrix that is
    not positive definite gives NaN (reported by the engines as NONFINITE).
    """
    for j in range(k):
        s = a[j * ld + j]
        for p in range(j):
            s -= a[j * ld + p] * a[j * ld + p]
        d = math.sqrt(s) if s > 0.0 else math.nan
        a[j * ld + j] = d
        for i in range(j + 1, k):
            s = a[i * ld + j]
            for p in range(j):
                s -= a[i * ld + p] * a[j * ld + p]
            a[i * ld + j] = s / d
    for i in range(k):
        s = x[i]
        for p in range(i):
            s -= a[i * ld + p] * x[p]
        x[i] = s / a[i * ld + i]
    for i in range(k - 1, -1, -1):
        s = x[i]
        for p in range(i + 1, k):
            s -= a[p * ld + i] * x[p]
        x[i] = s / a[i * ld + i]


@register_jitable
def _rhs_inertial(t, y, out, P, w):  # pragma: no cover - compiled
    """Configuration-dependent mass matrix and/or prescribed hub motion (module docstring)."""
    ints, inert = P[0], P[7]
    n = ints[0]
    N = n - 1
    pk = ints[4]
    o_p = 0
    o_f = ints[2]
    o_m = o_f + n
    o_y = o_m + n * n
    o_a = o_y + 2 * n
    ys = w[o_y : o_y + 2 * n]
    for i in range(2 * n):
        ys[i] = y[i]
    th_dd = 0.0
    if pk > 0:
        th, th_d, th_dd = hub_motion(pk, P[8], t)
        ys[N] = th
        ys[n + N] = th_d
        tau = 0.0
    else:
        tau = torque_lin(ys, n, P[3])
        th_d = ys[n + N]
    _forces(ys, tau, P, w, o_f, o_p)
    o_m0, o_mb, o_j0, o_kc, o_ct, o_et, o_z, o_al = inert_offsets(N)
    alpha = inert[o_al]
    beta = inert[o_al + 1]
    qf = ys[:N]
    qd = ys[n : n + N]
    mtt = inert[o_j0]
    hub = 0.0
    for v in range(N):
        m0q = 0.0
        kcq = 0.0
        gq = 0.0
        fl = 0.0
        zc = 0.0
        yv = 0.0
        for r in range(N):
            m0q += inert[o_m0 + v * N + r] * qf[r]
            kcq += inert[o_kc + v * N + r] * qf[r]
            for s in range(N):
                c_vrs = inert[o_ct + (v * N + r) * N + s]
                yv += (inert[o_ct + (r * N + s) * N + v] - 0.5 * c_vrs) * qf[r] * qf[s]
                gq += 2.0 * (inert[o_ct + (r * N + v) * N + s] - c_vrs) * qf[s] * qd[r]
                hub -= beta * c_vrs * qf[v] * qd[r] * qd[s]
                for u in range(N):
                    e = inert[o_et + ((v * N + r) * N + s) * N + u]
                    fl += e * qf[r] * qd[s] * qd[u]
                    zc += inert[o_z + ((v * N + r) * N + s) * N + u] * qf[r] * qf[s] * qf[u]
        for tt in range(N):
            mff = inert[o_m0 + v * N + tt]
            for r in range(N):
                for s in range(N):
                    mff += beta * inert[o_et + ((v * N + r) * N + tt) * N + s] * qf[r] * qf[s]
            w[o_m + v * n + tt] = mff
        mtf = inert[o_mb + v] + beta * yv
        w[o_m + N * n + v] = mtf
        w[o_m + v * n + N] = mtf
        mtt += alpha * qf[v] * m0q + beta * (-qf[v] * kcq + qf[v] * zc)
        w[o_f + v] += -beta * (th_d * gq + fl) + th_d * th_d * (alpha * m0q - beta * kcq + 2.0 * beta * zc)
        hub += -2.0 * th_d * (alpha * qd[v] * m0q + beta * (-qd[v] * kcq + 2.0 * zc * qd[v]))
    w[o_m + N * n + N] = mtt
    w[o_f + N] += hub
    for i in range(n):
        out[i] = ys[n + i]
    a = w[o_a : o_a + n]
    if pk == 0:
        for i in range(n):
            a[i] = w[o_f + i]
        chol_solve(w[o_m:], n, n, a)
        for i in range(n):
            out[n + i] = a[i]
        return tau
    for v in range(N):
        a[v] = w[o_f + v] - w[o_m + N * n + v] * th_dd
    chol_solve(w[o_m:], n, N, a)
    tau = w[o_m + N * n + N] * th_dd - w[o_f + N]
    for v in range(N):
        out[n + v] = a[v]
        tau += w[o_m + N * n + v] * a[v]
    out[n + N] = th_dd
    return tau


@register_jitable(inline="always")
def rhs_const(y, out, P, w):  # pragma: no cover - compiled
    """Constant-mass ``y' = f(y)`` of a packed system into ``out``; returns the torque."""
    ints = P[0]
    n = ints[0]
    Minv = P[1]
    tau = torque_lin(y, n, P[3])
    o_f = ints[2]
    _forces(y, tau, P, w, o_f, 0)
    for i in range(n):
        out[i] = y[n + i]
    for r in range(n):
        acc = Minv[r * n] * w[o_f]
        for j in range(1, n):
            acc += Minv[r * n + j] * w[o_f + j]
        out[n + r] = acc
    return tau


@register_jitable
def rhs_two_point(q0, q1, v0, v1, m00, m01, m10, m11, k00, k01, k10, k11, b0, b1, kq0, kq1, kv0, kv1, r0, r1,
                  s0, s1, kc, tau0, c0, c1, c2, c3, c4, c5, c6, c7):  # pragma: no cover - compiled
    """One mode (``n = 2``): :func:`rhs_const` unrolled; returns ``(v0', v1', tau)``.

    The operations are those of the general form in the same order, so the result is the
    same to the bit. Everything is dimensionless.

    Parameters
    ----------
    q0, q1, v0, v1, m00, m01, m10, m11, k00, k01, k10, k11 : float
        The state (q_f, q_theta, their rates), ``Minv`` (eq. 4) and ``K``, row-major.
    b0, b1, kq0, kq1, kv0, kv1, r0, r1, s0, s1, kc, tau0 : float
        Input vector ``b``, linear gains, reference ``qref``, cubic feedback ``kc (s . q)^3``
        and constant torque.
    c0, c1, c2, c3, c4, c5, c6, c7 : float
        The cubic matrix of the monomials ``000, 001, 011, 111`` (``c[2 k + r]``).

    Returns
    -------
    tuple of float
        ``(v0', v1', tau)``: the accelerations and the torque.
    """
    tau = tau0
    tau += kq0 * (q0 - r0) + kv0 * v0
    tau += kq1 * (q1 - r1) + kv1 * v1
    s = 0.0
    s += s0 * q0
    s += s1 * q1
    tau += kc * (s * s * s)
    p00 = q0 * q0
    p01 = q0 * q1
    p11 = q1 * q1
    f0 = b0 * tau
    f0 -= k00 * q0
    f0 -= k01 * q1
    f1 = b1 * tau
    f1 -= k10 * q0
    f1 -= k11 * q1
    f0 -= (c0 * p00) * q0
    f1 -= (c1 * p00) * q0
    f0 -= (c2 * p00) * q1
    f1 -= (c3 * p00) * q1
    f0 -= (c4 * p01) * q1
    f1 -= (c5 * p01) * q1
    f0 -= (c6 * p11) * q1
    f1 -= (c7 * p11) * q1
    a0 = m00 * f0
    a0 += m01 * f1
    a1 = m10 * f0
    a1 += m11 * f1
    return a0, a1, tau


@register_jitable
def rhs_two(y, out, P):  # pragma: no cover - compiled
    """:func:`rhs_two_point` on a packed one-mode system (``y``, ``out`` of length 4); returns tau."""
    Mi, K, lin, c = P[1], P[2], P[3], P[4]
    a0, a1, tau = rhs_two_point(y[0], y[1], y[2], y[3], Mi[0], Mi[1], Mi[2], Mi[3], K[0], K[1], K[2], K[3],
                                lin[0], lin[1], lin[2], lin[3], lin[4], lin[5], lin[6], lin[7], lin[8],
                                lin[9], lin[12], lin[13], c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7])
    out[0] = y[2]
    out[1] = y[3]
    out[2] = a0
    out[3] = a1
    return tau


@register_jitable(inline="always")
def rhs_eval(t, y, out, P, w):  # pragma: no cover - compiled
    """``y' = f(t, y)`` of a packed system into ``out``; returns the hub torque (module docstring).

    Parameters
    ----------
    t : float
        Nondimensional time (used by a prescribed hub motion only).
    y, out : 1-D arrays of length 2n
        State ``[q, v]`` and its derivative (must not alias).
    P : tuple
        The packed system.
    w : 1-D array
        Scratch of at least :func:`scratch_size` entries.
    """
    ints = P[0]
    if ints[3] != 0 or ints[4] != 0:
        return _rhs_inertial(t, y, out, P, w)
    return rhs_const(y, out, P, w)


def marker_bits(marker):
    """Bit width of a variant marker (a compile-time constant in compiled code)."""
    return np.asarray(marker).dtype.itemsize * 8


@overload(marker_bits)
def _marker_bits_typed(marker):  # pragma: no cover - compiled
    bits = marker.bitwidth if isinstance(marker, types.Integer) else 64
    return lambda marker: bits


def rhs_v(marker, t, y, out, P, w):
    """:func:`rhs_two`, :func:`rhs_const` or :func:`rhs_eval`, chosen by the *type* of ``marker``.

    Each variant (:data:`VARIANTS`) is compiled and cached only when used: an 8-bit integer
    selects the unrolled one-mode form, a 16-bit one the constant-mass form, a 64-bit one the
    general one. Called from Python (the CUDA simulator), it decides by the marker's dtype.
    """
    bits = marker_bits(marker)
    if bits == 8:
        return rhs_two(y, out, P)
    if bits == 16:
        return rhs_const(y, out, P, w)
    return rhs_eval(t, y, out, P, w)  # compiled: see _inline_unrolled; rhs_v_cold is never inlined


def rhs_v_cold(marker, t, y, out, P, w):
    """:func:`rhs_v` compiled as a call, not inlined (for the rarely taken evaluations of a kernel)."""
    return rhs_v(marker, t, y, out, P, w)


def _rhs_v_impl(marker, t, y, out, P, w):  # pragma: no cover - compiled
    bits = marker.bitwidth if isinstance(marker, types.Integer) else 64
    if bits == 8:
        return lambda marker, t, y, out, P, w: rhs_two(y, out, P)
    if bits == 16:
        return lambda marker, t, y, out, P, w: rhs_const(y, out, P, w)
    return lambda marker, t, y, out, P, w: rhs_eval(t, y, out, P, w)


def _inline_unrolled(expr, caller_info, callee_info) -> bool:  # pragma: no cover - compile time
    """Cost model of :func:`rhs_v`: inline the one-mode form, call the others (one copy, not per stage)."""
    marker = caller_info.typemap[expr.args[0].name]
    return isinstance(marker, types.Integer) and marker.bitwidth == 8


overload(rhs_v, inline=_inline_unrolled)(_rhs_v_impl)
overload(rhs_v_cold)(_rhs_v_impl)
#: Variant markers of the kernels by name: unrolled one-mode, constant mass, general (variable mass, profile).
VARIANTS = {"two": np.int8(1), "lanes": np.int16(0), "any": np.int64(2)}
