"""Simulation commands of the ``microbeam`` CLI: ``simulate`` and ``reproduce`` (section 5).

Everything ``simulate`` can refuse is refused before the run (exit status 2): output paths
(:mod:`microbeam.io`), the solver options (:class:`~microbeam.integrate.SolverOptions`), the mode
count (:data:`~microbeam.model.modes.MAX_MODES`), an initial state outside the divergence bound, and a
horizon the step budget cannot cover (:func:`step_estimate`, docs/cli.md).
"""

from __future__ import annotations

import contextlib
import enum
import math
import sys
import time
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from microbeam.cli.checks import check_finite, check_horizon, command_flags, count_option, flag_advice
from microbeam.cli.common import (
    DEFAULT_CLI_METHOD,
    NETCDF_SUFFIXES,
    AtolOpt,
    CliExitError,
    ConfigOpt,
    DatasetOutOpt,
    DesignNonlinearityOpt,
    JsonOpt,
    KineticsOpt,
    LengthScaleOpt,
    MethodOpt,
    ModesOpt,
    NonlinearityOpt,
    RtolOpt,
    output_dir,
    output_figure,
    output_file,
    plant_modes,
    print_json,
    print_summary,
    say,
    scenario_model,
    write_outputs,
    written,
    wrote,
)
from microbeam.cli.gains_input import (
    AOpt,
    EpsOpt,
    GainsFileOpt,
    OmegaOpt,
    SiOpt,
    design_from_cli,
    gains_from_flags,
)
from microbeam.errors import Interrupted, short_repr
from microbeam.resultset import MANIFEST

__all__ = ["ControllerKind", "reproduce_cmd", "simulate_cmd", "step_estimate"]

#: Steps per unit of nondimensional time (1/omega_1) at rtol = 1e-8: ``(accuracy, stiffness)``
#: coefficients of :func:`step_estimate`, measured on the Table-1 loop with N = 1, 4, 8 modes.
_STEP_RATES = {"dopri5": (14.0, 1.6), "scipy-RK45": (14.0, 1.6), "dop853": (2.3, 0.5),
               "scipy-DOP853": (2.3, 0.5), "scipy-Radau": (38.0, 2.9)}
_ORDER = {"dopri5": 5, "scipy-RK45": 5, "dop853": 8, "scipy-DOP853": 8, "scipy-Radau": 5}
#: Runs estimated above this many steps get a notice on stderr (they take minutes).
_LONG_RUN_STEPS = 200_000


class ControllerKind(enum.StrEnum):
    """Controllers selectable on the command line."""

    cl = "cl"
    pd = "pd"
    lqr = "lqr"


def step_estimate(method: str, n_modes: int, s_end: float, rtol: float) -> float | None:
    """About how many steps ``method`` takes for a horizon ``s_end`` (units 1/omega_1).

    Per unit of time: the larger of an accuracy rate (the first mode; scaled by
    ``(1e-8 / rtol)^(1/order)``) and a stiffness rate proportional to ``(beta_N / beta_1)^2``, the
    frequency of the highest plant mode relative to the first, which limits the step of an
    explicit method (and the accuracy of an implicit one, every mode being excited). Measured on
    the Table-1 loop within about 10 % for N = 1, 4, 8; ``None`` for LSODA (no estimate).

    Parameters
    ----------
    method : str
        Integration method.
    n_modes : int
        Plant modes N.
    s_end : float
        Horizon (nondimensional).
    rtol : float
        Relative tolerance.

    Returns
    -------
    float or None
        Estimated number of accepted steps.
    """
    from microbeam.model.modes import clamped_free_betas

    if method not in _STEP_RATES:
        return None
    acc, stiff = _STEP_RATES[method]
    b = clamped_free_betas(n_modes)
    rate = max(acc * (1e-8 / rtol) ** (1.0 / _ORDER[method]), stiff * (b[-1] / b[0]) ** 2)
    return rate * s_end


def _check_budget(opts, n_modes: int, t_end: float, time_unit: float) -> None:
    """Refuse a run whose step estimate exceeds ``max_steps`` (a notice for long ones)."""
    est = step_estimate(opts.method, n_modes, t_end / time_unit, opts.rtol)
    if est is None:
        return
    if 0.8 * est > opts.max_steps:  # 0.8: refuse only what clearly cannot finish
        t_max = opts.max_steps / est * t_end
        raise CliExitError(
            2, f"error: --t-end {t_end:g} s with N = {n_modes} plant mode(s) needs about {est:.2g} steps of "
               f"{opts.method} (the stiffest mode limits the step), more than --max-steps {opts.max_steps}; "
               f"shorten --t-end to about {t_max:.2g} s, use fewer --modes, or raise --max-steps."
        )
    if est > _LONG_RUN_STEPS:
        sys.stderr.write(f"microbeam: simulating about {est:.2g} steps (N = {n_modes} mode(s)); this "
                         f"takes a while and the compiled run cannot be interrupted between steps.\n")


