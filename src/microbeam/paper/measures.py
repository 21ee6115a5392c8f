"""Measures of a simulated response that the claims of section 5 rest on (``microbeam.paper.reproduce``).

* :func:`energy_drift` - max |E(t) - E(0)| / |E(0)| of the closed-loop energy (Figure 2c and its claim);
* :func:`envelope_rate` - exponential growth or decay rate of the q_f envelope (Figure 4);
* :func:`two_frequency_fit` - q_f(t) as the sum of two sinusoids of fitted frequencies (Figure 2d):
  the undamped closed loop is a centre with two frequencies, so its trajectory fills a band of
  nested ellipses in the phase plane of q_f rather than one closed orbit.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import xarray as xr
from scipy.optimize import least_squares

__all__ = ["TwoFrequencyFit", "energy_drift", "envelope_rate", "two_frequency_fit"]


def energy_drift(energy) -> float:
    """Relative drift of a conserved energy: max |E(t) - E(0)| / |E(0)| (nondimensional).

    The one definition of the drift of Figure 2(c) (eq. 21: without damping injection the shaped
    energy E-hat is conserved): its claim in ``summary.json`` and the figure's label both use it.

    Parameters
    ----------
    energy : array_like
        E(t) at the saved times [J].

    Returns
    -------
    float
        The drift; 0 for fewer than two samples, inf when E(0) = 0 and E changes.
    """
    e = np.asarray(energy, dtype=float)
    if e.size < 2:
        return 0.0
    change = float(np.max(np.abs(e - e[0])))
    return change / abs(float(e[0])) if e[0] != 0 else (0.0 if change == 0 else float("inf"))


def envelope_rate(ds: xr.Dataset, *, max_amplitude: float | None = None) -> float:
    """Exponential growth (> 0) or decay (< 0) rate of the q_f envelope [1/s].

    The record is cut into windows of about two periods of the dominant
    oscillation; the log of each window's peak |q_f| is fitted by a line over
    the second half of the record (after the transient of the faster modes),
    using only windows whose peak stays below ``max_amplitude`` (to stay in
    the linear regime when the response grows).

    Parameters
    ----------
    ds : xarray.Dataset
        A simulation result.
    max_amplitude : float, optional
        Largest peak [m] used in the fit.

    Returns
    -------
    float
        The fitted rate [1/s].
    """
    t = ds.time.values
    q = ds.q_f.isel(mode=0).values
    zero = np.flatnonzero(np.diff(np.signbit(q)))
    period = 2 * np.median(np.diff(t[zero])) if zero.size > 4 else (t[-1] - t[0]) / 20
    edges = np.arange(t[0], t[-1], 2 * period)
    idx = np.searchsorted(t, edges)
    peaks = np.array([np.abs(q[a:b]).max() for a, b in itertools.pairwise(idx) if b > a])
    centres = 0.5 * (edges[:-1] + edges[1:])[: peaks.size]
    keep = np.arange(peaks.size) >= peaks.size // 2
    if max_amplitude is not None:
        early = peaks < max_amplitude
        if early.sum() >= 4:
            keep = early & (np.arange(peaks.size) >= min(2, peaks.size - 1))
    slope = np.polyfit(centres[keep], np.log(peaks[keep]), 1)[0]
    return float(slope)


@dataclass(frozen=True)
class TwoFrequencyFit:
    """Least-squares fit ``q_f(t) = sum_k a_k cos(w_k t) + b_k sin(w_k t)`` (see :func:`two_frequency_fit`).

    Attributes
    ----------
    frequencies_rad_s : tuple of float
        The fitted frequencies w_1 < w_2 [rad/s].
    amplitudes_m : tuple of float
        ``sqrt(a_k^2 + b_k^2)`` of each [m].
    residual : float
        ``||fit - q_f|| / ||q_f||`` of the two-frequency fit.
    residual_one_frequency : float
        The same for the best single sinusoid (a closed orbit): large if the orbit does not close.
    """

    frequencies_rad_s: tuple[float, float]
    amplitudes_m: tuple[float, float]
    residual: float
    residual_one_frequency: float

    @property
    def amplitude_ratio(self) -> float:
        """Smaller over larger amplitude (0 for a single-frequency, closed orbit)."""
        return float(min(self.amplitudes_m) / max(self.amplitudes_m))


def _sinusoid_fit(t: np.ndarray, q: np.ndarray, w0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Frequencies (nonlinear least squares from ``w0``), amplitudes and relative residual."""
    def resid(w):
        a = np.column_stack([f(wk * t) for wk in w for f in (np.cos, np.sin)])
        c = np.linalg.lstsq(a, q, rcond=None)[0]
        return a @ c - q, c

    scale = float(np.abs(q).max()) or 1.0
    w = least_squares(lambda w: resid(w)[0] / scale, w0, x_scale=w0).x
    r, c = resid(w)
    amps = np.hypot(c[0::2], c[1::2])
    return w, amps, float(np.linalg.norm(r) / np.linalg.norm(q))


def two_frequency_fit(ds: xr.Dataset, frequencies_rad_s) -> TwoFrequencyFit:
    """Fit q_f(t) by two sinusoids, starting from the linearised loop's two frequencies.

    Parameters
    ----------
    ds : xarray.Dataset
        A simulation of the undamped loop (Figure 2).
    frequencies_rad_s : sequence of 2 floats
        Starting frequencies [rad/s]: the imaginary parts of the centre's eigenvalues.

    Returns
    -------
    TwoFrequencyFit
        Fitted frequencies and amplitudes, and the residuals of the two- and one-frequency fits.
    """
    t = ds.time.values
    q = ds.q_f.isel(mode=0).values
    w0 = np.sort(np.asarray(frequencies_rad_s, dtype=float))
    w, amps, res = _sinusoid_fit(t, q, w0)
    order = np.argsort(w)
    one = min(_sinusoid_fit(t, q, w0[k:k + 1])[2] for k in range(2))
    return TwoFrequencyFit(frequencies_rad_s=tuple(float(x) for x in w[order]),
                           amplitudes_m=tuple(float(x) for x in amps[order]), residual=res,
                           residual_one_frequency=float(one))
