"""Monte Carlo robustness: joint structured uncertainty over several parameters (eq. 28).

Each sample draws relative changes ``delta_k`` of several device parameters from
chosen distributions, builds the plant ``p_k = p0_k (1 + delta_k)`` (eq. 28, all
changes relative to the *nominal* device, as :meth:`microbeam.plant.Plant.perturbed`
accumulates them) and decides stability of the fixed-gain closed loop from the
eigenvalues of its linearisation (:func:`microbeam.closed_loop.linearize`). The
probability of stability is reported with a 95 % Wilson score interval (or
Clopper–Pearson on request).

Reproducibility: every parameter draws from its own generator,
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` with ``i`` the
parameter's index in :data:`microbeam.params.PARAMETER_NAMES`. The samples of one
parameter therefore depend only on the seed, its distribution and ``n_samples`` --
not on the order of the specification or on which other parameters are included.

Distributions of a relative change (CLI syntax in brackets):

* :class:`Uniform` ``(lo, hi)`` [``uniform:LO:HI``];
* :class:`Normal` ``(sd, mean=0)`` [``normal:SD`` or ``normal:MEAN:SD``];
* :class:`TruncatedNormal` ``(sd, lo, hi, mean=0)`` [``truncnormal:SD:LO:HI`` or
  ``truncnormal:MEAN:SD:LO:HI``].
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import xarray as xr
from scipy import stats

from microbeam.closed_loop import Controller
from microbeam.errors import ParameterError
from microbeam.model import HubBeamModel
from microbeam.params import PARAMETER_NAMES
from microbeam.plant import Plant
from microbeam.robustness import _check_param
from microbeam.scaling import Scales

__all__ = [
    "Distribution",
    "MonteCarloResult",
    "Normal",
    "TruncatedNormal",
    "Uniform",
    "batch_eigenvalues",
    "clopper_pearson_interval",
    "monte_carlo",
    "parse_distribution",
    "parse_param_spec",
    "plant_with_changes",
    "wilson_interval",
]

#: Relative changes must keep p = p0 (1 + delta) positive (Device validation).
_DELTA_MIN = -1.0


def _finite(what: str, value: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} = {value!r} is not a number; give a finite float.") from None
    if not math.isfinite(x):
        raise ParameterError(f"{what} = {value!r} is not finite; give a finite float.")
    return x


@dataclass(frozen=True)
class Uniform:
    """Uniform relative change on ``[lo, hi)`` [-].

    Parameters
    ----------
    lo, hi : float
        Bounds of the relative change, ``-1 < lo < hi``.
    """

    lo: float
    hi: float

    def __post_init__(self) -> None:
        lo, hi = _finite("uniform lo", self.lo), _finite("uniform hi", self.hi)
        if not (_DELTA_MIN < lo < hi):
            raise ParameterError(
                f"uniform:{lo:g}:{hi:g} needs -1 < lo < hi (relative changes, p = p0 (1 + delta) > 0); "
                f"e.g. uniform:-0.1:0.1."
            )
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw ``n`` relative changes [-].

        Parameters
        ----------
        rng : numpy.random.Generator
            Generator to draw from.
        n : int
            Number of draws.

        Returns
        -------
        numpy.ndarray
            ``(n,)`` relative changes [-].
        """
        return rng.uniform(self.lo, self.hi, size=n)

    def __str__(self) -> str:
        return f"uniform:{self.lo:g}:{self.hi:g}"


