"""Run a sweep into its store: in-process (default) or on Dask distributed workers.

* **In-process**: the pending chunks are evaluated one after the other, each while the
  one before is written and committed (a background thread); inside each,
  :func:`~microbeam.integrate.integrate_batch` spreads the lanes over ``workers`` Numba
  threads.
* **Local cluster** (``cluster="local:N"``): a :class:`distributed.LocalCluster` with
  ``N`` worker processes of one thread each (and one Numba thread each) evaluates the
  chunks as tasks.
* **Scheduler** (``scheduler="tcp://host:8786"``): the same, on the workers of a
  running ``dask scheduler`` (see ``docs/sweeps.md``).

In every case the tasks only compute: each returns its chunk's outputs to this process,
which writes and commits them (:meth:`~microbeam.sweep.store.SweepStore.write_chunk`),
so the store needs no shared file system and has one writer. At most ``2 N`` tasks are
in flight, which bounds the memory held by results not written yet. A progress bar
(rich) shows samples done, samples per second and the ETA.

A resume first checks the store (:meth:`~microbeam.sweep.store.SweepStore.repair`) and
removes the leftovers of killed creations; the report lists every repair. Ctrl-C raises
:class:`SweepInterrupted` (a :class:`KeyboardInterrupt`) saying how many chunks are
committed. No port is fixed: a local cluster's scheduler and HTTP server bind random
localhost ports, without the dashboard.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack, closing, contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from microbeam.errors import ConfigError, Interrupted
from microbeam.integrate.status import Status
from microbeam.progress import progress_bar
from microbeam.sweep.dask_runner import dask_client, evaluate_distributed, parse_cluster
from microbeam.sweep.evaluate import evaluate_chunk
from microbeam.sweep.outputs import ChunkResult
from microbeam.sweep.size import check_sweep_size
from microbeam.sweep.spec.reader import SweepSpec
from microbeam.sweep.store import SweepStore, open_store
from microbeam.sweep.store_integrity import Repair
from microbeam.sweep.store_locks import remove_creation_leftovers

__all__ = ["SweepInterrupted", "SweepReport", "parse_cluster", "run_sweep"]



@dataclass(frozen=True)
class SweepReport:
    """What a call of :func:`run_sweep` did.

    Attributes
    ----------
    store : str
        Store path.
    spec_hash : str
        The spec's hash.
    n_samples, n_chunks : int
        Size of the sweep.
    created : bool
        Whether the store was created by this call.
    chunks_computed : int
        Chunks evaluated and committed by this call.
    chunks_skipped : int
        Chunks already committed before this call (not recomputed).
    samples_computed : int
        Samples in the chunks computed by this call.
    seconds : float
        Wall time of this call [s].
    runner : str
        ``"in-process"``, ``"local:N"`` or the scheduler address.
    complete : bool
        Whether every chunk of the store is committed.
    status_counts : dict of str to int
        Number of samples per status name (complete stores only).
    repairs : tuple of Repair
        What the resume found and repaired (damaged chunks recomputed, lost commit records,
        leftovers of killed creations).
    """

    store: str
    spec_hash: str
    n_samples: int
    n_chunks: int
    created: bool
    chunks_computed: int
    chunks_skipped: int
    samples_computed: int
    seconds: float
    runner: str
    complete: bool
    status_counts: dict[str, int] = field(default_factory=dict)
    repairs: tuple[Repair, ...] = ()

    @property
    def samples_per_second(self) -> float:
        """Samples computed per second of wall time (NaN when none were computed)."""
        if self.samples_computed == 0 or self.seconds <= 0:
            return float("nan")
        return self.samples_computed / self.seconds

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "store": self.store,
            "spec_hash": self.spec_hash,
            "n_samples": self.n_samples,
            "n_chunks": self.n_chunks,
            "created": self.created,
            "chunks_computed": self.chunks_computed,
            "chunks_skipped": self.chunks_skipped,
            "samples_computed": self.samples_computed,
            "seconds": self.seconds,
            "samples_per_second": self.samples_per_second,
            "runner": self.runner,
            "complete": self.complete,
            "status_counts": dict(self.status_counts),
            "repairs": [r.to_dict() for r in self.repairs],
        }

    def plot(self, output: str = "tip_peak", fig=None):
        """Draw the store's status counts and one output over the first varied dimensions
        (:func:`microbeam.figures.sweep.plot_sweep_store`).

        Parameters
        ----------
        output : str
            A scalar output of the store, e.g. ``"tip_peak"`` [m] or ``"settling_time"`` [s].
        fig : matplotlib.figure.Figure, optional
            Figure to draw on (two panels are added); default a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        from microbeam.figures.sweep import plot_sweep_store

        return plot_sweep_store(self.store, output, fig)


