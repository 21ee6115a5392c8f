"""Nonlinear confirmation of the Monte Carlo verdicts (which are linear: eigenvalues of the linearisation).

:func:`confirm_nonlinear` simulates the chosen samples of a Monte Carlo run -- every sample, or
a subset stratified over the linear margin ``max Re(lambda)`` so that the stable bulk, the
boundary and the unstable tail are all represented -- with the lane-batched engine, through
the one physics path: ``Plant.with_changes`` with the samples' relative changes ->
``closed_loop.nondim_system(plants, controller.feedback_law(N))`` -> ``integrate_batch``.

Each sample starts from the paper's initial condition (q_f = 1e-7 m, everything else zero)
and runs ``periods`` periods ``2 pi / omega_1`` of its own plant. Its nonlinear verdict is
*stable* when the run reached its horizon and the envelope of the nondimensional state over
the last tenth of the horizon is below that over the first tenth, *unstable* otherwise (it
diverged, or the envelope grew): the one rule of :mod:`microbeam.verdict`. A disagreement
with the linear verdict is *decisive* when the linear prediction changes the amplitude by more
than a factor e over the horizon (``|max Re(lambda)| t_end > 1``); closer to the boundary the
horizon cannot tell, and such samples are reported as undecided.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from microbeam.closed_loop import Controller, nondim_system
from microbeam.errors import ParameterError
from microbeam.integrate import Status, integrate_batch
from microbeam.model.params import PARAMETER_NAMES
from microbeam.model.plant import Plant
from microbeam.progress import progress_bar
from microbeam.verdict import envelope_ratio, nonlinear_stable

__all__ = ["NonlinearCheck", "choose_samples", "confirm_nonlinear"]

_POINTS_PER_PERIOD = 16  # dense-output samples per period for the envelope


@dataclass(frozen=True)
class NonlinearCheck:
    """Nonlinear simulations of Monte Carlo samples beside their linear verdicts.

    Attributes
    ----------
    indices : numpy.ndarray
        ``(k,)`` indices of the simulated samples.
    linear_stable, nonlinear_stable : numpy.ndarray
        ``(k,)`` verdicts (linear: ``max Re(lambda) < 0``; nonlinear: module docstring).
    max_real : numpy.ndarray
        ``(k,)`` largest real part of the linearised loop [1/s].
    envelope_ratio : numpy.ndarray
        ``(k,)`` envelope of the last tenth over the first tenth (nondimensional state).
    status : tuple of Status
        Outcome of each run (its label in :meth:`to_dict`).
    t_end_s : numpy.ndarray
        ``(k,)`` horizon of each run [s].
    periods : float
        Horizon in periods of each plant's first mode.
    q_f0 : float
        Initial first-mode deflection [m].
    stratified : bool
        Whether the samples are a stratified subset (else all of them).
    """

    indices: np.ndarray = field(repr=False)
    linear_stable: np.ndarray = field(repr=False)
    nonlinear_stable: np.ndarray = field(repr=False)
    max_real: np.ndarray = field(repr=False)
    envelope_ratio: np.ndarray = field(repr=False)
    status: tuple[Status, ...] = field(repr=False)
    t_end_s: np.ndarray = field(repr=False)
    periods: float
    q_f0: float
    stratified: bool

    @property
    def disagree(self) -> np.ndarray:
        """Positions (into :attr:`indices`) where the linear and nonlinear verdicts differ."""
        return np.flatnonzero(self.linear_stable != self.nonlinear_stable)

    @property
    def decisive(self) -> np.ndarray:
        """Whether the horizon can decide each sample: ``|max Re(lambda)| t_end > 1``."""
        return np.abs(self.max_real) * self.t_end_s > 1.0

    def to_dict(self) -> dict:
        """JSON-friendly summary: counts and every disagreement with its sample index and margin."""
        dis = self.disagree
        return {
            "n_simulated": int(self.indices.size),
            "stratified": self.stratified,
            "periods": self.periods,
            "q_f0_m": self.q_f0,
            "n_nonlinear_stable": int(self.nonlinear_stable.sum()),
            "n_agree": int(self.indices.size - dis.size),
            "n_disagree": int(dis.size),
            "n_disagree_decisive": int(self.decisive[dis].sum()),
            "disagreements": [
                {"sample": int(self.indices[k]), "linear_stable": bool(self.linear_stable[k]),
                 "nonlinear_stable": bool(self.nonlinear_stable[k]),
                 "max_real_rad_s": float(self.max_real[k]),
                 "envelope_ratio": float(self.envelope_ratio[k]), "status": self.status[k].outcome,
                 "decisive": bool(self.decisive[k])}
                for k in dis
            ],
        }


def choose_samples(max_real: np.ndarray, n: int | None, seed: int) -> np.ndarray:
    """Indices to simulate: all (``n is None`` or ``n >= len``), or one per stratum of ``max_real``.

    The samples are sorted by their linear margin and cut into ``n`` strata of (nearly) equal
    size; one sample is drawn from each (generator seeded from ``seed``), so every part of the
    margin's distribution is represented, its least and most stable tenth included.

    Parameters
    ----------
    max_real : numpy.ndarray
        ``(N,)`` largest real parts [1/s].
    n : int or None
        Size of the subset.
    seed : int
        Seed of the draw.

    Returns
    -------
    numpy.ndarray
        Sorted sample indices.
    """
    total = int(np.size(max_real))
    if n is None or n >= total:
        return np.arange(total)
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ParameterError(f"confirm = {n!r} must be a positive number of samples, or 'all'.")
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(len(PARAMETER_NAMES),)))
    strata = np.array_split(np.argsort(max_real, kind="stable"), int(n))
    return np.sort(np.array([s[rng.integers(s.size)] for s in strata]))


def confirm_nonlinear(nominal: Plant, controller: Controller, names, samples: np.ndarray,
                      max_real: np.ndarray, indices: np.ndarray, *, periods: float = 50.0,
                      q_f0: float = 1e-7, stratified: bool = False, chunk: int = 256,
                      progress: bool = False) -> NonlinearCheck:
    """Simulate the samples ``indices`` and compare their nonlinear and linear verdicts.

    Parameters
    ----------
    nominal : Plant
        The nominal plant (its mode count is that of the simulations).
    controller : Controller
        The fixed-gain controller.
    names : sequence of str
        The perturbed parameters (columns of ``samples``).
    samples : numpy.ndarray
        ``(N, len(names))`` relative changes [-].
    max_real : numpy.ndarray
        ``(N,)`` largest real parts of the linearised loops [1/s].
    indices : numpy.ndarray
        The samples to simulate (:func:`choose_samples`).
    periods : float
        Horizon in periods ``2 pi / omega_1`` of each plant (> 0).
    q_f0 : float
        Initial first-mode deflection [m].
    stratified : bool
        Recorded in the result (``indices`` is a stratified subset).
    chunk : int
        Samples per batched integration.
    progress : bool
        Show a progress bar.

    Returns
    -------
    NonlinearCheck
        The verdicts side by side.
    """
    from microbeam.simulate import initial_state

    if not (np.isfinite(periods) and periods > 0):
        raise ParameterError(f"periods = {periods!r} must be finite and > 0, e.g. 50.")
    idx = np.asarray(indices, dtype=int)
    s_end = 2 * np.pi * float(periods)
    tc = np.linspace(0.0, s_end, max(20, int(_POINTS_PER_PERIOD * periods)))
    law = controller.feedback_law(nominal.n_modes)
    ratio = np.empty(idx.size)
    status = np.empty(idx.size, dtype=np.int64)
    t_end = np.empty(idx.size)
    with progress_bar(progress, int(idx.size), "nonlinear confirmation", unit="runs") as advance:
        for lo in range(0, idx.size, chunk):
            sel = idx[lo:lo + chunk]
            plants = nominal.with_changes({n: samples[sel, j] for j, n in enumerate(names)})
            loop = nondim_system(plants, law)
            y0 = initial_state(plants, q_f=q_f0) / loop.scales.state
            res = integrate_batch(loop.system, y0, s_end, t_coarse=tc)
            env = np.abs(res.y_coarse).max(axis=2)  # (lanes, points): inf-norm of the state; NaN once stopped
            ratio[lo:lo + sel.size] = envelope_ratio(env, min_points=2)
            status[lo:lo + sel.size] = res.status
            t_end[lo:lo + sel.size] = s_end * np.asarray(loop.scales.time)
            advance(sel.size)
    return NonlinearCheck(
        indices=idx, linear_stable=max_real[idx] < 0, nonlinear_stable=nonlinear_stable(status, ratio),
        max_real=max_real[idx], envelope_ratio=ratio, status=tuple(Status(int(c)) for c in status),
        t_end_s=t_end, periods=float(periods), q_f0=float(q_f0), stratified=bool(stratified),
    )
