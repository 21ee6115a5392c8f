"""Scalar root bracketing by Brent's method, in pure Python (no scipy import on the model path).

Importing :mod:`scipy.optimize` costs about half a CPU second, more than building a
one-mode model; the model needs only scalar roots in known brackets (the frequency
equations of :mod:`microbeam.model.modes`). :func:`brentq` is the algorithm of
``scipy.optimize.brentq`` (Brent 1973, the variant of scipy's ``brentq.c``: inverse
quadratic interpolation or secant steps, safeguarded by bisection), step for step, so
it returns the same floating-point root for the same function, bracket and tolerances.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from microbeam.errors import ConvergenceError, ParameterError

__all__ = ["brentq"]

_EPS = 2.220446049250313e-16


def brentq(f: Callable[[float], float], a: float, b: float, *, xtol: float = 2e-12,
           rtol: float = 4 * _EPS, maxiter: int = 100) -> float:
    """A root of ``f`` in ``[a, b]``, where ``f(a)`` and ``f(b)`` differ in sign.

    Parameters
    ----------
    f : callable
        Scalar function of one float, continuous on ``[a, b]``.
    a, b : float
        The bracket.
    xtol, rtol : float
        The root is returned once the bracket half-width is below
        ``(xtol + rtol |x|) / 2``; ``xtol > 0``, ``rtol >= 4 eps`` (scipy's limits).
    maxiter : int
        Iteration budget.

    Returns
    -------
    float
        The root (``a`` or ``b`` itself when ``f`` vanishes there).

    Raises
    ------
    ParameterError
        If the tolerances are out of range or ``f(a)`` and ``f(b)`` have the same sign.
    ConvergenceError
        If ``maxiter`` iterations do not meet the tolerance.
    """
    if not xtol > 0 or not rtol >= 4 * _EPS:
        raise ParameterError(f"brentq needs xtol > 0 and rtol >= 4 eps; got xtol = {xtol!r}, "
                             f"rtol = {rtol!r}.")
    xpre, xcur = float(a), float(b)
    fpre, fcur = float(f(xpre)), float(f(xcur))
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ParameterError(f"f({a!r}) = {fpre!r} and f({b!r}) = {fcur!r} have the same sign: "
                             f"[a, b] does not bracket a root; choose a bracket where f changes sign.")
    xblk = fblk = spre = scur = 0.0
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate (secant)
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate (inverse quadratic)
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre, scur = scur, stry  # good short step
            else:
                spre = scur = sbis
        else:
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = float(f(xcur))
    raise ConvergenceError(f"brentq did not converge in {maxiter} iterations on [{a!r}, {b!r}] "
                           f"(last x = {xcur!r}); raise maxiter or loosen xtol.")
