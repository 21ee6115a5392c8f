"""Memory estimates before work (issue 24): refuse what this machine cannot hold, in one line.

Every array-building analysis (stability maps, Monte Carlo, rate maps, sweeps) estimates the
memory its arrays need from their sizes *before* allocating anything and calls
:func:`check_memory`, which refuses an estimate above half of this machine's physical memory
(:func:`machine_memory`) with the estimate, the limit and how to lower it, instead of numpy's
``ArrayMemoryError`` traceback after work started, and warns (one line on stderr, before work, as
sweeps do for their disk) when the estimate is above :data:`WARN_FRACTION` of that limit (a quarter of
the machine's memory): the run fits, but other programs may be pushed into swap.
"""

from __future__ import annotations

import os
import sys

from microbeam.errors import ParameterError

__all__ = ["WARN_FRACTION", "check_memory", "machine_memory", "memory_limit", "warn_memory"]

#: Estimates above this fraction of :func:`memory_limit` (a quarter of the machine) are warned about.
WARN_FRACTION = 0.5


def machine_memory() -> int:
    """Physical memory of this machine [bytes] (``sysconf``; 8 GiB where it is unknown).

    Returns
    -------
    int
        Bytes.
    """
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def memory_limit() -> int:
    """The most memory one analysis may plan to use: half of :func:`machine_memory` [bytes].

    Returns
    -------
    int
        Bytes.
    """
    return machine_memory() // 2


def check_memory(n_bytes: float, what: str, fix: str) -> None:
    """Refuse an analysis whose arrays would need more than :func:`memory_limit`.

    Parameters
    ----------
    n_bytes : float
        The estimate [bytes] (a float, so products of huge sizes do not overflow).
    what : str
        What is being sized, e.g. ``"the stability map (1e8 x 1e8 gains)"``.
    fix : str
        How to lower it, e.g. ``"use fewer gain values (--x/--y counts)"``.

    Raises
    ------
    ParameterError
        When the estimate exceeds the limit.
    """
    limit = memory_limit()
    if not n_bytes <= limit:  # also refuses NaN
        raise ParameterError(f"{what} would need about {n_bytes / 2**30:.3g} GiB of memory, more than the "
                             f"{limit / 2**30:.3g} GiB limit (half of this machine's); {fix}.")
    warn_memory(n_bytes, what, fix, limit)


def warn_memory(n_bytes: float, what: str, fix: str, limit: float | None = None) -> bool:
    """Warn, in one line on stderr, about an estimate above :data:`WARN_FRACTION` of the limit.

    Parameters
    ----------
    n_bytes : float
        The estimate [bytes].
    what : str
        What is being sized.
    fix : str
        How to lower it.
    limit : float, optional
        The limit [bytes]; default :func:`memory_limit`.

    Returns
    -------
    bool
        Whether it warned.
    """
    limit = memory_limit() if limit is None else limit
    if n_bytes <= WARN_FRACTION * limit:
        return False
    sys.stderr.write(f"microbeam: warning: {what} will need about {n_bytes / 2**30:.3g} GiB of memory, more "
                     f"than {WARN_FRACTION * limit / 2**30:.3g} GiB (a quarter of this machine's); it runs, "
                     f"but to use less, {fix}.\n")
    return True