class SweepInterrupted(Interrupted):
    """Ctrl-C during :func:`run_sweep`; the committed chunks are kept and a resume continues.

    Attributes
    ----------
    store : str
        The store path.
    committed, n_chunks : int
        Chunks committed, of all chunks.
    samples_committed, n_samples : int
        Samples in the committed chunks, of all samples.
    """

    def __init__(self, store: str, committed: int, n_chunks: int, samples_committed: int,
                 n_samples: int) -> None:
        super().__init__(f"{committed} of {n_chunks} chunks ({samples_committed} of {n_samples} samples) "
                         f"are committed in {store!r}; resume with run_sweep(..., resume=True)")
        self.store, self.committed, self.n_chunks = store, committed, n_chunks
        self.samples_committed, self.n_samples = samples_committed, n_samples


def _check_workers(workers: int | None) -> int | None:
    if workers is None:
        return None
    import numba

    hi = numba.config.NUMBA_NUM_THREADS
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= hi:
        raise ConfigError(
            f"--workers {workers!r} must be an integer in [1, {hi}] (Numba threads of the in-process "
            f"runner; {hi} is NUMBA_NUM_THREADS on this machine)."
        )
    return workers


# ------------------------------------------------------------------------------------------
# tasks
# ------------------------------------------------------------------------------------------


def _in_process(spec: SweepSpec, chunks: list[int], workers: int | None) -> Iterator[ChunkResult]:
    """Evaluate ``chunks`` in order in this process, each one while the one before is committed.

    One background thread evaluates chunk ``k + 1`` (the engine's compiled tasks release the
    GIL) while the caller writes and commits chunk ``k``, so the commit no longer leaves the
    cores idle; at most two chunks' outputs are held. Closing the generator (an error or
    Ctrl-C in the caller) cancels what has not started and waits for the chunk in flight, so
    no evaluation outlives the call.
    """
    if not chunks:
        return

    def work(i: int) -> ChunkResult:
        with _numba_threads(workers):  # Numba's thread count is per thread
            return evaluate_chunk(spec, i)

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="microbeam-sweep")
    try:
        ahead = pool.submit(work, chunks[0])
        for k in range(len(chunks)):
            res = ahead.result()
            ahead = pool.submit(work, chunks[k + 1]) if k + 1 < len(chunks) else None
            yield res
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def _numba_threads(workers: int | None) -> Iterator[None]:
    """Use ``workers`` Numba threads inside the block (None: leave the setting alone)."""
    if workers is None:
        yield
        return
    import numba

    old = numba.get_num_threads()
    numba.set_num_threads(workers)
    try:
        yield
    finally:
        numba.set_num_threads(old)


# ------------------------------------------------------------------------------------------
# entry point
# ------------------------------------------------------------------------------------------


