"""Distributions of relative parameter changes and binomial confidence intervals (Monte Carlo, eq. 28).

Distributions of a relative change (CLI syntax in brackets):

* :class:`Uniform` ``(lo, hi)`` [``uniform:LO:HI``];
* :class:`Normal` ``(sd, mean=0)`` [``normal:SD`` or ``normal:MEAN:SD``];
* :class:`TruncatedNormal` ``(sd, lo, hi, mean=0)`` [``truncnormal:SD:LO:HI`` or
  ``truncnormal:MEAN:SD:LO:HI``].

The probability of stability is reported with a Wilson score interval
(:func:`wilson_interval`) or the exact Clopper–Pearson interval.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from microbeam.errors import ParameterError
from microbeam.model.params import PARAMETER_NAMES
from microbeam.robustness.ranges import check_delta_range

__all__ = [
    "INTERVALS",
    "Distribution",
    "Normal",
    "TruncatedNormal",
    "Uniform",
    "clopper_pearson_interval",
    "parse_distribution",
    "parse_param_spec",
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


class _RelativeChange:
    """Base of the distributions: :meth:`sample` draws, the subclass's ``_draw`` says how."""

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
        return np.asarray(self._draw(rng, int(n)), dtype=float)

    def _store(self, **values: float) -> None:
        """Set the checked values of the (frozen) dataclass's fields."""
        for name, value in values.items():
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class Uniform(_RelativeChange):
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
        check_delta_range((lo, hi), name="uniform bounds (lo, hi)", around_zero=False,
                          example="uniform:-0.1:0.1")
        self._store(lo=lo, hi=hi)

    def _draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.uniform(self.lo, self.hi, size=n)

    def __str__(self) -> str:
        return f"uniform:{self.lo:g}:{self.hi:g}"


@dataclass(frozen=True)
class Normal(_RelativeChange):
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
        from scipy import stats  # loaded on use (it imports scipy.optimize)
        if stats.norm.cdf((_DELTA_MIN - mean) / sd) > 1e-9:
            raise ParameterError(
                f"normal:{mean:g}:{sd:g} puts probability {stats.norm.cdf((_DELTA_MIN - mean) / sd):.2g} "
                f"on delta <= -1 (a non-positive parameter); use a smaller sd or "
                f"truncnormal:{sd:g}:-0.9:0.9."
            )
        self._store(sd=sd, mean=mean)

    def _draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.normal(self.mean, self.sd, size=n)

    def __str__(self) -> str:
        return f"normal:{self.mean:g}:{self.sd:g}"


@dataclass(frozen=True)
class TruncatedNormal(_RelativeChange):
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
        check_delta_range((lo, hi), name="truncnormal bounds (lo, hi)", around_zero=False,
                          example="truncnormal:0.05:-0.1:0.1")
        a, b = (lo - mean) / sd, (hi - mean) / sd
        from scipy import stats  # loaded on use (it imports scipy.optimize)
        if stats.norm.cdf(b) - stats.norm.cdf(a) < 1e-12:
            raise ParameterError(
                f"truncnormal:{mean:g}:{sd:g}:{lo:g}:{hi:g} keeps almost no mass of the normal in "
                f"[lo, hi]; put the mean inside [lo, hi] or widen sd."
            )
        self._store(sd=sd, lo=lo, hi=hi, mean=mean)

    def _draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        # inverse-CDF method of scipy's truncnorm: every draw lies in [lo, hi]
        a, b = (self.lo - self.mean) / self.sd, (self.hi - self.mean) / self.sd
        from scipy import stats  # loaded on use (it imports scipy.optimize)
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
    from scipy import stats  # loaded on use (it imports scipy.optimize)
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
    from scipy import stats  # loaded on use (it imports scipy.optimize)
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


#: Interval methods by name.
INTERVALS = {"wilson": wilson_interval, "clopper-pearson": clopper_pearson_interval}
