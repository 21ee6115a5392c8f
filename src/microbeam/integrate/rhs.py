"""The polynomial closed-loop vector field, compiled (for the engines) and in numpy (reference).

With ``n`` generalised coordinates ``q`` (the ``N = n - 1`` flexible modal coordinates
first, the hub angle last), velocities ``v`` and state ``y = [q, v]`` of size ``2n``, in
nondimensional time ``s``::

    q' = v
    v' = Minv @ (b * tau - K @ q - D @ v - cubic(q))      (D: the optional damping, else 0)
    cubic(q)_r = sum_{s,t,u} C[r, s, t, u] q_s q_t q_u
    tau = kq @ (q - qref) + kv @ v + kc * (cm @ q)**3 + tau0

These are the numpy references (vectorised, written from the equations): the independent
check of the one compiled right-hand side every kernel calls
(:func:`microbeam.integrate.kernel_rhs.rhs_v`) and the right-hand side of the scipy methods.
All quantities are nondimensional.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from microbeam.errors import ParameterError

__all__ = ["rhs_full_np", "rhs_np", "torque_np"]


def torque_np(Y: ArrayLike, params: tuple) -> np.ndarray | float:
    """Control torque of many states at once (pure numpy, vectorised).

    Parameters
    ----------
    Y : array_like, shape (m, 2n) or (2n,)
        States ``[q, v]`` (nondimensional), one per row.
    params : PolySystem or tuple
        An unbatched system, or its ``(Minv, K, C, b, kq, kv, qref, cm, kc, tau0)``
        (:meth:`~microbeam.integrate.system.PolySystem.params`).

    Returns
    -------
    ndarray, shape (m,), or float
        ``tau = kq @ (q - qref) + kv @ v + kc * (cm @ q)**3 + tau0`` (nondimensional
        torque); a float when ``Y`` is one state.

    Raises
    ------
    ParameterError
        If the last axis of ``Y`` is not ``2n``.
    """
    if hasattr(params, "params"):
        params = params.params()
    _, _, _, b, kq, kv, qref, cm, kc, tau0 = params
    n = int(np.shape(b)[0])
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim not in (1, 2) or Y.shape[-1] != 2 * n:
        raise ParameterError(
            f"Y has shape {Y.shape} but states of length 2n = {2 * n} are required; pass an "
            f"(m, {2 * n}) array of states [q, v] (or one state of length {2 * n})."
        )
    Q = Y[..., :n]
    V = Y[..., n:]
    s = Q @ cm
    tau = (Q - qref) @ kq + V @ kv + kc * s**3 + tau0
    return float(tau) if Y.ndim == 1 else tau


def rhs_np(y: ArrayLike, params: tuple, D: ArrayLike | None = None) -> np.ndarray:
    """Right-hand side ``y' = f(y)`` of one state in pure numpy (a reference of the compiled forms).

    Parameters
    ----------
    y : array_like, shape (2n,)
        State ``[q, v]``.
    params : tuple
        ``(Minv, K, C, b, kq, kv, qref, cm, kc, tau0)`` of one system.
    D : array_like, shape (n, n), optional
        Damping matrix (the force ``-D v``); None: undamped.

    Returns
    -------
    ndarray, shape (2n,)
        ``y'`` (derivative with respect to nondimensional time).
    """
    Minv, K, C, b = params[:4]
    y = np.asarray(y, dtype=np.float64)
    n = b.shape[0]
    q, v = y[:n], y[n:]
    cubic = np.einsum("rstu,s,t,u->r", C, q, q, q)
    f = b * torque_np(y, params) - K @ q - cubic
    if D is not None:
        f = f - np.asarray(D) @ v
    return np.concatenate([v, Minv @ f])


def rhs_full_np(t: float, y: ArrayLike, system) -> tuple[np.ndarray, float]:
    """Right-hand side with a configuration-dependent mass matrix and/or a prescribed hub (numpy).

    The reference of the compiled :func:`microbeam.integrate.kernel_rhs.rhs_eval` and the
    right-hand side of the scipy methods for such systems, written from the equations with
    ``einsum`` (``N = n - 1`` modes, ``qf = q[:N]``, ``qfd = v[:N]``, ``thd = v[N]``)::

        f    = b tau - K q - D v - C(q, q, q)        (tau: the feedback law; 0 under a profile)
        Y    = Ct(qf, qf, .) - 0.5 Ct(., qf, qf)
        Mff  = M0 + beta Et[v, r, t, s] qf_r qf_s,   Mtf = mb + beta Y
        Mtt  = J0 + alpha qf.M0.qf + beta (-qf.Kc.qf + Z(qf, qf, qf, qf))
        G    = 2 (Ct[u, v, s] qf_s - Ct[v, u, s] qf_s)            (antisymmetric, [v, u])
        f_f += -beta (thd G.qfd + Et(., qf, qfd, qfd))
               + thd^2 (alpha M0.qf - beta Kc.qf + 2 beta Z(., qf, qf, qf))
        f_h += -2 thd (alpha qfd.M0.qf + beta (-qfd.Kc.qf + 2 Z(., qf, qf, qf).qfd)) - beta Ct(qf, qfd, qfd)
        M(q) a = f,  M = [[Mff, Mtf^T], [Mtf, Mtt]]

    Under a prescribed hub motion ``theta, thd, thdd`` come from the profile, the flexible
    rows solve ``Mff a_f = f_f - Mtf thdd`` and the torque is ``Mtf.a_f + Mtt thdd - f_h``.

    Parameters
    ----------
    t : float
        Nondimensional time.
    y : array_like, shape (2n,)
        State ``[q, v]``.
    system : PolySystem
        One system (its mass fields may be None: constant mass ``Minv^-1``).

    Returns
    -------
    ydot : numpy.ndarray
        ``(2n,)`` derivative with respect to nondimensional time.
    tau : float
        The torque (feedback, or the one a prescribed motion needs).
    """
    y = np.array(y, dtype=np.float64)
    n = system.n
    N = n - 1
    profile = system.profile
    if profile is not None:
        y[N], y[n + N], thdd = profile.motion(t)
        tau = 0.0
    else:
        tau = torque_np(y, system.params())
    q, v = y[:n], y[n:]
    f = system.b * tau - system.K @ q - np.einsum("rstu,s,t,u->r", system.C, q, q, q)
    if system.D is not None:
        f = f - system.D @ v
    qf, qfd, thd = q[:N], v[:N], v[N]
    if system.M0 is None:
        return np.concatenate([v, system.Minv @ f]), tau
    al, be = system.alpha, system.beta
    M0, Kc, Ct, Et, Z = system.M0, system.Kc, system.Ct, system.Et, system.Z
    Y = np.einsum("rsv,r,s->v", Ct, qf, qf) - 0.5 * np.einsum("vrs,r,s->v", Ct, qf, qf)
    Mff = M0 + be * np.einsum("vrts,r,s->vt", Et, qf, qf)
    Mtf = system.mb + be * Y
    Z4 = np.einsum("rstu,r,s,t,u->", Z, qf, qf, qf, qf)
    Mtt = system.J0 + al * qf @ M0 @ qf + be * (-qf @ Kc @ qf + Z4)
    G = 2.0 * (np.einsum("uvs,s->vu", Ct, qf) - np.einsum("vus,s->vu", Ct, qf))
    Fl = np.einsum("vrst,r,s,t->v", Et, qf, qfd, qfd)
    Zc = np.einsum("vstu,s,t,u->v", Z, qf, qf, qf)
    f[:N] += -be * (thd * G @ qfd + Fl) + thd**2 * (al * M0 @ qf - be * Kc @ qf + 2.0 * be * Zc)
    f[N] += -2.0 * thd * (al * qfd @ M0 @ qf + be * (-qfd @ Kc @ qf + 2.0 * Zc @ qfd)) \
        - be * np.einsum("suv,s,u,v->", Ct, qf, qfd, qfd)
    if profile is None:
        M = np.block([[Mff, Mtf[:, None]], [Mtf[None, :], np.array([[Mtt]])]])
        return np.concatenate([v, np.linalg.solve(M, f)]), tau
    af = np.linalg.solve(Mff, f[:N] - Mtf * thdd)
    return np.concatenate([v, af, [thdd]]), float(Mtf @ af + Mtt * thdd - f[N])
