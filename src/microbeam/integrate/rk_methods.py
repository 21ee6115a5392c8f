"""The compiled Runge–Kutta methods as data: :class:`RKMethod` and the registry :data:`RK_METHODS`.

Every compiled kernel of :mod:`microbeam.integrate` (scalar, lane-batched, GPU) runs the
same stepping loop on a method given as arrays (scipy's ``RungeKutta`` classes are the
model): the Butcher tableau of the stages, the error estimator(s), the extra stages and
the matrix of the continuous extension. Two methods are registered:

* ``"dopri5"`` -- Dormand–Prince 5(4) (:mod:`microbeam.integrate.tableau`, scipy's RK45),
  4th-order dense output from the 7 stages of a step;
* ``"dop853"`` -- Dormand–Prince 8(5,3) (:mod:`microbeam.integrate.tableau_dop853`, scipy's
  DOP853), error from the 5th- and 3rd-order estimators combined as in Hairer's code,
  7th-order dense output that needs three extra stages (evaluated only in steps that
  contain an output time).

The continuous extension of both is written in one nested form over the stages ``K`` of
the step (the extra ones included), ``y(t + x h) = y + h f_0 (Q_0 + f_1 (Q_1 + f_2 (...)))``
with ``Q = K^T P`` and each factor ``f_p`` either ``x`` or ``1 - x``: all ``x`` for DOPRI5
(Horner's form of scipy's ``RkDenseOutput``), alternating for DOP853 (scipy's
``Dop853DenseOutput``), so one dense-output loop serves both.

The fixed-step methods (:data:`FIXED_METHODS`, classic RK4 today) are tableaux too
(:class:`FixedRK`): the hybrid sampled-data loop and the fixed-step lanes run their stages
through the same generator (:mod:`microbeam.integrate.rk_codegen`) and the same lane stage
loop as the adaptive pairs. Everything is dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

import microbeam.integrate.tableau as dp5
import microbeam.integrate.tableau_dop853 as dp8
from microbeam.integrate.stepsize import PIController

__all__ = ["FIXED_METHODS", "RK4", "RK_METHODS", "FixedRK", "KernelTableau", "RKMethod"]

#: The arrays a kernel receives: ``(A, C, E, E_aux, P, ints)`` (see :meth:`RKMethod.kernel_tableau`).
KernelTableau = tuple


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64, order="C")
    a.setflags(write=False)
    return a


def _ints(a: list[int]) -> np.ndarray:
    out = np.array(a, dtype=np.int64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class RKMethod:
    """An explicit embedded Runge–Kutta pair with a continuous extension (dimensionless data).

    Attributes
    ----------
    name : str
        Registry name.
    order, error_order : int
        Order of the propagated solution and of the (main) error estimator.
    n_stages : int
        Stages of one step, the FSAL stage not counted; stage ``n_stages`` is
        ``f(t + h, y_new)`` (first stage of the next step).
    A : numpy.ndarray
        ``(S, S)`` Runge–Kutta matrix over all ``S`` stages (the FSAL row holds the weights
        ``B``, the rows after it the extra dense-output stages).
    C : numpy.ndarray
        ``(S,)`` nodes.
    E, E_aux : numpy.ndarray
        ``(n_stages + 1,)`` error estimators (``E_aux`` is zero for a single estimator).
    P : numpy.ndarray
        ``(S_dense, n_pow)`` continuous extension over the first ``S_dense`` stages.
    dense_factors : numpy.ndarray
        ``(n_pow,)`` int: the factor of level ``p`` of the nested extension, 0 for ``x``,
        1 for ``1 - x``: ``y(t + x h) = y + h f_0 (Q_0 + f_1 (Q_1 + ...))`` with ``Q = K^T P``.
    controller : PIController
        The default step-size controller of the method.
    """

    name: str
    order: int
    error_order: int
    n_stages: int
    A: np.ndarray
    C: np.ndarray
    E: np.ndarray
    E_aux: np.ndarray
    P: np.ndarray
    dense_factors: np.ndarray
    controller: PIController

    @property
    def two_estimators(self) -> bool:
        """Whether the error norm combines two estimators (DOP853)."""
        return bool(np.any(self.E_aux != 0.0))

    @property
    def B(self) -> np.ndarray:
        """Weights of the propagated solution, ``(n_stages,)``."""
        return self.A[self.n_stages, : self.n_stages]

    @property
    def n_dense_stages(self) -> int:
        """Stages the continuous extension needs (``n_stages + 1`` plus the extra ones)."""
        return int(self.P.shape[0])

    @cached_property
    def _kernel_tableau(self) -> KernelTableau:
        head = [self.n_stages, self.n_dense_stages, int(self.two_estimators), self.error_order + 1]
        return (self.A, self.C, self.E, self.E_aux, self.P, _ints([*head, *self.dense_factors.tolist()]))

    def kernel_tableau(self) -> KernelTableau:
        """The method as the tuple of arrays the compiled kernels take (built once, read-only).

        Returns
        -------
        tuple
            ``(A, C, E, E_aux, P, ints)``; ``ints`` (int64) is ``(n_stages, n_dense_stages,
            two_estimators, error_order + 1, factor_0, ..., factor_{n_pow-1})``, where
            ``error_order + 1`` is the exponent denominator of Hairer's automatic initial step.
        """
        return self._kernel_tableau


def _dopri5() -> RKMethod:
    s = dp5.N_STAGES
    a = np.zeros((s + 1, s + 1))
    a[:s, : dp5.A.shape[1]] = dp5.A
    a[s, :s] = dp5.B
    return RKMethod(name="dopri5", order=dp5.ORDER, error_order=dp5.ERROR_ORDER, n_stages=s, A=_frozen(a),
                    C=_frozen(np.append(dp5.C, 1.0)), E=_frozen(dp5.E), E_aux=_frozen(np.zeros(s + 1)),
                    P=_frozen(dp5.P), dense_factors=_ints([0, 0, 0, 0]),
                    controller=PIController())


def _dop853_dense_matrix() -> np.ndarray:
    """``P`` of DOP853 (16, 7): scipy's ``F_i / h`` of ``Dop853DenseOutput`` as rows over the stages.

    ``F0 = B.K``, ``F1 = k0 - B.K``, ``F2 = 2 B.K - k12 - k0`` and ``F3..F6 = D K`` (times ``h``),
    evaluated as ``x (F0 + (1 - x)(F1 + x (F2 + ...)))`` (factors ``x`` and ``1 - x`` alternate).
    """
    s, se = dp8.N_STAGES, dp8.N_STAGES_EXTENDED
    g = np.zeros((7, se))
    g[0, :s] = dp8.B
    g[1, :s] = -dp8.B
    g[1, 0] += 1.0
    g[2, :s] = 2.0 * dp8.B
    g[2, 0] -= 1.0
    g[2, s] -= 1.0
    g[3:] = dp8.D
    return g.T


def _dop853() -> RKMethod:
    s = dp8.N_STAGES
    return RKMethod(name="dop853", order=dp8.ORDER, error_order=7, n_stages=s, A=dp8.A, C=dp8.C,
                    E=dp8.E5, E_aux=dp8.E3, P=_frozen(_dop853_dense_matrix()),
                    dense_factors=_ints([0, 1, 0, 1, 0, 1, 0]),
                    controller=PIController(alpha=0.125, beta=0.0, reject_exponent=0.125))


#: The compiled methods by name.
RK_METHODS: dict[str, RKMethod] = {"dopri5": _dopri5(), "dop853": _dop853()}


@dataclass(frozen=True, eq=False)
class FixedRK:
    """An explicit Runge–Kutta method without error control (fixed steps; dimensionless data).

    Attributes
    ----------
    name : str
        Registry name.
    order : int
        Order of the method.
    A : numpy.ndarray
        ``(S + 1, S + 1)`` Runge–Kutta matrix of the ``S`` stages, its row ``S`` the weights
        ``B`` (the update ``y_new = y + h sum_j B_j k_j`` is that row's stage input).
    C : numpy.ndarray
        ``(S + 1,)`` nodes (the last is 1, the end of the step).
    """

    name: str
    order: int
    A: np.ndarray
    C: np.ndarray

    @property
    def n_stages(self) -> int:
        """Right-hand-side evaluations per step."""
        return int(self.A.shape[0] - 1)

    @property
    def B(self) -> np.ndarray:
        """Weights of the update, ``(n_stages,)``."""
        return self.A[self.n_stages, : self.n_stages]


def _rk4() -> FixedRK:
    a = np.zeros((5, 5))
    a[1, 0] = a[2, 1] = 0.5
    a[3, 2] = 1.0
    a[4, :4] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0]
    return FixedRK(name="rk4", order=4, A=_frozen(a), C=_frozen([0.0, 0.5, 0.5, 1.0, 1.0]))


#: The classic Runge–Kutta method of order 4.
RK4: FixedRK = _rk4()
#: The fixed-step methods by name.
FIXED_METHODS: dict[str, FixedRK] = {"rk4": RK4}
