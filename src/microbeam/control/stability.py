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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from microbeam.control.gains import Gains
from microbeam.control.lagrangian import require_one_mode
from microbeam.errors import GainConditionError, ParameterError
from microbeam.model import HubBeamModel

__all__ = ["Condition", "GainCheck", "check_gains", "shaped_hessian"]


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
    value : float
        Its left-hand side in SI units.
    unit : str
        Unit of ``value``.
    margin : float
        ``value`` divided by its value for the reference design abar = (1, 1, 1),
        epsbar = 1 (dimensionless; > 0 iff the condition holds).
    hint : str
        What to change when it fails.
    """

    name: str
    equation: str
    expression: str
    value: float
    unit: str
    margin: float
    hint: str

    @property
    def holds(self) -> bool:
        """Whether the strict inequality holds."""
        return bool(self.value > 0)

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "name": self.name,
            "equation": self.equation,
            "expression": self.expression,
            "value": self.value,
            "unit": self.unit,
            "margin": self.margin,
            "holds": self.holds,
        }


def _raw_conditions(model: HubBeamModel, gains: Gains) -> list[tuple]:
    m = model.mass_matrix
    si = gains.to_si(model)
    k1 = model.K1
    det = si.a1 * si.a3 - si.a2**2
    D = si.a1 * m[0, 0] + si.a2 * m[0, 1]
    cn = si.a2 * m[0, 0] + si.a3 * m[0, 1]
    eps = si.eps
    with np.errstate(divide="ignore", invalid="ignore"):
        v22 = eps * k1 / (D * det)
        v23 = eps * k1 * si.a3 / (D * det)
        v24 = k1 / D + eps * cn**2 / D**2
        v25 = eps * k1 / D
    return [
        ("eq22", "(22)", "eps K1 / ((a1 m11 + a2 m12)(a1 a3 - a2^2)) > 0", v22, "N^2 kg^2 m^2 / rad^2",
         "make eps, D and a1 a3 - a2^2 positive"),
        ("eq23", "(23)", "eps K1 a3 / ((a1 m11 + a2 m12)(a1 a3 - a2^2)) > 0", v23,
         "N^2 kg / rad^2", "make eps, a3, D and a1 a3 - a2^2 positive"),
        ("eq24", "(24)", "K1 / (a1 m11 + a2 m12) + eps (a2 m11 + a3 m12)^2 / (a1 m11 + a2 m12)^2 > 0",
         v24, "N/m", "increase abar1 (D > 0) or epsbar"),
        ("eq25", "(25)", "eps K1 / (a1 m11 + a2 m12) > 0", v25, "N^2 / rad^2",
         "make epsbar > 0 and D > 0"),
        ("eq26_eps", "(26)", "eps > 0", eps, "N m/rad^2", "choose epsbar > 0"),
        ("eq26_a3", "(26)", "a3 > 0", si.a3, "1/(kg m^2)", "choose abar3 > 0"),
        ("eq26_det", "(26)", "a1 a3 - a2^2 > 0", det, "1/(kg^2 m^2)",
         "increase abar1 abar3 or decrease |abar2| so that M-hat is positive definite"),
        ("eq26_D", "(26)", "a1 m11 + a2 m12 > 0", D, "1",
         "increase abar1 or change abar2 so that a1 m11 + a2 m12 > 0"),
    ]


def shaped_hessian(model: HubBeamModel, gains: Gains, q_f: float = 0.0) -> np.ndarray:
    """Hessian of the shaped energy, eq. (21), at deflection ``q_f`` (SI, 4x4).

    Rows/columns are ``(q_f, q_theta, qdot_f, qdot_theta)``. Unlike the paper's
    conditions, the ``-3 K2 q_f^2`` term of h1 is kept.

    Parameters
    ----------
    model : HubBeamModel
        One-mode design model.
    gains : Gains
        Normalised gains.
    q_f : float
        Beam deflection [m] at which h1 is evaluated (0 = the equilibrium).

    Returns
    -------
    numpy.ndarray
        The 4x4 Hessian in SI units [N/m, N/rad, ..., kg m^2].
    """
    require_one_mode(model, "shaped_hessian")
    m, si = model.mass_matrix, gains.to_si(model)
    D = si.a1 * m[0, 0] + si.a2 * m[0, 1]
    c = (si.a2 * m[0, 0] + si.a3 * m[0, 1]) / D
    det = si.a1 * si.a3 - si.a2**2
    h = np.zeros((4, 4))
    h[0, 0] = (model.K1 - 3.0 * model.K2 * q_f**2) / D + si.eps * c**2
    h[0, 1] = h[1, 0] = -si.eps * c
    h[1, 1] = si.eps
    h[2:, 2:] = np.array([[si.a3, -si.a2], [-si.a2, si.a1]]) / det
    return h


@dataclass(frozen=True, eq=False)
class GainCheck:
    """Result of :func:`check_gains`.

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
    convex_interval : tuple of float
        ``(lo, hi)`` [m]: U-hat is strictly convex for lo < q_f < hi (may be infinite;
        empty, ``(0, 0)``, if convex nowhere).
    """

    gains: Gains
    conditions: tuple[Condition, ...]
    hessian: np.ndarray
    hessian_eigenvalues: np.ndarray
    hessian_eigenvalues_scaled: np.ndarray
    convex_interval: tuple[float, float]

    @property
    def valid(self) -> bool:
        """Whether every condition holds."""
        return all(c.holds for c in self.conditions)

    @property
    def violated(self) -> list[Condition]:
        """The conditions that fail."""
        return [c for c in self.conditions if not c.holds]

    def raise_if_invalid(self) -> None:
        """Raise :class:`GainConditionError` naming every violated condition."""
        bad = self.violated
        if bad:
            lines = "; ".join(
                f"{c.equation} {c.expression} fails with value {c.value:.4g} {c.unit} ({c.hint})"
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


def convex_interval(model: HubBeamModel, gains: Gains) -> tuple[float, float]:
    """Exact interval of q_f [m] on which the shaped potential (eq. 19) is strictly convex.

    Parameters
    ----------
    model : HubBeamModel
        One-mode design model.
    gains : Gains
        Normalised gains.

    Returns
    -------
    tuple of float
        ``(lo, hi)``, the interval around the equilibrium q_f = 0; ``(-inf, inf)`` for a
        hardening beam (K2 < 0) with valid gains; ``(0.0, 0.0)`` when U-hat is not convex
        at the equilibrium.
    """
    require_one_mode(model, "convex_interval")
    m, si = model.mass_matrix, gains.to_si(model)
    D = si.a1 * m[0, 0] + si.a2 * m[0, 1]
    k1, k2 = model.K1, model.K2
    # the potential block is PD iff eps > 0 and f(q) = (k1 - 3 k2 q^2) / D > 0
    if si.eps <= 0 or D == 0 or k1 / D <= 0:
        return (0.0, 0.0)
    if k2 / D <= 0:
        return (-math.inf, math.inf)
    r = math.sqrt(k1 / (3.0 * k2))
    return (-r, r)


def check_gains(model: HubBeamModel, gains: Gains) -> GainCheck:
    """Evaluate every stability condition of eqs. (22)–(26) with its value and margin.

    Parameters
    ----------
    model : HubBeamModel
        One-mode design model.
    gains : Gains
        Normalised gains.

    Returns
    -------
    GainCheck
        Conditions, Hessian (21) and its eigenvalues, and the convexity interval.
    """
    require_one_mode(model, "check_gains")
    if not isinstance(gains, Gains):
        raise ParameterError(f"gains must be a microbeam.Gains, got {type(gains).__name__}.")
    if model.K1 <= 0:
        raise ParameterError(
            f"The design model has K1 = {model.K1:.4g} N/m <= 0: the beam has no positive "
            f"stiffness and eq. (26) does not apply; check the device and length scale."
        )
    ref = {r[0]: r[3] for r in _raw_conditions(model, Gains())}
    conds = tuple(
        Condition(name=n, equation=e, expression=x, value=float(v), unit=u,
                  margin=float(v / ref[n]) if np.isfinite(v) else float("nan"), hint=h)
        for n, e, x, v, u, h in _raw_conditions(model, gains)
    )
    hess = shaped_hessian(model, gains)
    from microbeam.scaling import Scales

    s = Scales.from_model(model).hessian_scaling(model)
    scaled = s @ hess @ s
    return GainCheck(
        gains=gains,
        conditions=conds,
        hessian=hess,
        hessian_eigenvalues=np.linalg.eigvalsh(hess),
        hessian_eigenvalues_scaled=np.linalg.eigvalsh(scaled),
        convex_interval=convex_interval(model, gains),
    )
