"""Dormand–Prince 5(4) Butcher tableau, error weights and dense-output matrix.

The coefficients are those of :class:`scipy.integrate.RK45` (``scipy/integrate/_ivp/rk.py``),
with the same array shapes and conventions, so that the compiled engines of
:mod:`microbeam.integrate` and scipy take the same steps from the same data:

* stage ``s`` (``s = 0 .. 5``) is evaluated at ``t + C[s] h`` and
  ``y + h * sum_j A[s, j] k_j``;
* the propagated (5th-order) solution is ``y + h * sum_j B[j] k_j``;
* the error estimate is ``h * sum_j E[j] k_j`` over the seven stages ``k_0 .. k_6``
  (``k_6 = f(t + h, y_new)`` is the FSAL stage, which is ``k_0`` of the next step);
  ``E = B_HAT - [B, 0]`` where ``B_HAT`` are the weights of the embedded 4th-order solution;
* the 4th-order continuous extension (Shampine 1986, optimum ``c_6``) is
  ``y(t + x h) = y + h * sum_k Q[:, k] x**(k + 1)`` with ``Q = K.T @ P`` and ``K`` the
  ``(7, n)`` matrix of stages, ``0 <= x <= 1``.

All arrays are float64 and read-only. Time is nondimensional throughout the package,
so the tableau is dimensionless.

References
----------
.. [1] J. R. Dormand, P. J. Prince, "A family of embedded Runge-Kutta formulae",
   J. Comput. Appl. Math. 6 (1980) 19-26.
.. [2] L. W. Shampine, "Some practical Runge-Kutta formulas", Math. Comp. 46 (1986) 135-150.
"""

from __future__ import annotations

import numpy as np

__all__ = ["B_HAT", "ERROR_ORDER", "N_STAGES", "ORDER", "A", "B", "C", "E", "P"]

#: Order of the propagated solution.
ORDER = 5
#: Order of the embedded solution used for the error estimate.
ERROR_ORDER = 4
#: Number of stages of one step, not counting the FSAL stage.
N_STAGES = 6


def _frozen(values: object) -> np.ndarray:
    arr = np.array(values, dtype=np.float64)
    arr.setflags(write=False)
    return arr


#: Nodes ``c_s``, shape (6,).
C = _frozen([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])

#: Runge–Kutta matrix (strictly lower triangular part), shape (6, 5).
A = _frozen(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [1 / 5, 0.0, 0.0, 0.0, 0.0],
        [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
        [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
        [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
        [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    ]
)

#: Weights of the 5th-order solution, shape (6,).
B = _frozen([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])

#: Error weights over the seven stages (``B_HAT - [B, 0]``), shape (7,).
E = _frozen([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])

#: Weights of the embedded 4th-order solution over the seven stages, shape (7,).
B_HAT = _frozen(np.append(B, 0.0) + E)

#: Dense-output matrix of the 4th-order continuous extension, shape (7, 4).
P = _frozen(
    [
        [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [
            0.0,
            127303824393 / 49829197408,
            -318862633887 / 49829197408,
            701980252875 / 199316789632,
        ],
        [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
    ]
)
