"""The ``microbeam`` command line (thin: it parses, calls the library and prints).

Exit status: 0 success, 2 bad flags or input (one line on stderr, no
traceback), 3 controller gains that violate eq. (26), 4 a simulation that
did not reach its horizon (diverged or out of steps).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from microbeam.errors import GainConditionError, MicrobeamError
from microbeam.io import to_jsonable

try:  # typer >= 0.20 vendors click as typer._click; older releases use click itself
    from typer import _click as click
except ImportError:  # pragma: no cover
    import click

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Modelling, controlled-Lagrangian control and robustness of a rotating microbeam.",
)
console = Console()

ConfigOpt = Annotated[Path | None, typer.Option("--config", help="TOML scenario file (units allowed).")]
ModesOpt = Annotated[int | None, typer.Option("--modes", help="Number of assumed modes N (>= 1).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of tables.")]


class CliExitError(Exception):
    """Leave the CLI with a status and a one-line message on stderr."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


def print_json(obj) -> None:
    """Print ``obj`` as one JSON object on stdout."""
    sys.stdout.write(json.dumps(to_jsonable(obj), indent=2) + "\n")


def scenario_model(config: Path | None, modes: int | None, theory: str | None, length_scale: float | None):
    """Load the scenario and build the model the flags describe."""
    from microbeam.config import load_config
    from microbeam.model import HubBeamModel
    from microbeam.theories import with_length_scale

    sc = load_config(config)
    n = modes if modes is not None else (sc.modes or 1)
    th = theory if theory is not None else (sc.theory or "paper")
    device = sc.device
    if length_scale is not None:
        device = with_length_scale(device, th, length_scale)
    return HubBeamModel.from_device(device, n, th)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _matrix_table(title: str, a: np.ndarray, unit: str) -> Table:
    t = Table(title=f"{title} [{unit}]", show_header=False)
    for row in np.atleast_2d(a):
        t.add_row(*(f"{v: .6e}" for v in row))
    return t


