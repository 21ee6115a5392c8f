"""Size of a sweep before any work (issue 24): chunk count, memory of a chunk, disk of the store.

:func:`check_sweep_size` refuses, in one line with the estimate, the limit and how to lower it,

* more than :data:`MAX_CHUNKS` chunks (each chunk is a file of every output array and a commit
  record: 250,000 chunks of 4 samples made creation and every resume crawl);
* a chunk whose outputs need more than half of this machine's memory (``n_modes = 20`` with
  ``coarse_points = 100000`` keeps 42 x 100,000 states per sample);
* a store whose uncompressed size exceeds the free space of its file system (a 1e9-sample grid);

and warns (on stderr) when the store would take more than half of that free space. The
estimates are upper bounds: the outputs of every sample, uncompressed, plus the inputs.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from microbeam.errors import ConfigError
from microbeam.sizing import machine_memory
from microbeam.sweep.outputs import output_variables
from microbeam.sweep.spec.reader import SweepSpec

__all__ = ["MAX_CHUNKS", "bytes_per_sample", "check_sweep_size"]

#: Most chunks a sweep may have.
MAX_CHUNKS = 100_000


def bytes_per_sample(spec: SweepSpec) -> int:
    """Uncompressed bytes one sample takes in the store: its outputs, inputs and index.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.

    Returns
    -------
    int
        Bytes.
    """
    out = sum(np.dtype(v["dtype"]).itemsize * math.prod(v["shape"]) for v in output_variables(spec).values())
    return int(out + 8 * (len(spec.dimensions) + 1))


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def check_sweep_size(spec: SweepSpec, store: str | os.PathLike) -> None:
    """Refuse a sweep beyond the limits of the module docstring; warn near the disk's free space.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    store : str or PathLike
        Its store path (the free space is that of its nearest existing ancestor).

    Raises
    ------
    ConfigError
        If the sweep has too many chunks, a chunk would not fit in memory, or the store would
        not fit on the disk.
    """
    if spec.n_chunks > MAX_CHUNKS:
        raise ConfigError(
            f"the sweep has {spec.n_chunks} chunks of sweep.chunk_size = {spec.chunk_size} samples, more "
            f"than the limit of {MAX_CHUNKS}; raise sweep.chunk_size to at least "
            f"{-(-spec.n_samples // MAX_CHUNKS)}."
        )
    per = bytes_per_sample(spec)
    chunk = 3 * per * spec.chunk_size  # the outputs, their copy for the store, the work arrays
    memory = machine_memory()
    if chunk > memory // 2:
        raise ConfigError(
            f"one chunk of {spec.chunk_size} samples needs about {_gb(chunk)} of memory ({per} bytes per "
            f"sample), more than half of this machine's {_gb(memory)}; lower sweep.chunk_size or "
            f"solver.coarse_points."
        )
    total = per * spec.n_samples
    anc = Path(store).absolute()
    while not anc.exists():
        anc = anc.parent
    free = shutil.disk_usage(anc).free
    if Path(store).exists():
        return  # a resume: the store already holds its inputs and what was computed
    if total > free:
        raise ConfigError(
            f"the store of {spec.n_samples} samples would take up to {_gb(total)} ({per} bytes per "
            f"sample, uncompressed), more than the {_gb(free)} free on {str(anc)!r}; use fewer samples, "
            f"fewer solver.coarse_points, or another --store location."
        )
    if total > free // 2:
        sys.stderr.write(f"microbeam: warning: the store may take up to {_gb(total)}, more than half of "
                         f"the {_gb(free)} free on {str(anc)!r}.\n")
