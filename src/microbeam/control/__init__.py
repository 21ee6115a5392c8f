"""Controllers: controlled Lagrangian (eqs. 5-20), its stability certificate (eqs. 16-26), baselines.

Also the N-mode controlled Lagrangian (:mod:`~microbeam.control.nmode.law`, docs/nmode.md) and the
gain synthesis with a robustness certificate (:func:`tune`, docs/tuning.md).
"""

from microbeam.control.baselines import LQR, PD, design_lqr, design_pd
from microbeam.control.certificate import Condition, GainCheck, check_gains, shaped_hessian
from microbeam.control.gains import DEFAULT_GAINS, GAIN_NAMES, Gains, GainsSI
from microbeam.control.lagrangian import ControlledLagrangian, design_controlled_lagrangian
from microbeam.control.nmode.conditions import check_nmode_gains
from microbeam.control.nmode.gainset import NModeGains
from microbeam.control.nmode.law import NModeControlledLagrangian, design_nmode_controlled_lagrangian
from microbeam.control.tune.space import GainSpace, default_space
from microbeam.control.tune.uncertainty import UncertaintySet, parse_uncertainty

#: Names served on first use (:func:`__getattr__`): they need the simulation stack (xarray), which
#: ``import microbeam.control`` alone should not pay for.
_LAZY = {
    "Certificate": "tune.set_certificate", "certify": "tune.set_certificate",
    "TuneObjective": "tune.objective",
    "ParetoFront": "tune.front", "pareto_front": "tune.front", "TuneResult": "tune.result",
    "DesignComparison": "nmode.compare", "compare_designs": "nmode.compare",
    "StabilityMargins": "margins", "stability_margins": "margins",
    "BudgetComparison": "budget", "compare_at_equal_budget": "budget", "lqr_at_peak_torque": "budget",
}


def __getattr__(name: str):
    """Import the tuning and comparison names on first use (PEP 562)."""
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(f"microbeam.control.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'microbeam.control' has no attribute {name!r}")

__all__ = [
    "DEFAULT_GAINS",
    "GAIN_NAMES",
    "LQR",
    "PD",
    "BudgetComparison",
    "Certificate",
    "Condition",
    "ControlledLagrangian",
    "DesignComparison",
    "GainCheck",
    "GainSpace",
    "Gains",
    "GainsSI",
    "NModeControlledLagrangian",
    "NModeGains",
    "ParetoFront",
    "StabilityMargins",
    "TuneObjective",
    "TuneResult",
    "UncertaintySet",
    "certify",
    "check_gains",
    "check_nmode_gains",
    "compare_at_equal_budget",
    "compare_designs",
    "default_space",
    "design_controlled_lagrangian",
    "design_lqr",
    "design_nmode_controlled_lagrangian",
    "design_pd",
    "lqr_at_peak_torque",
    "pareto_front",
    "parse_uncertainty",
    "shaped_hessian",
    "stability_margins",
]