def _check_initial_state(q_f0: float, thickness: float, bound: float) -> None:
    """Refuse an initial state outside the divergence bound (deflections are in units of h)."""
    y = abs(q_f0) / thickness
    if not math.isfinite(q_f0) or y > bound:
        raise CliExitError(
            2, f"error: --q-f0 {q_f0:g} m: the initial state is outside the divergence bound: max |y_i| = "
               f"|q_f0| / h = {y:.4g} > --bound {bound:g} (the state is nondimensional, deflections in "
               f"thicknesses h = {thickness:g} m); start from a smaller --q-f0 (at most "
               f"{bound * thickness:.3g} m) or raise --bound."
        )


def _diverged_message(ds, plant, ctrl, q_f0: float) -> str | None:
    """The diagnosis of a run that left the bound within its first period, or ``None``.

    The bound is on the nondimensional state; a large initial deflection of the hardening beam
    drives the velocities past it at once. That is not evidence of an unstable loop when the
    linearised loop is stable: then the initial state is too large for the bound.
    """
    from microbeam.closed_loop import linearize
    from microbeam.integrate.status import Status

    scale = ds.attrs["time_scale_s"]
    s_stop = ds.attrs["t_stop_s"] / scale
    if not Status.of(ds).diverged or s_stop >= 2 * math.pi:
        return None
    max_real = float(linearize(plant, ctrl).max_real)
    if max_real >= 0:
        return None
    h = plant.model.device.thickness
    return (f"The state left the divergence bound {ds.attrs['bound']:g} at t = {ds.attrs['t_stop_s']:.3g} s, "
            f"within the first period of the loop, from q_f0 = {q_f0:g} m "
            f"({abs(q_f0) / h:.3g} thicknesses h): "
            f"the initial state is too large for the bound (the hardening beam's velocities exceed it at "
            f"once; the linearised loop is stable, max Re(lambda) = {max_real:.4g} 1/s); raise --bound "
            f"(e.g. --bound {10 * ds.attrs['bound']:g}) or start from a smaller --q-f0.")


