"""Characteristic polynomials and the Routh-Hurwitz and Schur tests in ball arithmetic.

The tests return the *Routh first column* ``r_0 .. r_n`` of a polynomial with positive leading
coefficient: by the Routh-Hurwitz theorem all roots lie in the open left half-plane if and only if
every entry is positive, and when no entry is zero the number of sign changes equals the number
of roots in the right half-plane (Gantmacher, *The Theory of Matrices* II, 1959, ch. XV). On balls,
"every entry certainly positive" proves stability for every polynomial the balls contain; "every
entry certainly nonzero and one certainly negative" proves instability. Schur stability (roots in
the open unit disc) is reduced to Hurwitz stability by the bilinear map ``z = (1 + s) / (1 - s)``
(Jury, *Theory and Application of the z-Transform Method*, 1964, sec. 3.4).
"""

from __future__ import annotations

from math import comb
from typing import Any

import flint
import numpy as np

__all__ = ["ball_matrix", "bilinear", "charpoly", "routh_column"]


def ball_matrix(a: np.ndarray) -> flint.arb_mat:
    """A square object array of arb balls (or floats) as a python-flint ``arb_mat``.

    Parameters
    ----------
    a : numpy.ndarray
        ``(n, n)`` array.

    Returns
    -------
    flint.arb_mat
        The same entries (floats converted exactly).
    """
    return flint.arb_mat([[flint.arb(x) for x in row] for row in np.asarray(a)])


def charpoly(a: np.ndarray) -> list:
    """Coefficients ``c_0 .. c_n`` (``c_n = 1``) of ``det(s I - A)`` enclosed in balls.

    Parameters
    ----------
    a : numpy.ndarray
        ``(n, n)`` object array of arb balls, or of :class:`~microbeam.certify.dual.Dual`.

    Returns
    -------
    list
        The coefficients, lowest degree first (arb or Dual). For arb entries, python-flint's
        ``arb_mat.charpoly``; otherwise the Faddeev-LeVerrier recursion ``M_k = A M_{k-1} +
        c_{n-k+1} I``, ``c_{n-k} = -tr(A M_k) / k`` (divisions by integers only).
    """
    n = a.shape[-1]
    if all(isinstance(x, flint.arb | float | int) for x in a.ravel()):
        p = ball_matrix(a).charpoly()
        return [p[k] for k in range(n + 1)]
    c = [None] * (n + 1)
    c[n] = 1.0
    m = np.zeros((n, n), dtype=object)
    for k in range(1, n + 1):
        m = a @ m
        for i in range(n):
            m[i, i] = m[i, i] + c[n - k + 1]
        am = a @ m
        c[n - k] = -sum(am[i, i] for i in range(n)) / k
    return c


def bilinear(coeffs: list) -> list:
    """``q(s) = (1 - s)^n p((1 + s) / (1 - s))``: Schur stability of p is Hurwitz stability of q.

    Parameters
    ----------
    coeffs : list
        ``p``'s coefficients, lowest degree first.

    Returns
    -------
    list
        ``q``'s coefficients, lowest degree first (leading coefficient ``(-1)^n p(-1)``; the sign
        is normalised by :func:`routh_column`).
    """
    n = len(coeffs) - 1
    q: list[Any] = [0.0] * (n + 1)
    for k, a in enumerate(coeffs):
        # (1 + s)^k (1 - s)^(n-k) = sum_j s^j sum_i C(k, i) C(n-k, j-i) (-1)^(j-i)
        for j in range(n + 1):
            w = sum(comb(k, i) * comb(n - k, j - i) * (-1) ** (j - i)
                    for i in range(max(0, j - (n - k)), min(k, j) + 1))
            if w:
                q[j] = q[j] + w * a
    return q


def routh_column(coeffs: list) -> list:
    """The first column of the Routh array of ``c_n s^n + ... + c_0``, normalised by ``c_n``.

    Parameters
    ----------
    coeffs : list
        Coefficients, lowest degree first (balls, Duals or floats).

    Returns
    -------
    list
        ``n + 1`` entries ``1, r_1, ..., r_n`` (the array divided by ``c_n``). A pivot ball that
        may be zero raises ``ZeroDivisionError``: the test is then undecided on that box.
    """
    n = len(coeffs) - 1
    lead = coeffs[n]
    c = [x / lead for x in coeffs]
    rows = [[c[n - 2 * j] for j in range(n // 2 + 1) if n - 2 * j >= 0],
            [c[n - 1 - 2 * j] for j in range((n - 1) // 2 + 1) if n - 1 - 2 * j >= 0]]
    col = [rows[0][0], rows[1][0]]
    for _ in range(n - 1):
        up, low = rows[-2], rows[-1]
        piv = low[0]
        new = []
        for j in range(len(up) - 1):
            nxt = low[j + 1] if j + 1 < len(low) else 0.0
            new.append(up[j + 1] - up[0] * nxt / piv)
        if not new:
            break
        rows.append(new)
        col.append(new[0])
    return col[: n + 1]
