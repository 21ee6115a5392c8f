"""Exact discretisation of the linearised loop: zero-order hold with a computation delay.

Over one period ``[kT, (k+1)T)`` the hold applies ``u[k-d-1]`` on ``[kT, kT + theta T)`` and
``u[k-d]`` on ``[kT + theta T, (k+1)T)`` (delay ``tau_d = (d + theta) T``, see
:mod:`microbeam.implement.implementation`). Integrating ``x' = A x + B u`` over the period exactly gives

    x[k+1] = Phi x[k] + Gamma1 u[k-d-1] + Gamma0 u[k-d],
    Phi = e^{AT},  Gamma0 = int_0^{(1-theta)T} e^{As} ds B,
    Gamma1 = e^{A(1-theta)T} int_0^{theta T} e^{As} ds B        (Gamma0 + Gamma1: the plain ZOH).

With ``M = [[A, B], [0, 0]]``, ``expm(M t) = [[e^{At}, int_0^t e^{As} ds B], [0, 1]]`` (Van Loan,
"Computing integrals involving the matrix exponential", IEEE Trans. Autom. Control 23, 1978);
the two exponentials ``expm(M (1-theta) T)`` and ``expm(M theta T)`` are one batched call. ``A``
is never inverted (it is singular: the free hub is a double integrator), the result is exact
for any ``T``, and it is computed in the plant's nondimensional units where ``||A T|| =
O(omega_1 T)`` (Franklin, Powell and Workman, *Digital Control of Dynamic Systems*, 1998, sec.
4.3.4; Astrom and Wittenmark, *Computer-Controlled Systems*, 1997, sec. 2.3).

The past commands are kept in registers, oldest first, ``xi[k] = (x[k], u[k-r], ..., u[k-1])``
with ``r = d + [theta > 0]`` registers, so that ``xi[k+1] = Aa xi[k] + Ba u[k]``. The law
``u[k] = K x[k]`` closes the loop: ``xi[k+1] = (Aa + Ba K Sx) xi[k]``, asymptotically stable if
and only if the spectral radius ``rho`` of that matrix is < 1. Every function broadcasts over
leading axes of the period (one plant at many rates in one call).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike

from microbeam.batch import real_array
from microbeam.errors import ParameterError

__all__ = ["SampledPlant", "augment", "sample", "spectral_radius", "state_feedback", "zoh"]


def zoh(
    a: np.ndarray, b: np.ndarray, period: ArrayLike, theta: ArrayLike = 0.0, *,
    expm: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order hold with the input switching at ``theta T`` (one batched ``expm``).

    Parameters
    ----------
    a : numpy.ndarray
        ``(n, n)`` continuous state matrix (nondimensional).
    b : numpy.ndarray
        ``(n,)`` input column.
    period : float or array_like
        Sample period(s) T in the same time unit; an array gives a stack.
    theta : float or array_like
        Fraction(s) of the period before the new command acts, ``0 <= theta < 1`` (broadcast
        with ``period``).
    expm : callable, optional
        Matrix exponential of a stack ``(..., m, m)``; default ``scipy.linalg.expm``.
        :mod:`microbeam.certify` passes a validated enclosure for matrices of balls.

    Returns
    -------
    tuple of numpy.ndarray
        ``Phi (..., n, n)``, ``Gamma0 (..., n)``, ``Gamma1 (..., n)`` of the module docstring.
    """
    th = np.asarray(theta, dtype=float)
    if not np.all((th >= 0.0) & (th < 1.0)):
        raise ParameterError(f"theta = {theta!r} must satisfy 0 <= theta < 1; put whole periods in d.")
    a = real_array(a)
    n = a.shape[-1]
    t, th = np.broadcast_arrays(np.asarray(period, dtype=float), th)
    m = np.zeros((n + 1, n + 1), dtype=np.result_type(a, real_array(b)))
    m[:n, :n] = a
    m[:n, n] = b
    split = bool(np.any(th > 0))
    times = np.stack([(1.0 - th) * t, th * t]) if split else t[None]
    e = (sla.expm if expm is None else expm)(times[..., None, None] * m)
    phi, g0 = e[0, ..., :n, :n], e[0, ..., :n, n]
    if not split:
        return phi, g0, np.zeros_like(g0)
    return phi @ e[1, ..., :n, :n], g0, np.einsum("...ij,...j->...i", phi, e[1, ..., :n, n])