def simulate_cmd(
    config: ConfigOpt = None,
    controller: Annotated[ControllerKind, typer.Option("--controller", help="cl (eq. 15), pd or lqr.")] = (
        ControllerKind.cl
    ),
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    gains_file: GainsFileOpt = None,
    t_end: Annotated[float, typer.Option("--t-end", help="Horizon [s].")] = 3e-3,
    modes: ModesOpt = None,
    theory: Annotated[str | None, typer.Option("--theory", help="paper, classical, couple-stress, "
                                               "strain-gradient (plant and design model).")] = None,
    length_scale: LengthScaleOpt = None,
    kinetics: KineticsOpt = None,
    nonlinearity: NonlinearityOpt = None,
    design_nonlinearity: DesignNonlinearityOpt = None,
    q_f0: Annotated[float, typer.Option("--q-f0", help="Initial first-mode deflection [m] "
                                        "(the paper's '1e-7 um' read as 1e-7 m, docs/model.md).")] = 1e-7,
    method: MethodOpt = DEFAULT_CLI_METHOD,
    rtol: RtolOpt = 1e-8,
    atol: AtolOpt = 1e-10,
    max_steps: Annotated[int, count_option("--max-steps", "Step budget (accepted plus rejected) of the "
                                           "run; 1e6 is read as 1000000.")] = 1_000_000,
    bound: Annotated[float, typer.Option("--bound", help="Divergence bound on max |y_i| of the "
                                         "nondimensional state (deflection in thicknesses h, angle in h/L, "
                                         "velocities per 1/omega_1).")] = 1e3,
    out: DatasetOutOpt = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="Write the 4-panel figure (.png, .pdf, .svg).")]
    = None,
    as_json: JsonOpt = False,
) -> None:
    """Simulate one nonlinear closed-loop run (plant with --modes modes, controller on 1 mode, or on K
    modes for an N-mode --gains-file).

    With --controller pd, --eps and --omega are the PD gains kpbar = kp/(m22 omega_1^2) and
    kdbar = kd/(m22 omega_1) (the CL law with abar = (1, 1, 1) is this PD).
    """
    from microbeam.control import design_lqr, design_pd
    from microbeam.integrate import SolverOptions, Status
    from microbeam.model.plant import Plant
    from microbeam.simulate import initial_state

    output_file(out, "--out", NETCDF_SUFFIXES)
    output_figure(plot)
    opts = SolverOptions(method=method, rtol=rtol, atol=atol, max_steps=max_steps, bound=bound)
    check_horizon(t_end, "--t-end", None)  # finite and > 0 before the model is built
    check_finite(q_f0, "--q-f0", "m", "1e-7")
    n_plant = plant_modes(config, modes)
    design = scenario_model(config, 1, theory, length_scale, nonlinearity=design_nonlinearity, design=True)
    check_horizon(t_end, "--t-end", design.omega1)
    _check_initial_state(q_f0, design.device.thickness, opts.bound)
    _check_budget(opts, n_plant, t_end, 1.0 / design.omega1)
    if controller is ControllerKind.cl:
        ctrl = design_from_cli(config, a, eps, omega, si, gains_file, n_plant=n_plant, theory=theory,
                               length_scale=length_scale, nonlinearity=design_nonlinearity).controller
    elif controller is ControllerKind.pd:
        if a is not None or si or gains_file is not None:
            raise CliExitError(2, "error: --controller pd takes only --eps (kpbar) and --omega (kdbar); "
                                  "drop --a/--si/--gains-file.")
        g = gains_from_flags(None, eps, omega)
        ctrl = design_pd(design, g.epsbar, g.omegabar)
    else:
        if a is not None or eps is not None or omega is not None or si or gains_file is not None:
            raise CliExitError(2, "error: --controller lqr has its own weights (unit Q, r = 1 on the "
                                  "nondimensional state); drop --a/--eps/--omega/--si/--gains-file.")
        ctrl = design_lqr(design)
    plant = Plant.from_model(scenario_model(config, n_plant, theory, length_scale, kinetics=kinetics,
                                            nonlinearity=nonlinearity))
    from microbeam import simulate as simulation  # looked up at call time (tests interrupt it)

    # the Dataset (xarray, pandas) is built only when it is written or drawn
    run_fn = simulation.simulate if out is not None or plot is not None else simulation.simulate_arrays
    ds = run_fn(plant, ctrl, initial_state(plant, q_f=q_f0), t_end, options=opts)
    diagnosis = _diverged_message(ds, plant, ctrl, q_f0)
    if diagnosis is not None:
        ds = ds.assign_attrs(message=diagnosis)
    fig = None
    if plot is not None:
        from microbeam.figures import plant_label, plot_response

        on = plant_label(plant.model)
        title = f"{ctrl.name} controller, N = {plant.n_modes}" + (f", {on}" if on else "")
        fig = plot_response(ds, title=title)
    written = write_outputs(ds, out, fig, plot)
    e = np.asarray(ds["energy"])
    q_f, q_theta = np.asarray(ds["q_f"]), np.asarray(ds["q_theta"])
    summary = {
        "status": ds.attrs["status"],
        "message": ds.attrs["message"],
        "controller": ds.attrs["controller"],
        "n_modes": plant.n_modes,
        "theory": plant.model.theory,
        "kinetics": plant.model.kinetics,
        "nonlinearity": plant.model.nonlinearity,
        "design_nonlinearity": design.nonlinearity,
        "t_final_s": ds.attrs["t_final_s"],
        "t_stop_s": ds.attrs["t_stop_s"],
        "q_f_final_m": float(q_f[-1, 0]),
        "q_f_peak_m": float(np.abs(q_f[:, 0]).max()),
        "q_theta_final_rad": float(q_theta[-1]),
        "tau_peak_N_m": float(np.abs(np.asarray(ds["tau"])).max()),
        "energy_ratio": float(e[-1] / e[0]) if e[0] != 0 else None,
        "n_accepted": ds.attrs["n_accepted"],
        "max_slope": ds.attrs["max_slope"],
        "validity": ds.attrs["validity"],
        **written,
    }
    print_summary(summary, as_json)
    if not Status.of(ds).success:
        raise CliExitError(4, f"simulation ended with status {ds.attrs['status']}: "
                              f"{flag_advice(ds.attrs['message'], command_flags())} "
                              f"(flags: --t-end, --max-steps, --rtol, --bound)")


