"""Linearisation of a :class:`~microbeam.integrate.system.PolySystem` about its set point (nondimensional)."""

from __future__ import annotations

from typing import Any

import numpy as np

from microbeam.errors import ParameterError

__all__ = ["state_matrix"]


def state_matrix(system: Any) -> np.ndarray:
    """Jacobian of the vector field at the set point ``q = qref, v = 0`` (single or batched).

    The linear part of the cubic feedback about a nonzero set point is kept
    (``kq + 3 kc (cm.qref)^2 cm``), as is the tangent stiffness of the cubic tensor; a damping
    matrix ``D`` (when the system has one) enters the velocity block as ``-Minv D``.

    Parameters
    ----------
    system : PolySystem
        A constant-mass system (single or batched).

    Returns
    -------
    numpy.ndarray
        ``(..., 2n, 2n)`` nondimensional state matrices.

    Raises
    ------
    ParameterError
        If the set point is not an equilibrium (then a linearisation about it says
        nothing about stability).
    """
    n = system.n
    Minv, K, C, b = (np.asarray(getattr(system, k)) for k in ("Minv", "K", "C", "b"))
    kq, kv, q, cm = (np.asarray(getattr(system, k)) for k in ("kq", "kv", "qref", "cm"))
    kc, tau0 = np.asarray(system.kc)[..., None], np.asarray(system.tau0)[..., None]
    s = np.sum(cm * q, axis=-1, keepdims=True)
    cubic = np.einsum("...rstu,...s,...t,...u->...r", C, q, q, q)
    force = b * (kc * s**3 + tau0) - np.einsum("...rs,...s->...r", K, q) - cubic
    residual = np.einsum("...rs,...s->...r", Minv, force)
    scale = 1.0 + np.max(np.abs(q), axis=-1)
    bad = np.max(np.abs(residual), axis=-1) > 1e-12 * scale
    if np.any(bad):
        i = np.unravel_index(int(np.argmax(bad)), np.shape(bad)) if np.ndim(bad) else ()
        raise ParameterError(
            f"The set point qref = {q[i].tolist()} is not an equilibrium of the closed loop "
            f"(acceleration {residual[i].tolist()} there); use a feedback law whose set point has "
            "zero deflection and no net torque."
        )
    dcubic = 3.0 * np.einsum("...rstu,...t,...u->...rs", C, q, q)  # C symmetric in (s, t, u)
    kq_eff = kq + 3.0 * kc * s**2 * cm
    shape = (*np.broadcast_shapes(Minv.shape[:-2], kq.shape[:-1]), 2 * n, 2 * n)
    a = np.zeros(shape, dtype=np.result_type(Minv, K, kq, kv))  # object arrays of balls stay balls
    a[..., :n, n:] = np.eye(n)
    a[..., n:, :n] = Minv @ (b[..., :, None] * kq_eff[..., None, :] - K - dcubic)
    a[..., n:, n:] = Minv @ (b[..., :, None] * kv[..., None, :])
    d = getattr(system, "D", None)
    if d is not None:  # the damping force -D v
        a[..., n:, n:] = a[..., n:, n:] - Minv @ np.asarray(d)
    return a
