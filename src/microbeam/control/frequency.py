"""Margins of a single-input state-feedback loop from its frequency response (no physics).

The arithmetic of :mod:`microbeam.control.margins` (which builds the loop of a plant and a
controller): :func:`loop_margins` takes ``x' = A x + B u, u = K x`` (or its sampled form) and
returns the gain, phase, balanced disk and delay margins of the return ratio at the input;
:func:`frequency_grid` is its frequency grid, with points around every open- and closed-loop modal
frequency, which :func:`microbeam.implement.continuous.delay_margin` shares.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from microbeam.errors import ParameterError

__all__ = ["LoopMargins", "disk_ranges", "frequency_grid", "loop_margins"]

N_GRID = 6000


def disk_ranges(alpha: float) -> tuple[float, float]:
    """Gain [dB] and phase [deg] ranges guaranteed by a balanced disk margin ``alpha``.

    Parameters
    ----------
    alpha : float
        Balanced disk margin (>= 0).

    Returns
    -------
    tuple of float
        ``(+-gain dB, +-phase deg)``: ``20 log10((2 + alpha) / (2 - alpha))`` (inf for
        ``alpha >= 2``) and ``2 atan(alpha / 2)``.
    """
    if not alpha >= 0:
        raise ParameterError(f"alpha = {alpha!r} must be >= 0 (a disk margin).")
    gain = math.inf if alpha >= 2 else 20 * math.log10((2 + alpha) / (2 - alpha))
    return gain, math.degrees(2 * math.atan(alpha / 2))


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one single-input loop ``u = K x`` (see the module docstring).

    Attributes
    ----------
    stable : bool
        Whether the nominal loop is asymptotically stable (margins are NaN when not).
    gain_margin : float
        The gain margin nearer 1 in dB (factor).
    gain_margin_lower, gain_margin_upper : float
        Largest destabilising factor below 1 (0: none) and smallest above 1 (inf: none).
    phase_margin_deg : float
        Phase margin [deg] (inf: no gain crossover).
    gain_crossover_rad_s : float
        Crossover of the phase margin [rad/s].
    disk_margin : float
        Balanced disk margin alpha [-].
    disk_frequency_rad_s : float
        Frequency of the disk margin's peak [rad/s].
    delay_margin_s : float
        Delay margin [s] (inf: none).
    """

    stable: bool
    gain_margin: float
    gain_margin_lower: float
    gain_margin_upper: float
    phase_margin_deg: float
    gain_crossover_rad_s: float
    disk_margin: float
    disk_frequency_rad_s: float
    delay_margin_s: float

    @property
    def disk_gain_db(self) -> float:
        """Gain range ``+-`` [dB] of the disk margin."""
        return disk_ranges(self.disk_margin)[0] if self.stable else math.nan

    @property
    def disk_phase_deg(self) -> float:
        """Phase range ``+-`` [deg] of the disk margin."""
        return disk_ranges(self.disk_margin)[1] if self.stable else math.nan

    def to_dict(self) -> dict:
        """JSON-friendly dict (inf and NaN as None)."""

        def num(x: float):
            return float(x) if math.isfinite(x) else None

        gm = self.gain_margin
        return {
            "stable": self.stable,
            "gain_margin": num(gm),
            "gain_margin_db": num(20 * math.log10(gm)) if gm > 0 else None,
            "gain_margin_lower": num(self.gain_margin_lower),
            "gain_margin_upper": num(self.gain_margin_upper),
            "phase_margin_deg": num(self.phase_margin_deg),
            "gain_crossover_rad_s": num(self.gain_crossover_rad_s),
            "disk_margin": num(self.disk_margin),
            "disk_gain_db": num(self.disk_gain_db),
            "disk_phase_deg": num(self.disk_phase_deg),
            "disk_frequency_rad_s": num(self.disk_frequency_rad_s),
            "delay_margin_s": num(self.delay_margin_s),
        }


def _closed_eigs(a: np.ndarray, b: np.ndarray, k: np.ndarray) -> np.ndarray:
    return np.linalg.eigvals(a + b[:, None] * k[None, :])