@dataclass(frozen=True)
class Normal:
    """Normal relative change N(mean, sd^2) [-].

    Parameters
    ----------
    sd : float
        Standard deviation, > 0.
    mean : float
        Mean (default 0).

    Notes
    -----
    A draw at or below -1 would make the parameter non-positive; the distribution is
    refused when ``P(delta <= -1) > 1e-9`` (use :class:`TruncatedNormal` instead).
    """

    sd: float
    mean: float = 0.0

    def __post_init__(self) -> None:
        sd, mean = _finite("normal sd", self.sd), _finite("normal mean", self.mean)
        if sd <= 0:
            raise ParameterError(f"normal sd = {sd!r} must be > 0; e.g. normal:0.02.")
        if stats.norm.cdf((_DELTA_MIN - mean) / sd) > 1e-9:
            raise ParameterError(
                f"normal:{mean:g}:{sd:g} puts probability {stats.norm.cdf((_DELTA_MIN - mean) / sd):.2g} "
                f"on delta <= -1 (a non-positive parameter); use a smaller sd or "
                f"truncnormal:{sd:g}:-0.9:0.9."
            )
        object.__setattr__(self, "sd", sd)
        object.__setattr__(self, "mean", mean)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw ``n`` relative changes [-].

        Parameters
        ----------
        rng : numpy.random.Generator
            Generator to draw from.
        n : int
            Number of draws.

        Returns
        -------
        numpy.ndarray
            ``(n,)`` relative changes [-].
        """
        return rng.normal(self.mean, self.sd, size=n)

    def __str__(self) -> str:
        return f"normal:{self.mean:g}:{self.sd:g}"


@dataclass(frozen=True)
class TruncatedNormal:
    """Normal relative change N(mean, sd^2) truncated to ``[lo, hi]`` [-].

    Parameters
    ----------
    sd : float
        Standard deviation of the parent normal, > 0.
    lo, hi : float
        Truncation bounds, ``-1 < lo < hi``.
    mean : float
        Mean of the parent normal (default 0).
    """

    sd: float
    lo: float
    hi: float
    mean: float = 0.0

    def __post_init__(self) -> None:
        sd = _finite("truncnormal sd", self.sd)
        lo, hi = _finite("truncnormal lo", self.lo), _finite("truncnormal hi", self.hi)
        mean = _finite("truncnormal mean", self.mean)
        if sd <= 0:
            raise ParameterError(f"truncnormal sd = {sd!r} must be > 0; e.g. truncnormal:0.05:-0.1:0.1.")
        if not (_DELTA_MIN < lo < hi):
            raise ParameterError(
                f"truncnormal bounds lo = {lo:g}, hi = {hi:g} need -1 < lo < hi (relative changes); "
                f"e.g. truncnormal:0.05:-0.1:0.1."
            )
        a, b = (lo - mean) / sd, (hi - mean) / sd
        if stats.norm.cdf(b) - stats.norm.cdf(a) < 1e-12:
            raise ParameterError(
                f"truncnormal:{mean:g}:{sd:g}:{lo:g}:{hi:g} keeps almost no mass of the normal in "
                f"[lo, hi]; put the mean inside [lo, hi] or widen sd."
            )
        for k, v in (("sd", sd), ("lo", lo), ("hi", hi), ("mean", mean)):
            object.__setattr__(self, k, v)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw ``n`` relative changes [-] (inverse-CDF method of scipy's ``truncnorm``).

        Parameters
        ----------
        rng : numpy.random.Generator
            Generator to draw from.
        n : int
            Number of draws.

        Returns
        -------
        numpy.ndarray
            ``(n,)`` relative changes in ``[lo, hi]`` [-].
        """
        a, b = (self.lo - self.mean) / self.sd, (self.hi - self.mean) / self.sd
        return stats.truncnorm.rvs(a, b, loc=self.mean, scale=self.sd, size=n, random_state=rng)

    def __str__(self) -> str:
        return f"truncnormal:{self.mean:g}:{self.sd:g}:{self.lo:g}:{self.hi:g}"


Distribution = Uniform | Normal | TruncatedNormal

_SYNTAX = ("uniform:LO:HI, normal:SD, normal:MEAN:SD, truncnormal:SD:LO:HI or "
           "truncnormal:MEAN:SD:LO:HI (relative changes, e.g. uniform:-0.1:0.1)")


