"""Clamped-free Euler–Bernoulli modes, evaluated stably at high order (eq. 3).

The assumed modes phi_r of eq. (3) are the eigenfunctions of a clamped-free
Euler–Bernoulli beam,

    phi(xi) = cosh(z) - cos(z) - sigma (sinh(z) - sin(z)),   z = beta_r L xi,
    sigma = (cosh(beta L) + cos(beta L)) / (sinh(beta L) + sin(beta L)),

with ``xi = x / L`` and ``beta_r L`` the roots of ``1 + cos x cosh x = 0``.
This textbook form cancels two numbers of size ``e^{beta L}`` and loses all
digits above ``beta L ~ 20``. Here it is rewritten with exponentials that
never grow:

    cosh z - sigma sinh z = (1 + sigma)/2 e^{-z} + (1 - sigma)/2 e^{z},
    (1 - sigma) e^{z} = 2 (sin b - cos b - e^{-b}) e^{z - b} / (1 - e^{-2b} + 2 e^{-b} sin b),

where ``b = beta L`` and ``z <= b``, so every term is O(1). The modes are
normalised so that ``int_0^1 phi_r^2 dxi = 1`` (``int_0^L phi_r^2 dx = L``; the
tip value is ``2 (-1)^(r+1)``), making the modal coordinate q_r a length.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.roots import brentq

__all__ = [
    "MAX_MODES",
    "check_n_modes",
    "clamped_free_betas",
    "free_hub_betas",
    "mode_shapes",
    "tip_mass_betas",
]


#: Largest number of assumed modes N the package accepts (docs/model.md, "How many modes"):
#: the mode shapes are verified to round-off up to N = 40, and assembling the model needs
#: memory and time that grow like N^4 (about 1.3 GB and 20 s at N = 40 on the reference
#: machine), while the explicit integrators' step shrinks like 1 / N^2.
MAX_MODES = 40


def check_n_modes(n_modes: int) -> int:
    """Return ``n_modes`` as an int if it is an integer in ``[1, MAX_MODES]``, else raise.

    Parameters
    ----------
    n_modes : int
        Number of assumed modes N.

    Returns
    -------
    int
        ``n_modes``.

    Raises
    ------
    ParameterError
        If ``n_modes`` is not an integer, is < 1 or exceeds :data:`MAX_MODES`.
    """
    if isinstance(n_modes, bool) or not isinstance(n_modes, int | np.integer) or n_modes < 1:
        raise ParameterError(
            f"n_modes = {n_modes!r} must be a positive integer (the number of assumed modes N)."
        )
    if n_modes > MAX_MODES:
        raise ParameterError(
            f"n_modes = {n_modes} exceeds the limit of {MAX_MODES} modes (the mode shapes are verified "
            f"to N = {MAX_MODES}; memory and time of the model grow like N^4, about 1.3 GB at "
            f"N = {MAX_MODES}); use {MAX_MODES} modes or fewer (docs/model.md, 'How many modes')."
        )
    return int(n_modes)


def _sech(x: float) -> float:
    """1 / cosh x without overflow (cosh overflows beyond x ~ 710)."""
    e = math.exp(-abs(x))
    return 2.0 * e / (1.0 + e * e)


@lru_cache(maxsize=64)
def _betas(n_modes: int) -> tuple[float, ...]:
    roots = []
    for r in range(1, n_modes + 1):
        # 1 + cos x cosh x = 0  <=>  cos x + sech x = 0: well scaled for every x.
        lo, hi = (r - 0.5) * math.pi - 0.5, (r - 0.5) * math.pi + 0.5
        if r == 1:
            lo, hi = 1.0, 2.5
        roots.append(brentq(lambda x: math.cos(x) + _sech(x), lo, hi, xtol=1e-15))
    return tuple(roots)


def clamped_free_betas(n_modes: int) -> np.ndarray:
    """Roots beta_r L of the clamped-free frequency equation 1 + cos x cosh x = 0.

    Parameters
    ----------
    n_modes : int
        Number of roots N (>= 1).

    Returns
    -------
    numpy.ndarray
        ``(N,)`` array of beta_r L [-]: 1.87510407, 4.69409113, 7.85475744, ...

    Notes
    -----
    The equation is solved as ``cos x + sech x = 0`` by Brent's method in
    brackets around ``(r - 1/2) pi``, which stays well conditioned for any r.
    The clamped-free natural frequencies are
    ``omega_r = (beta_r L)^2 sqrt(E I / (rho A L^4))``.
    """
    return np.array(_betas(check_n_modes(n_modes)))


@filldoc
def mode_shapes(n_modes: int, xi: np.ndarray, max_derivative: int = 4) -> np.ndarray:
    """Normalised clamped-free mode shapes and their derivatives with respect to xi = x/L.

    Parameters
    ----------
    {n_modes}
    xi : array_like
        Points in [0, 1] (nondimensional abscissa x / L).
    max_derivative : int, optional
        Highest derivative k returned (0 to 4).

    Returns
    -------
    numpy.ndarray
        Array ``D`` of shape ``(max_derivative + 1, N, len(xi))`` with
        ``D[k, r, j] = d^k phi_r / d xi^k (xi_j)`` [-]. Derivatives with respect
        to x are ``D[k] / L^k``.

    Notes
    -----
    Implements the assumed modes of eq. (3) in the overflow-free form given in
    the module docstring; accurate to round-off for N up to at least 40.
    """
    n_modes = check_n_modes(n_modes)
    if not 0 <= max_derivative <= 4:
        raise ParameterError(f"max_derivative = {max_derivative!r} must be between 0 and 4.")
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    if np.any(xi < 0.0) or np.any(xi > 1.0) or not np.all(np.isfinite(xi)):
        raise ParameterError("mode_shapes: every xi must lie in [0, 1] (xi = x / L).")
    out = np.empty((max_derivative + 1, n_modes, xi.size))
    for r, b in enumerate(_betas(n_modes)):
        sb, cb, eb = math.sin(b), math.cos(b), math.exp(-b)
        one_minus_sigma = _one_minus_sigma(b)
        sigma = 1.0 - one_minus_sigma
        z = b * xi
        em = 0.5 * (1.0 + sigma) * np.exp(-z)  # coefficient of e^{-z}
        ep = (sb - cb - eb) * np.exp(z - b) / (1.0 - eb * eb + 2.0 * eb * sb)  # (1-sigma)/2 e^z
        cz, sz = np.cos(z), np.sin(z)
        for k in range(max_derivative + 1):
            # d^k/dz^k of -cos z + sigma sin z: cycle of period 4.
            trig = (-cz, sz, cz, -sz)[k % 4] + sigma * (sz, cz, -sz, -cz)[k % 4]
            out[k, r] = b**k * ((-1.0) ** k * em + ep + trig)
    return out


def _one_minus_sigma(b: float) -> float:
    """1 - sigma computed without cancellation (see the module docstring)."""
    sb, cb, eb = math.sin(b), math.cos(b), math.exp(-b)
    # 1 - sigma = (sinh b + sin b - cosh b - cos b) / (sinh b + sin b)
    return 2.0 * eb * (sb - cb - eb) / (1.0 - eb * eb + 2.0 * eb * sb)


def tip_mass_betas(mass_ratio: float, n_roots: int) -> np.ndarray:
    """Exact beta L of the clamped-free Euler–Bernoulli beam carrying a tip point mass (hub locked).

    Roots of ``1 + cos x cosh x + mu x (cos x sinh x - sin x cosh x) = 0`` with
    ``mu = m_t / (rho A L)`` (no rotary inertia of the mass), solved in the scaled form (divided
    by cosh x). ``mu = 0`` gives the clamped-free roots; the frequencies are
    ``(beta L)^2 sqrt(EI / (rho A L^4))``.

    Parameters
    ----------
    mass_ratio : float
        mu = m_t / (rho A L) [-], >= 0.
    n_roots : int
        Number of positive roots.

    Returns
    -------
    numpy.ndarray
        ``(n_roots,)`` beta_r L.
    """
    if not math.isfinite(mass_ratio) or mass_ratio < 0:
        raise ParameterError(f"mass_ratio = {mass_ratio!r} must be finite and >= 0.")
    mu = float(mass_ratio)

    def f(x: float) -> float:
        sech = 2.0 * math.exp(-x) / (1.0 + math.exp(-2.0 * x))
        return sech + math.cos(x) + mu * x * (math.cos(x) * math.tanh(x) - math.sin(x))

    return _bracketed_roots(f, n_roots)


def _bracketed_roots(f, n_roots: int) -> np.ndarray:
    """The first ``n_roots`` positive roots of ``f``, bracketed on a fine grid and refined by Brent."""
    if isinstance(n_roots, bool) or not isinstance(n_roots, int | np.integer) or n_roots < 1:
        raise ParameterError(f"n_roots = {n_roots!r} must be a positive integer.")
    roots: list[float] = []
    grid = np.linspace(1e-3, (n_roots + 2) * math.pi, 400 * (n_roots + 2))
    vals = np.array([f(x) for x in grid])
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:], strict=True):
        if fa == 0.0 or fa * fb < 0:
            roots.append(brentq(f, a, b, xtol=1e-14) if fa != 0 else a)
            if len(roots) == n_roots:
                break
    return np.array(roots)


def free_hub_betas(hub_inertia_ratio: float, n_roots: int) -> np.ndarray:
    """Exact beta L of the Euler–Bernoulli beam driven by a free hub (reference of docs/model.md).

    Roots of ``J x^3 (1 + cos x cosh x) + sin x cosh x - cos x sinh x = 0`` with
    ``J = J_h / (rho A L^3)``, solved in the scaled form (divided by cosh x).
    ``J = 0`` gives the pinned-free roots ``tan x = tanh x``; ``J -> inf`` the
    clamped-free roots.

    Parameters
    ----------
    hub_inertia_ratio : float
        J = J_h / (rho A L^3) [-], >= 0.
    n_roots : int
        Number of positive roots.

    Returns
    -------
    numpy.ndarray
        ``(n_roots,)`` beta_r L; the frequencies are ``(beta L)^2 sqrt(EI/(rho A L^4))``.
    """
    if not math.isfinite(hub_inertia_ratio) or hub_inertia_ratio < 0:
        raise ParameterError(f"hub_inertia_ratio = {hub_inertia_ratio!r} must be finite and >= 0.")
    J = hub_inertia_ratio

    def f(x: float) -> float:
        sech = 2.0 * math.exp(-x) / (1.0 + math.exp(-2.0 * x))  # 1/cosh x without overflow
        return J * x**3 * (sech + math.cos(x)) + math.sin(x) - math.cos(x) * math.tanh(x)

    return _bracketed_roots(f, n_roots)
