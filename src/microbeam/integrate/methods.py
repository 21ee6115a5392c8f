"""Integration methods by name: the compiled engine and the :mod:`scipy.integrate` references.

:data:`METHODS` maps each name of :data:`~microbeam.integrate.options.METHOD_NAMES` to a
runner ``run(system, y0, s_end, s_save, options) -> EngineResult`` (scipy's registry of
``OdeSolver`` classes is the model); the compiled ones run
:func:`~microbeam.integrate.integrate_rk`, the scipy ones the numpy right-hand side
:meth:`~microbeam.integrate.PolySystem.rhs_np` (which covers the configuration-dependent mass
matrix and prescribed hub motions, a user callable included). Every runner honours the same
:class:`~microbeam.integrate.options.SolverOptions`: tolerances, ``max_steps`` (the scipy
runners step the solver themselves to count steps) and ``bound`` (tested after every
accepted step, so a diverging run stops with the samples it reached), and reports the
same :class:`~microbeam.integrate.status.Status`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from microbeam.integrate.options import METHOD_NAMES, SolverOptions
from microbeam.integrate.profile import bounded_states
from microbeam.integrate.rk_methods import RK_METHODS
from microbeam.integrate.scalar import EngineResult, integrate_rk
from microbeam.integrate.status import Status
from microbeam.integrate.system import PolySystem

__all__ = ["METHODS", "Runner", "run_method"]

#: Signature of a runner: ``(system, y0, s_end, s_save, options) -> EngineResult``.
Runner = Callable[[PolySystem, np.ndarray, float, np.ndarray, SolverOptions], EngineResult]


def _run_compiled(system, y0, s_end, s_save, options) -> EngineResult:
    return integrate_rk(system, y0, s_end, s_save, options=options)


def _scipy(name: str) -> Runner:
    """A runner stepping ``scipy.integrate.<name>`` (the same steps as ``solve_ivp``)."""

    def run(system, y0, s_end, s_save, options) -> EngineResult:
        from scipy import integrate

        solver = getattr(integrate, name)(system.rhs_np, 0.0, np.array(y0, dtype=float), s_end,
                                          rtol=options.rtol, atol=options.atol)
        m = system.n_states
        y_save = np.full((s_save.size, m), np.nan)
        idx = 0
        while idx < s_save.size and s_save[idx] <= 0.0:
            y_save[idx] = y0
            idx += 1
        status, message, n_steps = None, "", 0
        bounded = bounded_states(system.n, system.profile)
        if np.max(np.abs(np.asarray(y0)[bounded])) > options.bound:
            status = Status.DIVERGED
        while status is None:
            if n_steps >= options.max_steps:
                status = Status.MAX_STEPS
                break
            t_old = solver.t
            msg = solver.step()
            n_steps += 1
            if solver.status == "failed":
                status, message = Status.STEP_UNDERFLOW, f"scipy's {name} failed: {msg}"
                break
            hit = idx + int(np.searchsorted(s_save[idx:], solver.t, side="right"))
            if hit > idx:
                dense = solver.dense_output()
                y_save[idx:hit] = dense(s_save[idx:hit]).T
                if s_save[hit - 1] == solver.t:
                    y_save[hit - 1] = solver.y
                idx = hit
            if not np.all(np.isfinite(solver.y)):
                status = Status.NONFINITE
            elif np.max(np.abs(solver.y[bounded])) > options.bound:
                status = Status.DIVERGED
            elif solver.status == "finished":
                status = Status.SUCCESS
            del t_old
        finite = np.all(np.isfinite(y_save[:idx]), axis=1)
        n_valid = int(np.argmin(finite)) if not np.all(finite) else idx
        y_final = np.array(solver.y, dtype=float)
        if not message:
            message = status.message(float(solver.t), s_end, n_accepted=n_steps, max_steps=options.max_steps,
                                     bound=options.bound, ymax=float(np.abs(y_final[bounded]).max()),
                                     initial=n_steps == 0)
        return EngineResult(t_save=s_save, y_save=y_save, status=status, message=message, n_valid=n_valid,
                            t_final=float(solver.t), y_final=y_final, n_accepted=n_steps, n_rejected=-1,
                            n_fev=int(solver.nfev))

    return run


#: Registry of integration methods: name -> runner.
METHODS: dict[str, Runner] = {
    **dict.fromkeys(RK_METHODS, _run_compiled),
    "scipy-DOP853": _scipy("DOP853"),
    "scipy-RK45": _scipy("RK45"),
    "scipy-Radau": _scipy("Radau"),
    "scipy-LSODA": _scipy("LSODA"),
}
if tuple(METHODS) != METHOD_NAMES:  # pragma: no cover - a developer's slip
    raise RuntimeError("METHODS and options.METHOD_NAMES list different methods")


def run_method(system: PolySystem, y0: np.ndarray, s_end: float, s_save: np.ndarray,
               options: SolverOptions) -> EngineResult:
    """Integrate one trajectory with the method ``options.method``.

    Parameters
    ----------
    system : PolySystem
        The closed loop (unbatched, nondimensional).
    y0 : numpy.ndarray
        Initial state (nondimensional).
    s_end : float
        End time (nondimensional).
    s_save : numpy.ndarray
        Sorted output times in ``[0, s_end]``.
    options : SolverOptions
        Method, tolerances, step budget and bound.

    Returns
    -------
    EngineResult
        The outcome; rows of ``y_save`` after ``n_valid`` are NaN.
    """
    return METHODS[options.method](system, y0, s_end, s_save, options)
