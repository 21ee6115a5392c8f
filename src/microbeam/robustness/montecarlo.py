"""Monte Carlo robustness: joint structured uncertainty over several parameters (eq. 28).

Each sample draws relative changes ``delta_k`` of several device parameters from
chosen distributions (:mod:`microbeam.robustness.distributions`), builds the plant
``p_k = p0_k (1 + delta_k)`` (eq. 28, all changes relative to the *nominal* device,
:meth:`microbeam.model.plant.Plant.with_changes`, a batch of plants per chunk) and decides
stability of the fixed-gain closed loop from the eigenvalues of its linearisation
(:func:`microbeam.closed_loop.linearize`). The probability of stability is reported with a
95 % Wilson score interval (or Clopper–Pearson on request). The verdicts are linear; with
``confirm`` every sample, or a subset stratified over the linear margin, is also simulated
nonlinearly with the batched engine and the disagreements are reported
(:mod:`microbeam.robustness.confirm`).

Reproducibility: every parameter draws from its own generator,
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(i,)))`` with ``i`` the
parameter's index in :data:`microbeam.model.params.PARAMETER_NAMES`. The samples of one
parameter therefore depend only on the seed, its distribution and ``n_samples`` --
not on the order of the specification or on which other parameters are included.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from microbeam.closed_loop import Controller, linearize
from microbeam.display import HtmlRepr
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import PARAMETER_NAMES
from microbeam.model.plant import Plant, check_uncertain_parameter
from microbeam.progress import progress_bar
from microbeam.robustness.confirm import NonlinearCheck, choose_samples, confirm_nonlinear
from microbeam.robustness.distributions import INTERVALS, Distribution, Normal, TruncatedNormal, Uniform
from microbeam.sizing import check_memory

if TYPE_CHECKING:  # xarray loads when a dataset is built
    import xarray as xr

__all__ = ["MonteCarloResult", "monte_carlo"]


@dataclass(frozen=True)
class MonteCarloResult(HtmlRepr):
    """Result of :func:`monte_carlo`.

    Attributes
    ----------
    names : tuple of str
        Perturbed parameters, in :data:`~microbeam.model.params.PARAMETER_NAMES` order.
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
    nonlinear : NonlinearCheck or None
        The nonlinear confirmation, if one was asked for (``confirm``).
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
    nonlinear: NonlinearCheck | None = None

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
        if self.nonlinear is not None:
            out["nonlinear"] = self.nonlinear.to_dict()
        if include_samples:
            out["samples"] = {n: self.samples[:, j].tolist() for j, n in enumerate(self.names)}
            out["max_real_rad_s"] = self.max_real.tolist()
            out["stable"] = self.stable.tolist()
        return out

    def plot(self, fig=None):
        """Draw the samples by verdict and the probability of stability
        (:func:`microbeam.figures.uncertainty.plot_monte_carlo`).

        Parameters
        ----------
        fig : matplotlib.figure.Figure, optional
            Figure to draw on (three panels are added); default a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        from microbeam.figures.uncertainty import plot_monte_carlo

        return plot_monte_carlo(self, fig)

    def to_dataset(self) -> xr.Dataset:
        """Per-sample data as an :class:`xarray.Dataset` (dimension ``sample``)."""
        data = {f"delta_{n}": ("sample", self.samples[:, j], {"units": "1", "long_name":
                                                                f"relative change of {n}"})
                for j, n in enumerate(self.names)}
        data["max_real"] = ("sample", self.max_real, {"units": "1/s",
                                                      "long_name": "largest closed-loop real part"})
        data["stable"] = ("sample", self.stable, {"units": "1", "long_name": "max_real < 0"})
        sample = ("sample", np.arange(self.n_samples), {"units": "1", "long_name": "sample index"})
        import xarray as xr

        return xr.Dataset(data, coords={"sample": sample},
                          attrs={"seed": self.seed, "n_modes": self.n_modes,
                                 "probability_stable": self.probability,
                                 "ci_lo": self.ci[0], "ci_hi": self.ci[1],
                                 "interval": self.interval, "confidence": self.confidence,
                                 "spec": "; ".join(f"{n}={d}" for n, d in
                                                   zip(self.names, self.distributions, strict=True))})


@filldoc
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
    confirm: int | str | None = None,
    confirm_periods: float = 50.0,
) -> MonteCarloResult:
    """Probability that the fixed-gain closed loop stays stable under joint uncertainty (eq. 28).

    Parameters
    ----------
    {model_nominal}
    {controller_fixed}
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
    {progress}
    confirm : int or "all", optional
        Also simulate every sample (``"all"``) or a subset of that many samples stratified over
        the linear margin, nonlinearly (:func:`~microbeam.robustness.confirm.confirm_nonlinear`).
    confirm_periods : float
        Horizon of those runs in periods of each plant's first mode.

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
        check_uncertain_parameter(name, model)
        if not isinstance(dist, Uniform | Normal | TruncatedNormal):
            raise ParameterError(
                f"spec[{name!r}] = {dist!r} is not a distribution; use Uniform, Normal, TruncatedNormal "
                f"or parse_distribution('uniform:-0.1:0.1')."
            )
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ParameterError(f"n_samples = {n_samples!r} must be a positive integer, e.g. 1000.")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ParameterError(f"seed = {seed!r} must be a non-negative integer (it makes runs reproducible).")
    if interval not in INTERVALS:
        raise ParameterError(f"interval = {interval!r} is unknown; choose one of {', '.join(INTERVALS)}.")
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise ParameterError(f"chunk = {chunk!r} must be a positive integer.")
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence = {confidence!r} must lie in (0, 1), e.g. 0.95.")
    n_plant = model.n_modes if n_modes is None else n_modes

    names = tuple(n for n in PARAMETER_NAMES if n in spec)
    dists = tuple(spec[n] for n in names)
    # per sample: one column per parameter, their stacked copy, the decay rate and the verdict
    check_memory(float(n_samples) * (2 * len(names) + 2) * 8.0, f"the Monte Carlo run ({n_samples} samples)",
                 "use fewer samples (--samples); 1e5 gives the probability to about +-0.3 %")
    cols = []
    for name, dist in zip(names, dists, strict=True):
        ss = np.random.SeedSequence(int(seed), spawn_key=(PARAMETER_NAMES.index(name),))
        rng = np.random.default_rng(ss)
        cols.append(np.asarray(dist.sample(rng, int(n_samples)), dtype=float))
    samples = np.column_stack(cols)
    nominal = Plant.from_model(model, n_plant)
    max_real = np.empty(int(n_samples))
    with progress_bar(progress, int(n_samples), "Monte Carlo") as advance:
        for start in range(0, int(n_samples), int(chunk)):
            stop = min(start + int(chunk), int(n_samples))
            plants = nominal.with_changes({n: samples[start:stop, j] for j, n in enumerate(names)})
            max_real[start:stop] = linearize(plants, controller).max_real
            advance(stop - start)
    stable = max_real < 0
    k = int(stable.sum())
    check = None
    if confirm is not None:
        if confirm != "all" and (isinstance(confirm, bool) or not isinstance(confirm, int | np.integer)
                                 or confirm < 1):
            raise ParameterError(f"confirm = {confirm!r} must be a positive number of samples or 'all'.")
        idx = choose_samples(max_real, None if confirm == "all" else int(confirm), int(seed))
        check = confirm_nonlinear(nominal, controller, names, samples, max_real, idx, periods=confirm_periods,
                                  stratified=idx.size < int(n_samples), chunk=min(256, int(chunk)),
                                  progress=progress)
    return MonteCarloResult(
        names=names, distributions=dists, samples=samples, max_real=max_real,
        omega1=float(model.omega1), stable=stable, probability=k / int(n_samples),
        ci=INTERVALS[interval](k, int(n_samples), confidence), confidence=float(confidence),
        interval=interval, seed=int(seed), n_modes=n_plant,
        nominal_max_real=float(linearize(nominal, controller).max_real), nonlinear=check,
    )
