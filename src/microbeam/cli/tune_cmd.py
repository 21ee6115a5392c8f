"""The ``microbeam tune`` command: gain synthesis with a robustness certificate (docs/tuning.md).

It parses the flags, calls :func:`microbeam.control.tune` (and, with ``--plot``,
:func:`microbeam.control.pareto_front`; on an N-mode plant also
:func:`microbeam.control.compare_designs`) and prints. ``--json`` prints the result's
``to_dict()``; its ``gains`` entry is what ``--gains-file`` reads
(:func:`microbeam.control.gains_file.read_gains_file`), and ``--gains-out`` writes a gains file
of the design's family (the N-mode one with ``--design-modes K > 1``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from microbeam.cli.checks import count_option
from microbeam.cli.common import (
    CliExitError,
    ConfigOpt,
    JsonOpt,
    KineticsOpt,
    NonlinearityOpt,
    console,
    output_file,
    print_json,
)
from microbeam.errors import ParameterError
from microbeam.io import write_json_atomic

__all__ = ["tune_cmd"]


def _bounds(spec: str | None) -> dict[str, tuple[float, float]]:
    if not spec:
        return {}
    out = {}
    for item in spec.split(","):
        name, sep, rng = item.strip().partition("=")
        parts = rng.split(":")
        try:
            if not sep or len(parts) != 2:
                raise ValueError
            out[name.strip()] = (float(parts[0]), float(parts[1]))
        except ValueError:
            raise ParameterError(
                f"--bounds item {item.strip()!r} must be NAME=LO:HI, e.g. --bounds epsbar=0.1:10,abar2=-5:5."
            ) from None
    return out


def _comparison(res):
    """The one-mode default design, the tuned design and LQR on the tuned plant (N > 1)."""
    from microbeam.control import compare_designs, design_lqr
    from microbeam.control.tune.search import default_design
    from microbeam.model.assembly import HubBeamModel

    plant = res.plant
    one_mode = plant.model.spec.replace(n_modes=1, kinetics="paper")
    default = default_design(HubBeamModel.from_device(plant.model.device, one_mode))
    designs = {} if default is None else {"one-mode CL (default gains)": default}
    designs[f"tuned {res.space.family} CL"] = res.controller
    designs["LQR (Q = I, R = 1)"] = design_lqr(plant.model)
    return compare_designs(
        plant,
        designs,
        initial_deflection=res.objective.initial_deflection,
        torque_periods=res.objective.torque_periods,
    )


def tune_cmd(
    uncertainty: Annotated[
        str,
        typer.Option(
            "--uncertainty",
            help="Relative parameter ranges NAME=LO:HI[,NAME=LO:HI...] (NAME=W for -W:W), e.g. "
            "length=-0.1:0.1,youngs_modulus=-0.05:0.05 (eq. 28: p = p0 (1 + delta)).",
        ),
    ],
    config: ConfigOpt = None,
    objective: Annotated[
        str,
        typer.Option(
            "--objective",
            help="decay: maximise the worst-case decay rate over the set; size: maximise the scale "
            "of the set that keeps --min-decay.",
        ),
    ] = "decay",
    min_decay: Annotated[
        float | None,
        typer.Option("--min-decay", help="Required decay rate -max Re(lambda) [1/s] (objective size)."),
    ] = None,
    modes: Annotated[
        int | None,
        count_option("--modes", "Modes N of the plant (default: model.modes of the config, else 1)."),
    ] = None,
    design_modes: Annotated[
        int,
        count_option(
            "--design-modes",
            "Modes K of the design: 1 = the paper's CL (abar, epsbar, omegabar); K > 1 = the "
            "N-mode CL of docs/nmode.md.",
        ),
    ] = 1,
    seed: Annotated[
        int, typer.Option("--seed", help="Seed (>= 0); the same seed gives the same result.")
    ] = 0,
    plot: Annotated[
        Path | None,
        typer.Option(
            "--plot",
            help="Write the Pareto figure (set size vs decay rate, decay vs torque) (.png, .pdf, .svg).",
        ),
    ] = None,
    max_peak_torque: Annotated[
        float | None,
        typer.Option(
            "--max-peak-torque",
            help="Constraint: peak |tau| [N m] of the nominal response from --initial-deflection.",
        ),
    ] = None,
    initial_deflection: Annotated[
        float,
        typer.Option("--initial-deflection", help="q_1(0) [m] of the response that sets the peak torque."),
    ] = 1e-7,
    min_damping: Annotated[
        float | None,
        typer.Option("--min-damping", help="Constraint: smallest damping ratio over the set, in (0, 1)."),
    ] = None,
    min_margin: Annotated[
        float | None,
        typer.Option(
            "--min-margin", help="Constraint: smallest margin of eqs. (22)-(26) (1 for M-hat = M)."
        ),
    ] = None,
    max_gain: Annotated[
        float | None,
        typer.Option("--max-gain", help="Constraint: largest nondimensional feedback gain max|kq|,|kv|."),
    ] = None,
    min_disk_margin: Annotated[
        float | None,
        typer.Option(
            "--min-disk-margin", help="Constraint: balanced disk margin at the plant input (checked)."
        ),
    ] = None,
    min_delay_margin: Annotated[float | None, typer.Option(
        "--min-delay-margin", help="Constraint: delay margin at the plant input [s] (checked).")] = None,
    max_sample_rate: Annotated[
        float | None,
        typer.Option(
            "--max-sample-rate",
            help="Constraint: sample-rate budget [Hz] for the minimum stable rate with --delay-samples.",
        ),
    ] = None,
    delay_samples: Annotated[float, typer.Option(
        "--delay-samples", help="Computation delay [samples] of --max-sample-rate and --sample-rate.")] = 0.0,
    sample_rate: Annotated[float | None, typer.Option(
        "--sample-rate", help="The rate [Hz] the design will run at: search, score and prove it on the "
                              "sampled loop at this rate with --delay-samples (docs/tuning.md).")] = None,
    bounds: Annotated[
        str | None,
        typer.Option(
            "--bounds", help="Search box NAME=LO:HI,... of normalised gains (default docs/tuning.md)."
        ),
    ] = None,
    maxiter: Annotated[
        int | None, count_option("--maxiter", "Generations of differential evolution.")
    ] = None,
    restarts: Annotated[
        int, count_option("--restarts", "Independent searches; the best is kept.")
    ] = 3,
    kinetics: KineticsOpt = None,
    nonlinearity: NonlinearityOpt = None,
    proof: Annotated[
        bool,
        typer.Option(
            "--proof/--no-proof",
            help="Prove the tuned design over the certified set in ball arithmetic (microbeam certify): "
            "continuous, and sampled with the delay when --max-sample-rate is given (docs/theory/proof.md).",
        ),
    ] = True,
    proof_boxes: Annotated[
        int | None,
        count_option(
            "--proof-boxes",
            "Budget of sub-boxes of each proved loop (default DEFAULT_PROOF_BOXES of "
            "microbeam.control.tune.proof); a proof not finished within it is undecided.",
        ),
    ] = None,
    gains_out: Annotated[
        Path | None,
        typer.Option(
            "--gains-out",
            help="Also write the tuned normalised gains to this JSON file ({'abar': [...], 'epsbar': e, "
            "'omegabar': w}; with --design-modes K > 1 {'family': 'nmode', 'design_modes': K, "
            "'kappabar': ..., ...}): --gains-file of every command reads it, a sweep's [gains] file the "
            "one-mode gains.",
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """Tune CL gains for robustness over an uncertainty set, with a certificate (docs/tuning.md).

    The search (differential evolution over the normalised gains, seeded) evaluates every
    candidate on a grid of the set through the linearised closed loop. The certificate then
    evaluates the vertices, a dense grid and a local maximisation of the spectral abscissa,
    and confirms the worst point by a nonlinear simulation; the proof (--proof, default) then
    proves the linearised loop stable on every point of the set, or finds a counterexample, or
    leaves sub-boxes undecided within --proof-boxes. Exit status 3 if no candidate satisfies
    eq. (26).
    """
    from microbeam.control import TuneObjective, default_space, pareto_front
    from microbeam.control.gains_file import nmode_gains_record
    from microbeam.control.tune import tune
    from microbeam.figures import FIGURE_SUFFIXES
    from microbeam.model.scenario import load_config

    output_file(plot, "--plot", FIGURE_SUFFIXES)  # the path policy of every command (microbeam.io)
    output_file(gains_out, "--gains-out", (".json",))
    sc = load_config(config)
    n_plant = modes if modes is not None else (sc.modes or 1)
    if n_plant < 1 or design_modes < 1:
        raise ParameterError(f"--modes {n_plant} and --design-modes {design_modes} must be >= 1.")
    plant = sc.model_spec(n_modes=n_plant, kinetics=kinetics, nonlinearity=nonlinearity)
    obj = TuneObjective(
        kind=objective,
        min_decay=min_decay,
        min_condition_margin=min_margin,
        max_peak_torque=max_peak_torque,
        initial_deflection=initial_deflection,
        min_damping_ratio=min_damping,
        max_feedback_gain=max_gain,
        min_disk_margin=min_disk_margin,
        min_delay_margin=min_delay_margin,
        max_sample_rate=max_sample_rate,
        delay_samples=delay_samples,
        sample_rate_hz=sample_rate,
    )
    space = default_space("paper" if design_modes == 1 else "nmode").with_bounds(_bounds(bounds))
    theory = plant.theory
    res = tune(
        uncertainty,
        device=sc.device,
        objective=obj,
        n_modes=n_plant,
        design_modes=design_modes,
        theory=theory,
        plant=plant,
        space=space,
        seed=seed,
        maxiter=maxiter,
        restarts=restarts,
        proof=proof,
        **({} if proof_boxes is None else {"proof_boxes": proof_boxes}),
        progress=True,
    )
    out = res.to_dict()
    out["plant"] = res.plant.spec.to_dict()  # the plant the search and the certificate ran on
    if n_plant > 1:
        out["comparison"] = _comparison(res).to_dict()
    if plot is not None:
        from microbeam.figures import save_figure_as

        front = pareto_front(
            res.uncertainty,
            device=sc.device,
            objective=TuneObjective(**{**obj.to_dict(), "kind": "decay", "min_decay": None}),
            n_modes=n_plant,
            design_modes=design_modes,
            theory=theory,
            plant=plant,
            seed=seed,
            maxiter=maxiter,
            progress=True,
        )
        try:
            save_figure_as(front.plot(), plot)
        except OSError as exc:
            raise CliExitError(
                2, f"error: cannot write --plot {str(plot)!r}: {exc.strerror or exc}; check the directory."
            ) from None
        out["pareto"] = front.to_dict()
        out["plot"] = str(plot)
    if gains_out is not None and res.check.valid:
        record = res.gains.to_dict() if design_modes == 1 else nmode_gains_record(res.gains, design_modes)
        write_json_atomic(record, gains_out)
        out["gains_file"] = str(gains_out)
    if as_json:
        print_json(out)
    else:
        _print(res, out)
    if not res.check.valid:
        raise CliExitError(
            3, "invalid gains: no candidate in the search box satisfies eq. (26); widen --bounds."
        )


def _print(res, out: dict) -> None:
    cert = res.certificate
    console.print(
        f"[bold]Tuned {res.space.family} CL[/bold] ({res.controller.model.n_modes}-mode design, plant "
        f"with N = {res.plant.n_modes}), objective {res.objective.kind}, set {escape(str(res.uncertainty))},"
        f" seed {res.seed}: {res.evaluations} candidates, {res.linearisations} linearisations, "
        f"{res.seconds:.1f} s"
    )
    console.print(f"Gains: {res.gains}")
    if res.space.family == "paper":
        g = res.gains
        console.print(f"For the other commands: --a {g.abar[0]:.10g} {g.abar[1]:.10g} {g.abar[2]:.10g} "
                      f"--eps {g.epsbar:.10g} --omega {g.omegabar:.10g} (or --gains-file with the --json "
                      f"output)")
    console.print(
        "SI gains: " + ", ".join(f"{k} = {v:.6e}" for k, v in res.controller.gains_si.to_dict().items())
    )
    if res.set_scale is not None:
        console.print(
            f"Largest set keeping {res.objective.min_decay:g} 1/s: scale {res.set_scale:.4g}, "
            f"{escape(str(res.certified_set))}"
        )
    t = Table(title=f"Certificate over {escape(str(res.certified_set))}")
    for col in ("stage", "points", "worst decay rate [1/s]", "at"):
        t.add_column(col)
    for st in (cert.vertices, cert.grid, cert.local):
        at = ", ".join(f"{k} {v:+.4g}" for k, v in res.certified_set.point_dict(st.worst_point).items())
        t.add_row(st.stage, str(len(st.points)), f"{st.worst_decay:.6g}", at)
    console.print(t)
    nl = cert.nonlinear
    if nl is not None:
        console.print(
            f"Nonlinear confirmation of the worst point: {nl.verdict} (envelope rate "
            f"{nl.envelope_rate_1_s:.6g} 1/s, predicted {nl.predicted_rate_1_s:.6g} 1/s)"
        )
    for c in res.check.conditions:
        console.print(
            f"  {c.equation} {c.expression}: margin {c.margin:.4g} "
            + ("[green]holds[/green]" if c.holds else "[red]FAILS[/red]")
        )
    if "comparison" in out:
        t = Table(title=f"Designs on the {res.plant.n_modes}-mode plant")
        for col in (
            "design",
            "margin [1/s]",
            "slowest mode",
            "critical length -",
            "critical length +",
            "peak torque [N m]",
        ):
            t.add_column(col)
        for r in out["comparison"]["designs"]:
            slow = min(r["modes"], key=lambda m: m["decay_rate_1_s"])["label"]
            t.add_row(
                escape(r["name"]),
                f"{r['margin_1_s']:.4g}",
                slow,
                str(r["critical_lower"]),
                str(r["critical_upper"]),
                f"{r['peak_torque_N_m']:.3g}",
            )
        console.print(t)
    if out.get("plot"):
        console.print(f"Pareto figure written to {out['plot']}")
    if out.get("gains_file"):
        console.print(f"Gains written to {out['gains_file']} (--gains-file, or [gains] file of a sweep spec)")
    d = res.defaults
    worst = cert.worst_case_decay_rate
    verdict = "stable over the whole set" if cert.stable else "NOT stable over the whole set"
    note = (
        f"Closing note: the tuned gains are {verdict}, worst-case decay rate {worst:.6g} 1/s at "
        f"{cert.worst_case_point}"
    )
    if d is not None and not d.get("valid", True):
        note += (f"; the paper's default gains violate {', '.join(d['violated'])} on this device, so they "
                 f"are not compared")
    elif d is not None:
        note += (
            f"; the paper's default gains have a nominal decay rate of {d['nominal_decay_rate_1_s']:.6g} 1/s "
            f"and a worst case of {d['worst_case_decay_rate_1_s']:.6g} 1/s over the set "
            f"({'stable' if d['stable_on_set'] else 'unstable'} there)"
        )
    console.print(note + ".")
    on = out["certified_on"]
    console.print(
        f"Certificate computed on: {on['n_modes']}-mode plant, kinetics {on['kinetics']}, nonlinearity "
        f"{on['nonlinearity']} (linearised, continuous)" + (f"; {on['note']}" if on["note"] else "") + "."
    )
    console.print(f"Search: {out['optimality']}.")
    if res.proof is not None:
        from microbeam.control.tune.proof import proof_line

        console.print(escape(proof_line(res.proof)) + ".")
    for name, c in res.constraints.items():
        if not c["holds"]:
            console.print(f"[red]Constraint {name} FAILS[/red]: value {c['value']}, limit {c['limit']:g}.")
