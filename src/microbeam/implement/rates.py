"""How fast the law must be sampled: spectral radius against rate, minimum stable rate, stability map.

:func:`spectral_radii` evaluates ``rho(F)`` of the linearised sampled loop
(:mod:`microbeam.implement.loop`) at many rates; without an observer all rates with the same
whole delay are one batched exponential.

**Minimum stable rate** (:func:`min_sample_rate`): ``f* = sup {f_s : rho(f_s) >= 1}``, the rate
above which the loop is stable at every rate. As ``f_s -> inf`` the eigenvalues of F tend to
``exp(lambda T)`` (lambda: the continuous closed-loop eigenvalues), so a high enough rate is
stable when the continuous loop is and its delay is within the delay margin. The search

1. takes the upper bracket ``f_hi = 100 f_cl`` (``f_cl = max|lambda| / 2 pi``), where ``rho < 1``
   must hold (else ``f_hi`` is raised tenfold, at most four times and not beyond a delay of
   100 samples; if ``rho >= 1`` still, no rate is stable);
2. walks down a geometric grid (ratio 1.01) to the first rate with ``rho >= 1``, adding the
   rates ``2 f_i / j`` (+-0.1 %) of every oscillatory open- and closed-loop mode ``f_i`` in the
   range walked: there a lightly damped mode is sampled at a multiple of its Nyquist rate, and a
   narrow window of instability can sit between two grid points;
3. refines the topmost sign change with Brent's method (``rho`` is continuous in ``f_s``, though
   not smooth where two eigenvalues swap as the largest);
4. verifies ``rho < 1`` at 400 log-spaced rates in ``(f*, f_hi]`` (100 for an observer loop, whose
   every rate needs a Riccati solution).

The continuous delay margin (:func:`~microbeam.implement.continuous.delay_margin`) explains the
result: the hold acts like a delay of ``T/2``, so ``f* ~ (D + 1/2) / tau*`` for a delay of D
samples. The stability map over rates and delays is :func:`microbeam.implement.ratemap.rate_map`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from microbeam.closed_loop import Controller
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.implement.continuous import DelayMargin, LinearLoop, delay_margin, design_loop, linear_loop
from microbeam.implement.implementation import MAX_DELAY_SAMPLES, Implementation
from microbeam.implement.loop import digital_loop
from microbeam.implement.sampling import sample, spectral_radius, state_feedback
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant
from microbeam.progress import progress_bar
from microbeam.record import Record
from microbeam.roots import brentq

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["MinRateResult", "min_sample_rate", "spectral_radii"]

STEP = 1.01
START_FACTOR = 100.0
N_VERIFY = 400


def _structure(impl: Implementation, rates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whole samples and fraction of the delay at each rate."""
    whole = np.array([impl.with_rate(float(f)).whole_and_fraction for f in rates]).reshape(-1, 2)
    return whole[:, 0].astype(int), whole[:, 1]


@filldoc
def spectral_radii(
    plant: Plant | HubBeamModel, controller: Controller, impl: Implementation, rates: ArrayLike
) -> np.ndarray:
    """``rho(F)`` of the linearised sampled loop at each rate (the delay kept in its unit).

    Parameters
    ----------
    {plant_digital}
    {controller_any}
    impl : Implementation
        Delay, observer, sensors and noise model (its rate is replaced by each of ``rates``).
    rates : array_like
        Sample rates [Hz] (> 0).

    Returns
    -------
    numpy.ndarray
        Spectral radii, shape of ``rates``.
    """
    rates = np.asarray(rates, dtype=float)
    if rates.size and not np.all(np.isfinite(rates) & (rates > 0)):
        raise ParameterError(f"rates must be finite and > 0 Hz; got {rates.ravel()[:5].tolist()}...")
    flat = rates.ravel()
    out = np.empty(flat.size)
    pl = linear_loop(plant, controller)
    if impl.observer != "none":
        loops = (pl, design_loop(controller))
        for i, f in enumerate(flat):
            out[i] = digital_loop(plant, controller, impl.with_rate(float(f)), loops=loops).spectral_radius
        return out.reshape(rates.shape)
    whole, frac = _structure(impl, flat)
    for d in np.unique(whole):
        sel = whole == d
        sp = sample(pl.a, pl.b, 1.0 / (flat[sel] * pl.time_unit), int(d), frac[sel])
        out[sel] = np.atleast_1d(spectral_radius(state_feedback(sp, pl.k)))
    return out.reshape(rates.shape)


