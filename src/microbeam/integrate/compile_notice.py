"""One line on stderr before the first long compilation of a process (issue 22).

numba compiles an engine form the first time it is used, and only then (later processes
load it from the cache, ``NUMBA_CACHE_DIR``); that takes from seconds to a minute of CPU for
the larger forms. A listener of numba's ``numba:compile`` event (fired on a cache miss only)
prints one notice the first time one of the engine kernels (:data:`LONG_KERNELS`) is compiled
in a process, naming ``microbeam warm-up``, which compiles every form ahead.
"""

from __future__ import annotations

import sys

from numba.core import event

__all__ = ["LONG_KERNELS", "install"]

#: The compiled entry points whose first compilation is long (seconds to a minute of CPU) -> engine.
LONG_KERNELS = {"scalar_kernel": "scalar", "batch_task": "batched", "fixed_task": "fixed-step",
                "hybrid_kernel": "hybrid"}

NOTICE = ("microbeam: compiling the {name} engine for this problem once (seconds to a minute; "
          "later runs load it from the cache; `microbeam warm-up` compiles every engine ahead)\n")


class _Notice(event.Listener):
    """Writes :data:`NOTICE` once, on the first compilation of a kernel of :data:`LONG_KERNELS`."""

    def __init__(self) -> None:
        self.told = False

    def on_start(self, ev: event.Event) -> None:
        if self.told:
            return
        disp = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
        name = getattr(getattr(disp, "py_func", None), "__name__", "")
        if name in LONG_KERNELS:
            self.told = True
            sys.stderr.write(NOTICE.format(name=LONG_KERNELS[name]))
            sys.stderr.flush()

    def on_end(self, ev: event.Event) -> None:
        """Nothing to do when the compilation ends."""


_LISTENER = _Notice()
_installed = False


def install() -> None:
    """Register the listener (once per process; importing :mod:`microbeam.integrate` does it)."""
    global _installed
    if not _installed:
        event.register("numba:compile", _LISTENER)
        _installed = True
