"""State estimation from the measured outputs: Luenberger observer and steady-state Kalman filter.

The observer runs on the *design model* (the one-mode model of eq. 4 the controller was
designed on), sampled exactly like the plant (:mod:`microbeam.implement.sampling`), in the
predictor form that a computation delay needs:

    xh[k+1] = Phi xh[k] + Gamma1 u[k-d-1] + Gamma0 u[k-d] + L (y[k] - C xh[k]),

with the sent commands known to the controller. The law of eq. (15) is then evaluated on
``xh`` instead of the state. Two gains:

* :func:`kalman_gain` - the steady-state Kalman predictor of python-control's ``dlqe``
  (``L = Phi P C^T (C P C^T + R)^-1`` with P from the discrete Riccati equation), designed for
  the driver noise entering through the held input (``G = Gamma0 + Gamma1``, variance
  ``sigma_u^2``; the DAC rounding is not in it: the controller knows the command it sent) and
  the sensor noise (variances ``R``);
* :func:`luenberger_gain` - pole placement (python-control ``place``) of ``Phi - L C`` at
  ``exp(s lambda T)``, the continuous closed-loop eigenvalues lambda of the design model made
  ``s`` times faster.

Both need ``(Phi, C)`` detectable, which :func:`check_detectable` tests (Hautus) before any
design: without the hub-angle sensor the rigid-body mode is not. The outputs are divided by
their per-sample noise standard deviation before the design, so that the Riccati equation is
well scaled; the returned gain acts on SI outputs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from microbeam.errors import ParameterError

__all__ = ["Observer", "check_detectable", "continuous_kalman_gain", "kalman_gain", "luenberger_gain"]


def _unit_rows(c: np.ndarray) -> np.ndarray:
    """Output rows scaled to a largest entry of 1 (zero rows kept): the rank tests compare units."""
    scale = np.max(np.abs(c), axis=1, keepdims=True)
    return c / np.where(scale > 0, scale, 1.0)


def check_detectable(phi: np.ndarray, c: np.ndarray, sensors: Sequence[str]) -> None:
    """Refuse outputs from which a mode on or outside the unit circle cannot be seen (Hautus test).

    Parameters
    ----------
    phi : numpy.ndarray
        ``(n, n)`` sampled state matrix.
    c : numpy.ndarray
        ``(n_y, n)`` output rows.
    sensors : sequence of str
        Their names (for the message).

    Raises
    ------
    ParameterError
        If ``rank [lambda I - Phi; C] < n`` for an eigenvalue with ``|lambda| >= 1``.
    """
    n = phi.shape[0]
    cn = _unit_rows(c)
    for lam in np.linalg.eigvals(phi):
        if abs(lam) < 1.0 - 1e-9:
            continue
        s = np.linalg.svd(np.vstack([lam * np.eye(n) - phi, cn]), compute_uv=False)
        if s[-1] <= 1e-8 * s[0]:
            raise ParameterError(
                f"The sensors {','.join(sensors)} cannot see the mode at z = {complex(lam):.6g} of the "
                "sampled design model (not detectable), so no observer exists; add the hub sensor 'hub'."
            )


def kalman_gain(
    phi: np.ndarray, gamma: np.ndarray, c: np.ndarray, q: float, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state Kalman predictor gain (python-control ``dlqe``).

    Parameters
    ----------
    phi : numpy.ndarray
        ``(n, n)`` sampled state matrix.
    gamma : numpy.ndarray
        ``(n,)`` column through which the process noise enters (the held input).
    c : numpy.ndarray
        ``(n_y, n)`` output rows.
    q : float
        Process-noise variance per sample (> 0).
    r : numpy.ndarray
        ``(n_y,)`` sensor-noise variances per sample (> 0).

    Returns
    -------
    tuple of numpy.ndarray
        ``L (n, n_y)`` with ``xh[k+1] = Phi xh + ... + L (y - C xh)``, and the predicted-error
        covariance ``P (n, n)``.
    """
    import control as ct  # python-control (and scipy.signal) load only when an observer is designed

    L, P, _ = ct.dlqe(phi, np.asarray(gamma, dtype=float)[:, None], c, np.array([[q]]), np.diag(r))
    return np.asarray(L), np.asarray(P)


def continuous_kalman_gain(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, q: float, r: np.ndarray
) -> np.ndarray:
    """Continuous-time Kalman gain (python-control ``lqe``): the limit ``L_d / T`` of fast sampling.

    Parameters
    ----------
    a : numpy.ndarray
        ``(n, n)`` continuous state matrix.
    b : numpy.ndarray
        ``(n,)`` column of the process noise.
    c : numpy.ndarray
        ``(n_y, n)`` output rows.
    q : float
        Process-noise intensity (> 0).
    r : numpy.ndarray
        ``(n_y,)`` sensor-noise intensities (> 0).

    Returns
    -------
    numpy.ndarray
        ``(n, n_y)`` gain of ``xh' = A xh + B u + L (y - C xh)``.
    """
    import control as ct

    L, _, _ = ct.lqe(a, np.asarray(b, dtype=float)[:, None], c, np.array([[q]]), np.diag(r))
    return np.asarray(L)


def luenberger_gain(phi: np.ndarray, c: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Gain placing the eigenvalues of ``Phi - L C`` at ``poles`` (python-control ``place``).

    Parameters
    ----------
    phi : numpy.ndarray
        ``(n, n)`` sampled state matrix.
    c : numpy.ndarray
        ``(n_y, n)`` output rows.
    poles : numpy.ndarray
        ``(n,)`` desired eigenvalues inside the unit circle (conjugate pairs).

    Returns
    -------
    numpy.ndarray
        ``(n, n_y)``.
    """
    poles = np.asarray(poles)
    if np.any(np.abs(poles) >= 1.0):
        raise ParameterError(f"observer poles {poles.tolist()} must lie inside the unit circle.")
    rank = np.linalg.matrix_rank(_unit_rows(c))
    if rank < c.shape[0]:
        raise ParameterError(
            f"the {c.shape[0]} outputs have rank {rank} on the design model (on one mode the tip "
            "deflection and the root strain both read q_f), so pole placement is not unique; drop "
            "the redundant sensor (e.g. sensors 'hub,tip') or use the Kalman observer."
        )
    try:
        import control as ct

        return np.asarray(ct.place(phi.T, c.T, poles)).T
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ParameterError(
            f"the observer poles cannot be placed ({exc}); change observer_speed (e.g. 2) or use the "
            "Kalman observer."
        ) from None


@dataclass(frozen=True, eq=False)
class Observer:
    """An observer designed on the sampled design model.

    Attributes
    ----------
    kind : str
        ``"luenberger"`` or ``"kalman"``.
    gain : numpy.ndarray
        ``(n, n_y)`` gain on SI outputs (state in the design model's nondimensional units).
    c : numpy.ndarray
        ``(n_y, n)`` SI output rows on the design model's nondimensional state.
    poles : numpy.ndarray
        Eigenvalues of ``Phi - L C``.
    design_variances : numpy.ndarray
        ``(n_y + 1,)`` per-sample variances it was designed for: the sensors (SI), then the
        driver torque [N^2 m^2].
    """

    kind: str
    gain: np.ndarray
    c: np.ndarray
    poles: np.ndarray
    design_variances: np.ndarray

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "kind": self.kind,
            "poles": self.poles.tolist(),
            "design_variances": self.design_variances.tolist(),
        }