def parse_distribution(text: str) -> Distribution:
    """Parse the CLI syntax of a distribution of relative changes.

    Parameters
    ----------
    text : str
        ``uniform:LO:HI``, ``normal:SD``, ``normal:MEAN:SD``, ``truncnormal:SD:LO:HI``
        or ``truncnormal:MEAN:SD:LO:HI``.

    Returns
    -------
    Distribution
        The distribution.
    """
    kind, *args = str(text).strip().split(":")
    kind = kind.lower().replace("_", "").replace("-", "")
    try:
        nums = [float(a) for a in args]
    except ValueError:
        raise ParameterError(
            f"Distribution {text!r} has a non-numeric argument; the syntax is {_SYNTAX}."
        ) from None
    if kind == "uniform" and len(nums) == 2:
        return Uniform(*nums)
    if kind == "normal" and len(nums) == 1:
        return Normal(sd=nums[0])
    if kind == "normal" and len(nums) == 2:
        return Normal(mean=nums[0], sd=nums[1])
    if kind in ("truncnormal", "truncatednormal") and len(nums) == 3:
        return TruncatedNormal(sd=nums[0], lo=nums[1], hi=nums[2])
    if kind in ("truncnormal", "truncatednormal") and len(nums) == 4:
        return TruncatedNormal(mean=nums[0], sd=nums[1], lo=nums[2], hi=nums[3])
    raise ParameterError(f"Distribution {text!r} is not understood; the syntax is {_SYNTAX}.")


def parse_param_spec(items: Sequence[str]) -> dict[str, Distribution]:
    """Parse ``NAME=DIST`` items (the CLI's repeated ``--param``) into a specification.

    Parameters
    ----------
    items : sequence of str
        E.g. ``["length=uniform:-0.1:0.1", "density=normal:0.02"]``.

    Returns
    -------
    dict
        Parameter name -> :data:`Distribution`.
    """
    spec: dict[str, Distribution] = {}
    for item in items:
        name, sep, dist = str(item).partition("=")
        name = name.strip()
        if not sep or not name or not dist:
            raise ParameterError(
                f"--param {item!r} must be NAME=DIST, e.g. length=uniform:-0.1:0.1; DIST is {_SYNTAX}."
            )
        if name not in PARAMETER_NAMES:
            raise ParameterError(
                f"Unknown parameter {name!r} in --param {item!r}; valid names are "
                f"{', '.join(PARAMETER_NAMES)}."
            )
        if name in spec:
            raise ParameterError(f"Parameter {name!r} is given twice in --param; give each parameter once.")
        spec[name] = parse_distribution(dist)
    return spec


