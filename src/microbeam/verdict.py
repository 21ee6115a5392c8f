"""The one rule that confirms a linear verdict by a nonlinear run.

A nonlinear run is *stable* when it reached its horizon (:attr:`Status.success
<microbeam.integrate.Status.success>`) and the envelope of its response over the last tenth of
the horizon is below that over the first tenth (:func:`envelope_ratio` < 1); otherwise it is
*unstable* (it diverged, ran out of steps, or the envelope grew). The Monte Carlo confirmation
(:func:`microbeam.robustness.confirm.confirm_nonlinear`), the spillover worst case
(:class:`microbeam.robustness.spillover.WorstCaseResponse`) and the tuning's worst point
(:class:`microbeam.control.tune.confirmation.NonlinearConfirmation`) judge their runs by it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from microbeam.integrate.status import Status

__all__ = ["WINDOWS", "envelope_ratio", "nonlinear_stable"]

#: The horizon is cut into this many windows; the first and the last are compared.
WINDOWS = 10


def _window_max(a: np.ndarray) -> np.ndarray:
    """Maxima over the last axis ignoring NaN (points after a lane stopped); ``inf`` when none is left."""
    m = np.where(np.isnan(a), -np.inf, a).max(axis=-1)
    return np.where(np.isneginf(m), np.inf, m)


def envelope_ratio(envelope: ArrayLike, *, min_points: int = 1) -> np.ndarray | float:
    """``max`` of the envelope over the last tenth of the samples over its ``max`` over the first tenth.

    Parameters
    ----------
    envelope : array_like
        ``(..., n_t)`` non-negative envelope at equally spaced times (the state's inf-norm, ``|w(L)|``,
        the modulus of a modal coordinate); NaN after a run stopped.
    min_points : int
        Fewest samples in a window (a window is ``max(min_points, n_t // 10)`` samples).

    Returns
    -------
    float or numpy.ndarray
        The ratio per leading index (``< 1``: the response decays); NaN when the first window is zero.
    """
    env = np.asarray(envelope, dtype=float)
    k = max(int(min_points), env.shape[-1] // WINDOWS)
    first, last = _window_max(env[..., :k]), _window_max(env[..., -k:])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(first > 0, last / np.where(first > 0, first, 1.0), np.nan)
    return float(ratio) if ratio.ndim == 0 else ratio


def nonlinear_stable(status: Status | ArrayLike, ratio: ArrayLike) -> bool | np.ndarray:
    """The verdict of the rule (module docstring): reached the horizon and ``ratio < 1``.

    Parameters
    ----------
    status : Status or array_like of int
        Outcome of each run.
    ratio : float or array_like
        :func:`envelope_ratio` of each run.

    Returns
    -------
    bool or numpy.ndarray
        Whether each run is stable.
    """
    ok = (np.asarray(status) == Status.SUCCESS) & (np.asarray(ratio, dtype=float) < 1.0)
    return bool(ok) if ok.ndim == 0 else ok