def run_sweep(
    spec: SweepSpec,
    store: str | os.PathLike,
    *,
    resume: bool = False,
    workers: int | None = None,
    cluster: str | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    on_commit: Callable[[ChunkResult], None] | None = None,
) -> SweepReport:
    """Run (or resume) a sweep into a Zarr store.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    store : str or PathLike
        Store directory (created if absent).
    resume : bool, optional
        Continue an existing store: only chunks not committed are computed. Without it an
        existing store is refused.
    workers : int, optional
        Numba threads of the in-process runner (default: Numba's default).
    cluster : str, optional
        ``"local:N"``: run on a new :class:`distributed.LocalCluster` with N worker
        processes (1 thread each).
    scheduler : str, optional
        Address of a running Dask scheduler to submit the chunks to.
    progress : bool, optional
        Show a progress bar on stderr when it is a terminal.
    on_commit : callable, optional
        Called with each :class:`~microbeam.sweep.evaluate.ChunkResult` after its commit.

    Returns
    -------
    SweepReport
        What was done.

    Raises
    ------
    ConfigError
        Conflicting runner options, an existing store without ``resume``, a locked
        store, or a path that is not a sweep store.
    StoreMismatchError
        If the existing store was written for another spec.
    """
    if cluster is not None and scheduler is not None:
        raise ConfigError(
            f"--cluster {cluster!r} and --scheduler {scheduler!r} were both given; choose one "
            f"(local:N starts a cluster, --scheduler uses a running one)."
        )
    n_local = parse_cluster(cluster) if cluster is not None else None
    distributed = n_local is not None or scheduler is not None
    if distributed and workers is not None:
        raise ConfigError(
            f"--workers {workers!r} sets the Numba threads of the in-process runner and cannot be "
            f"combined with --cluster/--scheduler (each Dask worker uses one thread); drop --workers."
        )
    workers = _check_workers(workers)
    check_sweep_size(spec, store)  # chunk count, memory of a chunk, disk of the store: before any work
    t0 = time.perf_counter()
    with ExitStack() as stack:
        # a scheduler is reached before the store is created, so a wrong address leaves nothing behind
        client = stack.enter_context(dask_client(None, scheduler)) if scheduler is not None else None
        repairs = remove_creation_leftovers(Path(store))
        st, created = open_store(store, spec, resume=resume, hold_lock=True)
        stack.enter_context(st.lock())
        if not created:
            repairs += st.repair()
        pending = st.pending_chunks()
        skipped = spec.n_chunks - len(pending)
        todo_samples = sum(b - a for a, b in map(spec.chunk_bounds, pending))
        counter = {"chunks": 0, "samples": 0}
        runner = "in-process" if not distributed else (cluster or str(scheduler))
        with progress_bar(progress, spec.n_samples, "sweep", completed=spec.n_samples - todo_samples,
                          unit="samples", transient=False,
                          first_label="sweep: compiling the engine, first chunk") as advance:

            def consume(results: Iterable[ChunkResult]) -> None:
                for res in results:
                    st.write_chunk(res)
                    counter["chunks"] += 1
                    counter["samples"] += res.stop - res.start
                    advance(res.stop - res.start)
                    if on_commit is not None:
                        on_commit(res)

            try:
                if pending and not distributed:
                    with _numba_threads(workers), closing(_in_process(spec, pending, workers)) as results:
                        consume(results)
                elif pending:
                    if client is None:
                        client = stack.enter_context(dask_client(n_local, None))
                    consume(evaluate_distributed(spec, pending, client))
            except KeyboardInterrupt:
                done = st.done_chunks()
                samples = sum(b - a for i, (a, b) in enumerate(map(spec.chunk_bounds, range(spec.n_chunks)))
                              if done[i])
                raise SweepInterrupted(str(store), int(done.sum()), spec.n_chunks, samples,
                                       spec.n_samples) from None
        st.finalize()
        complete = st.complete
        counts = _status_counts(st) if complete else {}
    return SweepReport(
        store=str(Path(store)),
        spec_hash=spec.hash,
        n_samples=spec.n_samples,
        n_chunks=spec.n_chunks,
        created=created,
        chunks_computed=counter["chunks"],
        chunks_skipped=skipped,
        samples_computed=counter["samples"],
        seconds=time.perf_counter() - t0,
        runner=runner,
        complete=complete,
        status_counts=counts,
        repairs=tuple(repairs),
    )


def _status_counts(st: SweepStore) -> dict[str, int]:
    arr = st.variable("status")
    counts = np.zeros(256, dtype=np.int64)
    step = max(st.spec.chunk_size, (1_000_000 // st.spec.chunk_size) * st.spec.chunk_size)
    for lo in range(0, st.spec.n_samples, step):
        vals = np.asarray(arr[lo : lo + step]).astype(np.int64)
        counts += np.bincount(vals + 128, minlength=256)
    labels = Status.labels()
    return {labels.get(k - 128, str(k - 128)): int(c) for k, c in enumerate(counts) if c}
