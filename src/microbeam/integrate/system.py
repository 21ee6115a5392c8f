"""The polynomial closed-loop vector field integrated by :mod:`microbeam.integrate`.

Every plant/controller pair of the package (controlled-Lagrangian, PD and LQR feedback)
is written in one nondimensional form. With ``n`` generalised coordinates ``q`` (the
``N = n - 1`` flexible modal coordinates first, the hub angle last), velocities ``v`` and
state ``y = [q, v]`` of size ``2n``, in nondimensional time ``s``::

    q' = v
    v' = Minv @ (b * tau - K @ q - cubic(q))
    cubic(q)_r = sum_{s,t,u} C[r, s, t, u] q_s q_t q_u
    tau = kq @ (q - qref) + kv @ v + kc * (cm @ q)**3 + tau0

This module holds the parameters (:class:`PolySystem`), the compiled right-hand side
(:func:`rhs`) and torque (:func:`torque`) used by the engines, and pure-numpy versions
(:meth:`PolySystem.rhs_np`, :func:`torque_np`) that serve as independent references and
as the right-hand side for :func:`scipy.integrate.solve_ivp`.

All quantities are nondimensional (time in units of the model's time scale, torque in
units of the model's torque scale); the arrays are float64.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from microbeam.errors import ParameterError

__all__ = ["PolyParams", "PolySystem", "rhs", "torque", "torque_np"]

#: The parameters in the argument order of :func:`rhs` and :func:`torque`:
#: ``(Minv, K, C, b, kq, kv, qref, cm, kc, tau0)``.
PolyParams: TypeAlias = tuple[
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    float,
    float,
]


@njit(cache=True, error_model="numpy", fastmath=False)
def torque(y, Minv, K, C, b, kq, kv, qref, cm, kc, tau0):  # pragma: no cover - compiled
    """Control torque of one state (compiled).

    Parameters
    ----------
    y : ndarray, shape (2n,)
        State ``[q, v]`` (nondimensional).
    Minv, K, C, b, kq, kv, qref, cm, kc, tau0
        System parameters, see :class:`PolySystem`. ``Minv``, ``K`` and ``C`` are unused
        but accepted so that every compiled function takes ``*PolySystem.params()``.

    Returns
    -------
    float
        ``tau = kq @ (q - qref) + kv @ v + kc * (cm @ q)**3 + tau0`` (nondimensional torque).
    """
    n = b.shape[0]
    tau = tau0
    for i in range(n):
        tau += kq[i] * (y[i] - qref[i]) + kv[i] * y[n + i]
    s = 0.0
    for i in range(n):
        s += cm[i] * y[i]
    tau += kc * (s * s * s)
    return tau


@njit(cache=True, error_model="numpy", fastmath=False)
def rhs(y, out, Minv, K, C, b, kq, kv, qref, cm, kc, tau0):  # pragma: no cover - compiled
    """Right-hand side ``y' = f(y)`` of the closed loop (compiled, allocation free).

    Terms of the cubic tensor that are exactly zero are skipped (the tensor is usually
    sparse); for finite states this does not change the result.

    Parameters
    ----------
    y : ndarray, shape (2n,)
        State ``[q, v]`` (nondimensional).
    out : ndarray, shape (2n,)
        Written with ``y'`` (derivative with respect to nondimensional time). Must not
        alias ``y``.
    Minv, K, C, b, kq, kv, qref, cm, kc, tau0
        System parameters in the order of :meth:`PolySystem.params`.

    Returns
    -------
    float
        The torque ``tau`` at ``y`` (a by-product of the evaluation).
    """
    n = b.shape[0]
    tau = torque(y, Minv, K, C, b, kq, kv, qref, cm, kc, tau0)
    for i in range(n):
        out[i] = y[n + i]
        out[n + i] = 0.0
    for j in range(n):
        f = b[j] * tau
        for k in range(n):
            f -= K[j, k] * y[k]
        for s in range(n):
            ys = y[s]
            for t in range(n):
                yst = ys * y[t]
                for u in range(n):
                    c = C[j, s, t, u]
                    if c != 0.0:  # the cubic tensor is usually sparse
                        f -= c * yst * y[u]
        for r in range(n):
            out[n + r] += Minv[r, j] * f
    return tau


def _frozen_array(name: str, value: ArrayLike, shape: tuple[int, ...], hint: str) -> np.ndarray:
    """Return a read-only C-contiguous float64 copy of ``value``, checked against ``shape``."""
    try:
        arr = np.array(value, dtype=np.float64, order="C")
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name} = {value!r} cannot be converted to a float64 array; pass {hint}."
        ) from exc
    if arr.shape != shape:
        raise ParameterError(f"{name} has shape {arr.shape} but shape {shape} is required; pass {hint}.")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ParameterError(
            f"{name} contains a non-finite entry ({arr[tuple(bad)]} at index {tuple(bad)}); "
            "every parameter must be finite, so replace NaN/inf by a finite value."
        )
    arr.setflags(write=False)
    return arr


def _finite_scalar(name: str, value: object) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} = {value!r} is not a real number; pass a float.") from exc
    if not math.isfinite(x):
        raise ParameterError(f"{name} = {x} must be finite; pass a finite float.")
    return x


@dataclass(frozen=True, eq=False)
class PolySystem:
    """Parameters of the polynomial closed loop (see the module docstring).

    All fields are nondimensional and are stored as read-only C-contiguous float64
    arrays (validated at construction).

    Parameters
    ----------
    Minv : array_like, shape (n, n)
        Inverse of the mass matrix.
    K : array_like, shape (n, n)
        Linear stiffness matrix.
    C : array_like, shape (n, n, n, n)
        Cubic stiffness tensor, ``cubic(q)_r = sum C[r, s, t, u] q_s q_t q_u``.
    b : array_like, shape (n,)
        Input vector of the torque.
    kq, kv : array_like, shape (n,)
        Position and velocity feedback gains (torque per unit coordinate / velocity).
    qref : array_like, shape (n,)
        Reference configuration of the position feedback.
    cm : array_like, shape (n,)
        Combination of coordinates entering the cubic feedback term.
    kc : float
        Cubic feedback gain.
    tau0 : float
        Constant torque offset.

    Raises
    ------
    ParameterError
        If a shape does not match ``n = Minv.shape[0]`` or an entry is not finite.
    """

    Minv: np.ndarray
    K: np.ndarray
    C: np.ndarray
    b: np.ndarray
    kq: np.ndarray
    kv: np.ndarray
    qref: np.ndarray
    cm: np.ndarray
    kc: float
    tau0: float

    def __post_init__(self) -> None:
        minv = np.asarray(self.Minv)
        if minv.ndim != 2 or minv.shape[0] != minv.shape[1] or minv.shape[0] < 1:
            raise ParameterError(
                f"Minv has shape {minv.shape} but a square (n, n) matrix with n >= 1 is "
                "required; pass the inverse mass matrix of the n generalised coordinates."
            )
        n = minv.shape[0]
        vec = f"a vector of length n = {n}"
        fields = {
            "Minv": ((n, n), f"the (n, n) = ({n}, {n}) inverse mass matrix"),
            "K": ((n, n), f"the (n, n) = ({n}, {n}) stiffness matrix"),
            "C": ((n, n, n, n), f"the (n, n, n, n) cubic stiffness tensor with n = {n}"),
            "b": ((n,), vec),
            "kq": ((n,), vec),
            "kv": ((n,), vec),
            "qref": ((n,), vec),
            "cm": ((n,), vec),
        }
        for name, (shape, hint) in fields.items():
            object.__setattr__(self, name, _frozen_array(name, getattr(self, name), shape, hint))
        object.__setattr__(self, "kc", _finite_scalar("kc", self.kc))
        object.__setattr__(self, "tau0", _finite_scalar("tau0", self.tau0))

    @property
    def n(self) -> int:
        """Number of generalised coordinates ``n = N + 1``."""
        return int(self.b.shape[0])

    @property
    def n_states(self) -> int:
        """Size ``2n`` of the state ``y = [q, v]``."""
        return 2 * self.n

    def params(self) -> PolyParams:
        """Parameters in the argument order of :func:`rhs` and :func:`torque`.

        Returns
        -------
        tuple
            ``(Minv, K, C, b, kq, kv, qref, cm, kc, tau0)``.
        """
        return (
            self.Minv,
            self.K,
            self.C,
            self.b,
            self.kq,
            self.kv,
            self.qref,
            self.cm,
            self.kc,
            self.tau0,
        )

    def rhs_np(self, t: float, y: ArrayLike) -> np.ndarray:
        """Right-hand side in pure numpy, signature of :func:`scipy.integrate.solve_ivp`.

        Parameters
        ----------
        t : float
            Nondimensional time (unused: the system is autonomous).
        y : array_like, shape (2n,)
            State ``[q, v]``.

        Returns
        -------
        ndarray, shape (2n,)
            ``y'`` (derivative with respect to nondimensional time).
        """
        y = np.asarray(y, dtype=np.float64)
        n = self.n
        q, v = y[:n], y[n:]
        tau = torque_np(y, self)
        cubic = np.einsum("rstu,s,t,u->r", self.C, q, q, q)
        return np.concatenate([v, self.Minv @ (self.b * tau - self.K @ q - cubic)])

    def torque_np(self, Y: ArrayLike) -> np.ndarray | float:
        """Torque of one state or of a stack of states; see :func:`torque_np`.

        Parameters
        ----------
        Y : array_like, shape (m, 2n) or (2n,)
            States ``[q, v]`` (nondimensional).

        Returns
        -------
        ndarray or float
            The nondimensional torque.
        """
        return torque_np(Y, self)


def torque_np(Y: ArrayLike, params: PolySystem | PolyParams) -> np.ndarray | float:
    """Control torque of many states at once (pure numpy, vectorised).

    Parameters
    ----------
    Y : array_like, shape (m, 2n) or (2n,)
        States ``[q, v]`` (nondimensional), one per row.
    params : PolySystem or tuple
        The system, or its :meth:`PolySystem.params` tuple.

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
    if isinstance(params, PolySystem):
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