def frequency_grid(a: np.ndarray, b: np.ndarray, k: np.ndarray, sampled: bool) -> np.ndarray:
    """Frequencies with extra points around the open- and closed-loop modal frequencies.

    Parameters
    ----------
    a, b, k : numpy.ndarray
        The loop ``x' = A x + B u, u = K x`` (or its sampled form).
    sampled : bool
        Discrete time: frequencies in rad/sample on ``(0, pi]``.

    Returns
    -------
    numpy.ndarray
        Sorted frequencies (per time unit of ``a``, or rad/sample): a log grid from ``1e-4`` times
        the slowest to 50 times the fastest mode (continuous), and 82 points within 8 decay widths
        of every lightly damped mode, where a narrow crossover or peak of ``|S|`` sits.
    """
    ev_cl, ev_ol = _closed_eigs(a, b, k), np.linalg.eigvals(a)
    if sampled:
        top = math.pi
        poles = [(abs(np.angle(z)), abs(math.log(max(abs(z), 1e-300)))) for z in (*ev_cl, *ev_ol) if z != 0]
        mags = np.array([math.hypot(*p) for p in poles if math.hypot(*p) > 1e-12] or [1.0])
        low = max(1e-4 * float(mags.min()), 1e-12)
        pts = [np.linspace(low, top, N_GRID), np.geomspace(low, top, N_GRID // 2)]
    else:
        mags = np.abs(np.concatenate([ev_cl, ev_ol]))
        top = 50.0 * float(np.max(mags))
        low = 1e-4 * float(np.min(mags[mags > 1e-9 * top])) if np.any(mags > 1e-9 * top) else 1e-4
        pts = [np.geomspace(low, top, N_GRID)]
        poles = [(abs(z.imag), abs(z.real)) for z in (*ev_cl, *ev_ol)]
    for w0, width in poles:
        if w0 > 0:
            span = max(width, 1e-9 * w0)
            pts.append(w0 + span * np.concatenate([np.linspace(-8, 8, 80), [-1e-3, 1e-3]]))
    w = np.unique(np.concatenate(pts))
    return w[(w > 0) & (w <= top)]


def loop_margins(a: np.ndarray, b: np.ndarray, k: np.ndarray, *, sampled: bool = False,
                 time_unit_s: float = 1.0) -> LoopMargins:
    """Gain, phase, disk and delay margins of the loop ``x' = A x + B u, u = K x`` (or its sampled form).

    Parameters
    ----------
    a : numpy.ndarray
        ``(n, n)`` state matrix (continuous, per time unit; or the sampled ``Aa``).
    b : numpy.ndarray
        ``(n,)`` input column.
    k : numpy.ndarray
        ``(n,)`` state-feedback gain (``u = K x``).
    sampled : bool
        ``a, b`` are a discrete-time loop (one step per sample): frequencies in rad/sample,
        ``L`` on the unit circle.
    time_unit_s : float
        Seconds per time unit of ``a`` (continuous) or per sample (sampled): frequencies are
        divided and the delay multiplied by it.

    Returns
    -------
    LoopMargins
        The margins (for a sampled loop the delay margin is ``PM / w_c``, exact for whole
        samples; :func:`stability_margins` replaces it by the exact sampled-data value).
    """
    a, b, k = (np.asarray(x, dtype=float) for x in (a, b, k))
    n = a.shape[0]
    if a.shape != (n, n) or b.shape != (n,) or k.shape != (n,):
        raise ParameterError(
            f"a, b, k have shapes {a.shape}, {b.shape}, {k.shape}; expected (n, n), (n,), (n,)."
        )
    ev = _closed_eigs(a, b, k)
    stable = bool(np.all(np.abs(ev) < 1.0)) if sampled else bool(np.all(ev.real < 0.0))
    if not stable:
        nan = math.nan
        return LoopMargins(False, nan, nan, nan, nan, nan, nan, nan, nan)

    # sampled: zI - Aa = (z - 1) I - (Aa - I) with z - 1 = expm1(jw), accurate near z = 1 (the free hub)
    shifted = a - np.eye(n) if sampled else a

    def ret(w):
        w = np.atleast_1d(np.asarray(w, dtype=float))
        z = np.expm1(1j * w) if sampled else 1j * w
        rhs = np.broadcast_to(b, (w.size, n))[..., None]
        try:
            sol = np.linalg.solve(z[:, None, None] * np.eye(n) - shifted, rhs)
        except np.linalg.LinAlgError:  # w on an open-loop pole (an undamped mode): |L| is infinite there
            return np.full(w.size, complex(math.inf, math.inf)) if w.size == 1 else np.array(
                [ret(x)[0] for x in w])
        return -(sol[..., 0] @ k)

    w = frequency_grid(a, b, k, sampled)
    lw = ret(w)
    # phase crossovers: Im L changes sign through 0 (not through a pole of L)
    gains = []
    ends = [w[-1]] if sampled else []
    for i in np.flatnonzero(np.sign(lw.imag[:-1]) != np.sign(lw.imag[1:])):
        wr = brentq(lambda x: float(ret(x)[0].imag), w[i], w[i + 1], xtol=1e-14 * w[i + 1])
        ends.append(wr)
    for wr in ends:
        val = ret(wr)[0]
        if abs(val.imag) <= 1e-6 * abs(val) and val.real < 0:
            gains.append(-1.0 / val.real)
    gains = np.array(gains)
    upper = float(gains[gains > 1].min()) if np.any(gains > 1) else math.inf
    lower = float(gains[gains < 1].max()) if np.any(gains < 1) else 0.0
    gm = upper if abs(math.log(upper)) <= (abs(math.log(lower)) if lower > 0 else math.inf) else lower
    # gain crossovers
    logmag = np.log(np.abs(lw))
    pm, wc, delay = math.inf, math.nan, math.inf
    for i in np.flatnonzero(np.sign(logmag[:-1]) != np.sign(logmag[1:])):
        x = brentq(lambda s: float(np.log(np.abs(ret(s)[0]))), w[i], w[i + 1], xtol=1e-14 * w[i + 1])
        ang = float(np.angle(ret(x)[0])) + math.pi  # phase margin in (0, 2 pi]
        signed = (ang + math.pi) % (2 * math.pi) - math.pi
        if abs(math.degrees(signed)) < abs(pm):
            pm, wc = math.degrees(signed), x
        delay = min(delay, (ang % (2 * math.pi)) / x)
    # disk margin: peak of |S - 1/2| = |(1 - L) / (2 (1 + L))|
    peak = np.abs((1 - lw) / (2 * (1 + lw)))
    j = int(np.argmax(peak))
    lo, hi = w[max(j - 1, 0)], w[min(j + 1, w.size - 1)]
    best = minimize_scalar(lambda x: -float(np.abs((1 - ret(x)[0]) / (2 * (1 + ret(x)[0])))),
                           bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * hi})
    wd, pk = (best.x, -best.fun) if -best.fun > peak[j] else (w[j], peak[j])
    return LoopMargins(
        stable=True,
        gain_margin=gm,
        gain_margin_lower=lower,
        gain_margin_upper=upper,
        phase_margin_deg=pm,
        gain_crossover_rad_s=wc / time_unit_s,
        disk_margin=float(1.0 / pk),
        disk_frequency_rad_s=float(wd) / time_unit_s,
        delay_margin_s=delay * time_unit_s,
    )


