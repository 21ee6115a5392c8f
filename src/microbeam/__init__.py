"""microbeam: modelling, controlled-Lagrangian control and robustness of a rotating microbeam.

The package follows the data flow of the design notes: device parameters ->
modal basis -> :class:`~microbeam.model.assembly.HubBeamModel` -> controller -> closed loop ->
simulation and analysis. Every stage returns a new immutable object.

The main entry points are importable from here (``from microbeam import HubBeamModel, linearize``);
they are loaded on first use (a module ``__getattr__``), so ``import microbeam`` costs nothing
beyond this file. (``microbeam.simulate`` is the module: the function is
``from microbeam.simulate import simulate``, a package attribute cannot be both.)
The curated reference groups them by task: ``docs/api/index.md``.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("microbeam")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

#: Public name -> the module that defines it (loaded on first access).
_ENTRY_POINTS: dict[str, str] = {
    # device, model, plant
    "Device": "microbeam.model.params",
    "HubBeamModel": "microbeam.model.assembly",
    "Plant": "microbeam.model.plant",
    "load_config": "microbeam.model.scenario",
    "Scales": "microbeam.scaling",
    # controllers
    "DEFAULT_GAINS": "microbeam.control.gains",
    "Gains": "microbeam.control.gains",
    "design_controlled_lagrangian": "microbeam.control.lagrangian",
    "check_gains": "microbeam.control.certificate",
    "design_pd": "microbeam.control.baselines",
    "design_lqr": "microbeam.control.baselines",
    # closed loop and simulation
    "linearize": "microbeam.closed_loop",
    "initial_state": "microbeam.simulate",
    "HubMotion": "microbeam.prescribed",
    "simulate_prescribed": "microbeam.prescribed",
    # robustness
    "critical_perturbations": "microbeam.robustness.critical",
    "monte_carlo": "microbeam.robustness.montecarlo",
    "stability_map": "microbeam.robustness.maps",
    # digital implementation
    "Implementation": "microbeam.implement.implementation",
    "digital_loop": "microbeam.implement.loop",
    # the paper, sweeps, doors
    "reproduce": "microbeam.paper.reproduce",
    "run_sweep": "microbeam.sweep.runner",
    "statespace": "microbeam.export.doors",
}

__all__ = ["__version__", *sorted(_ENTRY_POINTS)]


def __getattr__(name: str):
    """Load an entry point of :data:`__all__` on first access (PEP 562)."""
    home = _ENTRY_POINTS.get(name)
    if home is None:
        raise AttributeError(f"module 'microbeam' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_ENTRY_POINTS})