# ------------------------------------------------------------------------------------------------
# Confidence intervals of a binomial proportion
# ------------------------------------------------------------------------------------------------
def _check_counts(k: int, n: int, confidence: float) -> None:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ParameterError(f"n = {n!r} must be a positive integer (number of samples).")
    if isinstance(k, bool) or int(k) != k or not 0 <= k <= n:
        raise ParameterError(f"k = {k!r} must be an integer in [0, n = {n}] (number of successes).")
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence = {confidence!r} must lie in (0, 1), e.g. 0.95.")


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n.

    ``(p + z^2/2n -+ z sqrt(p (1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with
    ``z = Phi^-1((1 + confidence)/2)`` (Wilson 1927).

    Parameters
    ----------
    k : int
        Successes (stable samples).
    n : int
        Trials (samples).
    confidence : float
        Coverage, e.g. 0.95.

    Returns
    -------
    tuple of float
        ``(lo, hi)`` within [0, 1].
    """
    _check_counts(k, n, confidence)
    z = float(stats.norm.ppf(0.5 * (1 + confidence)))
    p = k / n
    den = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def clopper_pearson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper–Pearson) interval of a binomial proportion k/n from Beta quantiles.

    Parameters
    ----------
    k : int
        Successes.
    n : int
        Trials.
    confidence : float
        Coverage, e.g. 0.95.

    Returns
    -------
    tuple of float
        ``(lo, hi)`` within [0, 1].
    """
    _check_counts(k, n, confidence)
    a = 1 - confidence
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


_INTERVALS = {"wilson": wilson_interval, "clopper-pearson": clopper_pearson_interval}


# ------------------------------------------------------------------------------------------------
# Plants and batched linearisation
# ------------------------------------------------------------------------------------------------
def plant_with_changes(
    model: HubBeamModel, changes: Mapping[str, float], n_modes: int | None = None
) -> Plant:
    """Plant with several parameters changed relatively to the nominal device (eq. 28).

    Equal to chaining :meth:`Plant.perturbed` over ``changes`` (each change is relative
    to the nominal value), but the Rayleigh–Ritz model is derived once.

    Parameters
    ----------
    model : HubBeamModel
        Nominal model (its device, theory; N unless ``n_modes``).
    changes : mapping
        Parameter name -> relative change [-].
    n_modes : int, optional
        Modes of the plant; default the model's.

    Returns
    -------
    Plant
        The perturbed plant.
    """
    nominal = model.device
    for name, d in changes.items():
        nominal.perturbed(name, float(d))  # validates the name and delta > -1
    device = nominal.replace(**{n: getattr(nominal, n) * (1.0 + float(d)) for n, d in changes.items()})
    n = model.n_modes if n_modes is None else n_modes
    return Plant(model=HubBeamModel.from_device(device, n, model.theory), nominal=nominal,
                 perturbation=tuple(sorted((k, float(v)) for k, v in changes.items())))


def batch_eigenvalues(plants: Sequence[Plant], controller: Controller) -> np.ndarray:
    """Closed-loop eigenvalues of many plants (same N) under one controller, vectorised.

    The linearisation is that of :func:`microbeam.closed_loop.linearize`,
    ``x' = [[0, I], [M_p^-1 (b kq^T - K_p), M_p^-1 b kv^T]] x`` about the set point,
    assembled for all plants at once in the nondimensional units of the first plant's
    :class:`~microbeam.scaling.Scales` and solved with one batched ``numpy.linalg.eigvals``.

    Parameters
    ----------
    plants : sequence of Plant
        Plants with the same number of modes N.
    controller : Controller
        Any controller of :mod:`microbeam.control`.

    Returns
    -------
    numpy.ndarray
        ``(len(plants), 2 (N+1))`` eigenvalues [1/s], each row sorted by decreasing
        real part.
    """
    if len(plants) == 0:
        return np.zeros((0, 0), dtype=complex)
    n_modes = plants[0].n_modes
    if any(p.n_modes != n_modes for p in plants):
        raise ParameterError("batch_eigenvalues needs plants with the same number of modes; "
                             "group them by n_modes.")
    law = controller.feedback_law(n_modes)
    sc = Scales.from_model(plants[0].model)
    s = sc.coordinates
    w1 = 1.0 / sc.time
    n = n_modes + 1
    mass = np.stack([p.model.mass_matrix for p in plants])
    stiff = np.zeros((len(plants), n, n))
    stiff[:, :n_modes, :n_modes] = np.stack([p.model.stiffness for p in plants])
    ss = s[:, None] * s[None, :] / sc.energy
    m_nd = w1**2 * mass * ss
    k_nd = stiff * ss
    b = np.zeros(n)
    b[-1] = 1.0
    kq = law.kq * s / sc.torque
    kv = law.kv * s * w1 / sc.torque
    minv = np.linalg.inv(m_nd)
    a = np.zeros((len(plants), 2 * n, 2 * n))
    a[:, :n, n:] = np.eye(n)
    a[:, n:, :n] = minv @ (np.outer(b, kq)[None] - k_nd)
    a[:, n:, n:] = minv @ np.outer(b, kv)[None]
    ev = np.linalg.eigvals(a) * w1
    order = np.lexsort((ev.imag, -ev.real), axis=-1)
    return np.take_along_axis(ev, order, axis=-1)


# ------------------------------------------------------------------------------------------------
# Monte Carlo
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MonteCarloResult:
    """Result of :func:`monte_carlo`.

    Attributes
    ----------
    names : tuple of str
        Perturbed parameters, in :data:`~microbeam.params.PARAMETER_NAMES` order.
    distributions : tuple of Distribution
        Their distributions.
    samples : numpy.ndarray
        ``(n_samples, len(names))`` relative changes [-].
    max_real : numpy.ndarray
        ``(n_samples,)`` largest real part of the closed-loop eigenvalues [1/s].
    omega1 : float
        First locked-hub frequency of the nominal design model [rad/s].
    stable : numpy.ndarray
        ``(n_samples,)`` bool, ``max_real < 0``.
    probability : float
        Fraction of stable samples.
    ci : tuple of float
        Confidence interval of the probability of stability.
    confidence : float
        Coverage of ``ci``.
    interval : str
        ``"wilson"`` or ``"clopper-pearson"``.
    seed : int
        Seed of the generators (see the module docstring).
    n_modes : int
        Modes N of the plants.
    nominal_max_real : float
        Largest real part of the nominal closed loop [1/s].
    """

    names: tuple[str, ...]
    distributions: tuple[Distribution, ...]
    samples: np.ndarray = field(repr=False)
    max_real: np.ndarray = field(repr=False)
    omega1: float
    stable: np.ndarray = field(repr=False)
    probability: float
    ci: tuple[float, float]
    confidence: float
    interval: str
    seed: int
    n_modes: int
    nominal_max_real: float

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return int(self.stable.size)

    @property
    def n_stable(self) -> int:
        """Number of stable samples."""
        return int(self.stable.sum())

    @property
    def worst(self) -> dict[str, float]:
        """The sample with the largest real part: its relative changes and max real part [1/s]."""
        i = int(np.argmax(self.max_real))
        out = {n: float(self.samples[i, j]) for j, n in enumerate(self.names)}
        out["max_real_rad_s"] = float(self.max_real[i])
        return out

    def to_dict(self, include_samples: bool = False) -> dict:
        """JSON-friendly summary.

        Parameters
        ----------
        include_samples : bool
            Also return the per-sample relative changes, max real parts [1/s] and verdicts.

        Returns
        -------
        dict
            Specification, counts, probability and interval, quantiles of max Re / omega_1,
            the worst sample.
        """
        q = np.quantile(self.max_real / self.omega1, [0.0, 0.05, 0.5, 0.95, 1.0])
        out = {
            "spec": {n: str(d) for n, d in zip(self.names, self.distributions, strict=True)},
            "n_samples": self.n_samples,
            "n_stable": self.n_stable,
            "probability_stable": self.probability,
            "ci": list(self.ci),
            "confidence": self.confidence,
            "interval": self.interval,
            "seed": self.seed,
            "n_modes": self.n_modes,
            "nominal_max_real_rad_s": self.nominal_max_real,
            "omega1_rad_s": self.omega1,
            "max_real_over_omega1_quantiles": dict(zip(("min", "q05", "median", "q95", "max"),
                                                       q.tolist(), strict=True)),
            "worst": self.worst,
        }
        if include_samples:
            out["samples"] = {n: self.samples[:, j].tolist() for j, n in enumerate(self.names)}
            out["max_real_rad_s"] = self.max_real.tolist()
            out["stable"] = self.stable.tolist()
        return out

    def to_dataset(self) -> xr.Dataset:
        """Per-sample data as an :class:`xarray.Dataset` (dimension ``sample``)."""
        data = {f"delta_{n}": ("sample", self.samples[:, j], {"units": "1", "long_name":
                                                                f"relative change of {n}"})
                for j, n in enumerate(self.names)}
        data["max_real"] = ("sample", self.max_real, {"units": "1/s",
                                                      "long_name": "largest closed-loop real part"})
        data["stable"] = ("sample", self.stable, {"long_name": "max_real < 0"})
        return xr.Dataset(data, coords={"sample": np.arange(self.n_samples)},
                          attrs={"seed": self.seed, "n_modes": self.n_modes,
                                 "probability_stable": self.probability,
                                 "ci_lo": self.ci[0], "ci_hi": self.ci[1],
                                 "interval": self.interval, "confidence": self.confidence,
                                 "spec": "; ".join(f"{n}={d}" for n, d in
                                                   zip(self.names, self.distributions, strict=True))})


def monte_carlo(
    model: HubBeamModel,
    controller: Controller,
    spec: Mapping[str, Distribution],
    n_samples: int = 1000,
    seed: int = 0,
    *,
    n_modes: int | None = None,
    confidence: float = 0.95,
    interval: str = "wilson",
    chunk: int = 512,
    progress: bool = False,
) -> MonteCarloResult:
    """Probability that the fixed-gain closed loop stays stable under joint uncertainty (eq. 28).

    Parameters
    ----------
    model : HubBeamModel
        Nominal design model.
    controller : Controller
        Controller designed on ``model`` (kept fixed).
    spec : mapping
        Parameter name -> :data:`Distribution` of its relative change [-].
    n_samples : int
        Number of samples (>= 1).
    seed : int
        Seed (>= 0) of the per-parameter generators (module docstring).
    n_modes : int, optional
        Modes of the plants (spillover); default the model's.
    confidence : float
        Coverage of the interval (default 0.95).
    interval : str
        ``"wilson"`` (default) or ``"clopper-pearson"``.
    chunk : int
        Samples linearised per batched eigenvalue call.
    progress : bool
        Show a rich progress bar on stderr.

    Returns
    -------
    MonteCarloResult
        Samples, per-sample largest real part [1/s] and stability, probability and interval.
    """
    if not isinstance(spec, Mapping) or not spec:
        raise ParameterError(
            f"spec = {spec!r} must be a non-empty dict of parameter name -> distribution, "
            f"e.g. {{'length': Uniform(-0.1, 0.1)}}."
        )
    for name, dist in spec.items():
        _check_param(name, model)
        if not isinstance(dist, Uniform | Normal | TruncatedNormal):
            raise ParameterError(
                f"spec[{name!r}] = {dist!r} is not a distribution; use Uniform, Normal, TruncatedNormal "
                f"or parse_distribution('uniform:-0.1:0.1')."
            )
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ParameterError(f"n_samples = {n_samples!r} must be a positive integer, e.g. 1000.")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ParameterError(f"seed = {seed!r} must be a non-negative integer (it makes runs reproducible).")
    if interval not in _INTERVALS:
        raise ParameterError(f"interval = {interval!r} is unknown; choose one of {', '.join(_INTERVALS)}.")
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise ParameterError(f"chunk = {chunk!r} must be a positive integer.")
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence = {confidence!r} must lie in (0, 1), e.g. 0.95.")
    n_plant = model.n_modes if n_modes is None else n_modes

    names = tuple(n for n in PARAMETER_NAMES if n in spec)
    dists = tuple(spec[n] for n in names)
    cols = []
    for name, dist in zip(names, dists, strict=True):
        ss = np.random.SeedSequence(int(seed), spawn_key=(PARAMETER_NAMES.index(name),))
        rng = np.random.default_rng(ss)
        cols.append(np.asarray(dist.sample(rng, int(n_samples)), dtype=float))
    samples = np.column_stack(cols)
    if np.any(samples <= _DELTA_MIN):
        raise ParameterError("A sampled relative change is <= -1 (non-positive parameter); "
                             "use truncnormal with lo > -1.")

    max_real = np.empty(int(n_samples))
    nominal = plant_with_changes(model, {}, n_plant)
    with _Progress(progress, int(n_samples), "Monte Carlo") as advance:
        for start in range(0, int(n_samples), int(chunk)):
            stop = min(start + int(chunk), int(n_samples))
            plants = [plant_with_changes(model, dict(zip(names, samples[i], strict=True)), n_plant)
                      for i in range(start, stop)]
            max_real[start:stop] = batch_eigenvalues(plants, controller)[:, 0].real
            advance(stop - start)
    stable = max_real < 0
    k = int(stable.sum())
    return MonteCarloResult(
        names=names, distributions=dists, samples=samples, max_real=max_real,
        omega1=float(model.omega1), stable=stable, probability=k / int(n_samples),
        ci=_INTERVALS[interval](k, int(n_samples), confidence), confidence=float(confidence),
        interval=interval, seed=int(seed), n_modes=n_plant,
        nominal_max_real=float(batch_eigenvalues([nominal], controller)[0, 0].real),
    )


class _Progress:
    """Context manager yielding ``advance(n)``: a rich progress bar on stderr, or a no-op."""

    def __init__(self, enabled: bool, total: int, label: str) -> None:
        self.enabled, self.total, self.label = enabled, total, label
        self._bar = None

    def __enter__(self):
        if not self.enabled:
            return lambda n: None
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

        self._bar = Progress("[progress.description]{task.description}", BarColumn(),
                             MofNCompleteColumn(), TimeRemainingColumn(),
                             console=Console(stderr=True), transient=True)
        self._bar.__enter__()
        task = self._bar.add_task(self.label, total=self.total)
        return lambda n: self._bar.advance(task, n)

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.__exit__(*exc)
