"""The ``microbeam certify`` command: a rigorous robust-stability certificate (docs/theory/proof.md).

It parses the flags, calls :func:`microbeam.certify.certify` and prints the verdict. Exit status
0 proved, 3 counterexample, 4 undecided (docs/cli.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from microbeam.cli.checks import count_option
from microbeam.cli.common import (
    CliExitError,
    ConfigOpt,
    JsonOpt,
    console,
    output_figure,
    print_json,
    scenario_model,
    write_figure,
)
from microbeam.cli.gains_input import AOpt, EpsOpt, GainsFileOpt, OmegaOpt, SiOpt, design_from_cli
from microbeam.errors import ParameterError

__all__ = ["EXIT_STATUS", "certify_cmd"]

#: Exit status of each verdict.
EXIT_STATUS = {"proved": 0, "counterexample": 3, "undecided": 4}


def _controller(design: str, config: Path | None, n_plant: int, a, eps, omega, si, gains_file):
    from microbeam.control.baselines import design_lqr

    if design == "cl":
        return design_from_cli(config, a, eps, omega, si, gains_file, n_plant=n_plant).controller
    if design == "lqr":
        if any(v is not None for v in (a, eps, omega, gains_file)) or si:
            raise ParameterError("--design lqr takes no gains (--a/--eps/--omega/--si/--gains-file); "
                                 "drop them or use --design cl.")
        return design_lqr(scenario_model(config, n_plant, None, None, design=True))
    raise ParameterError(f"--design {design!r} must be cl (the controlled Lagrangian of the gains) or lqr.")


def _attraction(ctrl, tau_max: float | None, as_json: bool) -> None:
    """Print :func:`microbeam.certify.region_of_attraction`; exit 4 when no level is proved."""
    from microbeam.certify import region_of_attraction

    est = region_of_attraction(ctrl, tau_max)
    d = est.to_dict()
    if as_json:
        print_json(d)
    elif d["global"]:
        console.print("[bold]proved[/bold]: without saturation every level of E-hat is proved (global).")
    else:
        console.print(f"[bold]proved[/bold] level E-hat <= {est.proved_level_J:.6g} J (q_f0 = "
                      f"{est.proved_q_f0_m:.6g} m); {est.upper_verdict} at {est.upper_level_J:.6g} J; "
                      f"{est.n_boxes} sub-boxes")
        if est.level_set is not None:
            console.print(f"Lyapunov level-set estimate: {est.level_set.energy_J:.6g} J "
                          f"(q_f0 = {est.level_set.q_f0_m:.6g} m)")
    if est.proved_level_J <= 0:
        raise CliExitError(EXIT_STATUS["undecided"], "undecided: no level of E-hat was proved.")


def certify_cmd(
    uncertainty: Annotated[str | None, typer.Option(
        "--uncertainty", help="Relative parameter ranges NAME=LO:HI[,NAME=LO:HI...] (NAME=W for -W:W), "
                              "-1 < LO <= 0 <= HI, e.g. length=-0.07:0.5 (eq. 28: p = p0 (1 + delta)); "
                              "required unless --attraction.")] = None,
    config: ConfigOpt = None,
    modes: Annotated[int | None, count_option(
        "--modes", "Modes N of the plant (default: model.modes of the config, else 1).")] = None,
    design: Annotated[str, typer.Option(
        "--design", help="cl: the controlled Lagrangian of the gains (paper defaults, flags or "
                         "--gains-file, e.g. from tune; an N-mode file gives the N-mode CL); lqr: LQR "
                         "(Q = I, R = 1) on the N-mode model.")] = "cl",
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    gains_file: GainsFileOpt = None,
    fs: Annotated[float | None, typer.Option(
        "--fs", help="Sample rate [Hz] of a digital implementation: prove the exact ZOH loop with the "
                     "delay (Schur) instead of the continuous loop (Hurwitz).")] = None,
    delay: Annotated[float, typer.Option("--delay", help="Computation delay [s] (needs --fs).")] = 0.0,
    max_depth: Annotated[int, count_option(
        "--max-depth", "Most bisections of one sub-box before it is left undecided.")] = 24,
    figure: Annotated[Path | None, typer.Option(
        "--figure", help="Write the box coloured by verdict (.png, .pdf, .svg).")] = None,
    attraction: Annotated[bool, typer.Option(
        "--attraction", help="Prove instead a region of attraction of the nonlinear one-mode CL loop: the "
                             "largest level of the shaped energy (eq. 17) on which its rate is proved "
                             "<= 0, with --tau-max (docs/theory/proof.md).")] = False,
    tau_max: Annotated[float | None, typer.Option(
        "--tau-max", help="Torque saturation [N m] for --attraction (default: none).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Prove robust stability of the linearised loop on every point of a box, or refute it.

    The closed-loop matrix is enclosed in ball arithmetic (python-flint) over sub-boxes of the
    uncertainty set, through the package's own device-to-model assembly; each sub-box is proved
    Hurwitz (or, with --fs, Schur for the sampled loop with its delay) or bisected. Exit status 0
    proved, 3 counterexample (an unstable point, confirmed in floats and in balls), 4 undecided.
    """
    from microbeam.certify import certify
    from microbeam.control.tune.uncertainty import parse_uncertainty
    from microbeam.model.modes import check_n_modes
    from microbeam.model.plant import Plant
    from microbeam.model.scenario import load_config

    if attraction:
        if any(v is not None for v in (uncertainty, fs, modes, figure)) or design != "cl":
            raise ParameterError("--attraction proves the one-mode CL loop's region of attraction; drop "
                                 "--uncertainty, --fs, --modes, --design and --figure.")
        cl = design_from_cli(config, a, eps, omega, si, gains_file)
        cl.require_paper("--attraction")
        _attraction(cl.controller, tau_max, as_json)
        return
    if tau_max is not None:
        raise ParameterError(f"--tau-max {tau_max:g} needs --attraction.")
    if uncertainty is None:
        raise ParameterError("--uncertainty is required (e.g. --uncertainty length=-0.07:0.5), "
                             "or --attraction for the region of attraction.")
    output_figure(figure, "--figure")
    u = parse_uncertainty(uncertainty)
    if delay and fs is None:
        raise ParameterError(f"--delay {delay:g} needs --fs (the sample rate of the implementation).")
    n = check_n_modes(modes if modes is not None else (load_config(config).modes or 1))
    ctrl = _controller(design, config, n, a, eps, omega, si, gains_file)
    plant = Plant.from_model(scenario_model(config, n, None, None))
    res = certify(plant, ctrl, u, sample_rate_hz=fs, delay_s=delay, max_depth=max_depth)
    out = {**res.to_dict(), "n_modes_plant": n, "design": design, "sample_rate_hz": fs, "delay_s": delay}
    if figure is not None:
        from microbeam.figures import plot_verdicts

        out["figure"] = write_figure(plot_verdicts(res), figure)
    if as_json:
        print_json(out)
    else:
        loop = "continuous" if fs is None else f"sampled at {fs:g} Hz, delay {delay:g} s"
        console.print(f"[bold]{res.verdict}[/bold] over {escape(str(u))} ({loop}, N = {n}, design {design}): "
                      f"{res.evaluations} sub-boxes, {res.seconds:.2f} s")
        if res.counterexample is not None:
            items = res.counterexample.items()
            console.print("counterexample: " + ", ".join(f"{k} = {v:.6g}" for k, v in items))
        if res.verdict != "proved":
            console.print(f"undecided relative volume: {res.undecided_volume:.3g}")
        if figure is not None:
            console.print(f"Plot written to {escape(str(figure))}")
    if res.verdict != "proved":
        raise CliExitError(EXIT_STATUS[res.verdict], f"{res.verdict}: the loop is not proved stable on "
                                                     f"the whole set {u} (see the output).")
