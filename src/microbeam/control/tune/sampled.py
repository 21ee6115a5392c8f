"""The sampled loop a design will drive, for many candidates at once (docs/tuning.md, "Sampled").

When the tuning is given the rate it will run at (``TuneObjective.sample_rate_hz``), the search
scores each candidate on the loop the hardware closes: the plant (every mode) held by a
zero-order hold at that rate, with the computation delay, under the candidate's law,

    z[k+1] = F z[k],   F = Aa + Ba K Sx      (:mod:`microbeam.implement.sampling`),

so its decay rate is ``-f_s ln rho(F)`` [1/s] (it tends to the continuous ``-max Re(lambda)`` as
``f_s -> inf``), and its peak torque is the largest commanded ``|u[k]| = |K x[k]|`` of the sampled
linearised nominal loop from the initial deflection, over the same horizon as the continuous peak
torque (:func:`~microbeam.control.tune.scores.nominal_peak_torque`).

The augmented plant ``Aa, Ba`` depends on the plant point only, so :func:`sampled_points` builds
it once per point of the search; per candidate only the feedback row ``K`` changes.
``K`` is read off the closed-loop state matrix exactly as
:func:`~microbeam.implement.continuous.linear_loop` does (:func:`feedback_row`), so both paths
share one linearisation (:func:`microbeam.closed_loop.linearize`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from microbeam.closed_loop import Controller
from microbeam.implement.continuous import feedback_row, linear_loop
from microbeam.implement.implementation import Implementation
from microbeam.implement.sampling import sample
from microbeam.model.plant import Plant

__all__ = ["SampledPoints", "sampled_certificate", "sampled_decay", "sampled_decays", "sampled_points",
           "sampled_torque_peak"]


@dataclass(frozen=True, eq=False)
class SampledPoints:
    """The sampled open-loop plants of S points at one rate and delay (nondimensional).

    Attributes
    ----------
    aa : numpy.ndarray
        ``(S, m, m)`` augmented ZOH plant with the command registers.
    ba : numpy.ndarray
        ``(S, m)`` its input column.
    a_open : numpy.ndarray
        ``(S, 2n, 2n)`` continuous open-loop state matrices (units of each plant's scales).
    beta : numpy.ndarray
        ``(S, n)`` ``M^-1 W`` of each plant (the torque column of the velocity rows).
    x0 : numpy.ndarray
        ``(S, 2n)`` initial deflection in each plant's units (for the peak torque).
    torque_unit : numpy.ndarray
        ``(S,)`` [N m].
    steps : int
        Samples of the peak-torque horizon.
    rate_hz : float
        Sample rate [Hz].
    delay_samples : float
        Computation delay [samples].
    """

    aa: np.ndarray
    ba: np.ndarray
    a_open: np.ndarray
    beta: np.ndarray
    x0: np.ndarray
    torque_unit: np.ndarray
    steps: int
    rate_hz: float
    delay_samples: float


def sampled_points(plants: Plant, controller: Controller, rate_hz: float, delay_samples: float, *,
                   initial_deflection: float = 1e-7, torque_periods: float = 3.0) -> SampledPoints:
    """ZOH-discretise the plants of S points once (the law's set point taken from ``controller``).

    Parameters
    ----------
    plants : Plant
        One plant or a batch of S plants (every mode, any kinetics: linearised at the set point).
    controller : Controller
        Any design of the family searched (only its set point and held torque are used: zero
        for the regulation problem of the paper).
    rate_hz : float
        Sample rate f_s [Hz].
    delay_samples : float
        Computation delay [samples] (whole samples and a fraction, as
        :class:`~microbeam.implement.implementation.Implementation`).
    initial_deflection : float
        q_1(0) [m] of the peak-torque response.
    torque_periods : float
        Horizon of that response, in periods of the first locked mode.

    Returns
    -------
    SampledPoints
        The stacked sampled plants.
    """
    from microbeam.simulate import initial_state

    d, theta = Implementation(rate_hz=rate_hz, delay_samples=delay_samples).whole_and_fraction
    batch = plants.batch_shape
    count = int(np.prod(batch)) if batch else 1
    aa, ba, a_open, beta, x0, unit = [], [], [], [], [], []
    steps = 1
    for s in range(count):
        p = plants.take(s) if batch else plants
        loop = linear_loop(p, controller)
        sp = sample(loop.a, loop.b, 1.0 / (rate_hz * loop.time_unit), d, theta)
        n = loop.n_states // 2
        aa.append(sp.aa)
        ba.append(sp.ba)
        a_open.append(loop.a)
        beta.append(loop.b[n:])
        x0.append(loop.scales.to_nondim(initial_state(p, initial_deflection)))
        unit.append(loop.torque_unit)
        steps = max(steps, math.ceil(2.0 * math.pi * torque_periods / p.model.omega1 * rate_hz))
    return SampledPoints(aa=np.stack(aa), ba=np.stack(ba), a_open=np.stack(a_open), beta=np.stack(beta),
                         x0=np.stack(x0), torque_unit=np.asarray(unit), steps=steps, rate_hz=float(rate_hz),
                         delay_samples=float(delay_samples))


def _closed(sp: SampledPoints, a_closed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``F (..., S, m, m)`` and ``K (..., S, 2n)`` of closed-loop matrices ``(..., S, 2n, 2n)``."""
    k = feedback_row(sp.a_open, a_closed, sp.beta)
    n2 = k.shape[-1]
    f = np.array(np.broadcast_to(sp.aa, (*k.shape[:-1], *sp.aa.shape[-2:])))
    f[..., :, :n2] += sp.ba[..., :, None] * k[..., None, :]
    return f, k


def sampled_decay(sp: SampledPoints, a_closed: np.ndarray) -> np.ndarray:
    """Decay rate ``-f_s ln rho(F)`` [1/s] of the sampled loops (< 0: unstable).

    Parameters
    ----------
    sp : SampledPoints
        The S sampled plants.
    a_closed : numpy.ndarray
        ``(P, S, 2n, 2n)`` continuous closed-loop state matrices of P candidates at the S points,
        in the plants' units (``state_matrix_nondim`` of :func:`microbeam.closed_loop.linearize`).

    Returns
    -------
    numpy.ndarray
        ``(P, S)`` decay rates.
    """
    f, _ = _closed(sp, a_closed)
    rho = np.max(np.abs(np.linalg.eigvals(f)), axis=-1)
    with np.errstate(divide="ignore"):
        return -sp.rate_hz * np.log(rho)


def sampled_torque_peak(sp: SampledPoints, a_closed: np.ndarray, cubic: tuple | None = None) -> np.ndarray:
    """Peak commanded ``|u[k]|`` [N m] of the sampled loops from the initial deflection.

    The plant is the linearised one (ZOH with the delay); the command is the law's own, its cubic
    term ``kc (cm.q)^3`` of eq. (15) included when ``cubic`` is given (at the paper's deflection it
    adds 7 % to the first command of a tuned design), so ``z[k+1] = Aa z[k] + Ba u[k]`` with
    ``u[k] = K x[k] + kc (cm.q[k])^3``.

    Parameters
    ----------
    sp : SampledPoints
        One sampled plant (S = 1: the nominal plant).
    a_closed : numpy.ndarray
        ``(P, 2n, 2n)`` closed-loop state matrices of P candidates on it.
    cubic : tuple, optional
        ``(cm (P, n), kc (P,))`` of the laws in the plant's units (``PolySystem.cm``, ``.kc``).

    Returns
    -------
    numpy.ndarray
        ``(P,)`` peak torques (inf where the response grows beyond 1e6 times its start).
    """
    k = feedback_row(sp.a_open[0], a_closed, sp.beta[0])
    n2 = k.shape[-1]
    aa, ba = sp.aa[0], sp.ba[0]
    z = np.zeros((k.shape[0], aa.shape[-1]))
    z[:, :n2] = sp.x0[0]
    cm, kc = (None, None) if cubic is None else (np.atleast_2d(cubic[0]), np.atleast_1d(cubic[1]))
    peak = np.zeros(k.shape[0])
    with np.errstate(over="ignore", invalid="ignore"):  # a diverging candidate overflows: inf below
        for _ in range(sp.steps + 1):
            u = np.einsum("pi,pi->p", k, z[:, :n2])
            if cm is not None:
                u = u + kc * np.einsum("pi,pi->p", cm, z[:, : n2 // 2]) ** 3
            peak = np.maximum(peak, np.abs(u))
            z = z @ aa.T + u[:, None] * ba[None, :]
    scale = np.max(np.abs(sp.x0[0]))
    with np.errstate(invalid="ignore"):
        grown = ~np.isfinite(z).all(axis=-1) | (np.max(np.abs(z), axis=-1) > 1e6 * scale) | ~np.isfinite(peak)
    return np.where(grown, np.inf, peak * sp.torque_unit[0])


def sampled_decays(plant: Plant, controller: Controller, uncertainty, points: np.ndarray,
                   hardware) -> np.ndarray:
    """Sampled decay rates ``-f_s ln rho`` [1/s] of one design at points of a set (< 0: unstable).

    Parameters
    ----------
    plant : Plant
        The nominal plant (every mode).
    controller : Controller
        The design.
    uncertainty : UncertaintySet
        The set whose parameters the points change (eq. 28).
    points : numpy.ndarray
        ``(S, d)`` relative changes.
    hardware : Implementation
        Rate, delay and observer (with an observer the loops are built one point at a time,
        :func:`~microbeam.implement.loop.digital_loop`).

    Returns
    -------
    numpy.ndarray
        ``(S,)`` decay rates.
    """
    from microbeam.closed_loop import linearize

    plants = plant.with_changes(uncertainty.changes(points))
    if hardware.observer != "none":
        from microbeam.implement.loop import digital_loop

        rho = np.array([digital_loop(plants.take(i) if plants.batch_shape else plants, controller,
                                     hardware).spectral_radius for i in range(len(points))])
        with np.errstate(divide="ignore"):
            return -hardware.rate_hz * np.log(rho)
    sp = sampled_points(plants, controller, hardware.rate_hz, hardware.delay)
    a = np.asarray(linearize(plants, controller).state_matrix_nondim)
    return sampled_decay(sp, a.reshape(1, len(points), *a.shape[-2:]))[0]


def sampled_certificate(plant: Plant, controller: Controller, uncertainty, hardware, *,
                        n_grid: int | None = None, refine: int = 3) -> dict:
    """The worst sampled decay rate of one design over the set: grid, vertices, local refinement.

    The numerical certificate of the loop the hardware closes (every plant mode, ZOH at
    ``hardware.rate_hz`` with its delay, the observer when ``hardware.observer`` is not
    ``"none"``); the ball-arithmetic proof (:func:`microbeam.certify.certify`) makes it rigorous
    for full-state feedback.

    Parameters
    ----------
    plant : Plant
        The nominal truth plant.
    controller : Controller
        The design.
    uncertainty : UncertaintySet
        The set (eq. 28).
    hardware : Implementation
        Rate, delay, observer and sensors.
    n_grid : int, optional
        Points per axis (default ``min(41, 400^(1/d))``).
    refine : int
        Worst grid points refined by a bounded Nelder-Mead search of the smallest decay.

    Returns
    -------
    dict
        ``worst_case_decay_rate_1_s``, ``worst_case_point``, ``nominal_decay_rate_1_s``,
        ``stable_on_set`` (worst > 0), ``points`` evaluated, ``grid_per_axis``.
    """
    from scipy.optimize import minimize

    d = uncertainty.dimension
    n = n_grid if n_grid is not None else max(2, min(41, int(400 ** (1.0 / d))))
    pts = np.concatenate([uncertainty.grid(n), uncertainty.vertices()])
    dec = sampled_decays(plant, controller, uncertainty, pts, hardware)
    dec = np.where(np.isnan(dec), -np.inf, dec)
    lo, hi = np.asarray(uncertainty.lo), np.asarray(uncertainty.hi)
    best_p, best_v, count = pts[int(np.argmin(dec))], float(np.min(dec)), len(pts)
    for i in np.argsort(dec)[:refine]:
        def f(x):
            pt = np.clip(x, lo, hi)[None]
            return float(sampled_decays(plant, controller, uncertainty, pt, hardware)[0])

        r = minimize(f, pts[i], method="Nelder-Mead", bounds=list(zip(lo, hi, strict=True)),
                     options={"maxfev": 40 * d, "xatol": 1e-6 * float(np.max(hi - lo)), "fatol": 1e-9})
        count += int(r.nfev)
        if float(r.fun) < best_v:
            best_p, best_v = np.clip(r.x, lo, hi), float(r.fun)
    nominal = float(sampled_decays(plant, controller, uncertainty, np.zeros((1, d)), hardware)[0])
    return {"worst_case_decay_rate_1_s": best_v, "worst_case_point": uncertainty.point_dict(best_p),
            "nominal_decay_rate_1_s": nominal, "stable_on_set": bool(best_v > 0), "points": count,
            "grid_per_axis": n, "sample_rate_hz": hardware.rate_hz, "delay_s": hardware.delay_s,
            "observer": hardware.observer}
