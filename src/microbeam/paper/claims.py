"""The claims of section 5 of the paper, each with the quantity that tests it (``microbeam.paper.reproduce``).

One function per figure runs its simulations and evaluates its claims; every claim is a dict
``{figure, claim, quantity, value, holds, basis}`` (:func:`claim`, bases in
:data:`microbeam.paper.reproduce.BASES`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from microbeam.closed_loop import linearize
from microbeam.control.gains import Gains
from microbeam.control.lagrangian import ControlledLagrangian, design_controlled_lagrangian
from microbeam.docstrings import filldoc
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.paper.measures import energy_drift, envelope_rate, two_frequency_fit
from microbeam.robustness.calibration import critical_lower_length
from microbeam.robustness.critical import critical_perturbations
from microbeam.simulate import simulate

__all__ = ["claim", "figure2_run", "figure3_run", "figure4_claims", "figure4_run"]


def claim(figure: str, text: str, quantity: str, value, holds: bool, basis: str = "independent") -> dict:
    """One claim: ``{figure, claim, quantity, value, holds, basis}``.

    Parameters
    ----------
    figure : str
        ``"2"``, ``"3"`` or ``"4"``.
    text : str
        The claim.
    quantity : str
        What tests it.
    value : object
        Its value in this run (JSON-able).
    holds : bool
        Whether this run shows it.
    basis : str
        A key of :data:`microbeam.paper.reproduce.BASES`.

    Returns
    -------
    dict
        The claim.
    """
    return {"figure": figure, "claim": text, "quantity": quantity, "value": value, "holds": bool(holds),
            "basis": basis}


@filldoc
def figure2_run(model, plant, x0, gains, s) -> tuple[xr.Dataset, list[dict]]:
    """Figure 2 (no damping injection) and its claims: constant energy, a centre, the phase plane.

    Parameters
    ----------
    {model_figure}
    {plant_figure}
    {x0_figure}
    gains : Gains
        The gains; Figure 2 uses them with omegabar = 0.
    {settings_figure}

    Returns
    -------
    tuple
        The dataset and the claims.
    """
    c2 = design_controlled_lagrangian(model, gains.replace(omegabar=0.0))
    ds = simulate(plant, c2, x0, s.t_fig2, options=s.options, n_save=s.n_save)
    e = ds.energy.values
    drift = energy_drift(e)
    centre = float(np.max(np.abs(linearize(plant, c2).eigenvalues.real)) / model.omega1)
    w_lin = np.sort(np.abs(linearize(plant, c2).eigenvalues.imag))[::2]  # the centre's two frequencies
    fit = two_frequency_fit(ds, w_lin)
    shift = float(np.max(np.abs(np.array(fit.frequencies_rad_s) / w_lin - 1)))
    band = {"energy_drift": drift, "fitted_rad_s": list(fit.frequencies_rad_s),
            "linearised_rad_s": [float(w) for w in w_lin], "amplitudes_m": list(fit.amplitudes_m),
            "amplitude_ratio": fit.amplitude_ratio, "residual_two_frequencies": fit.residual,
            "residual_one_frequency": fit.residual_one_frequency}
    return ds, [
        claim("2", "total energy of the closed loop remains constant (Fig. 2c)",
               "max |E-hat(t) - E-hat(0)| / E-hat(0)", drift, drift < 1e-6),
        claim("2", "the matched equilibrium is a centre (undamped)",
               "max |Re(lambda)| / omega_1 of the linearised loop", centre, centre < 1e-9, "by-construction"),
        claim("2", "the phase plane of q_f (Fig. 2d) is a band of nested ellipses: the trajectory stays "
                    "on the invariant set E-hat = E-hat(0) and q_f is a two-frequency motion at the two "
                    "frequencies of the undamped loop (not a closed orbit)",
               "E-hat drift; two-sinusoid fit of q_f(t): frequencies vs the linearised ones, amplitude "
               "ratio, relative residuals of the two- and the one-frequency fit", band,
               drift < 1e-6 and fit.residual < 1e-2 and shift < 1e-2 and fit.amplitude_ratio > 1e-2
               and fit.residual_one_frequency > 10 * fit.residual),
    ]


@filldoc
def figure3_run(plant, x0, ctrl, s) -> tuple[xr.Dataset, list[dict]]:
    """Figure 3 (damping injected) and its claims: decay of vibration and energy, a stable focus.

    Parameters
    ----------
    {plant_figure}
    {x0_figure}
    ctrl : ControlledLagrangian
        The controller.
    {settings_figure}

    Returns
    -------
    tuple
        The dataset and the claims.
    """
    ds = simulate(plant, ctrl, x0, s.t_fig3, options=s.options, n_save=s.n_save)
    e3 = ds.energy.values
    decay = float(e3[-1] / e3[0])
    rise = float(np.max(np.diff(e3)) / e3[0])
    q3 = np.abs(ds.q_f.isel(mode=0).values)
    qfin = float(q3[-(q3.size // 10):].max() / s.q_f0)
    th = np.abs(ds.q_theta.values)
    th_ratio = float(th[-1] / th.max())
    ev3 = linearize(plant, ctrl).eigenvalues
    slow = ev3[np.argmax(ev3.real)]
    focus = bool(np.all(ev3.real < 0) and abs(slow.imag) > 0)
    return ds, [
        claim("3", "beam vibration decays toward zero (Fig. 3a)",
               "peak |q_f| over the last tenth / q_f(0)", qfin, qfin < 1e-2),
        claim("3", "the total energy of the closed loop decays toward zero (Fig. 3c)",
               "E-hat(t_end) / E-hat(0) (decay factor)", decay, decay < 1e-3),
        claim("3", "the energy never increases, dE-hat/dt = -omega (W-hat^T qdot)^2 <= 0 (eq. 16)",
               "max_k (E-hat(t_k+1) - E-hat(t_k)) / E-hat(0)", rise, rise <= 1e-9),
        claim("3", "the hub angle is regulated (Fig. 3b)",
               "|q_theta(t_end)| / max |q_theta|", th_ratio, th_ratio < 1e-2),
        claim("3", "the equilibrium becomes a stable focus after damping injection",
               "slowest eigenvalue of the linearised loop [1/s]",
               {"real": float(slow.real), "imag": float(slow.imag)}, focus),
    ]


@filldoc
def figure4_run(model, plant, x0, ctrl, dl, s) -> tuple[xr.Dataset, str, dict]:
    """One row of Figure 4: the plant's length changed by ``dl``, the gains fixed.

    Parameters
    ----------
    {model_figure}
    {plant_figure}
    {x0_figure}
    ctrl : ControlledLagrangian
        The controller (designed on the nominal model).
    dl : float
        The relative length error l~ (-0.06, -0.07 or -0.09).
    {settings_figure}

    Returns
    -------
    tuple
        The dataset, the row label and the claim.
    """
    expected = {-0.06: "asymptotically stable", -0.07: "stable", -0.09: "unstable"}[dl]
    p4 = plant.perturbed("length", dl)
    ds = simulate(p4, ctrl, x0, s.t_fig4, options=s.options, n_save=s.n_save)
    rate = envelope_rate(ds, max_amplitude=0.3 * model.device.thickness)
    lin = linearize(p4, ctrl).max_real
    want_growth = expected == "unstable"
    row = claim("4", f"l~ = {dl:+.2f}: {expected}",
                "growth rate of the q_f envelope from the nonlinear run [1/s] "
                "(linearised max Re(lambda) beside it)",
                {"nonlinear": rate, "linearised": lin},
                (rate > 0 and lin > 0) if want_growth else (rate < 0 and lin < 0), "calibrated")
    label = f"$\\tilde l$ = {dl:+.2f} ({expected}; rate {rate:+.0f} 1/s)"
    return ds, label, row


def figure4_claims(model: HubBeamModel, ctrl: ControlledLagrangian, gains: Gains, *,
                   plant: Plant | None = None) -> list[dict]:
    """The robustness claims of Figure 4: the critical l~, its independence of eps and omega, eq. (34).

    Parameters
    ----------
    model : HubBeamModel
        The design model.
    ctrl : ControlledLagrangian
        The controller.
    gains : Gains
        Its gains.
    plant : Plant, optional
        The nominal plant the claims are judged on (default: the design model).

    Returns
    -------
    list of dict
        The claims.
    """
    crit = critical_perturbations(model, ctrl, "length", delta_range=(-0.3, 0.3), n_grid=121, plant=plant)
    lower = crit.lower.delta if crit.lower else None
    variants = [(0.1, 0.05), (10.0, 0.05), (0.1, 2.0), (10.0, 2.0)]
    crits = [critical_lower_length(gains.replace(epsbar=eb, omegabar=ob), model, plant=plant)
             for eb, ob in variants]
    spread = float(np.nanmax(np.abs(np.array(crits) - lower))) if lower is not None else float("nan")
    agreement = crit.agreement()
    return [
        claim("4",
               "stable for l~ beyond -0.07, unstable below -0.08: the critical l~ lies in (-0.08, -0.07)",
               "critical relative length error (eigenvalues, Brent to 1e-6)",
               {"critical": lower, "crossing": crit.lower.crossing if crit.lower else None,
                "frequency_rad_s": crit.lower.frequency_rad_s if crit.lower else None},
               lower is not None and -0.08 < lower < -0.07, "calibrated"),
        claim("4", "eps and omega do not contribute to robust stability (section 4)",
               "max |critical l~(epsbar, omegabar) - critical l~(default)| over epsbar in {0.1, 10}, "
               "omegabar in {0.05, 2}", spread, spread < 1e-4),
        claim("4", "eq. (34): positive definiteness of the mapped Hessian decides robust stability",
               "grid points in l~ in [-0.3, 0.3] where eq. (34) says stable but the eigenvalues say unstable",
               agreement, agreement["paper_fails"] == 0),
    ]
