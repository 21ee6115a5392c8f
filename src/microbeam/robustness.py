"""Robust stability under structured uncertainty (section 4, eqs. 27–34; section 5, Figure 4).

The plant is re-derived at a perturbed parameter value ``p = p0 (1 + delta)``
(eq. 28) while the controller stays designed on the nominal model. Stability
of the fixed-gain closed loop is decided by the eigenvalues of its
linearisation (:func:`microbeam.closed_loop.linearize`); the critical deltas
are the nearest zeros of the largest real part on either side of 0, found by
bracketing on a grid and Brent's method.

The paper's own robustness test (eqs. 32–34) maps the uncertainty onto the
controlled Lagrangian: with ``M_p = M + M~`` and ``g_p = g + g~`` the matched
closed loop becomes

    (M-hat + M-hat M^-1 M~) q'' + (g-hat + M-hat M^-1 g~) = W-hat u_diss,

and eq. (34) asks that the Hessian ``blockdiag(d(g-hat + M-hat M^-1 g~)/dq,
M-hat + M-hat M^-1 M~)`` be positive definite. Neither block is symmetric in
general (the perturbed loop is not Lagrangian: circulatory forces appear), so
"positive definite" is read here as ``x^T A x > 0`` for all x, i.e. the
symmetric part is positive definite; :func:`paper_condition` reports that
verdict and how asymmetric the blocks are. It is neither necessary nor
sufficient for stability of a non-symmetric system, which is why the
eigenvalue result is computed beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from microbeam.closed_loop import Controller, linearize
from microbeam.control.gains import Gains
from microbeam.control.lagrangian import ControlledLagrangian, design_controlled_lagrangian
from microbeam.errors import ParameterError
from microbeam.model import HubBeamModel
from microbeam.params import PARAMETER_NAMES
from microbeam.plant import Plant

__all__ = [
    "CriticalPerturbation",
    "RobustnessResult",
    "UndampedLineMode",
    "calibrate_default_gains",
    "critical_lower_length",
    "critical_perturbations",
    "max_real_part",
    "nearest_crossings",
    "paper_condition",
    "undamped_line_deltas",
    "undamped_line_residual",
]


#: ``|max Re(lambda)| / omega_1`` at or below this is *marginal* (a centre to round-off, e.g.
#: omegabar = 0): neither asymptotically stable nor unstable, and no critical search is made.
MARGINAL_TOL = 1e-9


def _check_pair(model: HubBeamModel, controller: Controller) -> None:
    """Refuse a nominal model that is not the one the controller was designed on."""
    cm = getattr(controller, "model", None)
    if cm is None or cm is model:
        return
    if (cm.device, cm.n_modes, cm.theory) != (model.device, model.n_modes, model.theory):
        raise ParameterError(
            "The nominal model differs from the model the controller was designed on "
            f"(device/N/theory: {model.n_modes} mode(s), {model.theory!r} vs {cm.n_modes}, {cm.theory!r}"
            f"{'' if cm.device == model.device else ', devices differ'}); pass controller.model as the "
            "nominal model: perturbations are relative to the design model."
        )


_THEORY_SCALES = {
    "length_scale": ("paper", "couple-stress"),
    "l0": ("strain-gradient",),
    "l1": ("strain-gradient",),
    "l2": ("strain-gradient",),
}


def _check_param(name: str, model: HubBeamModel) -> None:
    if name not in PARAMETER_NAMES:
        raise ParameterError(
            f"Unknown parameter {name!r}; valid names are {', '.join(PARAMETER_NAMES)}."
        )
    if name in _THEORY_SCALES and model.theory not in _THEORY_SCALES[name]:
        raise ParameterError(
            f"Parameter {name!r} does not enter the {model.theory!r} theory, so perturbing it changes "
            f"nothing; use a theory among {', '.join(_THEORY_SCALES[name])} (--theory / [model] theory)."
        )
    if getattr(model.device, name) == 0.0:
        raise ParameterError(
            f"Parameter {name!r} is 0 on the nominal device, so a relative change p0 (1 + delta) "
            f"does nothing; give it a nonzero nominal value (e.g. in the config file)."
        )


def perturbed_plant(model: HubBeamModel, name: str, delta: float, n_modes: int | None = None) -> Plant:
    """Plant re-derived with ``name`` changed by ``delta`` (eq. 28), N modes (default: the model's).

    Parameters
    ----------
    model : HubBeamModel
        Nominal model (device and theory).
    name : str
        Parameter name.
    delta : float
        Relative change [-].
    n_modes : int, optional
        Modes of the plant.

    Returns
    -------
    Plant
        The perturbed plant.
    """
    device = model.device if delta == 0 else model.device.perturbed(name, delta)
    return Plant(
        model=HubBeamModel.from_device(device, n_modes or model.n_modes, model.theory),
        nominal=model.device,
        perturbation=() if delta == 0 else ((name, float(delta)),),
    )


def max_real_part(
    model: HubBeamModel, controller: Controller, name: str, delta: float, *, n_modes: int | None = None
) -> tuple[float, complex]:
    """Largest real part of the closed-loop eigenvalues for one perturbation.

    Parameters
    ----------
    model : HubBeamModel
        Nominal (design) model.
    controller : Controller
        Controller designed on ``model``.
    name : str
        Perturbed parameter (:data:`microbeam.params.PARAMETER_NAMES`).
    delta : float
        Relative change [-].
    n_modes : int, optional
        Modes of the plant (spillover); default the model's.

    Returns
    -------
    tuple
        ``(max real part / omega_1, eigenvalue [1/s])``: the real part normalised by
        the nominal first frequency, and the eigenvalue that attains it.
    """
    _check_pair(model, controller)
    lin = linearize(perturbed_plant(model, name, delta, n_modes), controller)
    ev = lin.eigenvalues[0]
    return float(ev.real / abs(model.omega1)), complex(ev)


@dataclass(frozen=True)
class CriticalPerturbation:
    """Where the fixed-gain closed loop loses stability on one side of delta = 0.

    Attributes
    ----------
    delta : float
        Critical relative change [-] (to ``xtol``).
    crossing : str
        ``"hopf"`` (a complex pair crosses: flutter) or ``"divergence"`` (a real eigenvalue).
    frequency_rad_s : float
        Imaginary part of the crossing eigenvalue [rad/s] (0 for divergence).
    """

    delta: float
    crossing: str
    frequency_rad_s: float


@dataclass(frozen=True, eq=False)
class RobustnessResult:
    """Result of :func:`critical_perturbations`.

    Attributes
    ----------
    param : str
        Parameter perturbed.
    deltas : numpy.ndarray
        Grid of relative changes.
    max_real : numpy.ndarray
        Largest closed-loop real part on the grid, normalised by omega_1 [-].
    lower, upper : CriticalPerturbation or None
        Nearest critical change below / above 0 within the range (None if none).
    paper_condition : numpy.ndarray or None
        Verdict of eq. (34) on the grid (True: the paper's condition holds); None where it
        does not apply (a controller other than the CL, or a plant with N > 1 modes).
    nominal_stable : bool
        Whether the nominal closed loop (delta = 0) is asymptotically stable.
    """

    param: str
    deltas: np.ndarray
    max_real: np.ndarray
    lower: CriticalPerturbation | None
    upper: CriticalPerturbation | None
    paper_condition: np.ndarray | None
    nominal_stable: bool

    @property
    def stable(self) -> np.ndarray:
        """Eigenvalue verdict on the grid: asymptotically stable (max Re / omega_1 < -MARGINAL_TOL)."""
        return self.max_real < -MARGINAL_TOL

    @property
    def nominal(self) -> str:
        """Verdict at delta = 0: ``"stable"``, ``"marginal"`` (within MARGINAL_TOL) or ``"unstable"``."""
        m = float(self.max_real[int(np.searchsorted(self.deltas, 0.0))])
        return "stable" if m < -MARGINAL_TOL else ("marginal" if m <= MARGINAL_TOL else "unstable")

    def agreement(self) -> dict:
        """Where the paper's condition and the eigenvalues agree, and where it is only sufficient or fails.

        Returns
        -------
        dict
            ``applicable`` and, where it applies, counts of grid points where both say
            stable, both say unstable, the paper says stable but the loop is unstable
            (the condition *fails*), the paper says nothing but the loop is stable (the
            condition is only *sufficient*); for the last two the span ``*_range``
            (smallest and largest delta) and the contiguous ``*_intervals`` of the grid.
        """
        if self.paper_condition is None:
            return {"applicable": False,
                    "reason": "eq. (34) is derived for the CL controller on the one-mode plant of eq. (4)"}
        st, pc = self.stable, self.paper_condition

        def span(mask):
            return [float(self.deltas[mask].min()), float(self.deltas[mask].max())] if mask.any() else None

        def intervals(mask):
            out, start = [], None
            for i, m in enumerate(mask):
                if m and start is None:
                    start = i
                if start is not None and (not m or i == mask.size - 1):
                    end = i if m else i - 1
                    out.append([float(self.deltas[start]), float(self.deltas[end])])
                    start = None
            return out

        return {
            "applicable": True,
            "agree_stable": int(np.sum(st & pc)),
            "agree_unstable": int(np.sum(~st & ~pc)),
            "paper_fails": int(np.sum(~st & pc)),
            "paper_fails_range": span(~st & pc),
            "paper_fails_intervals": intervals(~st & pc),
            "paper_only_sufficient": int(np.sum(st & ~pc)),
            "paper_only_sufficient_range": span(st & ~pc),
            "paper_only_sufficient_intervals": intervals(st & ~pc),
        }

    def to_dict(self) -> dict:
        """JSON-friendly dict with the keys of the CLI's ``--json`` output."""
        def side(c):
            return (None, None, None) if c is None else (c.delta, c.crossing, c.frequency_rad_s)

        lo, hi = side(self.lower), side(self.upper)
        return {
            "param": self.param,
            "critical_lower": lo[0],
            "critical_upper": hi[0],
            "crossing_lower": lo[1],
            "crossing_upper": hi[1],
            "frequency_lower_rad_s": lo[2],
            "frequency_upper_rad_s": hi[2],
            "nominal_stable": self.nominal_stable,
            "nominal": self.nominal,
            "paper_condition": (
                {"holds_everywhere": bool(self.paper_condition.all()),
                 "holds_nowhere": bool(not self.paper_condition.any()), **self.agreement()}
                if self.paper_condition is not None else self.agreement()
            ),
            "deltas": self.deltas.tolist(),
            "max_real_over_omega1": self.max_real.tolist(),
            "paper_condition_grid": (None if self.paper_condition is None
                                     else self.paper_condition.tolist()),
        }


def _crossing(model, controller, name, a, b, fa, xtol, n_modes) -> CriticalPerturbation:
    def f(d):
        return max_real_part(model, controller, name, d, n_modes=n_modes)[0]

    root = brentq(f, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps)
    # classify with the eigenvalue just on the unstable side of the root
    unstable_side = b if fa < 0 else a
    probe = root + math.copysign(min(xtol, abs(unstable_side - root)), unstable_side - root)
    _, ev = max_real_part(model, controller, name, probe, n_modes=n_modes)
    scale = abs(model.omega1)
    hopf = abs(ev.imag) > 1e-6 * scale
    return CriticalPerturbation(delta=float(root), crossing="hopf" if hopf else "divergence",
                                frequency_rad_s=float(abs(ev.imag)) if hopf else 0.0)


def nearest_crossings(
    model: HubBeamModel,
    controller: Controller,
    name: str,
    deltas: np.ndarray,
    max_real: np.ndarray,
    xtol: float,
    n_modes: int | None = None,
) -> tuple[bool, CriticalPerturbation | None, CriticalPerturbation | None]:
    """Refine the sign changes of the largest real part nearest to delta = 0 on either side.

    Parameters
    ----------
    model : HubBeamModel
        Nominal design model.
    controller : Controller
        Controller designed on ``model``.
    name : str
        Perturbed parameter.
    deltas : numpy.ndarray
        Sorted grid containing 0.
    max_real : numpy.ndarray
        ``max Re(lambda) / omega_1`` on the grid.
    xtol : float
        Tolerance of Brent's method.
    n_modes : int, optional
        Modes of the plant.

    Returns
    -------
    tuple
        ``(nominal_stable, lower, upper)``; no search is made unless the nominal loop is
        asymptotically stable (``max Re / omega_1 < -MARGINAL_TOL``). An unstable window
        narrower than the grid step can be missed.
    """
    i0 = int(np.searchsorted(deltas, 0.0))
    nominal_stable = bool(max_real[i0] < -MARGINAL_TOL)
    lower = upper = None
    if nominal_stable:
        for j in range(i0, 0, -1):
            if max_real[j - 1] >= 0:
                lower = _crossing(model, controller, name, deltas[j - 1], deltas[j], max_real[j - 1],
                                  xtol, n_modes)
                break
        for j in range(i0, deltas.size - 1):
            if max_real[j + 1] >= 0:
                upper = _crossing(model, controller, name, deltas[j], deltas[j + 1], max_real[j],
                                  xtol, n_modes)
                break
    return nominal_stable, lower, upper


def critical_perturbations(
    model: HubBeamModel,
    controller: Controller,
    name: str,
    *,
    delta_range: tuple[float, float] = (-0.5, 0.5),
    n_grid: int = 201,
    xtol: float = 1e-6,
    n_modes: int | None = None,
) -> RobustnessResult:
    """Critical relative changes of one parameter for a fixed-gain controller.

    Parameters
    ----------
    model : HubBeamModel
        Nominal design model.
    controller : Controller
        Controller designed on ``model`` (kept fixed).
    name : str
        Parameter (:data:`microbeam.params.PARAMETER_NAMES`).
    delta_range : tuple of float
        ``(lo, hi)`` with ``-1 < lo < 0 < hi``.
    n_grid : int
        Grid points for bracketing (the nearest sign change on each side of 0 is refined).
    xtol : float
        Absolute tolerance of the critical delta.
    n_modes : int, optional
        Modes of the plant (spillover); default the model's.

    Returns
    -------
    RobustnessResult
        Curve of the largest real part, critical deltas with crossing kind and frequency,
        and the paper's condition of eq. (34) on the same grid.
    """
    _check_param(name, model)
    lo, hi = (float(x) for x in delta_range)
    if not (-1 < lo < 0 < hi and math.isfinite(hi)):
        raise ParameterError(
            f"delta_range = {delta_range!r} must satisfy -1 < lo < 0 < hi (relative changes)."
        )
    if n_grid < 5:
        raise ParameterError(f"n_grid = {n_grid!r} must be >= 5.")
    _check_pair(model, controller)
    deltas = np.union1d(np.linspace(lo, hi, n_grid), [0.0])
    mr = np.array([max_real_part(model, controller, name, d, n_modes=n_modes)[0] for d in deltas])
    nominal_stable, lower, upper = nearest_crossings(model, controller, name, deltas, mr, xtol, n_modes)
    if isinstance(controller, ControlledLagrangian) and (n_modes or model.n_modes) == 1:
        pc = np.array([paper_condition(model, controller, name, d).holds for d in deltas])
    else:
        pc = None
    return RobustnessResult(param=name, deltas=deltas, max_real=mr, lower=lower, upper=upper,
                            paper_condition=pc, nominal_stable=nominal_stable)


@dataclass(frozen=True, eq=False)
class PaperCondition:
    """Eq. (34) evaluated for one perturbation.

    Attributes
    ----------
    holds : bool
        Both blocks have positive-definite symmetric parts.
    stiffness_block, mass_block : numpy.ndarray
        ``d(g-hat + M-hat M^-1 g~)/dq`` and ``M-hat + M-hat M^-1 M~`` at the equilibrium (SI).
    min_eig_stiffness, min_eig_mass : float
        Smallest eigenvalue of the symmetric part of each block, in the nondimensional
        units of the design model (sign decides).
    asymmetry : float
        Largest relative antisymmetric part of the two blocks (0 iff the perturbed loop is Lagrangian).
    """

    holds: bool
    stiffness_block: np.ndarray
    mass_block: np.ndarray
    min_eig_stiffness: float
    min_eig_mass: float
    asymmetry: float


def paper_condition(
    model: HubBeamModel, controller: ControlledLagrangian, name: str, delta: float
) -> PaperCondition:
    """The paper's robust-stability condition, eq. (34), for one perturbation (one-mode plant).

    Parameters
    ----------
    model : HubBeamModel
        Nominal design model (N = 1).
    controller : ControlledLagrangian
        Controller designed on ``model``.
    name : str
        Perturbed parameter.
    delta : float
        Relative change.

    Returns
    -------
    PaperCondition
        The blocks of eq. (34) and the verdict.
    """
    from microbeam.control.stability import shaped_hessian
    from microbeam.scaling import Scales

    _check_pair(model, controller)
    plant = perturbed_plant(model, name, delta, 1).model
    m0 = model.mass_matrix
    mt = plant.mass_matrix - m0
    kt = np.zeros((2, 2))
    kt[0, 0] = plant.K1 - model.K1  # g~ linearised at the equilibrium
    mh = controller.m_hat
    proj = mh @ np.linalg.inv(m0)
    hu = shaped_hessian(model, controller.gains)[:2, :2]
    kb = hu + proj @ kt
    mb = mh + proj @ mt
    s = Scales.from_model(model)
    t = np.diag(s.coordinates) / math.sqrt(s.energy)
    tv = t / s.time
    def sym_min(a, w):
        b = w @ a @ w
        return float(np.linalg.eigvalsh(0.5 * (b + b.T)).min()), b

    ek, kbn = sym_min(kb, t)
    em, mbn = sym_min(mb, tv)
    asym = max(np.abs(x - x.T).max() / np.abs(x).max() for x in (kbn, mbn))
    return PaperCondition(holds=bool(ek > 0 and em > 0), stiffness_block=kb, mass_block=mb,
                          min_eig_stiffness=ek, min_eig_mass=em, asymmetry=float(asym))


def critical_lower_length(gains: Gains, model: HubBeamModel | None = None, *, xtol: float = 1e-7) -> float:
    """Critical relative beam-length error below 0 for the CL controller with ``gains`` (Figure 4).

    Parameters
    ----------
    gains : Gains
        Normalised gains.
    model : HubBeamModel, optional
        Design model; default Table 1 with one mode.
    xtol : float
        Tolerance.

    Returns
    -------
    float
        The critical delta (nan if the loop stays stable down to delta = -0.5).
    """
    model = model or HubBeamModel.from_device()
    ctrl = design_controlled_lagrangian(model, gains)
    res = critical_perturbations(model, ctrl, "length", delta_range=(-0.5, 0.01), n_grid=52, xtol=xtol)
    return res.lower.delta if res.lower else float("nan")


def calibrate_default_gains(
    target: float = -0.075,
    *,
    abar1: float = 1.0,
    abar3: float = 1.0,
    epsbar: float = 1.0,
    omegabar: float = 0.2,
    bracket: tuple[float, float] = (1.8, 2.0),
    xtol: float = 1e-6,
) -> Gains:
    """Find abar2 so that the critical beam-length error of the CL loop equals ``target``.

    This is how :data:`microbeam.control.gains.DEFAULT_GAINS` was chosen: the
    paper does not give its gains but reports (Figure 4) that the fixed-gain
    loop is stable for l~ = -0.07 and unstable below -0.08. With abar1 = abar3 = 1
    the critical length error moves monotonically with abar2 (-0.30 at 1.5,
    -0.083 at 1.9), so Brent's method on abar2 puts it at ``target``, the middle
    of the paper's interval. The critical value does not depend on epsbar and
    omegabar (see :func:`critical_perturbations`), so those are chosen for the
    transient of Figure 3.

    Parameters
    ----------
    target : float
        Wanted critical relative length change (default -0.075).
    abar1, abar3, epsbar, omegabar : float
        The gains held fixed.
    bracket : tuple of float
        Interval of abar2 that brackets the target.
    xtol : float
        Tolerance on abar2.

    Returns
    -------
    Gains
        The calibrated gains.
    """
    model = HubBeamModel.from_device()

    def f(a2: float) -> float:
        return critical_lower_length(Gains((abar1, a2, abar3), epsbar, omegabar), model) - target

    a2 = brentq(f, *bracket, xtol=xtol)
    return Gains((abar1, float(a2), abar3), epsbar, omegabar)


# ------------------------------------------------------------------------------------------------
# Why the critical perturbation does not depend on epsbar and omegabar (added with issue 5)
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class UndampedLineMode:
    """The gain-independent oscillation on the line ``s = q_theta - c q_f = 0`` (eqs. 11, 12, 14, 20).

    Attributes
    ----------
    delta : float
        Relative change of the parameter [-].
    residual : float
        Dimensionless compatibility residual (zero where the perturbed plant admits the
        undamped oscillation), see :func:`undamped_line_residual`.
    frequency_rad_s : float
        ``sqrt(K1_p / (m11_p + m12_p c))`` [rad/s] of the oscillation (nan if not real).
    """

    delta: float
    residual: float
    frequency_rad_s: float


def undamped_line_residual(
    model: HubBeamModel, controller: ControlledLagrangian, name: str, delta: float
) -> UndampedLineMode:
    """Compatibility residual of the undamped oscillation that neither eps nor omega can see.

    The shaped potential (eqs. 19-20) depends on eps only through
    ``s = q_theta - c q_f`` with ``c = (m11 a2 + m12 a3) / D``, and the damping
    injection (eq. 14) acts through ``W-hat^T qdot``. Because
    ``M-hat^-1 (-c, 1)^T = (a1 a3 - a2^2) (-m12, m11)^T / D`` is proportional to
    ``M^-1 W``, ``W-hat`` (eq. 12) is parallel to ``(-c, 1)``: on the line ``s = 0``
    both the eps-term and the damping vanish, and the torque of eq. (15) reduces to
    ``tau = -kappa q_f`` with ``kappa = alpha K1 / D``, ``alpha = (M M-hat^-1)_21``
    (nominal design quantities). A motion ``q = (1, c) q_f(t)`` of the perturbed
    one-mode plant (eq. 4 with ``M_p``, ``K1_p``) under that torque is a harmonic
    oscillation iff its two rows agree::

        K1_p / (m11_p + m12_p c) = omega^2 = kappa / (m12_p + m22_p c).

    Where this holds the closed loop has a pair of eigenvalues ``+-i omega`` whatever
    epsbar and omegabar are: a Hopf point that depends only on the plant and on abar.
    The residual returned is ``[K1_p (m12_p + m22_p c) - kappa (m11_p + m12_p c)] /
    [K1 (|m12| + m22 |c|)]`` (nominal values in the denominator, so it is dimensionless
    and its sign is meaningful).

    Parameters
    ----------
    model : HubBeamModel
        Nominal one-mode design model.
    controller : ControlledLagrangian
        Controller designed on ``model``.
    name : str
        Perturbed parameter (:data:`microbeam.params.PARAMETER_NAMES`).
    delta : float
        Relative change [-].

    Returns
    -------
    UndampedLineMode
        Residual and frequency at ``delta``.
    """
    if not isinstance(controller, ControlledLagrangian):
        raise ParameterError(
            f"undamped_line_residual needs a ControlledLagrangian, got {type(controller).__name__}; "
            f"the line s = 0 is defined by the gains of eqs. (10) and (20)."
        )
    if model.n_modes != 1:
        raise ParameterError(
            f"undamped_line_residual is derived for the one-mode plant of eq. (4), but the model "
            f"has n_modes = {model.n_modes}; pass the one-mode design model."
        )
    _check_param(name, model)
    m0, g = model.mass_matrix, controller.gains_si
    alpha = m0[0, 1] * g.a1 + m0[1, 1] * g.a2
    kappa = alpha * model.K1 / controller.D
    c = controller.c
    p = perturbed_plant(model, name, float(delta), 1).model
    mp = p.mass_matrix
    flex = mp[0, 0] + mp[0, 1] * c
    hub = mp[0, 1] + mp[1, 1] * c
    res = (p.K1 * hub - kappa * flex) / (model.K1 * (abs(m0[0, 1]) + m0[1, 1] * abs(c)))
    w2 = p.K1 / flex
    return UndampedLineMode(delta=float(delta), residual=float(res),
                            frequency_rad_s=math.sqrt(w2) if w2 > 0 else float("nan"))


def undamped_line_deltas(
    model: HubBeamModel,
    controller: ControlledLagrangian,
    name: str,
    *,
    delta_range: tuple[float, float] = (-0.5, 0.5),
    n_grid: int = 201,
    xtol: float = 1e-12,
) -> list[UndampedLineMode]:
    """All perturbations in a range at which the eps/omega-independent oscillation exists.

    The roots of :func:`undamped_line_residual`, bracketed on a grid and refined with
    Brent's method. For the controlled Lagrangian on the one-mode plant the critical
    perturbations of :func:`critical_perturbations` are among these roots (checked in
    the tests for several gains), which is why they do not depend on epsbar and
    omegabar, as the paper states after eq. (34).

    Parameters
    ----------
    model : HubBeamModel
        Nominal one-mode design model.
    controller : ControlledLagrangian
        Controller designed on ``model``.
    name : str
        Perturbed parameter.
    delta_range : tuple of float
        ``(lo, hi)`` with ``-1 < lo < hi``.
    n_grid : int
        Bracketing grid points (>= 5).
    xtol : float
        Absolute tolerance on delta.

    Returns
    -------
    list of UndampedLineMode
        The roots with real frequency, in increasing delta.
    """
    lo, hi = (float(x) for x in delta_range)
    if not (-1 < lo < hi and math.isfinite(hi)):
        raise ParameterError(
            f"delta_range = {delta_range!r} must satisfy -1 < lo < hi (relative changes); "
            f"e.g. (-0.5, 0.5)."
        )
    if n_grid < 5:
        raise ParameterError(f"n_grid = {n_grid!r} must be >= 5; use e.g. 201.")
    grid = np.linspace(lo, hi, int(n_grid))
    f = np.array([undamped_line_residual(model, controller, name, d).residual for d in grid])
    out = []
    for i in range(grid.size - 1):
        if f[i] == 0.0 or f[i] * f[i + 1] < 0:
            root = grid[i] if f[i] == 0.0 else brentq(
                lambda d: undamped_line_residual(model, controller, name, d).residual,
                grid[i], grid[i + 1], xtol=xtol, rtol=4 * np.finfo(float).eps)
            mode = undamped_line_residual(model, controller, name, float(root))
            if math.isfinite(mode.frequency_rad_s):
                out.append(mode)
    return out