@dataclass(frozen=True, eq=False, repr=False)
class MinRateResult(Record):
    """Result of :func:`min_sample_rate`.

    Attributes
    ----------
    impl : Implementation
        The implementation (delay, observer) the rate is for; its ``rate_hz`` is ``f*``.
    rate_hz : float or None
        f* [Hz]; None when no rate up to the upper bracket is stable (``reason`` says why).
    bracket_hz : tuple of float
        The grid interval ``(unstable, stable)`` Brent's method refined.
    upper_hz : float
        The upper bracket f_hi (stable) [Hz].
    closed_loop_hz : float
        ``f_cl = max|lambda| / 2 pi`` of the continuous loop [Hz].
    verified : bool
        ``rho < 1`` at the verification rates in ``(f*, f_hi]`` (400; 100 with an observer).
    delay_margin : DelayMargin
        The continuous loop's delay margin.
    predicted_hz : float or None
        ``(D + 1/2) / tau*`` (delay in samples) or ``1 / (2 (tau* - tau_d))`` (in seconds).
    rates_hz, radii : numpy.ndarray
        Every rate evaluated and its ``rho``, sorted by rate.
    reason : str
        Empty, or why there is no f*.
    """

    impl: Implementation
    rate_hz: float | None
    bracket_hz: tuple[float, float]
    upper_hz: float
    closed_loop_hz: float
    verified: bool
    delay_margin: DelayMargin
    predicted_hz: float | None
    rates_hz: np.ndarray
    radii: np.ndarray
    reason: str = ""

    def to_dict(self) -> dict:
        """JSON-friendly dict (``min_sample_rate_hz`` and how it was found)."""
        return {
            "min_sample_rate_hz": self.rate_hz,
            "bracket_hz": list(self.bracket_hz),
            "upper_bracket_hz": self.upper_hz,
            "closed_loop_bandwidth_hz": self.closed_loop_hz,
            "verified_stable_above": self.verified,
            "predicted_from_delay_margin_hz": self.predicted_hz,
            **self.delay_margin.to_dict(),
            "n_evaluations": int(self.rates_hz.size),
            "reason": self.reason,
            **{k: v for k, v in self.impl.to_dict().items() if k != "sample_rate_hz"},
        }

    @filldoc
    def plot(self, ax: Axes | None = None) -> Axes:
        """Draw rho against the rate (:func:`microbeam.figures.digital.plot_min_rate`).

        {section_plot_ax}
        """
        from microbeam.figures.digital import plot_min_rate

        return plot_min_rate(self, ax)


def _pathological(loop: LinearLoop, lo: float, hi: float) -> np.ndarray:
    ev = np.concatenate([loop.eigenvalues, loop.open_loop_eigenvalues])
    freqs = {abs(z.imag) / (2 * math.pi) for z in ev if abs(z.imag) > 0}
    pts = [f * 2 / j * s for f in freqs for j in range(1, 400) for s in (0.999, 1.0, 1.001)]
    return np.array([p for p in pts if lo < p < hi])


