"""The Dask side of a sweep: a client (a new LocalCluster or a running scheduler) and the chunk tasks.

No port is fixed: the LocalCluster's scheduler, its HTTP server (no dashboard) and its workers
bind random ports on 127.0.0.1, so a busy port 8787 (or any other) never matters
(``tests/sweep/test_sweep_dask.py`` keeps 8787 busy).
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from microbeam.errors import ConfigError, short_repr
from microbeam.sweep.evaluate import evaluate_chunk
from microbeam.sweep.outputs import ChunkResult
from microbeam.sweep.spec.reader import SweepSpec

__all__ = [
    "THREAD_ENV",
    "WORKER_WAIT_S",
    "dask_client",
    "evaluate_distributed",
    "parse_cluster",
    "worker_task",
]

#: How long a scheduler may be without workers before giving up [s].
WORKER_WAIT_S = 60.0
#: Environment of the worker processes: one thread for every numerical library.
THREAD_ENV = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


def parse_cluster(text: str) -> int:
    """Number of workers of a ``--cluster local:N`` value.

    Parameters
    ----------
    text : str
        The option value, ``"local:N"``.

    Returns
    -------
    int
        N (>= 1).

    Raises
    ------
    ConfigError
        If ``text`` is not ``local:N`` with an integer N >= 1, or N exceeds
        :func:`max_local_workers`.
    """
    kind, _, num = str(text).partition(":")
    if kind != "local" or not num.isdigit() or int(num) < 1:
        raise ConfigError(
            f"--cluster {short_repr(text)} is not understood; write local:N with N >= 1 worker processes "
            f"(e.g. --cluster local:2), or use --scheduler ADDRESS for a running Dask scheduler."
        )
    limit = max_local_workers()
    if int(num) > limit:
        raise ConfigError(
            f"--cluster local:{int(num)} asks for more worker processes than this machine can hold "
            f"({limit}: 4 per core, 0.5 GB of memory each); give local:N with N <= {limit}, or use "
            f"--scheduler ADDRESS for a larger cluster."
        )
    return int(num)


def max_local_workers() -> int:
    """Most worker processes of ``--cluster local:N``: 4 per core, and 0.5 GB of memory each.

    Returns
    -------
    int
        ``min(4 cores, memory / 0.5 GB)``, at least 1 (cores: those this process may run on).
    """
    from microbeam.sizing import machine_memory

    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return max(1, min(4 * cores, machine_memory() // (512 << 20)))


def worker_task(spec: SweepSpec, chunk: int) -> ChunkResult:
    """Dask task: evaluate one chunk with one Numba thread.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    chunk : int
        The chunk to evaluate.

    Returns
    -------
    ChunkResult
        Its outputs.
    """
    import numba

    if numba.get_num_threads() != 1:
        numba.set_num_threads(1)
    return evaluate_chunk(spec, chunk)


@contextmanager
def dask_client(cluster: int | None, scheduler: str | None) -> Iterator[Any]:
    """A connected ``distributed.Client``: to ``scheduler``, or to a new LocalCluster of N workers.

    Parameters
    ----------
    cluster : int or None
        Worker processes of a new LocalCluster (random localhost ports, no dashboard; the workers
        ignore SIGINT, this process stops them).
    scheduler : str or None
        Address of a running scheduler (used when given).

    Yields
    ------
    distributed.Client
        The client (closed, with the cluster, on exit).

    Raises
    ------
    ConfigError
        If the scheduler cannot be reached or has no workers.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            # set_as_default=False: the client is passed explicitly, never made the process's default
            # scheduler; a default set by a Client whose connection fails is never undone and sends
            # every later xarray write through a distributed lock on that dead address.
            client = Client(scheduler, timeout="20s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(
                f"cannot connect to the Dask scheduler at --scheduler {scheduler!r} ({exc}); start one "
                f"with `dask scheduler` and workers with `dask worker ADDRESS --nthreads 1` "
                f"(docs/sweeps.md), or use --cluster local:N."
            ) from None
        with client:
            try:
                client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except TimeoutError:
                raise ConfigError(
                    f"the Dask scheduler at --scheduler {scheduler!r} has no workers after "
                    f"{WORKER_WAIT_S:g} s; start some with `dask worker {scheduler} --nthreads 1` "
                    f"(docs/sweeps.md), or use --cluster local:N."
                ) from None
            yield client
        return
    with _workers_ignore_ctrl_c():
        lc = LocalCluster(
            n_workers=cluster,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            scheduler_port=0,
            dashboard_address=None,  # no dashboard, and its HTTP server on a random port:
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # never the fixed 8787
            env=dict(THREAD_ENV),
            silence_logs=logging.ERROR,
        )
    with lc, Client(lc, set_as_default=False) as client:
        yield client


@contextmanager
def _workers_ignore_ctrl_c() -> Iterator[None]:
    """Start worker processes with SIGINT ignored (they inherit it): Ctrl-C in a terminal reaches
    the whole process group, and only this process should handle it (it stops the cluster)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def evaluate_distributed(spec: SweepSpec, chunks: list[int], client: Any) -> Iterator[ChunkResult]:
    """Evaluate ``chunks`` as tasks, at most two per worker in flight; yield results as they finish.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    chunks : list of int
        The chunks to evaluate.
    client : distributed.Client
        A connected client.

    Yields
    ------
    ChunkResult
        Each chunk's outputs, in the order they finish.
    """
    from distributed import as_completed

    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    window = 2 * n_workers
    todo = iter(chunks)
    prefix = f"microbeam-sweep-{spec.hash[:12]}-{uuid.uuid4().hex[:8]}"  # unique per run

    def submit(i: int) -> Any:
        return client.submit(worker_task, spec, i, key=f"{prefix}-chunk-{i}", pure=False)

    first = [submit(i) for _, i in zip(range(window), todo, strict=False)]
    pool = as_completed(first, loop=client.loop)  # the client is not the process's default (dask_client)
    for fut in pool:
        result = fut.result()
        fut.release()
        nxt = next(todo, None)
        if nxt is not None:
            pool.add(submit(nxt))
        yield result
