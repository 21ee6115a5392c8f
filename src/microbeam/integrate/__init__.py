"""Compiled integrators of the polynomial closed loop.

* :class:`PolySystem` - parameters of one closed loop (nondimensional);
* :func:`integrate_dopri5` - one trajectory, Dormand–Prince 5(4) with PI step control and
  dense output (:class:`EngineResult`);
* :class:`BatchedPolySystem`, :func:`integrate_batch` - many lanes in parallel with
  per-lane summaries (:class:`BatchSummary`);
* :class:`Status` - outcome codes shared by both engines.
"""

from microbeam.integrate.batched import BatchedPolySystem, BatchSummary, integrate_batch
from microbeam.integrate.dopri5 import EngineResult, Status, integrate_dopri5
from microbeam.integrate.system import PolySystem

__all__ = [
    "BatchSummary",
    "BatchedPolySystem",
    "EngineResult",
    "PolySystem",
    "Status",
    "integrate_batch",
    "integrate_dopri5",
]
