"""The ``microbeam certify`` command: a rigorous robust-stability certificate (docs/theory/proof.md).

It parses the flags, calls :func:`microbeam.certify.certify` and prints the verdict. Exit status
0 proved, 3 counterexample, 4 undecided (docs/cli.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from microbeam.cli.common import (
    AOpt,
    CliExitError,
    ConfigOpt,
    EpsOpt,
    GainsFileOpt,
    JsonOpt,
    OmegaOpt,
    SiOpt,
    console,
    gains_from_cli,
    output_figure,
    print_json,
    scenario_model,
    write_figure,
)
from microbeam.errors import ParameterError

__all__ = ["EXIT_STATUS", "certify_cmd"]

#: Exit status of each verdict.
EXIT_STATUS = {"proved": 0, "counterexample": 3, "undecided": 4}


def _controller(design: str, config: Path | None, n_plant: int, a, eps, omega, si, gains_file):
    from microbeam.control.baselines import design_lqr
    from microbeam.control.lagrangian import design_controlled_lagrangian

    if design == "cl":
        model = scenario_model(config, 1, None, None, design=True)
        return design_controlled_lagrangian(model, gains_from_cli(model, a, eps, omega, si, gains_file))
    if design == "lqr":
        if any(v is not None for v in (a, eps, omega, gains_file)) or si:
            raise ParameterError("--design lqr takes no gains (--a/--eps/--omega/--si/--gains-file); "
                                 "drop them or use --design cl.")
        return design_lqr(scenario_model(config, n_plant, None, None, design=True))
    raise ParameterError(f"--design {design!r} must be cl (the controlled Lagrangian of the gains) or lqr.")


def certify_cmd(
    uncertainty: Annotated[str, typer.Option(
        "--uncertainty", help="Relative parameter ranges NAME=LO:HI[,NAME=LO:HI...] (NAME=W for -W:W), "
                              "-1 < LO <= 0 <= HI, e.g. length=-0.07:0.5 (eq. 28: p = p0 (1 + delta)).")],
    config: ConfigOpt = None,
    modes: Annotated[int | None, typer.Option(
        "--modes", help="Modes N of the plant (default: model.modes of the config, else 1).")] = None,
    design: Annotated[str, typer.Option(
        "--design", help="cl: the one-mode controlled Lagrangian of the gains (paper defaults, flags "
                         "or --gains-file, e.g. from tune); lqr: LQR (Q = I, R = 1) on the N-mode "
                         "model.")] = "cl",
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    gains_file: GainsFileOpt = None,
    fs: Annotated[float | None, typer.Option(
        "--fs", help="Sample rate [Hz] of a digital implementation: prove the exact ZOH loop with the "
                     "delay (Schur) instead of the continuous loop (Hurwitz).")] = None,
    delay: Annotated[float, typer.Option("--delay", help="Computation delay [s] (needs --fs).")] = 0.0,
    max_depth: Annotated[int, typer.Option(
        "--max-depth", help="Most bisections of one sub-box before it is left undecided.")] = 24,
    figure: Annotated[Path | None, typer.Option(
        "--figure", help="Write the box coloured by verdict (.png, .pdf, .svg).")] = None,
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