@dataclass(frozen=True, eq=False)
class SampledPlant:
    """Augmented sampled plant ``xi[k+1] = Aa xi[k] + Ba u[k]`` (module docstring).

    Attributes
    ----------
    phi, gamma0, gamma1 : numpy.ndarray
        ``(..., n, n)``, ``(..., n)``, ``(..., n)`` exact ZOH matrices.
    aa, ba : numpy.ndarray
        ``(..., n + r, n + r)`` and ``(..., n + r)`` augmented matrices.
    d : int
        Whole samples of delay.
    theta : float or numpy.ndarray
        Fraction(s) of a sample of delay.
    """

    phi: np.ndarray
    gamma0: np.ndarray
    gamma1: np.ndarray
    aa: np.ndarray
    ba: np.ndarray
    d: int
    theta: float | np.ndarray

    @property
    def n(self) -> int:
        """Plant states n."""
        return int(self.phi.shape[-1])

    @property
    def n_registers(self) -> int:
        """Registers r = d + [theta > 0] of past commands."""
        return self.d + bool(np.any(np.asarray(self.theta) > 0))

    def register(self, lag: int) -> int:
        """Index in ``xi`` of the register holding ``u[k - lag]``.

        Parameters
        ----------
        lag : int
            1 .. r.

        Returns
        -------
        int
            The index.
        """
        return self.n + self.n_registers - lag


def sample(
    a: np.ndarray, b: np.ndarray, period: ArrayLike, d: int = 0, theta: ArrayLike = 0.0, *,
    expm: Callable[[np.ndarray], np.ndarray] | None = None,
) -> SampledPlant:
    """Discretise ``x' = A x + B u`` with ZOH and a delay of ``d + theta`` samples.

    Parameters
    ----------
    a : numpy.ndarray
        ``(n, n)`` continuous state matrix.
    b : numpy.ndarray
        ``(n,)`` input column.
    period : float or array_like
        Sample period(s) T (same time unit as ``a``).
    d : int
        Whole samples of delay (>= 0).
    theta : float or array_like
        Fraction of a sample, ``0 <= theta < 1`` (an array broadcasts with ``period``; a
        register for the fractional part is kept when any entry is > 0).
    expm : callable, optional
        Matrix exponential of a stack (:func:`zoh`).

    Returns
    -------
    SampledPlant
        ``Aa, Ba`` with the command registers.
    """
    if isinstance(d, bool) or int(d) != d or d < 0:
        raise ParameterError(f"d = {d!r} must be a whole number of samples >= 0.")
    d = int(d)
    phi, g0, g1 = zoh(a, b, period, theta, expm=expm)
    return augment(phi, g0, g1, d, theta)


def augment(phi: np.ndarray, g0: np.ndarray, g1: np.ndarray, d: int, theta: ArrayLike) -> SampledPlant:
    """The augmented plant with the command registers from the ZOH matrices (module docstring).

    Written once for floats and for object arrays of balls (:mod:`microbeam.certify` encloses
    ``Phi``, ``Gamma0`` and ``Gamma1`` over a box of devices).

    Parameters
    ----------
    phi, g0, g1 : numpy.ndarray
        ``(..., n, n)``, ``(..., n)``, ``(..., n)`` from :func:`zoh`.
    d : int
        Whole samples of delay (>= 0).
    theta : float or array_like
        Fraction of a sample, ``0 <= theta < 1``.

    Returns
    -------
    SampledPlant
        ``Aa, Ba`` with the command registers.
    """
    n = phi.shape[-1]
    split = bool(np.any(np.asarray(theta) > 0))
    r = d + split
    batch = phi.shape[:-2]
    dtype = np.result_type(phi, g0, g1)
    aa = np.zeros((*batch, n + r, n + r), dtype=dtype)
    ba = np.zeros((*batch, n + r), dtype=dtype)
    aa[..., :n, :n] = phi
    sp = SampledPlant(phi=phi, gamma0=g0, gamma1=g1, aa=aa, ba=ba, d=d, theta=theta)
    if split:
        aa[..., :n, sp.register(d + 1)] = g1
    if d >= 1:
        aa[..., :n, sp.register(d)] += g0
    else:
        ba[..., :n] = g0
    for lag in range(2, r + 1):
        aa[..., sp.register(lag), sp.register(lag - 1)] = 1.0
    if r:
        ba[..., sp.register(1)] = 1.0
    aa.setflags(write=False)
    ba.setflags(write=False)
    return sp


def state_feedback(sp: SampledPlant, k: np.ndarray) -> np.ndarray:
    """``F = Aa + Ba K Sx``: the loop with ``u[k] = K x[k]`` acting after the delay.

    Parameters
    ----------
    sp : SampledPlant
        The sampled plant.
    k : numpy.ndarray
        ``(n,)`` gain on the plant state (same units).

    Returns
    -------
    numpy.ndarray
        ``(..., n + r, n + r)``.
    """
    f = np.array(sp.aa)
    f[..., :, : sp.n] += sp.ba[..., :, None] * np.asarray(k)[None, :]
    return f


def spectral_radius(f: np.ndarray) -> np.ndarray | float:
    """``rho(F) = max |eig F|`` (stack-capable).

    Parameters
    ----------
    f : numpy.ndarray
        ``(..., m, m)`` matrices.

    Returns
    -------
    float or numpy.ndarray
        The spectral radius (``< 1``: asymptotically stable).
    """
    rho = np.max(np.abs(np.linalg.eigvals(f)), axis=-1)
    return float(rho) if np.ndim(rho) == 0 else rho
