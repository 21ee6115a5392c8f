"""Compile every engine form into numba's cache ahead of use (``microbeam warm-up``).

The compiled engines are specialised by the *types* of their markers (method: DOPRI5 or
DOP853; right-hand side: the unrolled one-mode form, the constant-mass form, the general form
of a configuration-dependent mass matrix, :data:`~microbeam.integrate.kernel_rhs.VARIANTS`),
and each specialisation is compiled once, on first use, into numba's on-disk cache
(``NUMBA_CACHE_DIR``). :data:`ENGINE_FORMS` names every form; :func:`warm_up` runs each on a
short problem through the same public calls the commands make (:func:`~microbeam.simulate.simulate`,
:func:`~microbeam.integrate.integrate_batch`, :func:`~microbeam.integrate.fixed.integrate_fixed`,
:func:`~microbeam.implement.simulate_hybrid`), so a machine or an image compiles them once.
The runs are nondimensionally tiny (microseconds of beam time); their results are discarded.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from microbeam.errors import ParameterError

__all__ = ["ENGINE_FORMS", "run_form", "warm_up"]

#: Plants of the forms: (modes, kinetics) -> the right-hand-side variant the engines pick.
_PLANTS = {"one-mode": (1, "paper"), "n-mode": (2, "paper"), "general": (1, "full")}
_ENGINES = ("scalar-dop853", "scalar-dopri5", "batched-dop853", "batched-dopri5", "fixed-rk4", "hybrid-rk4")

#: Every engine form: ``"<engine>/<plant>"``.
ENGINE_FORMS: tuple[str, ...] = tuple(f"{e}/{p}" for e in _ENGINES for p in _PLANTS)


def _problem(plant_kind: str):
    from microbeam.closed_loop import nondim_system
    from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
    from microbeam.model.assembly import HubBeamModel
    from microbeam.model.plant import Plant
    from microbeam.simulate import initial_state

    n_modes, kinetics = _PLANTS[plant_kind]
    plant = Plant.from_device(n_modes=n_modes, kinetics=kinetics, nonlinearity="inextensible")
    ctrl = design_controlled_lagrangian(HubBeamModel.from_device(), DEFAULT_GAINS)
    loop = nondim_system(plant, ctrl.feedback_law(plant.n_modes))
    return plant, ctrl, initial_state(plant, q_f=1e-7), loop


def run_form(form: str) -> None:
    """Run the engine form ``form`` (one of :data:`ENGINE_FORMS`) once on a short problem.

    Parameters
    ----------
    form : str
        ``"<engine>/<plant>"``, e.g. ``"scalar-dop853/general"``.

    Raises
    ------
    ParameterError
        If ``form`` is not one of :data:`ENGINE_FORMS`.
    """
    if form not in ENGINE_FORMS:
        raise ParameterError(f"engine form {form!r} is unknown; pass one of {', '.join(ENGINE_FORMS)}.")
    engine, plant_kind = form.split("/")
    from microbeam.integrate import SolverOptions

    plant, ctrl, x0, loop = _problem(plant_kind)
    method = engine.split("-")[1]
    opts = SolverOptions(method=method) if method in ("dop853", "dopri5") else None
    if engine.startswith("scalar-"):
        from microbeam.simulate import simulate

        simulate(plant, ctrl, x0, 2e-5, options=opts, n_save=11)
    elif engine.startswith("batched-"):
        from microbeam.integrate import PolySystem, integrate_batch

        lanes = PolySystem.stack([loop.system, loop.system])
        y0 = np.stack([loop.scales.to_nondim(x0)] * 2)
        integrate_batch(lanes, y0, 1.0, options=opts)
    elif engine == "fixed-rk4":
        from microbeam.integrate import PolySystem
        from microbeam.integrate.fixed import integrate_fixed

        lanes = PolySystem.stack([loop.system, loop.system])
        integrate_fixed(lanes, np.stack([loop.scales.to_nondim(x0)] * 2), 1.0)
    else:
        from microbeam.implement import Implementation, simulate_hybrid

        simulate_hybrid(plant, ctrl, Implementation(2e6), x0, 2e-6)


def warm_up(
    forms: tuple[str, ...] = ENGINE_FORMS, *, progress: Callable[[str, float], None] | None = None
) -> dict[str, float]:
    """Compile (or load from the cache) every engine form of ``forms``.

    Parameters
    ----------
    forms : tuple of str
        Forms of :data:`ENGINE_FORMS` (default all).
    progress : callable, optional
        Called as ``progress(form, cpu_seconds)`` after each form.

    Returns
    -------
    dict of str to float
        CPU seconds [s] each form took (compiling, or loading from the cache, and the run).
    """
    bad = [f for f in forms if f not in ENGINE_FORMS]
    if bad:
        raise ParameterError(f"engine form {bad[0]!r} is unknown; pass forms of {', '.join(ENGINE_FORMS)}.")
    out = {}
    for form in forms:
        t0 = time.process_time()
        run_form(form)
        out[form] = time.process_time() - t0
        if progress is not None:
            progress(form, out[form])
    return out