def _check_targets(out: Path, names: list[str]) -> None:
    """Refuse, before any work, a result directory in which a file to be written is a directory
    (``DIR/summary.json`` made by hand failed after all the work)."""
    for name in names:
        target = out / name
        if target.is_dir() and not target.is_symlink():
            raise CliExitError(2, f"error: --out {str(out)!r}: {str(target)!r} is a directory, but reproduce "
                                  f"writes the file {name} there; remove or rename it, or choose another "
                                  f"--out.")


def reproduce_cmd(
    out: Annotated[Path, typer.Option("--out", help="Output directory (created if missing).")] = Path("out"),
    kinetics: Annotated[str, typer.Option("--kinetics", help="Kinetic energy of the plant the claims are "
                                          "judged on: paper (eq. 2), conventional, full.")] = "paper",
    nonlinearity: Annotated[str, typer.Option("--nonlinearity", help="Cubic of that plant: stretching "
                                              "(eq. 1), inextensible, linear.")] = "stretching",
    strict: Annotated[bool, typer.Option("--strict", help="Exit with status 3 when a claim does not hold "
                                         "(all_hold false in summary.json), e.g. for CI.")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Reproduce Figures 2-4 of the paper with summary.json listing every claim of section 5.

    The controller is designed on the paper's model; --kinetics/--nonlinearity judge the same
    claims on another plant (docs/high_fidelity.md). The files are written whether the claims hold
    or not; --strict makes a claim that does not hold exit status 3.
    """
    from microbeam.model.spec import ModelSpec
    from microbeam.paper import reproduce as rp  # looked up at call time (tests replace its functions)

    output_dir(out, "--out", "a directory of figures and datasets")
    _check_targets(out, rp.reproduction_file_names())
    ModelSpec(kinetics=kinetics, nonlinearity=nonlinearity)  # refuses a bad name before any work
    had_set, start = (out / MANIFEST).is_file(), time.time()
    try:
        summary = rp.reproduce(out, progress=not as_json, on_write=wrote, kinetics=kinetics,
                               nonlinearity=nonlinearity)
    except KeyboardInterrupt:
        raise Interrupted(_interrupted_reproduction(out, had_set, start)) from None
    if as_json:
        print_json(summary)
    else:
        _print_reproduction(summary, out)
    if strict and not summary["all_hold"]:
        failed = [c for c in summary["claims"] if not c["holds"]]
        names = "; ".join(f"{c['figure']}: {c['claim']}" for c in failed)
        raise CliExitError(3, f"--strict: {len(failed)} of {len(summary['claims'])} claims do not hold "
                              f"(all_hold false in {str(out / 'summary.json')!r}): {short_repr(names)}")


def _interrupted_reproduction(out: Path, had_set: bool, start: float) -> str:
    """What an interrupted ``reproduce`` kept: the files it wrote (recorded, or renamed into place by this
    run just before the interrupt, by their modification time) and whether the set is incomplete."""
    from microbeam.paper.reproduce import reproduction_file_names

    names = {Path(f).name for f in written()}
    for name in reproduction_file_names():
        with contextlib.suppress(OSError):
            if (out / name).stat().st_mtime >= start:
                names.add(name)
    marked = had_set and not (out / MANIFEST).is_file()
    if not names:
        return ("nothing was written" + (f"; the previous set in {str(out)!r} is marked incomplete (its "
                f"{MANIFEST} was removed before writing): run the same command again" if marked else
                " (outputs are written only when complete)"))
    kept = ", ".join(repr(n) for n in sorted(names, key=reproduction_file_names().index))
    return (f"kept {len(names)} complete file(s) in {str(out)!r} ({kept}), but the set is incomplete (no "
            f"{MANIFEST}; microbeam.resultset.check_result_set says so); run the same command again to write "
            f"the whole set")


def _print_reproduction(summary: dict, out: Path) -> None:
    """The text output of ``reproduce``: the main lines and the count of claims that hold."""
    from microbeam.paper import reproduce as rp

    for line in rp.main_summary_lines(summary):
        say(line, soft_wrap=True)
    n_hold = sum(c["holds"] for c in summary["claims"])
    indep = [c for c in summary["claims"] if c["basis"] == "independent"]
    say(f"{n_hold}/{len(summary['claims'])} claims hold "
        f"({sum(c['holds'] for c in indep)}/{len(indep)} of the independent ones; the others "
        f"are [calibrated] or [by-construction], see summary.json 'bases'); files in {out}/ "
        f"({summary['elapsed_s']:.1f} s)", soft_wrap=True)
