"""Many trajectories at once with the lane-batched compiled engine: :func:`integrate_batch`.

Each lane is one closed loop of a batched :class:`~microbeam.integrate.system.PolySystem`
with its own initial state and end time; per lane the steps are those of
:func:`~microbeam.integrate.integrate_rk` with the same method (kernel:
:mod:`microbeam.integrate.batched_kernel`, right-hand sides :mod:`microbeam.integrate.lanes_rhs`).
No trajectory is stored: the engine returns per-lane summaries computed on the fly
(:class:`BatchSummary`) and, optionally, the states resampled on a shared coarse grid.
Working memory is ``O(stages * n * chunk)`` per thread (fields shared by every lane, such as a
large cubic tensor, are stored once) plus ``O(n)`` per lane for the results, so ``B = 1e5``
lanes need a few tens of MB (plus ``B * len(t_coarse) * 2n * 8`` bytes for the coarse
trajectories, if requested). Everything is nondimensional.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike

from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.integrate.batched_kernel import batch_task
from microbeam.integrate.lanes_rhs import KINDS
from microbeam.integrate.options import SolverOptions, check_times
from microbeam.integrate.rk_methods import RK_METHODS
from microbeam.integrate.scalar import check_initial_states
from microbeam.integrate.status import Status
from microbeam.integrate.system import PolySystem

__all__ = ["BatchOutputs", "BatchSummary", "check_lane_inputs", "integrate_batch", "kernel_form", "run_tasks"]


@dataclass(frozen=True, eq=False)
class BatchSummary:
    """Per-lane summaries of :func:`integrate_batch` (all nondimensional).

    Attributes
    ----------
    t_end : ndarray, shape (B,)
        Requested end times.
    status : ndarray of int8, shape (B,)
        :class:`~microbeam.integrate.status.Status` code per lane.
    t_final : ndarray, shape (B,)
        Time of the last accepted step.
    y_final : ndarray, shape (B, 2n)
        State at ``t_final``.
    q0_final, q0_peak : ndarray, shape (B,)
        ``|q_0|`` (first flexible coordinate) at ``t_final`` and its maximum over the
        accepted steps (initial state included).
    tip_final, tip_peak : ndarray, shape (B,)
        ``|tip @ q|`` at ``t_final`` and its maximum over the accepted steps.
    tau_peak : ndarray, shape (B,)
        Maximum of ``|tau|`` over the accepted steps (initial state included).
    settling_time : ndarray, shape (B,)
        Last accepted-step time at which ``|q_{n-1} - qref_{n-1}| > band`` (0 if never).
    n_accepted, n_rejected, n_fev : ndarray of int64, shape (B,)
        Step and right-hand-side counters.
    t_coarse : ndarray, shape (k,) or None
        The coarse grid, if one was requested.
    y_coarse : ndarray, shape (B, k, 2n) or None
        States on ``t_coarse`` (dense output); NaN after a lane stopped.
    max_steps : int
        Step budget per lane of the run.
    bound : float
        Divergence bound of the run.
    """

    t_end: np.ndarray
    status: np.ndarray
    t_final: np.ndarray
    y_final: np.ndarray
    q0_final: np.ndarray
    q0_peak: np.ndarray
    tip_final: np.ndarray
    tip_peak: np.ndarray
    tau_peak: np.ndarray
    settling_time: np.ndarray
    n_accepted: np.ndarray
    n_rejected: np.ndarray
    n_fev: np.ndarray
    t_coarse: np.ndarray | None = None
    y_coarse: np.ndarray | None = None
    max_steps: int = 1_000_000
    bound: float = 1e3

    @property
    def success(self) -> np.ndarray:
        """Boolean mask of the lanes that reached ``t_end``."""
        return self.status == Status.SUCCESS

    def counts(self) -> dict[Status, int]:
        """Number of lanes per outcome code."""
        return {s: int(np.count_nonzero(self.status == s)) for s in Status.outcomes()}

    @filldoc
    def message(self, i: int) -> str:
        """The sentence of :class:`~microbeam.integrate.scalar.EngineResult` for lane ``i``.

        Parameters
        ----------
        {lane}

        Returns
        -------
        str
            What happened in that lane and what to do about it.
        """
        status = Status(int(self.status[i]))
        return status.message(
            float(self.t_final[i]),
            float(self.t_end[i]),
            n_accepted=int(self.n_accepted[i]),
            max_steps=self.max_steps,
            bound=self.bound,
            ymax=float(np.abs(self.y_final[i]).max()),
            initial=bool(self.n_accepted[i] == 0 and status is Status.DIVERGED),
        )


def _per_lane(name: str, value: ArrayLike, batch: int, rule: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(batch, float(arr))
    if arr.shape != (batch,):
        raise ParameterError(
            f"{name} has shape {arr.shape} but a scalar or shape ({batch},) is required "
            f"for B = {batch} lanes; pass one value or one per lane."
        )
    bad = ~((arr > 0.0) & np.isfinite(arr))
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ParameterError(f"{name}[{k}] = {float(arr[k])!r} {rule}; pass finite positive values.")
    return np.array(arr, dtype=np.float64, order="C", copy=True)


def check_lane_inputs(systems: PolySystem, y0: ArrayLike, t_end: ArrayLike, band: ArrayLike,
                      t_coarse: ArrayLike | None, **options) -> tuple:
    """Validate the arguments shared by the batched engines (CPU lanes, GPU).

    Parameters
    ----------
    systems, y0, t_end, band, t_coarse : see integrate_batch
        The lanes, initial states, end times, settling bands and coarse grid.
    **options
        ``options`` and its overrides (``method``, ``rtol``, ``atol``, ``max_steps``, ``bound``).

    Returns
    -------
    tuple
        ``(opts, y0 (B, 2n), t_end (B,), band (B,), t_coarse (k,), coarse (B, k, 2n) or (1, 0, 2n))``.
    """
    if not isinstance(systems, PolySystem):
        raise ParameterError(
            f"systems must be a PolySystem, got {type(systems).__name__}; build one with "
            "PolySystem(...) or PolySystem.stack(...)."
        )
    base = options.pop("options", None)
    opts = SolverOptions.resolve(base, **options)
    if not opts.compiled:
        raise ParameterError(
            f"method {opts.method!r} is not a compiled method; the batched engines run "
            f"{', '.join(RK_METHODS)}."
        )
    batch = systems.batch_size
    m = systems.n_states
    if batch == 1:  # one system shared by every lane: the lanes are those of y0 or t_end
        if np.ndim(y0) == 2:
            batch = int(np.shape(y0)[0])
        elif np.ndim(t_end) == 1:
            batch = int(np.shape(t_end)[0])
    y0_arr = check_initial_states(y0, batch, m)
    t_end_arr = _per_lane("t_end", t_end, batch, "must be finite and > 0")
    band_arr = _per_lane("band", band, batch, "must be finite and > 0")
    if t_coarse is None:
        tc = np.empty(0)
        coarse = np.empty((1, 0, m))
    else:
        tc = check_times("t_coarse", t_coarse, float(t_end_arr.max()), "max(t_end)")
        coarse = np.full((batch, tc.size, m), np.nan)
    return opts, y0_arr, t_end_arr, band_arr, tc, coarse


def kernel_form(systems: PolySystem, kernel: str = "auto") -> np.integer:
    """The right-hand-side form of the batched kernel (:data:`~microbeam.integrate.lanes_rhs.KINDS`).

    Parameters
    ----------
    systems : PolySystem
        The lanes.
    kernel : str
        ``"auto"`` (the fastest that applies: ``"two"`` for one undamped mode, ``"lanes"`` for
        constant mass, else ``"any"``) or one of the forms.

    Returns
    -------
    numpy.integer
        The form's marker (its type selects the compiled variant).
    """
    if kernel == "auto":
        if not systems.constant_mass:
            return KINDS["any"]
        return KINDS["two"] if systems.n == 2 and systems.D is None else KINDS["lanes"]
    if kernel not in KINDS:  # a name
        raise ParameterError(f"kernel = {kernel!r} is unknown; pass 'auto' or one of {', '.join(KINDS)}.")
    if kernel != "any" and not systems.constant_mass:
        raise ParameterError(
            f"kernel = {kernel!r} needs constant mass and no prescribed hub motion; pass 'any' or 'auto'."
        )
    if kernel == "two" and systems.n != 2:
        raise ParameterError(f"kernel = 'two' needs n = 2 coordinates (one mode), not n = {systems.n}.")
    if kernel == "two" and systems.D is not None:
        raise ParameterError("kernel = 'two' is the undamped one-mode form; pass 'lanes' or 'auto' for a "
                             "system with a damping matrix D.")
    return KINDS[kernel]


def run_tasks(task_fn, n: int, size: int) -> None:
    """Run ``task_fn(lo, hi)`` over ``[0, n)`` in pieces of ``size`` on ``numba.get_num_threads()`` threads.

    The compiled tasks release the GIL, so the threads run in parallel; each takes the next
    piece when it is done (dynamic load balance). One thread runs them inline.

    Parameters
    ----------
    task_fn : callable
        ``task_fn(lo, hi)``.
    n, size : int
        Number of items and items per task.
    """
    bounds = [(lo, min(lo + size, n)) for lo in range(0, n, size)]
    threads = min(numba.get_num_threads(), len(bounds))
    if threads <= 1:
        for lo, hi in bounds:
            task_fn(lo, hi)
        return
    with ThreadPoolExecutor(max_workers=threads) as pool:
        for f in [pool.submit(task_fn, lo, hi) for lo, hi in bounds]:
            f.result()


def integrate_batch(
    systems: PolySystem,
    y0: ArrayLike,
    t_end: ArrayLike,
    *,
    options: SolverOptions | None = None,
    method: str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int | None = None,
    bound: float | None = None,
    band: ArrayLike = 1e-3,
    t_coarse: ArrayLike | None = None,
    chunk: int = 128,
    kernel: str = "auto",
) -> BatchSummary:
    """Integrate ``B`` independent trajectories and return per-lane summaries.

    Per lane the steps are those of :func:`~microbeam.integrate.integrate_rk` with the same
    method, tolerances and automatic initial step.

    Parameters
    ----------
    systems : PolySystem
        The ``B`` closed loops (a batched system; an unbatched one is shared by every lane).
    y0 : array_like, shape (B, 2n) or (2n,)
        Initial states ``[q, v]`` at ``s = 0`` (a single state is shared by all lanes).
    t_end : array_like, shape (B,) or scalar
        End times ``> 0`` (nondimensional).
    options : SolverOptions, optional
        Method (a compiled one), tolerances, step budget, divergence bound and step-size
        controller (per lane); default :data:`~microbeam.integrate.options.DEFAULT_OPTIONS`.
    method, rtol, atol, max_steps, bound : optional
        Overrides of ``options``.
    band : array_like, shape (B,) or scalar, optional
        Settling band ``> 0`` on ``|q_{n-1} - qref_{n-1}|`` (hub angle, nondimensional).
    t_coarse : array_like, shape (k,), optional
        Sorted grid within ``[0, max(t_end)]`` on which all lanes are resampled by dense
        output; points after a lane stopped (or after its ``t_end``) are NaN.
    chunk : int, optional
        Lanes (slots) per work item of the parallel loop (``>= 1``; need not divide ``B``).
    kernel : str, optional
        Right-hand-side form (:func:`kernel_form`); ``"auto"`` picks the fastest.

    Returns
    -------
    BatchSummary
        The per-lane summaries. A lane that fails has its own status code and does not
        affect the others; the function does not raise on failed lanes.

    Raises
    ------
    ParameterError
        If an argument is invalid.
    """
    opts, y0_arr, t_end_arr, band_arr, tc, coarse = check_lane_inputs(
        systems, y0, t_end, band, t_coarse, options=options, method=method, rtol=rtol, atol=atol,
        max_steps=max_steps, bound=bound)
    form = kernel_form(systems, kernel)
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise ParameterError(f"chunk = {chunk!r} must be an integer >= 1; pass e.g. 128.")
    batch, m = y0_arr.shape
    out = BatchOutputs.empty(batch, m)
    packed = systems.packed
    lanes = int(chunk)
    task = max(lanes, -(-batch // (4 * numba.get_num_threads())))
    scal = opts.kernel_scalars()
    args = (y0_arr, t_end_arr, band_arr, tc, scal, opts.step_controller.as_array(),
            RK_METHODS[opts.method].kernel_tableau(), packed, (*out.arrays(), coarse))
    run_tasks(lambda lo, hi: batch_task(form, lo, hi, min(lanes, hi - lo), *args), batch, task)
    return out.summary(t_end_arr, None if t_coarse is None else tc, None if t_coarse is None else coarse,
                       opts)


@dataclass(frozen=True)
class BatchOutputs:
    """The kernel's output arrays (one entry per lane), before they become a :class:`BatchSummary`."""

    status: np.ndarray
    t: np.ndarray
    y: np.ndarray
    q0f: np.ndarray
    q0p: np.ndarray
    tipf: np.ndarray
    tipp: np.ndarray
    taup: np.ndarray
    settle: np.ndarray
    nacc: np.ndarray
    nrej: np.ndarray
    nfev: np.ndarray

    @classmethod
    def empty(cls, batch: int, m: int) -> BatchOutputs:
        """Uninitialised outputs of ``batch`` lanes with ``m`` states.

        Parameters
        ----------
        batch, m : int
            Lanes and states.
        """
        f, i = (lambda: np.empty(batch)), (lambda: np.empty(batch, dtype=np.int64))
        return cls(i(), f(), np.empty((batch, m)), f(), f(), f(), f(), f(), f(), i(), i(), i())

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The arrays in the kernels' order."""
        return (self.status, self.t, self.y, self.q0f, self.q0p, self.tipf, self.tipp, self.taup,
                self.settle, self.nacc, self.nrej, self.nfev)

    def summary(self, t_end: np.ndarray, t_coarse: np.ndarray | None, y_coarse: np.ndarray | None,
                opts: SolverOptions) -> BatchSummary:
        """The :class:`BatchSummary` of these outputs.

        Parameters
        ----------
        t_end : numpy.ndarray
            End times of the lanes.
        t_coarse, y_coarse : numpy.ndarray or None
            Coarse grid and states, if requested.
        opts : SolverOptions
            The run's options.
        """
        return BatchSummary(
            t_end=t_end, status=self.status.astype(np.int8), t_final=self.t, y_final=self.y,
            q0_final=self.q0f, q0_peak=self.q0p, tip_final=self.tipf, tip_peak=self.tipp,
            tau_peak=self.taup, settling_time=self.settle, n_accepted=self.nacc, n_rejected=self.nrej,
            n_fev=self.nfev, t_coarse=t_coarse, y_coarse=y_coarse, max_steps=opts.max_steps,
            bound=opts.bound,
        )
