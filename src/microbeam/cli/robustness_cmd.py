"""Robustness commands of the CLI (robustness, montecarlo, spillover): parse flags, call
:mod:`microbeam.robustness`, print. The controller is the controlled Lagrangian designed on the
scenario's one-mode model (eq. 4) with the gains of ``--a/--eps/--omega`` (default ``DEFAULT_GAINS``).
The module is a little longer than the package's ~400-line rule: its four commands share the design,
range and output helpers.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from microbeam.cli.checks import check_horizon, count_option, count_value
from microbeam.cli.common import (
    NETCDF_SUFFIXES,
    ConfigOpt,
    DesignNonlinearityOpt,
    FigureOpt,
    JsonOpt,
    KineticsOpt,
    NonlinearityOpt,
    check_batch_memory,
    console,
    output_figure,
    output_file,
    plant_modes,
    plants_per_batch,
    print_json,
    say,
    scenario_model,
    table,
    working,
    write_figure,
    write_outputs,
)
from microbeam.cli.gains_input import AOpt, EpsOpt, GainsFileOpt, OmegaOpt, SiOpt, design_from_cli
from microbeam.errors import ParameterError

PlantModesOpt = Annotated[int | None, count_option(
    "--modes", "Modes N of the plant (the controller stays designed on the one-mode model); "
                    "default: model.modes of the config, else 1.")]
RangeOpt = Annotated[tuple[float, float] | None, typer.Option("--range", help=(
    "LO HI: range of the relative change delta = (p - p0)/p0, -1 < LO < 0 < HI (default -0.5 0.5)."))]
GridOpt = Annotated[int, count_option("--grid", "Grid points in delta used to bracket the crossings.")]


def _design(config: Path | None, a, eps, omega, si: bool, gains_file: Path | None = None,
            nonlinearity: str | None = None, n_plant: int | None = None, modes_flag: str = "--modes"):
    """The CL design of the gain options (:func:`microbeam.cli.gains_input.design_from_cli`): the
    one-mode design model (eq. 2 kinetics), or the K-mode one of an N-mode gains file."""
    return design_from_cli(config, a, eps, omega, si, gains_file, n_plant=n_plant, nonlinearity=nonlinearity,
                           modes_flag=modes_flag)


def _range(delta_range: tuple[float, float] | None) -> tuple[float, float]:
    lo, hi = delta_range if delta_range is not None else (-0.5, 0.5)
    if not (-1 < lo < 0 < hi and math.isfinite(hi)):
        raise ParameterError(
            f"--range {lo:g} {hi:g} must satisfy -1 < LO < 0 < HI (relative changes); e.g. --range -0.5 0.5."
        )
    return float(lo), float(hi)


def _fmt_delta(c) -> str:
    return "none in range" if c is None else f"{c.delta:.6f}"


def _fmt_freq(c) -> tuple[str, str]:
    if c is None or c.crossing != "hopf":
        return ("-", "-")
    return (f"{c.frequency_rad_s:.6g}", f"{c.frequency_rad_s / (2 * math.pi):.6g}")


def _span(r) -> str:
    return "-" if r is None else f"[{r[0]:.4g}, {r[1]:.4g}]"


def robustness_cmd(
    param: Annotated[str, typer.Option("--param", help="Parameter to perturb: length, width, thickness, "
                                       "youngs_modulus, density, hub_inertia (length_scale, l0, l1, l2 "
                                       "need a nonzero nominal value).")],
    config: ConfigOpt = None,
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    gains_file: GainsFileOpt = None,
    modes: PlantModesOpt = None,
    delta_range: RangeOpt = None,
    grid: GridOpt = 201,
    kinetics: KineticsOpt = None,
    nonlinearity: NonlinearityOpt = None,
    design_nonlinearity: DesignNonlinearityOpt = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Write max Re(lambda) against delta with the "
                                              "critical points and the eq. (34) region (.png, .pdf, .svg).")]
    = None,
    as_json: JsonOpt = False,
) -> None:
    """Critical relative change of one parameter for the fixed-gain CL controller (eqs. 27-34, Fig. 4).

    The plant is re-derived at p = p0 (1 + delta) (eq. 28); the controller
    stays designed on the nominal one-mode model. Stability is decided by the
    eigenvalues of the linearised closed loop; the critical deltas are the
    nearest sign changes of the largest real part on either side of 0,
    refined to 1e-6. The paper's condition (eq. 34) is evaluated on the same
    grid (one-mode plant only). Exit status 3 for gains violating eq. (26).
    """
    from microbeam import robustness  # looked up at call time (tests replace its functions)
    from microbeam.robustness import undamped_line_deltas

    output_figure(plot)
    lo, hi = _range(delta_range)
    n_plant = plant_modes(config, modes)
    check_batch_memory(n_plant, grid, f"--grid {grid} plants", "lower --grid or --modes")
    cl = _design(config, a, eps, omega, si, gains_file, design_nonlinearity, n_plant)
    model, gains, ctrl = cl.model, cl.gains, cl.controller
    from microbeam.model.plant import Plant

    plant = Plant.from_model(scenario_model(config, n_plant, None, None, kinetics=kinetics,
                                            nonlinearity=nonlinearity))
    with working(not as_json, f"robustness, {grid} plants, N = {n_plant}"):
        res = robustness.critical_perturbations(model, ctrl, param, delta_range=(lo, hi), n_grid=grid,
                                                plant=plant)
    out = res.to_dict()
    out["n_modes_plant"] = n_plant
    out["kinetics"] = plant.model.kinetics
    out["nonlinearity"] = plant.model.nonlinearity
    out["delta_range"] = [lo, hi]
    out["theory"] = model.theory
    out["omega1_rad_s"] = model.omega1
    out["gains"] = gains.to_dict()
    out["gains_si"] = gains.to_si(model).to_dict()
    if n_plant == 1 and plant.model.kinetics == "paper":
        out["undamped_line_deltas"] = [
            {"delta": m.delta, "frequency_rad_s": m.frequency_rad_s}
            for m in undamped_line_deltas(model, ctrl, param, delta_range=(lo, hi))
        ]
    if plot is not None:
        from matplotlib.figure import Figure

        from microbeam.figures import plot_robustness

        fig = Figure(figsize=(7.0, 4.6), layout="constrained")
        plot_robustness(res, fig.add_subplot(), omega1=model.omega1)
        out["plot"] = write_figure(fig, plot)
    if as_json:
        print_json(out)
        return
    say((f"Robustness to {param}", "bold"), f": CL controller ({gains}) designed on {cl.label}, "
        f"plant with N = {n_plant} mode(s), theory '{model.theory}', delta in [{lo:g}, {hi:g}] "
        f"({res.deltas.size} grid points)")
    say("Nominal closed loop: ", ("asymptotically stable", "green") if res.nominal_stable
        else ("not asymptotically stable", "red"))
    console.print(table(f"Critical relative change of {param} (eigenvalues of the linearised loop)",
                        ("side", "critical delta [-]", "crossing", "frequency [rad/s]", "frequency [Hz]"),
                        ((side, _fmt_delta(c), "-" if c is None else c.crossing, *_fmt_freq(c))
                         for side, c in (("below 0", res.lower), ("above 0", res.upper)))))
    pc = out["paper_condition"]
    if pc["applicable"]:
        say(
            f"Paper's condition eq. (34): holds on {pc['agree_stable'] + pc['paper_fails']} of "
            f"{res.deltas.size} grid points. Agrees (stable) {pc['agree_stable']}, agrees (unstable) "
            f"{pc['agree_unstable']}; holds although the loop is unstable (fails) {pc['paper_fails']} "
            f"{_span(pc['paper_fails_range'])}; does not hold although the loop is stable "
            f"(only sufficient) {pc['paper_only_sufficient']} {_span(pc['paper_only_sufficient_range'])}."
        )
    else:
        say("Paper's condition eq. (34): not applicable (derived for the one-mode plant).")
    if plot is not None:
        say(f"Plot written to {plot}")


def montecarlo_cmd(
    param: Annotated[list[str], typer.Option(
        "--param", help="NAME=DIST, repeatable. DIST of the relative change: uniform:LO:HI, normal:SD, "
                        "normal:MEAN:SD, truncnormal:SD:LO:HI or truncnormal:MEAN:SD:LO:HI "
                        "(e.g. --param length=uniform:-0.1:0.1 --param density=normal:0.02).")],
    samples: Annotated[int, count_option("--samples", "Number of samples.")] = 1000,
    seed: Annotated[int, typer.Option("--seed", help="Seed (>= 0); the same seed gives the same samples.")]
    = 0,
    config: ConfigOpt = None,
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    gains_file: GainsFileOpt = None,
    modes: PlantModesOpt = None,
    interval: Annotated[str, typer.Option("--interval", help="Confidence interval: wilson or "
                                          "clopper-pearson.")] = "wilson",
    confirm: Annotated[str | None, typer.Option(
        "--confirm", help="Confirm the linear verdicts by nonlinear simulation (batched engine): 'all' "
                          "samples, or N samples stratified over the linear margin; reports disagreements.")]
    = None,
    confirm_periods: Annotated[float, typer.Option(
        "--confirm-periods", help="Horizon of the confirming runs in periods 2 pi/omega_1 [-].")] = 50.0,
    plot: FigureOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Probability of stability under joint parameter uncertainty (eq. 28), with a 95% interval.

    Each sample changes every listed parameter, p = p0 (1 + delta), with
    delta drawn from its distribution (relative to the nominal device), and
    decides stability of the fixed-gain CL loop from the eigenvalues of its
    linearisation. Each parameter has its own generator seeded from --seed.
    With --confirm the samples are also simulated (nonlinear, from q_f = 1e-7 m).
    --plot draws the samples coloured by verdict and the probability with its interval.

    \b
    Distribution syntax (relative changes, -1 < delta):
      uniform:LO:HI              uniform on [LO, HI)
      normal:SD                  normal, mean 0
      normal:MEAN:SD             normal
      truncnormal:SD:LO:HI       normal (mean 0) truncated to [LO, HI]
      truncnormal:MEAN:SD:LO:HI  normal truncated to [LO, HI]
    Example: microbeam montecarlo --param length=uniform:-0.1:0.1 --param density=normal:0.02
    """
    from microbeam.robustness import monte_carlo, parse_param_spec

    output_figure(plot)
    spec = parse_param_spec(param)
    n_confirm = _confirm_count(confirm)
    n_plant = plant_modes(config, modes)
    cl = _design(config, a, eps, omega, si, gains_file, n_plant=n_plant)
    model, gains, ctrl = cl.model, cl.gains, cl.controller
    res = monte_carlo(model, ctrl, spec, samples, seed, n_modes=n_plant, interval=interval,
                      progress=not as_json, confirm=n_confirm, confirm_periods=confirm_periods,
                      chunk=min(512, plants_per_batch(n_plant)))  # batches that fit in memory
    out = res.to_dict()
    out["gains"] = gains.to_dict()
    out["theory"] = model.theory
    if plot is not None:
        out["plot"] = write_figure(res.plot(), plot)
    if as_json:
        print_json(out)
        return
    say(("Monte Carlo", "bold"), f": CL controller ({gains}), plant with N = {n_plant} mode(s), "
        f"{res.n_samples} samples, seed {res.seed}")
    console.print(table("Relative changes (eq. 28: p = p0 (1 + delta))",
                        ("parameter", "distribution", "sample min", "sample max"),
                        ((n, str(d), f"{res.samples[:, j].min():.4g}", f"{res.samples[:, j].max():.4g}")
                         for j, (n, d) in enumerate(zip(res.names, res.distributions, strict=True))),
                        justify="left"))
    lo, hi = res.ci
    say(f"Stable samples: {res.n_stable} / {res.n_samples}; P(stable) = {res.probability:.4f}, "
        f"{100 * res.confidence:g}% {res.interval} interval [{lo:.4f}, {hi:.4f}]")
    w = res.worst
    say("Worst sample: " + ", ".join(f"{n} = {w[n]:+.4f}" for n in res.names)
        + f" -> max Re(lambda) = {w['max_real_rad_s']:.5g} rad/s")
    if res.nonlinear is not None:
        nl = out["nonlinear"]
        kind = ", stratified" if nl["stratified"] else ""
        say(f"Nonlinear confirmation ({nl['n_simulated']} samples{kind}, {nl['periods']:g} periods from "
            f"q_f = {nl['q_f0_m']:g} m): {nl['n_agree']} agree with the linear verdict, {nl['n_disagree']} "
            f"disagree ({nl['n_disagree_decisive']} where the horizon is long enough to decide)")
        for d in nl["disagreements"]:
            say(f"  sample {d['sample']}: linear {'stable' if d['linear_stable'] else 'unstable'} "
                f"(max Re(lambda) = {d['max_real_rad_s']:.4g} rad/s), nonlinear "
                f"{'stable' if d['nonlinear_stable'] else 'unstable'} (status {d['status']}, envelope ratio "
                f"{d['envelope_ratio']:.3g}){'' if d['decisive'] else ', undecided by the horizon'}")
    if plot is not None:
        say(f"wrote {plot}")


