"""Eigenvalue inclusion for a matrix of balls: similarity to near-diagonal form and Gershgorin discs.

With ``V`` the (floating-point) eigenvectors of the matrix at the box centre, ``B = V^-1 A V`` is
enclosed in complex ball arithmetic (``V`` is exact, ``V^-1`` a validated inverse) for every
matrix ``A`` of the box; by the mean-value form ``B(X) is contained in V^-1 A(m) V + sum_i V^-1
dA/ddelta_i(X) V [-r_i, r_i]``. Every eigenvalue of every such ``B`` lies in the union of the
Gershgorin discs ``|z - B_ii| <= sum_{j != i} |B_ij|``, and a disc disjoint from the others holds
exactly one (Gershgorin's theorem on connected components; Horn and Johnson, *Matrix Analysis*,
2013, thm. 6.1.1 and 6.1.3). Disc ``i`` is shrunk by the diagonal similarity that divides row ``i``
by ``t`` and multiplies column ``i`` by ``t`` (the others' discs grow by ``(t - 1) |B_ki|``); when
``n`` pairwise disjoint discs, each isolated under its own scaling, all lie in the stable region
(``Re z < 0``, or ``|z| < 1`` for a sampled loop), every eigenvalue of every matrix of the box does.
"""

from __future__ import annotations

from typing import Any

import flint
import numpy as np

from microbeam.certify.dual import Dual

__all__ = ["gershgorin_stable"]

#: Scalings tried for each disc.
_SCALINGS = (1.0, 4.0, 16.0, 64.0, 256.0, 1024.0, 4096.0, 16384.0, 65536.0)


def _part(a: np.ndarray, what: str, i: int = 0) -> flint.acb_mat:
    def get(x: Any) -> flint.arb:
        if isinstance(x, Dual):
            return x.centre if what == "centre" else x.grad[i]
        return flint.arb(x) if what == "centre" else flint.arb(0)

    return flint.acb_mat([[get(x) for x in row] for row in a])


def _modulus(b: flint.acb_mat, bc: flint.acb_mat, grads: list, i: int) -> flint.arb:
    """``|B_ii|`` over the box, by the mean-value form of the modulus when it is tighter.

    A sampled eigenvalue moves mostly along its circle as the device changes: the rectangular
    ball of ``B_ii`` overestimates its modulus by about that motion, while
    ``|z(X)| <= |z(m)| + sum_k r_k sup |Re(conj z dz/ddelta_k)| / |z|`` is second order in it.
    """
    z = b[i, i]
    natural = abs(z)
    if not natural > 0:
        return natural
    bound = abs(bc[i, i])
    for g, h in grads:
        bound = bound + abs((z.conjugate() * g[i, i]).real) / natural * flint.arb(0, h)
    return bound if bound.upper() < natural.upper() else natural


def gershgorin_stable(a: np.ndarray, half: tuple, *, discrete: bool) -> bool:
    """Whether every matrix of the box is proved Hurwitz (or Schur) stable by Gershgorin discs.

    Parameters
    ----------
    a : numpy.ndarray
        ``(m, m)`` object array of :class:`~microbeam.certify.dual.Dual` (or balls: a point).
    half : tuple of float
        Half-widths of the box [-].
    discrete : bool
        Schur (``|z| < 1``) instead of Hurwitz (``Re z < 0``).

    Returns
    -------
    bool
        True when proved; False when the discs do not decide (never a proof of instability).
    """
    centre = _part(a, "centre")
    mid = np.array([[float(x.real.mid()) for x in row] for row in centre.tolist()])
    if not np.all(np.isfinite(mid)):
        return False
    v = np.linalg.eig(mid)[1]
    vc = flint.acb_mat([[flint.acb(float(z.real), float(z.imag)) for z in row] for row in v])
    try:
        vi = vc.inv()
    except ZeroDivisionError:
        return False
    bc = vi * centre * vc
    grads = [(vi * _part(a, "grad", k) * vc, h) for k, h in enumerate(half) if h]
    b = bc
    for g, h in grads:
        b = b + g * flint.acb(flint.arb(0, h))
    n = b.nrows()
    modulus = [_modulus(b, bc, grads, i) for i in range(n)] if discrete else None
    absb = [[abs(b[i, j]) for j in range(n)] for i in range(n)]
    rows = [sum((absb[i][j] for j in range(n) if j != i), flint.arb(0)) for i in range(n)]
    radius = []
    for i in range(n):
        found = None
        for t in _SCALINGS:
            r_i = rows[i] / t
            inside = (modulus[i] + r_i < 1) if discrete else (b[i, i].real + r_i < 0)
            if not inside:
                continue
            if all(abs(b[i, i] - b[k, k]) > r_i + rows[k] + (t - 1) * absb[k][i] for k in range(n) if k != i):
                found = r_i
                break
        if found is None:
            return False
        radius.append(found)
    return all(abs(b[i, i] - b[k, k]) > radius[i] + radius[k] for i in range(n) for k in range(i + 1, n))
