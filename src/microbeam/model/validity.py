"""Is a computed deflection inside the model's validity? The beam slope along a run.

Every elastic model of the package is a truncation in the slope ``w'(x, t)`` of the beam: the
paper's eq. (1) (stretching) and the ``inextensible`` curvature are cubic in ``q``, and the
``full`` kinetics keeps the foreshortening to ``O(w'^4)`` (docs/theory/kinematics.md). The neglected
terms are of relative size ``w'^2``, so the models are trusted for ``|w'| <= 0.3``
(:data:`SLOPE_LIMIT`, docs/high_fidelity.md); a run whose largest slope passes it reports so, with
the measured slope, instead of passing as a valid result. The slope is that of the assumed-mode
field of eq. (3), ``w'(x) = sum_r q_r phi_r'(x/L) / L``, on the quadrature nodes of the model's own
basis (:mod:`microbeam.model.basis`: the clamped-free modes or the Kong clamp), where the
integrals of the model are taken.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np

from microbeam.errors import ModelValidityWarning
from microbeam.model.theories import basis_of

if TYPE_CHECKING:
    from microbeam.model.assembly import HubBeamModel

__all__ = ["SLOPE_LIMIT", "check_slope", "max_slope", "slope_warning"]

#: Largest beam slope |w'| [-] for which the models' truncation at O(w'^2) is trusted.
SLOPE_LIMIT = 0.3


def max_slope(model: HubBeamModel, q: np.ndarray) -> np.ndarray:
    """Largest beam slope ``max_x |w'(x)|`` of each configuration (eq. 3) [-].

    Parameters
    ----------
    model : HubBeamModel
        One model (no batch): its modes, clamp basis and length.
    q : array_like
        ``(..., N + 1)`` configurations ``(q_f [m], q_theta [rad])``, or ``(..., N)`` modal
        deflections [m].

    Returns
    -------
    numpy.ndarray
        ``(...)`` the largest ``|sum_r q_r phi_r'(x/L)| / L`` over the basis' quadrature nodes.
    """
    n = model.n_modes
    qf = np.asarray(q, dtype=float)[..., :n]
    b = basis_of(model.device, n, model.spec.theory, model.spec.clamp)
    slope = qf @ b.shapes[1] / float(model.device.length)
    return np.max(np.abs(slope), axis=-1)


def slope_warning(slopes: np.ndarray, times: np.ndarray | None = None) -> str | None:
    """One line saying where a run's slope passed :data:`SLOPE_LIMIT`, or ``None`` if it did not.

    Parameters
    ----------
    slopes : array_like
        ``(n_times,)`` the run's largest slope at each saved time (:func:`max_slope`) [-].
    times : array_like, optional
        ``(n_times,)`` their times [s], for the message.

    Returns
    -------
    str or None
        ``"the beam slope reached |w'| = 0.43 at t = 1.2 s, beyond the models' validity
        (|w'| <= 0.3): ..."``, or ``None``.
    """
    slopes = np.asarray(slopes, dtype=float)
    if slopes.size == 0 or not np.nanmax(slopes) > SLOPE_LIMIT:
        return None
    worst = int(np.nanargmax(slopes))
    first = int(np.argmax(slopes > SLOPE_LIMIT))
    when = "" if times is None else (f" at t = {float(times[worst]):.4g} s (first above {SLOPE_LIMIT:g} "
                                     f"at t = {float(times[first]):.4g} s)")
    return (f"the beam slope reached |w'| = {float(slopes[worst]):.3g}{when}, beyond the models' validity "
            f"(|w'| <= {SLOPE_LIMIT:g}, terms of relative size w'^2 are left out): read the result as "
            f"qualitative, or lower the load or the hub rate.")


def check_slope(model: HubBeamModel, q: np.ndarray, times: np.ndarray | None = None, *,
                warn: bool = True) -> dict[str, float | str]:
    """The validity attributes of a run, warning (:class:`~microbeam.errors.ModelValidityWarning`)
    when its slope passed :data:`SLOPE_LIMIT`.

    Parameters
    ----------
    model : HubBeamModel
        The plant's model.
    q : array_like
        ``(n_times, N + 1)`` configurations of the run [m, rad].
    times : array_like, optional
        ``(n_times,)`` their times [s].
    warn : bool
        Warn when the slope passed the limit (False for a run whose status already says it failed:
        a diverged run's slope is no news; the attributes still record it).

    Returns
    -------
    dict
        ``{"max_slope": largest |w'| [-], "validity": "" or the message of :func:`slope_warning`}``
        (attributes of the run's dataset).
    """
    slopes = max_slope(model, q)
    message = slope_warning(slopes, times)
    if message and warn:
        warnings.warn(message, ModelValidityWarning, stacklevel=3)
    return {"max_slope": float(np.nanmax(slopes)) if slopes.size else 0.0, "validity": message or ""}