@app.command("model")
def model_cmd(
    config: ConfigOpt = None,
    modes: ModesOpt = None,
    theory: Annotated[str | None, typer.Option("--theory", help="paper, classical, couple-stress, "
                                                               "strain-gradient.")] = None,
    length_scale: Annotated[float | None, typer.Option("--length-scale", help="Material length "
                                                       "scale l [m] of the theory.")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Print the Rayleigh-Ritz model (eqs. 1-4): M, K, cubic coefficients, natural frequencies."""
    model = scenario_model(config, modes, theory, length_scale)
    summary = model.summary()
    if as_json:
        print_json(summary)
        return
    d = model.device
    console.print(f"[bold]Hub-microbeam model[/bold]: N = {model.n_modes} mode(s), theory "
                  f"'{model.theory}', l = {d.length_scale:g} m, nu = {d.poisson_ratio:g}")
    dt = Table(title="Device (SI)")
    dt.add_column("parameter")
    dt.add_column("value", justify="right")
    dt.add_column("unit")
    for k, v in d.to_dict().items():
        dt.add_row(k, _fmt(v), d.units()[k])
    console.print(dt)
    console.print(_matrix_table("Mass matrix M (q_1..q_N, q_theta)", model.mass_matrix, "SI"))
    console.print(_matrix_table("Linear stiffness K", model.stiffness, "N/m"))
    if model.n_modes == 1:
        console.print(f"K1 = {model.K1:.6e} N/m,  K2 = {model.K2:.6e} N/m^3 "
                      f"(eq. 4: g_f = K1 q_f - K2 q_f^3; K2 < 0 means hardening)")
    else:
        diag = np.array([model.cubic_coefficients[r, r, r, r] for r in range(model.n_modes)])
        console.print(_matrix_table("Cubic coefficients C_rrrr (force = C(q,q,q))", diag, "N/m^3"))
    ft = Table(title="Natural frequencies")
    for col in ("mode", "locked [rad/s]", "locked [Hz]", "free hub [rad/s]", "free hub [Hz]"):
        ft.add_column(col, justify="right")
    for r, (a, b) in enumerate(zip(model.frequencies_locked, model.frequencies_free_hub, strict=True)):
        ft.add_row(str(r + 1), _fmt(a), _fmt(a / (2 * math.pi)), _fmt(b), _fmt(b / (2 * math.pi)))
    console.print(ft)


def _gains_from_flags(a: list[float] | None, eps: float | None, omega: float | None):
    from microbeam.control.gains import DEFAULT_GAINS, Gains

    g = DEFAULT_GAINS
    return Gains(
        abar=tuple(a) if a is not None else g.abar,
        epsbar=g.epsbar if eps is None else eps,
        omegabar=g.omegabar if omega is None else omega,
    )


AOpt = Annotated[tuple[float, float, float] | None,
                 typer.Option("--a", help="abar1 abar2 abar3: M-hat^-1 relative to M^-1 (eq. 10).")]
EpsOpt = Annotated[float | None, typer.Option("--eps", help="epsbar = eps/(m22 omega_1^2) (eq. 20).")]
OmegaOpt = Annotated[float | None, typer.Option("--omega", help="omegabar = omega/(m22 omega_1) (eq. 14).")]
SiOpt = Annotated[bool, typer.Option("--si", help="Read --a/--eps/--omega as SI values.")]


def gains_from_cli(model, a, eps, omega, si: bool):
    """Gains from the CLI flags (normalised, or SI with ``--si``)."""
    from microbeam.control.gains import DEFAULT_GAINS, Gains, GainsSI

    if not si:
        return _gains_from_flags(list(a) if a else None, eps, omega)
    d = DEFAULT_GAINS.to_si(model)
    a = a or (d.a1, d.a2, d.a3)
    return Gains.from_si(model, GainsSI(a1=a[0], a2=a[1], a3=a[2],
                                        eps=d.eps if eps is None else eps,
                                        omega=d.omega if omega is None else omega))


@app.command("design")
def design_cmd(
    config: ConfigOpt = None,
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Check controlled-Lagrangian gains (eqs. 21-26) and print the certificate."""
    from microbeam.closed_loop import linearize
    from microbeam.control.lagrangian import design_controlled_lagrangian
    from microbeam.control.stability import check_gains

    model = scenario_model(config, 1, None, None)
    gains = gains_from_cli(model, a, eps, omega, si)
    chk = check_gains(model, gains)
    ctrl = design_controlled_lagrangian(model, gains, check=False)
    lin = linearize(model, ctrl)
    out = chk.to_dict()
    out["gains_si"] = gains.to_si(model).to_dict()
    out["closed_loop_eigenvalues"] = lin.eigenvalues
    if as_json:
        print_json(out)
    else:
        console.print(f"[bold]Controlled-Lagrangian design[/bold] on the Table-1-type model: {gains}")
        console.print("SI gains: " + ", ".join(f"{k} = {v:.6e}" for k, v in out["gains_si"].items()))
        t = Table(title="Stability conditions (eqs. 22-26)")
        for col in ("eq.", "condition", "value (SI)", "margin", "holds"):
            t.add_column(col)
        for c in chk.conditions:
            t.add_row(c.equation, c.expression, f"{c.value:.4e} {c.unit}", f"{c.margin:.4g}",
                      "[green]yes[/green]" if c.holds else "[red]NO[/red]")
        console.print(t)
        console.print("Hessian (21) eigenvalues, SI (mixed units, only their signs mean something): "
                      + ", ".join(f"{v:.4e}" for v in chk.hessian_eigenvalues))
        console.print("Hessian (21) eigenvalues, nondimensional: "
                      + ", ".join(f"{v:.4g}" for v in chk.hessian_eigenvalues_scaled))
        lo, hi = chk.convex_interval
        console.print(f"U-hat strictly convex for {lo:.4g} m < q_f < {hi:.4g} m (-3 K2 q_f^2 kept)")
        console.print("Nominal closed-loop eigenvalues [1/s]: "
                      + ", ".join(f"{v.real:.5g}{v.imag:+.5g}j" for v in lin.eigenvalues))
    if not chk.valid:
        raise CliExitError(3, "invalid gains, violated conditions:\n" + "\n".join(
            f"  {c.equation} {c.expression}: value {c.value:.4g} {c.unit} ({c.hint})"
            for c in chk.violated))


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``microbeam`` console script."""
    import importlib

    for module in ("cli_more", "cli_robustness", "cli_sweep"):  # register the other commands
        importlib.import_module(f"microbeam.{module}")
    # the commands register on microbeam.cli.app, which is not this module's app when this
    # file runs as __main__ (python -m microbeam.cli): always use the package's one
    cmd = typer.main.get_command(importlib.import_module("microbeam.cli").app)
    args = sys.argv[1:] if argv is None else argv
    try:
        cmd.main(args=args, prog_name="microbeam", standalone_mode=False)
    except click.exceptions.NoArgsIsHelpError as exc:
        sys.stdout.write(exc.format_message() + "\n")
        return 0
    except typer.Exit as exc:
        return exc.exit_code
    except click.exceptions.ClickException as exc:
        sys.stderr.write(f"microbeam: error: {exc.format_message()}\n".replace("\n", " ").rstrip() + "\n")
        return 2
    except typer.Abort:
        sys.stderr.write("microbeam: aborted\n")
        return 130
    except CliExitError as exc:
        sys.stderr.write(f"microbeam: {exc}\n")
        return exc.code
    except GainConditionError as exc:
        sys.stderr.write(f"microbeam: invalid gains: {exc}\n")
        return 3
    except MicrobeamError as exc:
        sys.stderr.write(f"microbeam: error: {exc}\n")
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
