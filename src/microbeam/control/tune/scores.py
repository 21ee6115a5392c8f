"""Scores of the gain search: the scalar each candidate gets (docs/tuning.md, "The search").

:func:`decay_scores` and :func:`size_scores` turn a
:class:`~microbeam.control.tune.objective.CandidateBatch` into the values differential evolution
minimises (penalised by :meth:`TuneProblem.penalised`); :func:`nominal_peak_torque` is the exact
peak torque of one nonlinear response, for the final design and the comparisons.
"""

from __future__ import annotations

import math

import numpy as np

from microbeam.control.tune.objective import CLIP, CandidateBatch, TuneProblem, torque_samples
from microbeam.integrate.status import Status
from microbeam.model.plant import Plant
from microbeam.simulate import initial_state, simulate

__all__ = ["decay_scores", "nominal_peak_torque", "size_scores"]


def decay_scores(problem: TuneProblem, batch: CandidateBatch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Objective values of the decay objective: ``-(worst-case decay) / omega_1``, penalised.

    Parameters
    ----------
    problem : TuneProblem
        The problem (its plant's omega_1 normalises the rate).
    batch : CandidateBatch
        Candidates evaluated on the set's points.

    Returns
    -------
    tuple of numpy.ndarray
        ``(values (P,), worst-case decay [1/s] (P,), worst damping ratio (P,))``.
    """
    worst = np.min(batch.decay, axis=1)
    zeta = np.min(batch.damping, axis=1)
    return problem.penalised(batch, -worst / problem.plant.model.omega1, zeta), worst, zeta


def size_scores(
    problem: TuneProblem, batch: CandidateBatch, shell: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Objective values of the size objective: ``-r`` for the largest set ``r [lo, hi]`` that keeps the rate.

    The slack of a point is ``min((decay - R) / omega_1, zeta - zeta_min)``; its running minimum
    over the nested shells (:meth:`UncertaintySet.shells`) is interpolated linearly where it
    crosses 0. A candidate whose nominal loop misses the requirement scores the (positive)
    nominal shortfall.

    Parameters
    ----------
    problem : TuneProblem
        The problem (``objective.min_decay`` = R).
    batch : CandidateBatch
        Candidates evaluated on the shell points.
    shell : numpy.ndarray
        ``(S,)`` shell index of each point (0 = nominal).

    Returns
    -------
    tuple of numpy.ndarray
        ``(values (P,), scale r (P,))``.
    """
    o = problem.objective
    slack = (batch.decay - o.min_decay) / problem.plant.model.omega1
    if o.min_damping_ratio is not None:
        slack = np.minimum(slack, batch.damping - o.min_damping_ratio)
    n_sh = int(shell.max())
    per_shell = np.stack([np.min(slack[:, shell == k], axis=1) for k in range(n_sh + 1)], axis=1)
    run = np.minimum.accumulate(np.nan_to_num(per_shell, nan=-np.inf), axis=1)
    fails = run < 0
    first = np.where(fails.any(axis=1), np.argmax(fails, axis=1), n_sh + 1)
    scale = np.ones(len(first))
    inner = (first >= 1) & (first <= n_sh)
    i = np.flatnonzero(inner)
    a, b = run[i, first[i] - 1], run[i, first[i]]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(np.isfinite(b), a / (a - b), 0.0)
    scale[i] = (first[i] - 1 + frac) / n_sh
    value = np.where(first == 0, np.clip(-run[:, 0], 0.0, CLIP - 1.0) + 1e-9, -scale)
    scale = np.where(first == 0, 0.0, scale)
    zeta_inside = np.full(len(first), 1.0)  # damping is part of the slack above
    return problem.penalised(batch, value, zeta_inside), scale


def nominal_peak_torque(plant: Plant, controller, initial_deflection: float, torque_periods: float) -> float:
    """Peak ``|tau|`` [N m] of one nonlinear response of ``plant`` (:func:`microbeam.simulate.simulate`).

    The torque is the law's own (:meth:`FeedbackLaw.torque`, a general cubic term included), on
    :func:`~microbeam.control.tune.objective.torque_samples` equally spaced samples.

    Parameters
    ----------
    plant : Plant
        The plant.
    controller : Controller
        One controller.
    initial_deflection : float
        First modal coordinate q_1(0) [m] (:func:`microbeam.simulate.initial_state`).
    torque_periods : float
        Horizon in periods of the plant's first locked mode.

    Returns
    -------
    float
        The peak torque (inf if the run did not reach its horizon).
    """
    t_end = 2 * math.pi * torque_periods / plant.model.omega1
    ds = simulate(
        plant,
        controller,
        initial_state(plant, initial_deflection),
        t_end,
        n_save=torque_samples(torque_periods),
    )
    return float(np.max(np.abs(ds.tau.values))) if Status.of(ds).success else math.inf
