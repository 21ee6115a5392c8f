"""Model and design commands of the ``microbeam`` CLI: ``model`` (eqs. 1-4) and ``design`` (eqs. 21-26)."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from microbeam.cli.common import (
    CliExitError,
    ConfigOpt,
    DesignNonlinearityOpt,
    FigureOpt,
    JsonOpt,
    KineticsOpt,
    LengthScaleOpt,
    ModesOpt,
    NonlinearityOpt,
    console,
    fmt,
    matrix_table,
    output_figure,
    output_file,
    plant_modes,
    print_json,
    say,
    scenario_model,
    table,
    working,
    write_figure,
    wrote,
)
from microbeam.cli.gains_input import (
    AOpt,
    EpsOpt,
    GainsFileOpt,
    OmegaOpt,
    SiOpt,
    design_inputs_from_cli,
    design_label,
    design_law,
)

__all__ = ["design_cmd", "model_cmd"]

#: Mode counts from which assembling the model takes long enough to show a progress bar.
_SLOW_MODES = 12


def model_cmd(
    config: ConfigOpt = None,
    modes: ModesOpt = None,
    theory: Annotated[str | None, typer.Option("--theory", help="paper, classical, couple-stress, "
                                                               "strain-gradient.")] = None,
    length_scale: LengthScaleOpt = None,
    kinetics: KineticsOpt = None,
    nonlinearity: NonlinearityOpt = None,
    hub_rate: Annotated[float | None, typer.Option(
        "--hub-rate", help="Also give the in-plane bending frequencies about steady rotation at this hub "
                           "rate [rad/s], hub driven (frequencies_rotating_rad_s).")] = None,
    as_json: JsonOpt = False,
    mat: Annotated[Path | None, typer.Option("--mat", help="Also write M, K, the quartic tensor and the "
                                             "linearised plant and closed loop (default gains) to a "
                                             "MATLAB .mat file.")] = None,
    plot: FigureOpt = None,
) -> None:
    """Print the Rayleigh-Ritz model (eqs. 1-4): M, K, cubic coefficients, natural frequencies.

    --plot draws the N basis functions along the beam and the frequencies against the hub rate,
    from 0 to --hub-rate (default omega_1).
    """
    output_file(mat, "--mat", (".mat",))
    output_figure(plot)
    if hub_rate == 0.0 and plot is not None:
        raise CliExitError(2, "error: --plot draws the frequencies from 0 to --hub-rate: give a nonzero "
                              "--hub-rate, e.g. --hub-rate 3e4, or leave it out (then up to omega_1).")
    if hub_rate is not None and not math.isfinite(hub_rate):
        raise CliExitError(2, f"error: --hub-rate {hub_rate!r} must be a finite hub rate [rad/s], e.g. "
                              f"--hub-rate 3e4.")
    if hub_rate is not None:
        from microbeam.model.plausibility import check_hub_rate
        from microbeam.model.scenario import load_config

        check_hub_rate(load_config(config).device, hub_rate)
    n = plant_modes(config, modes)
    with working(not as_json and n >= _SLOW_MODES, f"assembling the {n}-mode model"):
        model = scenario_model(config, n, theory, length_scale, kinetics=kinetics, nonlinearity=nonlinearity)
    summary = model.summary(hub_rate)
    if hub_rate is not None and model.kinetics == "paper":
        sys.stderr.write("microbeam: note: --hub-rate has no effect with kinetics 'paper' (eq. 2 has no "
                         "centrifugal stiffening, so the frequencies do not depend on the hub rate); use "
                         "--kinetics conventional or full to see them change.\n")
    fig = None if plot is None else model.plot(hub_rate)  # built before anything is written
    if mat is not None:
        from microbeam.export.doors import write_model_mat

        write_model_mat(mat, model)
        wrote(mat)
    if plot is not None:
        summary["plot"] = write_figure(fig, plot)
    if as_json:
        print_json(summary)
        return
    d = model.device
    say(("Hub-microbeam model", "bold"), f": N = {model.n_modes} mode(s), theory '{model.theory}', "
        f"kinetics '{model.kinetics}', nonlinearity '{model.nonlinearity}', l = {d.length_scale:g} m, "
        f"nu = {d.poisson_ratio:g}")
    console.print(table("Device (SI)", ("parameter", "value", "unit"),
                        ((k, v, d.units()[k]) for k, v in d.to_dict().items())))
    console.print(matrix_table("Mass matrix M (q_1..q_N, q_theta)", model.mass_matrix, "SI"))
    console.print(matrix_table("Linear stiffness K", model.stiffness, "N/m"))
    if model.damped:
        console.print(matrix_table(f"Modal damping D (zeta = {d.damping_ratio:g}, Q = "
                                   f"{1 / (2 * d.damping_ratio):g})", model.damping, "N s/m"))
    else:
        say("Structural damping: none (damping_ratio = 0, the paper's model)")
    if model.n_modes == 1:
        say(f"K1 = {model.K1:.6e} N/m,  K2 = {model.K2:.6e} N/m^3 "
            f"(eq. 4: g_f = K1 q_f - K2 q_f^3; K2 < 0 means hardening)")
    else:
        diag = np.array([model.cubic_coefficients[r, r, r, r] for r in range(model.n_modes)])
        console.print(matrix_table("Cubic coefficients C_rrrr (force = C(q,q,q))", diag, "N/m^3"))
    pairs = zip(model.frequencies_locked, model.frequencies_free_hub, strict=True)
    rows = [(str(r + 1), fmt(a), fmt(a / (2 * math.pi)), fmt(b), fmt(b / (2 * math.pi)))
            for r, (a, b) in enumerate(pairs)]
    console.print(table("Natural frequencies", ("mode", "locked [rad/s]", "locked [Hz]", "free hub [rad/s]",
                                                 "free hub [Hz]"), rows))
    if hub_rate is not None:
        rot = summary["frequencies_rotating_rad_s"]
        console.print(table(f"In-plane bending about steady rotation at {hub_rate:g} rad/s (hub driven, "
                            f"kinetics '{model.kinetics}')", ("mode", "[rad/s]", "[Hz]"),
                            ((str(r + 1), fmt(w), fmt(w / (2 * math.pi))) for r, w in enumerate(rot))))
    for path in (mat, plot):
        if path is not None:
            say(f"wrote {path}")


def design_cmd(
    config: ConfigOpt = None,
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    gains_file: GainsFileOpt = None,
    design_nonlinearity: DesignNonlinearityOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Check controlled-Lagrangian gains (eqs. 21-26; their N-mode form for an N-mode gains file) and print
    the certificate."""
    from microbeam.closed_loop import linearize
    from microbeam.control.certificate import check_gains
    from microbeam.control.nmode.conditions import check_nmode_gains

    model, gains, family = design_inputs_from_cli(config, a, eps, omega, si, gains_file,
                                                  nonlinearity=design_nonlinearity)
    if family == "paper":
        a1, a2, a3 = (float(x) for x in gains.abar)
        if a1 * a3 - a2**2 == 0.0 or a1 == a2 == 0.0:  # eq. (26) needs them; the Hessian divides by them
            raise CliExitError(2, f"error: --a gives abar = ({a1:g}, {a2:g}, {a3:g}), for which a1 a3 "
                                  f"- a2^2 = 0 (or a1 = a2 = 0): the shaped inertia of eq. (10) is singular "
                                  f"and eq. (26) cannot be checked; choose gains with a1 a3 != a2^2, e.g. "
                                  f"--a 1 1.9 4.")
        chk = check_gains(model, gains)
    else:
        chk = check_nmode_gains(model, gains)
    law = design_law(model, gains, check=False)
    lin = linearize(model, law)
    out = chk.to_dict()
    out["gains_si"] = gains.to_si(model).to_dict()
    out["closed_loop_eigenvalues"] = lin.eigenvalues
    from microbeam.control.margins import stability_margins
    from microbeam.model.plant import Plant

    margins = stability_margins(Plant.from_model(model), law)  # at the plant input, continuous
    out["margins"] = margins.to_dict()
    if as_json:
        print_json(out)
    else:
        say(("Controlled-Lagrangian design", "bold"),
            f" on {design_label(model, family)} of the Table-1-type device: {gains}")
        say("SI gains: " + ", ".join(f"{k} = {v:.6e}" for k, v in out["gains_si"].items()))
        console.print(table("Stability conditions (eqs. 22-26)", ("eq.", "condition", "value (SI)", "margin",
                                                                  "holds"),
                            ((c.equation, c.expression, f"{c.value:.4e} {c.unit}", f"{c.margin:.4g}",
                              ("yes", "green") if c.holds else ("NO", "red")) for c in chk.conditions),
                            justify="left"))
        say("Hessian (21) eigenvalues, SI (mixed units, only their signs mean something): "
            + ", ".join(f"{v:.4e}" for v in chk.hessian_eigenvalues))
        say("Hessian (21) eigenvalues, nondimensional: "
            + ", ".join(f"{v:.4g}" for v in chk.hessian_eigenvalues_scaled))
        lo, hi = chk.convex_interval
        say(f"U-hat strictly convex for {lo:.4g} m < q_f < {hi:.4g} m (-3 K2 q_f^2 kept)")
        say("Nominal closed-loop eigenvalues [1/s]: "
            + ", ".join(f"{v.real:.5g}{v.imag:+.5g}j" for v in lin.eigenvalues))
        m = margins
        g = m.gain_margin  # NaN when the loop is unstable
        db = 20 * math.log10(g) if g > 0 else (-math.inf if g == 0 else math.nan)
        say(f"Margins at the plant input (continuous, docs/margins.md): gain {m.gain_margin:.3g} "
            f"({db:.3g} dB), phase {m.phase_margin_deg:.3g} deg, disk {m.disk_margin:.3g}, "
            f"delay {m.delay_margin_s:.3g} s")
    if not chk.valid:
        raise CliExitError(3, "invalid gains, violated conditions:\n" + "\n".join(
            f"  {c.equation} {c.expression}: value {c.value:.4g} {c.unit} ({c.hint})"
            for c in chk.violated))
