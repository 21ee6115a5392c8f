"""Compiled integrators of the polynomial closed loop (nondimensional).

* :class:`PolySystem` - the one system type: one closed loop or a batch (leading axis);
* :class:`SolverOptions` - method, tolerances, step budget, divergence bound and the
  :class:`PIController` step-size controller, validated once;
* :func:`integrate_rk` - one trajectory with a compiled method (``"dopri5"``: Dormand–Prince 5(4),
  ``"dop853"``: Dormand–Prince 8(5,3); :data:`RK_METHODS`), dense output (:class:`EngineResult`);
  :func:`integrate_dopri5`, :func:`integrate_dop853` with the method fixed;
* :func:`integrate_batch` - many lanes in parallel with per-lane summaries (:class:`BatchSummary`);
* :class:`HubProfile` - a prescribed hub motion;
* :data:`METHODS` / :func:`run_method` - the methods by name (compiled and scipy references);
* :class:`Status` - outcome codes, labels and messages shared by everything that integrates.

Importing the package keys numba's on-disk cache of the kernels on all their sources
(:mod:`~microbeam.integrate.kernel_cache`) before any kernel is defined.
"""

# First: keys numba's cache of every kernel on all the sources they are compiled from.
import microbeam.integrate.kernel_cache  # noqa: F401
from microbeam.integrate.batched import BatchSummary, integrate_batch
from microbeam.integrate.compile_notice import install as _install_compile_notice
from microbeam.integrate.methods import METHODS, run_method
from microbeam.integrate.options import DEFAULT_OPTIONS, METHOD_NAMES, SolverOptions
from microbeam.integrate.profile import HubProfile
from microbeam.integrate.rk_methods import RK_METHODS, RKMethod
from microbeam.integrate.scalar import (
    EngineResult,
    integrate_dop853,
    integrate_dopri5,
    integrate_rk,
    state_derivatives,
)
from microbeam.integrate.status import Status
from microbeam.integrate.stepsize import PIController
from microbeam.integrate.system import PolySystem

__all__ = [
    "DEFAULT_OPTIONS",
    "METHODS",
    "METHOD_NAMES",
    "RK_METHODS",
    "BatchSummary",
    "EngineResult",
    "HubProfile",
    "PIController",
    "PolySystem",
    "RKMethod",
    "SolverOptions",
    "Status",
    "integrate_batch",
    "integrate_dop853",
    "integrate_dopri5",
    "integrate_rk",
    "run_method",
    "state_derivatives",
]

_install_compile_notice()
