"""Stability margins at the plant input: gain, phase, disk (balanced) and delay margins.

The loop is broken at the hub torque, where the actuator acts. A plant under any controller
of :mod:`microbeam.control` (the paper's law of eq. 15, a tuned one, the N-mode law, LQR, PD)
is linearised by :func:`~microbeam.implement.continuous.linear_loop` into ``x' = A x + B u``,
``u = K x``; the return ratio at the plant input is

    L(s) = -K (sI - A)^-1 B                     (continuous),
    L(z) = -K Sx (zI - Aa)^-1 Ba,  z = e^{j w T}  (sampled with its delay, ZOH,
                                                  :mod:`microbeam.implement.sampling`).

From ``L`` on the imaginary axis (or the unit circle):

* **gain margin**: the factors ``g = -1 / L(jw)`` at the phase crossovers (``L`` real and
  negative); ``gain_margin_upper`` the smallest above 1, ``gain_margin_lower`` the largest below
  1 (a free hub under PD-like feedback loses stability when its gain is *reduced*, so the lower
  margin is the one that binds). ``gain_margin`` is the one nearer 1 in dB (python-control's
  convention);
* **phase margin**: ``arg L(jw_c) + 180 deg`` at the gain crossovers ``|L(jw_c)| = 1``, the one
  smallest in magnitude;
* **disk margin** (balanced, skew 0; Blight, Dailey and Gangsaas, "Practical control law design
  for aircraft using multivariable techniques", Int. J. Control 59, 1994; Seiler, Packard and
  Gahinet, "An introduction to disk margins", IEEE Control Syst. Mag. 40, 2020):
  ``alpha = 1 / max_w |S - 1/2|`` with ``S = 1 / (1 + L)``. The loop stays stable for every
  simultaneous gain and phase change ``f = (1 + alpha d/2) / (1 - alpha d/2)``, ``|d| <= 1``:
  gains within ``+-20 log10((2 + alpha) / (2 - alpha))`` dB and phases within
  ``+-2 atan(alpha / 2)``;
* **delay margin**: continuous, the smallest ``(arg L(jw_c) + pi) mod 2 pi / w_c`` over the
  crossovers (exact for a pure delay at the plant input). Sampled, the extra computation delay
  the sampled loop tolerates is found exactly: the spectral radius of the loop sampled with the
  delay ``tau_d + tau`` (:func:`~microbeam.implement.sampling.sample`) crosses 1 at the margin.

Frequencies come from a log grid refined by Brent's method, with extra points at the open-
and closed-loop modal frequencies, where a lightly damped beam mode puts a narrow peak of
``|S|`` that a plain grid can miss. The margins hold for the linearised loop about the set
point; they are stated with the model they were computed on (:attr:`StabilityMargins.model`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from microbeam.closed_loop import Controller
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant

__all__ = ["LoopMargins", "StabilityMargins", "disk_ranges", "loop_margins", "stability_margins"]

N_GRID = 6000
EXTRA_DELAY_SAMPLES = 400.0  # beyond this extra delay, the sampled delay margin is reported as inf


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


def _grid(a, b, k, sampled: bool) -> np.ndarray:
    """Frequencies (per time unit, or rad/sample) with extra points at the modal frequencies."""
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
        sol = np.linalg.solve(z[:, None, None] * np.eye(n) - shifted, rhs)
        return -(sol[..., 0] @ k)

    w = _grid(a, b, k, sampled)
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


@dataclass(frozen=True)
class StabilityMargins:
    """Margins of a controller on a plant, with the model they hold for (:func:`stability_margins`).

    Attributes
    ----------
    margins : LoopMargins
        Gain, phase, disk and delay margins at the plant input.
    model : dict
        What they were computed on: ``n_modes``, ``kinetics``, ``nonlinearity`` (linearised),
        ``sample_rate_hz`` (None: continuous), ``delay_s`` (the implementation's delay, which the
        delay margin is in addition to).
    """

    margins: LoopMargins
    model: dict = field(default_factory=dict)

    def __getattr__(self, name: str):
        """The fields of :attr:`margins` read through (``m.disk_margin``)."""
        if name in LoopMargins.__dataclass_fields__ or name in ("disk_gain_db", "disk_phase_deg"):
            return getattr(self.margins, name)
        raise AttributeError(f"'StabilityMargins' object has no attribute {name!r}")

    def to_dict(self) -> dict:
        """JSON-friendly dict: the margins and ``computed_on``."""
        return {**self.margins.to_dict(), "computed_on": dict(self.model)}


def _sampled_delay_margin(loop, impl, base_rho: float) -> float:
    """Smallest extra delay [s] that makes the sampled loop's spectral radius reach 1 (exact)."""
    from microbeam.implement.sampling import sample, spectral_radius, state_feedback

    t_s = impl.period_s
    d0 = impl.delay

    def rho(extra: float) -> float:
        total = d0 + extra
        d = math.floor(total + 1e-9)
        theta = total - d if total - d > 1e-9 else 0.0
        sp = sample(loop.a, loop.b, t_s / loop.time_unit, d, theta)
        return float(spectral_radius(state_feedback(sp, loop.k))) - 1.0

    if base_rho >= 1.0:
        return math.nan
    step, prev = 0.05, 0.0
    x = step
    while x <= EXTRA_DELAY_SAMPLES:
        if rho(x) >= 0.0:
            return brentq(rho, prev, x, xtol=1e-10) * t_s
        prev, x = x, x + step * (1 + int(x))
    return math.inf


def stability_margins(plant: Plant | HubBeamModel, controller: Controller, impl=None) -> StabilityMargins:
    """Gain, phase, disk and delay margins at the plant input (module docstring).

    Parameters
    ----------
    plant : Plant or HubBeamModel
        One plant (any number of modes, kinetics and nonlinearity; linearised at the set point).
    controller : Controller
        Any controller of :mod:`microbeam.control` (CL, tuned, N-mode, LQR, PD).
    impl : Implementation, optional
        A digital implementation (rate and computation delay, state feedback); None: continuous.

    Returns
    -------
    StabilityMargins
        The margins and the model they were computed on.
    """
    from microbeam.implement.continuous import linear_loop
    from microbeam.implement.sampling import sample, spectral_radius, state_feedback

    p = as_plant(plant)
    loop = linear_loop(p, controller)
    model = {"n_modes": p.n_modes, "kinetics": p.model.kinetics, "nonlinearity": p.model.nonlinearity,
             "linearised": True, "sample_rate_hz": None, "delay_s": 0.0}
    if impl is None:
        return StabilityMargins(loop_margins(loop.a, loop.b, loop.k, time_unit_s=loop.time_unit), model)
    if getattr(impl, "observer", None) != "none":
        raise ParameterError(
            f"stability_margins takes a state-feedback implementation (observer 'none'), got observer "
            f"{getattr(impl, 'observer', impl)!r}; margins with an observer are not computed here."
        )
    d, theta = impl.whole_and_fraction
    sp = sample(loop.a, loop.b, impl.period_s / loop.time_unit, d, theta)
    kaug = np.concatenate([loop.k, np.zeros(sp.n_registers)])
    lm = loop_margins(sp.aa, sp.ba, kaug, sampled=True, time_unit_s=impl.period_s)
    rho = float(spectral_radius(state_feedback(sp, loop.k)))
    exact = _sampled_delay_margin(loop, impl, rho)
    model.update(sample_rate_hz=impl.rate_hz, delay_s=impl.delay_s)
    return StabilityMargins(
        LoopMargins(**{**lm.__dict__, "delay_margin_s": exact if lm.stable else math.nan}), model
    )
