"""The sampled-data loop over a box: exact ZOH with the computation delay, in ball arithmetic.

The continuous plant ``x' = A x + B u`` and law ``u = K x`` of the box
(:meth:`microbeam.certify.loop.BoxLoop.split`) are discretised by the package's one path,
:func:`microbeam.implement.sampling.sample` (Van Loan's block exponential, the delay's registers)
and closed by :func:`microbeam.implement.sampling.state_feedback`, with the matrix exponential
replaced by :func:`dual_expm`, a validated enclosure: python-flint's ``arb_mat.exp`` encloses
``e^{M}`` for every matrix in a ball matrix (Taylor series with a rigorous remainder bound,
scaling and squaring). The derivative with respect to each box coordinate is enclosed by the same
exponential of the block matrix ``[[M, M'], [0, M]]``, whose upper-right block is the Frechet
derivative ``L(M, M')`` (Najfeld and Havel, *Adv. Appl. Math.* 16, 1995, thm. 4.1), so the
mean-value form of :mod:`~microbeam.certify.dual` applies to the sampled matrices too.

Schur stability of ``F = Aa + Ba K Sx`` on the box is proved by the Routh test of the bilinear
transform of its characteristic polynomial (:mod:`~microbeam.certify.polynomials`).
"""

from __future__ import annotations

import flint
import numpy as np

from microbeam.certify.dual import Dual
from microbeam.certify.loop import BoxLoop
from microbeam.implement.sampling import sample, state_feedback

__all__ = ["dual_expm", "sampled_closed"]


def _part(m: np.ndarray, what: str, i: int = 0) -> flint.arb_mat:
    def get(x):
        if isinstance(x, Dual):
            return x.value if what == "value" else x.centre if what == "centre" else x.grad[i]
        return flint.arb(0) if what == "grad" else flint.arb(x)

    return flint.arb_mat([[get(x) for x in row] for row in m])


def dual_expm(stack: np.ndarray) -> np.ndarray:
    """Validated ``e^M`` of a stack of matrices of Duals (or balls), with derivative enclosures.

    Parameters
    ----------
    stack : numpy.ndarray
        ``(..., m, m)`` object array.

    Returns
    -------
    numpy.ndarray
        The exponentials, entries :class:`~microbeam.certify.dual.Dual` (value, centre and
        gradient enclosed) when the input holds Duals, arb balls otherwise.
    """
    out = np.empty(stack.shape, dtype=object)
    for idx in np.ndindex(stack.shape[:-2]):
        m = stack[idx]
        k = m.shape[-1]
        duals = [x for x in m.ravel() if isinstance(x, Dual)]
        ev = _part(m, "value").exp()
        if not duals:
            out[idx] = np.array(ev.tolist(), dtype=object)
            continue
        half = duals[0].half
        ec = _part(m, "centre").exp()
        grads = []
        for i in range(len(duals[0].grad)):
            mv, g = _part(m, "value"), _part(m, "grad", i)
            big = flint.arb_mat(2 * k, 2 * k)
            for r in range(k):
                for c in range(k):
                    big[r, c] = big[k + r, k + c] = mv[r, c]
                    big[r, k + c] = g[r, c]
            eb = big.exp()
            grads.append([[eb[r, k + c] for c in range(k)] for r in range(k)])
        out[idx] = np.array([[Dual(ev[r, c], tuple(gr[r][c] for gr in grads), ec[r, c], half)
                              for c in range(k)] for r in range(k)], dtype=object)
    return out


def sampled_closed(loop: BoxLoop, centre: tuple, half: tuple, period_s: float, d: int, theta: float,
                   *, derivatives: bool = True) -> np.ndarray:
    """The closed sampled loop ``F`` enclosed over a box (balls or Duals).

    Parameters
    ----------
    loop : BoxLoop
        The prepared loop.
    centre, half : tuple of float
        Box centre and half-widths [-].
    period_s : float
        Sample period T [s].
    d : int
        Whole samples of computation delay.
    theta : float
        Fraction of a sample of delay, ``0 <= theta < 1``.
    derivatives : bool
        Carry derivative enclosures (mean-value form).

    Returns
    -------
    numpy.ndarray
        ``(2n + r, 2n + r)`` object array.
    """
    a, b, k = loop.split(centre, half, derivatives=derivatives)
    sp = sample(a, b, period_s / loop.time_unit, d, theta, expm=dual_expm)
    return state_feedback(sp, k)
