"""Why the critical perturbation does not depend on epsbar and omegabar (eqs. 11, 12, 14, 20).

On the line ``s = q_theta - c q_f = 0`` neither the potential-shaping term (eq. 20) nor the
damping injection (eq. 14) acts, because ``W-hat`` (eq. 12) is parallel to ``(-c, 1)``.
A perturbed plant that admits a harmonic motion along that line has an undamped pair of
eigenvalues whatever eps and omega are: the Hopf point of the critical-perturbation
search, which therefore depends on abar and the plant only (the paper's statement after
eq. 34). :func:`undamped_line_deltas` finds these points directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from microbeam.control.gains import require_one_mode
from microbeam.control.lagrangian import ControlledLagrangian
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, check_uncertain_parameter
from microbeam.robustness.ranges import check_delta_range
from microbeam.roots import brentq

__all__ = ["UndampedLineMode", "undamped_line_deltas", "undamped_line_residual"]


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


@filldoc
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

    {section_cl_param}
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
    require_one_mode(model, "undamped_line_residual")
    check_uncertain_parameter(name, model)
    m0, g = model.mass_matrix, controller.gains_si
    alpha = m0[0, 1] * g.a1 + m0[1, 1] * g.a2
    kappa = alpha * model.K1 / controller.D
    c = controller.c
    p = Plant.from_model(model, 1).with_changes({name: float(delta)}).model
    mp = p.mass_matrix
    flex = mp[0, 0] + mp[0, 1] * c
    hub = mp[0, 1] + mp[1, 1] * c
    res = (p.K1 * hub - kappa * flex) / (model.K1 * (abs(m0[0, 1]) + m0[1, 1] * abs(c)))
    w2 = p.K1 / flex
    return UndampedLineMode(delta=float(delta), residual=float(res),
                            frequency_rad_s=math.sqrt(w2) if w2 > 0 else float("nan"))


@filldoc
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

    {section_cl_param}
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
    lo, hi = check_delta_range(delta_range, around_zero=False)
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