@filldoc
def min_sample_rate(
    plant: Plant | HubBeamModel, controller: Controller, impl: Implementation, *, progress: bool = False
) -> MinRateResult:
    """Minimum stable sample rate ``f*`` for the delay of ``impl`` (algorithm in the module docstring).

    Parameters
    ----------
    {plant_digital}
    {controller_any}
    impl : Implementation
        Delay (in samples or seconds, kept as the rate changes), observer, sensors, noise model.
    progress : bool
        Show a rich progress bar on stderr.

    Returns
    -------
    MinRateResult
        f* with its bracket, verification and the delay-margin prediction.
    """
    p = as_plant(plant)
    pl = linear_loop(p, controller)
    dm = delay_margin(pl)
    f_cl = float(np.max(np.abs(pl.eigenvalues))) / (2 * math.pi)
    seen: dict[float, float] = {}

    def rho(fs):
        fs = np.atleast_1d(np.asarray(fs, dtype=float))
        new = np.array([f for f in fs if f not in seen])
        if new.size:
            seen.update(zip(new.tolist(), spectral_radii(p, controller, impl, new).tolist(), strict=True))
        return np.array([seen[f] for f in fs])

    if impl.delay_seconds is not None:
        predicted = 1.0 / (2 * (dm.delay_s - impl.delay_seconds)) if impl.delay_seconds < dm.delay_s else None
    else:
        predicted = (impl.delay + 0.5) / dm.delay_s if math.isfinite(dm.delay_s) else None

    def no_rate(upper, verified, reason):
        return _result(impl, None, (math.nan, math.nan), upper, f_cl, verified, dm, predicted, seen, reason)

    if impl.delay_seconds is not None and impl.delay_seconds >= dm.delay_s:
        return no_rate(
            math.nan,
            False,
            f"the delay {impl.delay_seconds:.4g} s is not below the delay margin {dm.delay_s:.4g} s of "
            "the continuous loop, and the hold only adds delay",
        )
    f_hi = START_FACTOR * f_cl
    for _ in range(4):
        if impl.with_rate(f_hi).delay > MAX_DELAY_SAMPLES / 10 or rho(f_hi)[0] < 1.0:
            break
        f_hi *= 10.0
    if not rho(f_hi)[0] < 1.0:
        return no_rate(
            f_hi,
            False,
            f"no rate up to {f_hi:.3g} Hz is stable: the continuous loop is unstable, or its delay "
            f"exceeds the delay margin {dm.delay_s:.4g} s",
        )
    floor = 1e-3 * f_cl
    grid = f_hi / STEP ** np.arange(1, int(math.log(f_hi / floor) / math.log(STEP)) + 1)
    stable_above, unstable = f_hi, None
    with progress_bar(progress, grid.size, "minimum sample rate (scan)") as advance:
        for chunk in np.array_split(grid, max(1, grid.size // 64)):
            r = rho(chunk)
            advance(chunk.size)
            bad = np.flatnonzero(r >= 1.0)
            if bad.size:
                unstable = float(chunk[bad[0]])
                stable_above = float(chunk[bad[0] - 1]) if bad[0] else stable_above
                break
            stable_above = float(chunk[-1])
    if unstable is None:
        return no_rate(f_hi, True, f"stable at every rate down to {floor:.3g} Hz (1e-3 f_cl)")
    extra = _pathological(pl, unstable, f_hi)
    if extra.size:
        r = rho(extra)
        if np.any(r >= 1.0):
            unstable = float(np.max(extra[r >= 1.0]))
            above = [f for f in seen if f > unstable and seen[f] < 1.0]
            stable_above = min(above)
    f_star = brentq(
        lambda f: float(rho(f)[0]) - 1.0,
        unstable,
        stable_above,
        xtol=1e-12 * stable_above,
        rtol=1e-12,
        maxiter=200,
    )
    n_verify = N_VERIFY if impl.observer == "none" else N_VERIFY // 4
    check = np.geomspace(f_star, f_hi, n_verify + 1)[1:]
    verified = bool(np.all(rho(check) < 1.0))
    return _result(
        impl.with_rate(f_star),
        f_star,
        (unstable, stable_above),
        f_hi,
        f_cl,
        verified,
        dm,
        predicted,
        seen,
        "",
    )


def _result(impl, f_star, bracket, f_hi, f_cl, verified, dm, predicted, seen, reason) -> MinRateResult:
    rates = np.array(sorted(seen))
    return MinRateResult(
        impl=impl,
        rate_hz=f_star,
        bracket_hz=bracket,
        upper_hz=f_hi,
        closed_loop_hz=f_cl,
        verified=verified,
        delay_margin=dm,
        predicted_hz=predicted,
        rates_hz=rates,
        radii=np.array([seen[f] for f in rates]),
        reason=reason,
    )
