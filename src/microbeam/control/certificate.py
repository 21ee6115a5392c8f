"""Stability certificate of the controlled Lagrangian (section 4: eqs. 16, 21–26).

The shaped energy E-hat (eq. 17) is the Lyapunov function. Its Hessian at
the equilibrium is eq. (21); its leading principal minors give eqs. (22)–(25),
which reduce to the gain conditions of eq. (26)

    eps > 0,   a3 > 0,   a1 a3 - a2^2 > 0,   D = a1 m11 + a2 m12 > 0   (K1 > 0).

Beyond the paper, which drops the ``-3 K2 q_f^2`` term of h1, this module also
returns the exact interval of q_f on which U-hat stays convex: the potential
block of the Hessian is positive definite iff ``eps > 0`` and
``(K1 - 3 K2 q_f^2) / D > 0`` (its determinant is ``eps (K1 - 3 K2 q_f^2) / D``).
With a hardening beam (K2 < 0) and D > 0 that is every q_f.

Every function accepts a batch of design models and/or gains (arrays over the batch):
:func:`condition_values` is the one definition of eqs. (22)–(26), used by
:func:`check_gains`, the sweeps, the maps and the tuning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from microbeam.batch import scalar_or_array
from microbeam.control.gains import Gains, GainsSI, require_one_mode
from microbeam.display import HtmlRepr
from microbeam.docstrings import filldoc
from microbeam.errors import GainConditionError, ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.scaling import Scales

__all__ = ["CONDITIONS", "Condition", "GainCheck", "check_gains", "condition_values",
           "conditions_from_values", "convex_interval", "degenerate_designs", "hessian_eigenvalues",
           "shaped_hessian"]

#: The conditions of eqs. (22)-(26): name -> (equation, expression, unit, hint).
CONDITIONS: dict[str, tuple[str, str, str, str]] = {
    "eq22": ("(22)", "eps K1 / ((a1 m11 + a2 m12)(a1 a3 - a2^2)) > 0", "N^2 kg^2 m^2 / rad^2",
             "make eps, D and a1 a3 - a2^2 positive"),
    "eq23": ("(23)", "eps K1 a3 / ((a1 m11 + a2 m12)(a1 a3 - a2^2)) > 0", "N^2 kg / rad^2",
             "make eps, a3, D and a1 a3 - a2^2 positive"),
    "eq24": ("(24)", "K1 / (a1 m11 + a2 m12) + eps (a2 m11 + a3 m12)^2 / (a1 m11 + a2 m12)^2 > 0",
             "N/m", "increase abar1 (D > 0) or epsbar"),
    "eq25": ("(25)", "eps K1 / (a1 m11 + a2 m12) > 0", "N^2 / rad^2", "make epsbar > 0 and D > 0"),
    "eq26_eps": ("(26)", "eps > 0", "N m/rad^2", "choose epsbar > 0"),
    "eq26_a3": ("(26)", "a3 > 0", "1/(kg m^2)", "choose abar3 > 0"),
    "eq26_det": ("(26)", "a1 a3 - a2^2 > 0", "1/(kg^2 m^2)",
                 "increase abar1 abar3 or decrease |abar2| so that M-hat is positive definite"),
    "eq26_D": ("(26)", "a1 m11 + a2 m12 > 0", "1",
               "increase abar1 or change abar2 so that a1 m11 + a2 m12 > 0"),
}


@filldoc
def condition_values(model: HubBeamModel, si: GainsSI) -> dict[str, Any]:
    """Left-hand sides of eqs. (22)–(26) in SI (each must be > 0), for one design or a batch.

    Parameters
    ----------
    {model_design}
    si : GainsSI
        The SI gains on that model (:meth:`Gains.to_si`).

    Returns
    -------
    dict
        :data:`CONDITIONS` name -> value (float, or array over the batch); NaN/inf where a
        denominator vanishes.
    """
    m = model.mass_matrix
    k1 = model.K1
    det = si.a1 * si.a3 - si.a2**2
    D = si.a1 * m[..., 0, 0] + si.a2 * m[..., 0, 1]
    cn = si.a2 * m[..., 0, 0] + si.a3 * m[..., 0, 1]
    eps = si.eps
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        values = {
            "eq22": eps * k1 / (D * det),
            "eq23": eps * k1 * si.a3 / (D * det),
            "eq24": k1 / D + eps * cn**2 / D**2,
            "eq25": eps * k1 / D,
            "eq26_eps": eps,
            "eq26_a3": si.a3,
            "eq26_det": det,
            "eq26_D": D,
        }
    shape = np.broadcast_shapes(model.batch_shape, *(np.shape(v) for v in values.values()))
    return {k: scalar_or_array(np.broadcast_to(v, shape)) for k, v in values.items()}


@dataclass(frozen=True)
class Condition:
    """One inequality ``value > 0`` of eqs. (22)–(26).

    Attributes
    ----------
    name : str
        Short name, e.g. ``"eq26_eps"``.
    equation : str
        Paper equation number, e.g. ``"(26)"``.
    expression : str
        The inequality in the paper's symbols.
    value : float or numpy.ndarray
        Its left-hand side in SI units (an array for a batch).
    unit : str
        Unit of ``value``.
    margin : float or numpy.ndarray
        ``value`` divided by its value for the reference design abar = (1, 1, 1),
        epsbar = 1 (dimensionless; > 0 iff the condition holds).
    hint : str
        What to change when it fails.
    """

    name: str
    equation: str
    expression: str
    value: Any
    unit: str
    margin: Any
    hint: str

    @property
    def holds(self) -> Any:
        """Whether the strict inequality holds (a boolean array for a batch)."""
        h = np.asarray(self.value) > 0
        return bool(h) if h.ndim == 0 else h

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {"name": self.name, "equation": self.equation, "expression": self.expression,
                "value": self.value, "unit": self.unit, "margin": self.margin, "holds": self.holds}


@filldoc
def shaped_hessian(model: HubBeamModel, gains: Gains, q_f: float = 0.0) -> np.ndarray:
    """Hessian of the shaped energy, eq. (21), at deflection ``q_f`` (SI, 4x4, or a batch of them).

    Rows/columns are ``(q_f, q_theta, qdot_f, qdot_theta)``. Unlike the paper's
    conditions, the ``-3 K2 q_f^2`` term of h1 is kept.

    Parameters
    ----------
    {model_design}
    {gains}
    q_f : float
        Beam deflection [m] at which h1 is evaluated (0 = the equilibrium).

    Returns
    -------
    numpy.ndarray
        ``(..., 4, 4)`` Hessian in SI units [N/m, N/rad, ..., kg m^2].
    """
    require_one_mode(model, "shaped_hessian")
    m, si = model.mass_matrix, gains.to_si(model)
    D = si.a1 * m[..., 0, 0] + si.a2 * m[..., 0, 1]
    c = (si.a2 * m[..., 0, 0] + si.a3 * m[..., 0, 1]) / D
    det = si.a1 * si.a3 - si.a2**2
    shape = np.broadcast_shapes(np.shape(D), np.shape(det), np.shape(si.eps))
    h = np.zeros((*shape, 4, 4))
    h[..., 0, 0] = (model.K1 - 3.0 * model.K2 * q_f**2) / D + si.eps * c**2
    h[..., 0, 1] = h[..., 1, 0] = -si.eps * c
    h[..., 1, 1] = si.eps
    h[..., 2, 2] = si.a3 / det
    h[..., 2, 3] = h[..., 3, 2] = -si.a2 / det
    h[..., 3, 3] = si.a1 / det
    return h


@filldoc
def convex_interval(model: HubBeamModel, gains: Gains) -> tuple[Any, Any]:
    """Exact interval of q_f [m] on which the shaped potential (eq. 19) is strictly convex.

    Parameters
    ----------
    {model_design}
    {gains}

    Returns
    -------
    tuple
        ``(lo, hi)``, the interval around the equilibrium q_f = 0; ``(-inf, inf)`` for a
        hardening beam (K2 < 0) with valid gains; ``(0.0, 0.0)`` when U-hat is not convex
        at the equilibrium (arrays for a batch).
    """
    require_one_mode(model, "convex_interval")
    m, si = model.mass_matrix, gains.to_si(model)
    D = si.a1 * m[..., 0, 0] + si.a2 * m[..., 0, 1]
    k1, k2 = model.K1, model.K2
    # the potential block is PD iff eps > 0 and f(q) = (k1 - 3 k2 q^2) / D > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        nowhere = (np.asarray(si.eps) <= 0) | (D == 0) | (k1 / D <= 0)
        everywhere = k2 / D <= 0
        r = np.sqrt(np.where(everywhere | nowhere, 1.0, k1 / (3.0 * k2)))
    hi = np.where(nowhere, 0.0, np.where(everywhere, math.inf, r))
    lo = np.where(nowhere, 0.0, -hi)
    return scalar_or_array(lo), scalar_or_array(hi)


@dataclass(frozen=True, eq=False)
class GainCheck(HtmlRepr):
    """Result of :func:`check_gains` (arrays over the batch for a batch of designs).

    Attributes
    ----------
    gains : Gains
        The gains checked.
    conditions : tuple of Condition
        Eqs. (22)–(25) and the four inequalities of eq. (26).
    hessian : numpy.ndarray
        Eq. (21) at the equilibrium, SI.
    hessian_eigenvalues : numpy.ndarray
        Its eigenvalues (SI, mixed units, as in the paper).
    hessian_eigenvalues_scaled : numpy.ndarray
        Eigenvalues of the Hessian in the nondimensional coordinates of the
        integrators (same signs, comparable sizes).
    convex_interval : tuple
        ``(lo, hi)`` [m]: U-hat is strictly convex for lo < q_f < hi (may be infinite;
        empty, ``(0, 0)``, if convex nowhere).
    positive_stiffness : bool or numpy.ndarray
        ``K1 > 0`` on the design model (eq. 26 assumes it).
    """

    gains: Gains
    conditions: tuple[Condition, ...]
    hessian: np.ndarray
    hessian_eigenvalues: np.ndarray
    hessian_eigenvalues_scaled: np.ndarray
    convex_interval: tuple[Any, Any]
    positive_stiffness: Any = True

    @property
    def valid(self) -> Any:
        """Whether every condition holds (and K1 > 0); a boolean array for a batch."""
        ok = np.logical_and.reduce([np.asarray(c.value) > 0 for c in self.conditions])
        ok = np.logical_and(ok, self.positive_stiffness)
        return bool(ok) if np.ndim(ok) == 0 else ok

    @property
    def violated(self) -> list[Condition]:
        """The conditions that fail (one design)."""
        return [c for c in self.conditions if not np.all(c.holds)]

    def raise_if_invalid(self) -> None:
        """Raise :class:`GainConditionError` naming every violated condition."""
        bad = self.violated
        if bad:
            lines = "; ".join(
                f"{c.equation} {c.expression} fails with value {np.min(c.value):.4g} {c.unit} ({c.hint})"
                for c in bad
            )
            raise GainConditionError(
                f"Gains {self.gains} violate the stability conditions: {lines}. "
                f"Pass check=False to design anyway.",
                violated=bad,
            )

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        lo, hi = self.convex_interval
        return {
            "gains": self.gains.to_dict(),
            "valid": self.valid,
            "conditions": [c.to_dict() for c in self.conditions],
            "hessian": self.hessian.tolist(),
            "hessian_eigenvalues": self.hessian_eigenvalues.tolist(),
            "hessian_eigenvalues_scaled": self.hessian_eigenvalues_scaled.tolist(),
            "convex_interval_m": [_json_float(lo), _json_float(hi)],
        }


def _json_float(x: float) -> float | str:
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def check_gains(model: HubBeamModel, gains: Gains) -> GainCheck:
    """Evaluate every stability condition of eqs. (22)–(26) with its value and margin.

    Parameters
    ----------
    model : HubBeamModel
        One-mode design model, or a batch of them.
    gains : Gains
        Normalised gains (possibly a batch, broadcast with the models).

    Returns
    -------
    GainCheck
        Conditions, Hessian (21) and its eigenvalues, and the convexity interval. For a
        batch, a design model with ``K1 <= 0`` is marked invalid (``positive_stiffness``).

    Raises
    ------
    ParameterError
        For one design model with ``K1 <= 0`` (eq. 26 does not apply).
    """
    require_one_mode(model, "check_gains")
    if not isinstance(gains, Gains):
        raise ParameterError(f"gains must be a microbeam.Gains, got {type(gains).__name__}.")
    k1 = np.asarray(model.K1)
    if not model.batch_shape and k1 <= 0:
        raise ParameterError(
            f"The design model has K1 = {model.K1:.4g} N/m <= 0: the beam has no positive "
            f"stiffness and eq. (26) does not apply; check the device and length scale."
        )
    conds = conditions_from_values(CONDITIONS, condition_values(model, gains.to_si(model)),
                                   condition_values(model, Gains().to_si(model)))
    hess = shaped_hessian(model, gains)
    ev, ev_scaled = hessian_eigenvalues(hess, Scales.from_model(model).hessian_scaling(model))
    return GainCheck(gains=gains, conditions=tuple(conds), hessian=hess, hessian_eigenvalues=ev,
                     hessian_eigenvalues_scaled=ev_scaled, convex_interval=convex_interval(model, gains),
                     positive_stiffness=bool(k1 > 0) if k1.ndim == 0 else k1 > 0)


def conditions_from_values(table: dict[str, tuple[str, str, str, str]], values: dict[str, Any],
                           reference: dict[str, Any]) -> tuple[Condition, ...]:
    """The :class:`Condition` objects of a table of inequalities, with margins against a reference.

    Parameters
    ----------
    table : dict
        Name -> ``(equation, expression, unit, hint)`` (:data:`CONDITIONS`, or the N-mode table
        of :mod:`microbeam.control.nmode.conditions`).
    values : dict
        Name -> left-hand side (float or array over a batch).
    reference : dict
        Name -> left-hand side of the reference design (margin 1).

    Returns
    -------
    tuple of Condition
        In the order of ``table``.
    """
    conds = []
    for name, (eq, expr, unit, hint) in table.items():
        v = values[name]
        with np.errstate(divide="ignore", invalid="ignore"):
            margin = scalar_or_array(np.where(np.isfinite(v), np.asarray(v) / reference[name], np.nan))
        conds.append(Condition(name=name, equation=eq, expression=expr, value=v, unit=unit,
                               margin=margin, hint=hint))
    return tuple(conds)


def hessian_eigenvalues(hess: np.ndarray, scaling: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of an SI Hessian (eq. 21) and of its nondimensional form ``T H T``.

    Parameters
    ----------
    hess : numpy.ndarray
        ``(..., k, k)`` symmetric Hessian(s) in SI.
    scaling : numpy.ndarray
        ``(..., k, k)`` diagonal scaling T (:meth:`Scales.hessian_scaling`).

    Returns
    -------
    tuple of numpy.ndarray
        ``(eigenvalues, scaled eigenvalues)``, NaN for a non-finite Hessian.
    """
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.all(np.isfinite(hess), axis=(-2, -1), keepdims=True)
        safe = np.where(finite, hess, 0.0)
        ev = np.where(finite[..., 0], np.linalg.eigvalsh(safe), np.nan)
        ev_scaled = np.where(finite[..., 0], np.linalg.eigvalsh(scaling @ safe @ scaling), np.nan)
    return ev, ev_scaled


@filldoc
def degenerate_designs(model: HubBeamModel, si: GainsSI) -> tuple[Any, Any]:
    """Where the CL law of eqs. (10)–(15) is undefined: singular ``M-hat^-1`` or ``D = 0``.

    Parameters
    ----------
    {model_design}
    si : GainsSI
        SI gains on it.

    Returns
    -------
    tuple
        ``(singular, zero_d)``: booleans (arrays for a batch); ``singular`` where
        ``|a1 a3 - a2^2| < 1e-14 |a1 a3|`` (or exactly 0), ``zero_d`` where ``D = 0``.
    """
    m = model.mass_matrix
    det = si.a1 * si.a3 - si.a2**2
    singular = np.asarray((det == 0) | (np.abs(det) < 1e-14 * np.abs(si.a1 * si.a3)))
    zero_d = np.asarray(m[..., 0, 0] * si.a1 + m[..., 0, 1] * si.a2 == 0)
    return tuple(bool(x) if x.ndim == 0 else x for x in (singular, zero_d))
