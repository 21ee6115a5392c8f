"""Gains of the N-mode controlled Lagrangian (docs/nmode.md) in normalised and SI form.

For the N-mode model of eq. (4), ``M = [[M_ff, m], [m^T, m_theta]]``, the shaped inverse mass
matrices that solve the potential matching condition (eq. 9) with the package's dense quartic
coupling form a three-parameter family (docs/nmode.md, Theorem 2):

    M-hat^-1 = [[kappa M_ff^-1 - sigma u u^T, sigma u], [sigma u^T, beta]],   u = M_ff^-1 m,

which generalises eq. (10). With ``rho = m^T u`` and ``delta = m_theta - rho`` (the Schur
complement, ``1 / (M^-1)_theta,theta``) the normalised gains are

    kappa = kappabar,  sigma = -sigmabar / delta,  beta = betabar / delta,
    eps = epsbar m_theta omega_1^2,  omega = omegabar m_theta omega_1,

so ``(kappabar, sigmabar, betabar) = (1, 1, 1)`` gives ``M-hat = M`` (the law is then a hub PD),
as ``abar = (1, 1, 1)`` does for eq. (10). For N = 1 they are the paper's gains:
``kappabar = D = a1 m11 + a2 m12``, ``sigmabar = abar2``, ``betabar = abar3``
(:meth:`NModeGains.from_paper`). Every gain may be an array (a batch).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from microbeam.batch import Batched, bordered, column, scalar_or_array
from microbeam.control.gains import Gains, check_damping_gain, check_gain, require_one_mode
from microbeam.docstrings import filldoc
from microbeam.model.assembly import HubBeamModel

__all__ = [
    "NMODE_GAIN_NAMES",
    "CouplingConstants",
    "NModeGains",
    "NModeGainsSI",
    "ShapingConstants",
    "coupling_constants",
    "shaped_inverse_mass",
    "shaped_mass",
    "shaping_constants",
]

#: Names of the normalised N-mode gains, in the order of a gain vector.
NMODE_GAIN_NAMES: tuple[str, ...] = ("kappabar", "sigmabar", "betabar", "epsbar", "omegabar")


@dataclass(frozen=True, eq=False)
class CouplingConstants:
    """The constants of the mass matrix that the N-mode design uses (arrays for a batch).

    Attributes
    ----------
    m : numpy.ndarray
        ``(..., N)`` hub-beam coupling column of M [kg m].
    m_theta : float or numpy.ndarray
        ``M_theta,theta`` [kg m^2].
    u : numpy.ndarray
        ``(..., N)`` ``M_ff^-1 m`` [m].
    rho : float or numpy.ndarray
        ``m^T M_ff^-1 m`` [kg m^2].
    delta : float or numpy.ndarray
        ``m_theta - rho = 1 / (M^-1)_theta,theta`` [kg m^2].
    """

    m: np.ndarray
    m_theta: Any
    u: np.ndarray
    rho: Any
    delta: Any


def coupling_constants(model: HubBeamModel) -> CouplingConstants:
    """``m``, ``m_theta``, ``u = M_ff^-1 m``, ``rho = m^T u``, ``delta = m_theta - rho`` of eq. (4).

    Parameters
    ----------
    model : HubBeamModel
        Design model with N >= 1 modes (a batch broadcasts).

    Returns
    -------
    CouplingConstants
        The constants (arrays over the batch).
    """
    mm = model.mass_matrix
    m = mm[..., :-1, -1]
    u = np.linalg.solve(mm[..., :-1, :-1], m[..., None])[..., 0]
    rho = np.sum(m * u, axis=-1)
    return CouplingConstants(
        m=m,
        m_theta=scalar_or_array(mm[..., -1, -1]),
        u=u,
        rho=scalar_or_array(rho),
        delta=scalar_or_array(mm[..., -1, -1] - rho),
    )


@dataclass(frozen=True)
class NModeGainsSI(Batched):
    """The N-mode gains in SI units (docs/nmode.md).

    Attributes
    ----------
    kappa : float
        Scale of ``(M-hat^-1)_ff`` relative to ``M_ff^-1`` [-] (``A_ff = kappa I``).
    sigma : float
        Coefficient of ``u u^T`` in ``M-hat^-1`` [1/(kg m^2)].
    beta : float
        ``(M-hat^-1)_theta,theta`` [1/(kg m^2)].
    eps : float
        Potential-shaping gain of ``F(s) = eps s^2 / 2`` (eq. 20) [N m / rad^2].
    omega : float
        Damping-injection gain (eq. 14) [N m s / rad].
    """

    kappa: Any
    sigma: Any
    beta: Any
    eps: Any
    omega: Any

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the SI gains."""
        return {
            "kappa": self.kappa,
            "sigma": self.sigma,
            "beta": self.beta,
            "eps": self.eps,
            "omega": self.omega,
        }