def _confirm_count(confirm: str | None) -> int | str | None:
    if confirm is None or confirm == "all":
        return confirm
    if confirm.isdigit() and int(confirm) >= 1:
        return int(confirm)
    raise ParameterError(f"--confirm {confirm!r} must be 'all' or a positive number of samples, e.g. "
                         f"--confirm 200.")


def spillover_cmd(
    config: ConfigOpt = None,
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    gains_file: GainsFileOpt = None,
    max_modes: Annotated[int, count_option("--max-modes", "Largest plant mode count N (1 to 40).")] = 8,
    param: Annotated[str, typer.Option("--param", help="Parameter whose critical changes are computed "
                                       "for every N.")] = "length",
    delta_range: RangeOpt = None,
    t_end: Annotated[float, typer.Option("--t-end", help="Horizon [s] of the worst-case simulation.")]
    = 2e-3,
    no_simulate: Annotated[bool, typer.Option("--no-simulate", help="Skip the worst-case simulation.")]
    = False,
    plot: FigureOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """The CL controller (one-mode, or K-mode from an N-mode file) on plants of N = 1 (K)..max-modes modes.

    For each N: nominal stability, largest closed-loop real part, eigenvalue
    margin min(-Re lambda), least-damped pole, and the critical relative
    changes of --param. The plant with the smallest margin is then simulated
    (nonlinear, dopri5) from the paper's initial condition q_f = 1e-7 m.
    --plot draws the margin, the critical changes and the worst-case response against N.
    """
    from microbeam.model.modes import check_n_modes
    from microbeam.robustness import spillover

    output_figure(plot)
    lo, hi = _range(delta_range)
    check_horizon(t_end, "--t-end", None, "2e-3")  # finite and > 0; the floor once the model is built
    check_n_modes(max_modes)
    check_batch_memory(max_modes, 101, "the 101 grid plants per mode count", "lower --max-modes")
    cl = _design(config, a, eps, omega, si, gains_file, n_plant=max_modes, modes_flag="--max-modes")
    model, gains, ctrl = cl.model, cl.gains, cl.controller
    check_horizon(t_end, "--t-end", model.omega1, "2e-3")
    n_min = model.n_modes  # the law reads the design model's modes: plants have at least as many
    with working(not as_json, f"spillover over N = {n_min}..{max_modes} modes"):
        res = spillover(model, ctrl, max_modes=max_modes, min_modes=n_min, name=param, delta_range=(lo, hi),
                        simulate_worst=not no_simulate, t_end=t_end)
    out = res.to_dict()
    out["gains"] = gains.to_dict()
    if plot is not None:
        out["plot"] = write_figure(res.plot(), plot)
    if as_json:
        print_json(out)
        return
    say(("Spillover", "bold"), f": CL controller ({gains}) designed on {cl.label}, plants with "
        f"N = {n_min}..{max_modes} modes; critical changes of {param} in [{lo:g}, {hi:g}]")
    rows = [(str(c.n_modes), "yes" if c.nominal_stable else ("NO", "red"), f"{c.max_real_rad_s:.4g}",
             f"{c.margin_rad_s:.4g}", f"{c.least_damped_frequency_rad_s:.3e}", f"{c.least_damped_ratio:.2g}",
             *("none" if x is None else f"{x.delta:.5f}" for x in (c.lower, c.upper))) for c in res.cases]
    console.print(table("Nominal closed loop and robustness per plant mode count",
                        ("N", "stable", "max Re\n[rad/s]", "margin\n[rad/s]", "|Im|\n[rad/s]", "zeta\n[-]",
                         "critical\ndelta < 0", "critical\ndelta > 0"), rows))
    say(f"|Im|, zeta: least-damped pole; critical delta: relative change of {param} where the "
        f"loop loses stability ('none': stable over the range).")
    say(f"Worst case (smallest margin): N = {res.worst_n_modes}")
    if res.response is not None:
        r = res.response
        say(f"Nonlinear response, N = {r.n_modes}, {r.t_end_s:g} s: status {r.status.outcome}; "
            f"tip envelope {r.tip_envelope_first_m:.3g} m (first tenth) -> "
            f"{r.tip_envelope_last_m:.3g} m (last tenth), ratio {r.decay_ratio:.3g}; "
            f"peak |tau| {r.peak_tau_N_m:.3g} N m; energy ratio {r.energy_ratio:.3g}", soft_wrap=True)
    if plot is not None:
        say(f"wrote {plot}")


def map_cmd(
    param: Annotated[str, typer.Option("--param", help="Parameter to perturb.")] = "length",
    axes: Annotated[tuple[str, str], typer.Option(
        "--axes", help="Two gains spanning the map: abar1, abar2, abar3, epsbar, omegabar.")] = (
        "abar2", "abar3"),
    x: Annotated[tuple[float, float, str], typer.Option(
        "--x", metavar="LO HI N", help="LO HI N: values of the first gain (N a count; 1e2 is read).")] = (
        1.5, 1.95, "10"),
    y: Annotated[tuple[float, float, str], typer.Option(
        "--y", metavar="LO HI N", help="LO HI N: values of the second gain.")] = (0.8, 1.2, "9"),
    config: ConfigOpt = None,
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    gains_file: GainsFileOpt = None,
    delta_range: RangeOpt = None,
    grid: GridOpt = 101,
    modes: PlantModesOpt = None,
    out: Annotated[Path | None, typer.Option("--out", help="Write the map dataset (NetCDF, .nc).")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Write the figure (.png/.pdf/.svg).")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Stability map: critical change of --param over a grid of two gains (the others fixed)."""
    import numpy as np

    from microbeam import robustness  # looked up at call time (tests replace its functions)
    from microbeam.figures import plot_stability_map

    output_file(out, "--out", NETCDF_SUFFIXES)
    output_figure(plot)
    for flag, (lo, hi, n) in (("--x", x), ("--y", y)):
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ParameterError(f"{flag} {lo:g} {hi:g} {n} needs finite LO, HI and N >= 1 values.")
    x, y = ((lo, hi, count_value(n, f"{flag} N")) for flag, (lo, hi, n) in (("--x", x), ("--y", y)))
    lo, hi = _range(delta_range)
    n_plant = plant_modes(config, modes)
    check_batch_memory(n_plant, grid, f"--grid {grid} plants", "lower --grid or --modes")
    cl = _design(config, a, eps, omega, si, gains_file)
    cl.require_paper("map (its axes are abar1..omegabar)")
    model, gains = cl.model, cl.gains
    ds = robustness.stability_map(model, gains, param, tuple(axes),
                                  (np.linspace(x[0], x[1], x[2]), np.linspace(y[0], y[1], y[2])),
                                  delta_range=(lo, hi), n_grid=grid, n_modes=n_plant, progress=not as_json)
    written = write_outputs(ds, out, plot_stability_map(ds).figure if plot is not None else None, plot)
    ax0, ax1 = ds.critical_lower.dims
    summary = {
        "param": param,
        "axes": [ax0, ax1],
        "values": [ds[ax0].values, ds[ax1].values],
        "critical_lower": ds.critical_lower.values,
        "critical_upper": ds.critical_upper.values,
        "valid_gains": ds.valid_gains.values,
        "gains": gains.to_dict(),
        **written,
    }
    if as_json:
        print_json(summary)
        return
    rows = [(f"{v:.4g}", *("-" if not np.isfinite(c) else f"{c:.4f}" for c in ds.critical_lower.values[i]))
            for i, v in enumerate(ds[ax0].values)]
    console.print(table(f"Critical lower change of {param} (rows {ax0}, columns {ax1}; '-' none or invalid)",
                        (f"{ax0} \\ {ax1}", *(f"{v:.4g}" for v in ds[ax1].values)), rows))
    for path in (out, plot):
        if path is not None:
            say(f"wrote {path}")
