"""Stability certificate of the N-mode controlled Lagrangian (eqs. 16, 21-26 for N modes; docs/nmode.md).

The shaped energy ``E-hat = 1/2 qdot^T M-hat qdot + U_f / kappa + eps s^2 / 2`` is the Lyapunov
function. Its Hessian at the equilibrium is ``blockdiag(H_U, M-hat)`` with

    H_U = [[K / kappa + eps c c^T, -eps c], [-eps c^T, eps]],   c = eta m      (eq. 21, N modes),

and it is positive definite iff (docs/nmode.md, Theorem 3; eq. 26 for N modes)

    eps > 0,   kappa > 0,   beta > 0,   Delta = kappa beta - sigma (sigma + beta) rho > 0

(for K > 0); in normalised gains ``epsbar, kappabar, betabar, gammabar > 0``. With the quartic
kept, ``Hess U-hat(q)`` is positive definite iff in addition ``K + 12 Q(q_f, q_f) > 0``: for the
package's stretching quartic (``Q(q, q) >= 0``) that holds for every ``q_f``.
:func:`check_nmode_gains` returns the same :class:`~microbeam.control.GainCheck` as
:func:`~microbeam.control.check_gains` does for the one-mode design.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from microbeam.batch import scalar_or_array
from microbeam.control.certificate import GainCheck, conditions_from_values, hessian_eigenvalues
from microbeam.control.nmode.gainset import (
    NModeGains,
    NModeGainsSI,
    coupling_constants,
    shaped_mass,
    shaping_constants,
)
from microbeam.docstrings import filldoc
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel, generalized_eigvalsh
from microbeam.scaling import Scales

__all__ = [
    "NMODE_CONDITIONS",
    "check_nmode_gains",
    "nmode_condition_values",
    "nmode_convex_interval",
    "nmode_shaped_hessian",
]

#: The N-mode conditions (eq. 26 for N modes): name -> (equation, expression, unit, hint).
NMODE_CONDITIONS: dict[str, tuple[str, str, str, str]] = {
    "nmode_eps": ("(26), N modes", "eps > 0", "N m/rad^2", "choose epsbar > 0"),
    "nmode_kappa": ("(26), N modes", "kappa > 0", "1", "choose kappabar > 0"),
    "nmode_beta": ("(26), N modes", "beta > 0", "1/(kg m^2)", "choose betabar > 0"),
    "nmode_Delta": (
        "(26), N modes",
        "Delta = kappa beta - sigma (sigma + beta) rho > 0",
        "1/(kg m^2)",
        "make gammabar = betabar + sigmabar (betabar - sigmabar) rho / (delta kappabar) > 0, "
        "e.g. increase betabar",
    ),
}


@filldoc
def nmode_condition_values(model: HubBeamModel, si: NModeGainsSI) -> dict[str, Any]:
    """Left-hand sides of the N-mode conditions (eq. 26 for N modes) in SI; each must be > 0.

    {section_model_si_nmode}

    Returns
    -------
    dict
        :data:`NMODE_CONDITIONS` name -> value (float or array over the batch).
    """
    big_delta = shaping_constants(model, si).Delta
    values = {"nmode_eps": si.eps, "nmode_kappa": si.kappa, "nmode_beta": si.beta, "nmode_Delta": big_delta}
    shape = np.broadcast_shapes(model.batch_shape, *(np.shape(v) for v in values.values()))
    return {k: scalar_or_array(np.broadcast_to(v, shape)) for k, v in values.items()}


def nmode_shaped_hessian(model: HubBeamModel, gains: NModeGains, q_f: Any = None) -> np.ndarray:
    """Hessian of the shaped energy (eq. 21 for N modes) at deflection ``q_f`` [SI].

    Rows/columns are ``(q_1..q_N, q_theta, qdot_1..qdot_N, qdot_theta)``; the quartic term
    ``12 Q(q_f, q_f)`` of the elastic Hessian is kept.

    Parameters
    ----------
    model : HubBeamModel
        Design model (a batch broadcasts).
    gains : NModeGains
        Normalised gains.
    q_f : array_like, optional
        ``(..., N)`` modal deflections [m]; default 0 (the equilibrium).

    Returns
    -------
    numpy.ndarray
        ``(..., 2(N+1), 2(N+1))``.
    """
    si = gains.to_si(model)
    cc, sh = coupling_constants(model), shaping_constants(model, si)
    n, N = model.n_dof, model.n_modes
    h = model.stiffness
    if q_f is not None:
        qf = np.asarray(q_f, dtype=float)
        h = h + 3.0 * np.einsum("...rstu,...t,...u->...rs", model.cubic_coefficients, qf, qf)
    eps = np.asarray(si.eps, dtype=float)
    c = np.asarray(sh.eta, dtype=float)[..., None] * cc.m
    with np.errstate(divide="ignore", invalid="ignore"):
        hff = (
            h / np.asarray(si.kappa, dtype=float)[..., None, None]
            + eps[..., None, None] * c[..., :, None] * c[..., None, :]
        )
    mh = shaped_mass(model, si)
    shape = np.broadcast_shapes(hff.shape[:-2], mh.shape[:-2], eps.shape)
    out = np.zeros((*shape, 2 * n, 2 * n))
    out[..., :N, :N] = hff
    out[..., :N, N] = out[..., N, :N] = -eps[..., None] * c
    out[..., N, N] = eps
    out[..., n:, n:] = mh
    return out


def nmode_convex_interval(model: HubBeamModel, gains: NModeGains) -> tuple[Any, Any]:
    """Interval of the first modal coordinate on which U-hat stays strictly convex [m].

    Along ``q_f = t e_1`` the potential block is positive definite iff ``eps > 0``,
    ``kappa > 0`` and ``K + 12 t^2 Q(e_1, e_1) > 0``; for N = 1 this is the interval of
    :func:`~microbeam.control.certificate.convex_interval`.

    Parameters
    ----------
    model : HubBeamModel
        Design model (one model, not a batch).
    gains : NModeGains
        Normalised gains (one design).

    Returns
    -------
    tuple of float
        ``(lo, hi)``; ``(-inf, inf)`` for a hardening quartic, ``(0.0, 0.0)`` if U-hat is not
        convex at the equilibrium.
    """
    si = gains.to_si(model)
    if not (np.all(np.asarray(si.eps) > 0) and np.all(np.asarray(si.kappa) > 0)):
        return 0.0, 0.0
    x = 3.0 * model.cubic_coefficients[..., 0, 0, :, :]
    lam = float(np.max(generalized_eigvalsh(-x, model.stiffness)))
    hi = math.inf if lam <= 0 else 1.0 / math.sqrt(lam)
    return -hi, hi


def check_nmode_gains(model: HubBeamModel, gains: NModeGains) -> GainCheck:
    """Evaluate the N-mode stability conditions (eqs. 21-26 for N modes) with values and margins.

    Parameters
    ----------
    model : HubBeamModel
        Design model (any N; a batch broadcasts with the gains).
    gains : NModeGains
        Normalised gains (possibly a batch).

    Returns
    -------
    GainCheck
        Conditions (margins relative to the reference design kappabar = sigmabar = betabar =
        epsbar = 1, i.e. M-hat = M), the Hessian at the equilibrium and its eigenvalues (SI and
        nondimensional), the convexity interval along the first mode (single designs only;
        ``(nan, nan)`` for a batch), and ``positive_stiffness`` (K > 0).

    Raises
    ------
    ParameterError
        If ``model``/``gains`` have the wrong type, or a single design model has K not
        positive definite (the conditions do not apply).
    """
    if not isinstance(model, HubBeamModel):
        raise ParameterError(f"check_nmode_gains needs a HubBeamModel, got {type(model).__name__}.")
    if not isinstance(gains, NModeGains):
        raise ParameterError(
            f"gains must be a microbeam.control.NModeGains, got {type(gains).__name__}; for the one-mode "
            f"design use check_gains(model, Gains(...))."
        )
    k_min = np.linalg.eigvalsh(model.stiffness)[..., 0]
    if not model.batch_shape and k_min <= 0:
        raise ParameterError(
            f"The design model's stiffness K has smallest eigenvalue {k_min:.4g} N/m <= 0: the N-mode "
            f"conditions need K > 0; check the device, theory and length scale."
        )
    conds = conditions_from_values(
        NMODE_CONDITIONS,
        nmode_condition_values(model, gains.to_si(model)),
        nmode_condition_values(model, NModeGains().to_si(model)),
    )
    hess = nmode_shaped_hessian(model, gains)
    ev, ev_scaled = hessian_eigenvalues(hess, Scales.from_model(model).hessian_scaling(model))
    single = not np.shape(hess)[:-2]
    interval = nmode_convex_interval(model, gains) if single else (math.nan, math.nan)
    k_ok = np.asarray(k_min) > 0
    return GainCheck(
        gains=gains,
        conditions=tuple(conds),
        hessian=hess,
        hessian_eigenvalues=ev,
        hessian_eigenvalues_scaled=ev_scaled,
        convex_interval=interval,
        positive_stiffness=bool(k_ok) if k_ok.ndim == 0 else k_ok,
    )