@dataclass(frozen=True)
class NModeGains(Batched):
    """Normalised gains of the N-mode controlled Lagrangian (see the module docstring).

    Parameters
    ----------
    kappabar : float
        kappa [-]; ``A_ff = M_ff (M-hat^-1)_ff + m (M-hat^-1)_theta,f = kappa I``.
    sigmabar : float
        ``-sigma delta`` [-].
    betabar : float
        ``beta delta`` [-].
    epsbar : float
        eps / (m_theta omega_1^2) [-] (eq. 20).
    omegabar : float
        omega / (m_theta omega_1) [-] (eq. 14); 0 means no damping injection.
    """

    kappabar: Any = 1.0
    sigmabar: Any = 1.0
    betabar: Any = 1.0
    epsbar: Any = 1.0
    omegabar: Any = 0.0

    def __post_init__(self) -> None:
        for name in NMODE_GAIN_NAMES[:-1]:
            object.__setattr__(self, name, check_gain(name, getattr(self, name)))
        object.__setattr__(self, "omegabar", check_damping_gain(self.omegabar))

    def to_si(self, model: HubBeamModel) -> NModeGainsSI:
        """Convert to SI on a design model (the normalisation of the module docstring).

        Parameters
        ----------
        model : HubBeamModel
            The design model (any N >= 1), or a batch of them.

        Returns
        -------
        NModeGainsSI
            The SI gains (arrays for a batch).
        """
        cc = coupling_constants(model)
        w1 = model.omega1
        return NModeGainsSI(
            kappa=scalar_or_array(np.asarray(self.kappabar, dtype=float) + 0.0 * np.asarray(cc.delta)),
            sigma=scalar_or_array(-self.sigmabar / cc.delta),
            beta=scalar_or_array(self.betabar / cc.delta),
            eps=scalar_or_array(self.epsbar * cc.m_theta * w1**2),
            omega=scalar_or_array(self.omegabar * cc.m_theta * w1),
        )

    @classmethod
    def from_paper(cls, model: HubBeamModel, gains: Gains) -> NModeGains:
        """The N-mode gains of the paper's one-mode design (eq. 10): the same control law.

        ``kappabar = (abar1 m11 m22 - abar2 m12^2) / det M = D``, ``sigmabar = abar2``,
        ``betabar = abar3``; epsbar and omegabar are the same (docs/nmode.md, section 5).

        Parameters
        ----------
        model : HubBeamModel
            The one-mode design model.
        gains : Gains
            The paper's normalised gains.

        Returns
        -------
        NModeGains
            The equivalent N-mode gains.
        """
        require_one_mode(model, "NModeGains.from_paper")
        m = model.mass_matrix
        det = m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] ** 2
        a1, a2, a3 = gains.abar
        kappa = (a1 * m[..., 0, 0] * m[..., 1, 1] - a2 * m[..., 0, 1] ** 2) / det
        return cls(
            kappabar=scalar_or_array(kappa),
            sigmabar=a2,
            betabar=a3,
            epsbar=gains.epsbar,
            omegabar=gains.omegabar,
        )

    def plant_form(self, model: HubBeamModel) -> dict[str, Any]:
        """The four gains that the law depends on (docs/nmode.md, section 6), normalised.

        ``tau = -k_g u^T g_f - k_s s - d_s s'`` with ``s = theta - theta_d - eta m^T q_f``:
        ``etabar = eta delta = (betabar - sigmabar) / kappabar``, ``k_g = 1 - sigmabar /
        kappabar``, ``ksbar = gammabar epsbar``, ``dsbar = omegabar / gammabar`` with
        ``gammabar = betabar + sigmabar etabar rho / delta`` (= gamma of docs/nmode.md).

        Parameters
        ----------
        model : HubBeamModel
            The design model.

        Returns
        -------
        dict
            ``etabar``, ``k_g``, ``ksbar``, ``dsbar``, ``gammabar`` (arrays for a batch).
        """
        cc = coupling_constants(model)
        with np.errstate(divide="ignore", invalid="ignore"):
            etabar = (self.betabar - self.sigmabar) / self.kappabar
            gammabar = self.betabar + self.sigmabar * etabar * cc.rho / cc.delta
            return {
                "etabar": scalar_or_array(etabar),
                "k_g": scalar_or_array(1.0 - self.sigmabar / self.kappabar),
                "ksbar": scalar_or_array(gammabar * self.epsbar),
                "dsbar": scalar_or_array(self.omegabar / gammabar),
                "gammabar": scalar_or_array(gammabar),
            }

    def replace(self, **changes: Any) -> NModeGains:
        """Copy with some gains changed (validated again).

        Parameters
        ----------
        **changes
            Any of :data:`NMODE_GAIN_NAMES`.

        Returns
        -------
        NModeGains
            The new gains.
        """
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the normalised gains (lists for a batch)."""
        return {
            name: (v.tolist() if isinstance(v, np.ndarray) else v)
            for name, v in ((n, getattr(self, n)) for n in NMODE_GAIN_NAMES)
        }

    def __str__(self) -> str:
        def fmt(x: Any) -> str:
            return f"{x:g}" if isinstance(x, float) else np.array2string(np.asarray(x), precision=6)

        return ", ".join(f"{n}={fmt(getattr(self, n))}" for n in NMODE_GAIN_NAMES)


@dataclass(frozen=True, eq=False)
class ShapingConstants:
    """Constants of an N-mode design (docs/nmode.md, section 4; arrays for a batch).

    Attributes
    ----------
    eta : float or numpy.ndarray
        ``(sigma + beta) / kappa`` [1/(kg m^2)]; ``s = theta - theta_d - eta m^T q_f``.
    Delta : float or numpy.ndarray
        ``kappa beta - sigma (sigma + beta) rho`` [1/(kg m^2)].
    gamma : float or numpy.ndarray
        ``delta Delta / kappa`` [-].
    k_g : float or numpy.ndarray
        ``1 + sigma delta / kappa`` [-], the gain of the root-moment feedback.
    """

    eta: Any
    Delta: Any
    gamma: Any
    k_g: Any


@filldoc
def shaping_constants(model: HubBeamModel, si: NModeGainsSI) -> ShapingConstants:
    """``eta``, ``Delta``, ``gamma`` and ``k_g`` of the N-mode law (docs/nmode.md, section 4).

    {section_model_si_nmode}

    Returns
    -------
    ShapingConstants
        The constants (NaN/inf where kappa = 0).
    """
    cc = coupling_constants(model)
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = (si.sigma + si.beta) / si.kappa
        big_delta = si.kappa * si.beta - si.sigma * (si.sigma + si.beta) * cc.rho
        return ShapingConstants(
            eta=scalar_or_array(eta),
            Delta=scalar_or_array(big_delta),
            gamma=scalar_or_array(cc.delta * big_delta / si.kappa),
            k_g=scalar_or_array(1.0 + si.sigma * cc.delta / si.kappa),
        )


@filldoc
def shaped_inverse_mass(model: HubBeamModel, si: NModeGainsSI) -> np.ndarray:
    """``M-hat^-1 = [[kappa M_ff^-1 - sigma u u^T, sigma u], [sigma u^T, beta]]`` (eq. 10, N modes).

    {section_model_si_nmode}

    Returns
    -------
    numpy.ndarray
        ``(..., N+1, N+1)`` [1/kg, 1/(kg m), 1/(kg m^2)].
    """
    cc = coupling_constants(model)
    mff_inv = np.linalg.inv(model.mass_matrix[..., :-1, :-1])
    sig = column(si.sigma)
    bff = column(si.kappa)[..., None] * mff_inv - sig[..., None] * cc.u[..., :, None] * cc.u[..., None, :]
    return bordered(bff, sig * cc.u, si.beta)


@filldoc
def shaped_mass(model: HubBeamModel, si: NModeGainsSI) -> np.ndarray:
    """The shaped mass matrix in closed form (docs/nmode.md, eq. N3) [kg, kg m, kg m^2].

    ``M-hat = [[(M_ff + sigma (sigma + beta) / Delta m m^T) / kappa, -(sigma / Delta) m],
    [-(sigma / Delta) m^T, (kappa - sigma rho) / Delta]]``, the inverse of
    :func:`shaped_inverse_mass`.

    {section_model_si_nmode}

    Returns
    -------
    numpy.ndarray
        ``(..., N+1, N+1)``.
    """
    cc = coupling_constants(model)
    D = column(shaping_constants(model, si).Delta)
    k, sig = column(si.kappa), column(si.sigma)
    mmt = cc.m[..., :, None] * cc.m[..., None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        ff = (model.mass_matrix[..., :-1, :-1] + (sig * (sig + column(si.beta)) / D)[..., None] * mmt) / k[
            ..., None
        ]
        off = -(sig / D) * cc.m
        corner = ((k - sig * column(cc.rho)) / D)[..., 0]
    return bordered(ff, off, corner)
