"""The ``implement`` command: the controlled-Lagrangian law implemented digitally (sampling, delay,
saturation, noise, observer); it parses the flags, calls :mod:`microbeam.implement` and prints.

Three modes: one implementation (``--fs HZ``: stability of the sampled loop, minimum rate for the
same delay, noise RMS, hybrid run), ``--find-min-rate`` (prints ``min_sample_rate_hz`` alone) and
``--map --fs LO HI N --delay LO HI N`` (a stability map over rate and delay). In the map the
numbers after ``--fs`` and ``--delay``/``--delay-samples`` are ``LO HI N``: the rates are
geometrically spaced, the delays linearly.
"""

from __future__ import annotations

import enum
import math
from pathlib import Path
from typing import Annotated

import typer

from microbeam.cli.checks import check_finite, check_horizon, command_flags, count_option, flag_advice
from microbeam.cli.common import (
    NETCDF_SUFFIXES,
    CliExitError,
    ConfigOpt,
    FigureOpt,
    JsonOpt,
    KineticsOpt,
    ModesOpt,
    console,
    output_figure,
    output_file,
    print_json,
    say,
    scenario_model,
    table,
    write_figure,
    write_outputs,
)
from microbeam.cli.gains_input import AOpt, EpsOpt, GainsFileOpt, OmegaOpt, SiOpt, design_from_cli
from microbeam.errors import ParameterError

__all__ = ["ObserverKind", "implement_cmd"]

_AXES = ("fs", "delay", "delay_samples")


class ObserverKind(enum.StrEnum):
    """Observers selectable on the command line."""

    none = "none"
    luenberger = "luenberger"
    kalman = "kalman"


def _record_order(ctx: typer.Context, param: typer.CallbackParam, value):
    """Remember the order of --fs/--delay/--delay-samples (the extra map numbers follow them)."""
    if value is not None:
        ctx.meta.setdefault("microbeam_axis_order", []).append(param.name)
    return value


def _number(flag: str, text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ParameterError(f"{flag} {text!r} is not a number; e.g. {flag} 2e6.") from None
    if not math.isfinite(v):
        raise ParameterError(f"{flag} {text!r} must be finite.")
    return v


def _axes(ctx: typer.Context, given: dict, extra: list[str], is_map: bool) -> dict:
    """The values of each axis flag: one number, or ``LO HI N`` in a map."""
    order = [a for a in ctx.meta.get("microbeam_axis_order", []) if given.get(a) is not None]
    flags = {a: "--" + a.replace("_", "-") for a in _AXES}
    if not is_map:
        if extra:
            raise ParameterError(
                f"unexpected values {' '.join(extra)!r}; --fs and --delay take one number "
                "(LO HI N only with --map)."
            )
        return {a: _number(flags[a], given[a]) for a in order}
    if len(extra) != 2 * len(order):
        raise ParameterError(
            f"--map takes LO HI N after each of {', '.join(flags[a] for a in order) or '--fs'} "
            f"but got {len(extra)} extra values; e.g. --map --fs 1e5 1e7 40 --delay 0 1.5e-6 16."
        )
    out = {}
    for i, a in enumerate(order):
        lo, hi = _number(flags[a], given[a]), _number(flags[a], extra[2 * i])
        n = _number(flags[a], extra[2 * i + 1])
        if n != int(n) or n < 1 or not (hi >= lo):
            raise ParameterError(
                f"{flags[a]} {lo:g} {hi:g} {n:g} must be LO <= HI and a whole number N >= 1."
            )
        out[a] = (lo, hi, int(n))
    if is_map:
        from microbeam.sizing import check_memory

        counts = [n for _, _, n in out.values()]
        points = math.prod(float(n) for n in counts)
        # the axes, the spectral radii and the per-point loop matrices built one row at a time
        shape = " x ".join(map(str, counts))
        check_memory(points * 64.0 + sum(counts) * 8.0, f"the rate map ({shape} points)",
                     "use fewer points (the N of --fs/--delay LO HI N)")
    return out


def implement_cmd(
    ctx: typer.Context,
    config: ConfigOpt = None,
    a: AOpt = None,
    eps: EpsOpt = None,
    omega: OmegaOpt = None,
    si: SiOpt = False,
    gains_file: GainsFileOpt = None,
    fs: Annotated[
        str | None,
        typer.Option(
            "--fs", callback=_record_order, help="Sample rate [Hz]; with --map: LO HI N (geometric)."
        ),
    ] = None,
    delay: Annotated[
        str | None,
        typer.Option("--delay", callback=_record_order, help="Computation delay [s]; with --map: LO HI N."),
    ] = None,
    delay_samples: Annotated[
        str | None,
        typer.Option(
            "--delay-samples",
            callback=_record_order,
            help="Computation delay in samples (whole + fraction); with --map: LO HI N.",
        ),
    ] = None,
    tau_max: Annotated[
        float | None,
        typer.Option(
            "--tau-max",
            help="Torque saturation |tau| <= tau_max [N m] (1e-10: an electrostatic side-drive actuator).",
        ),
    ] = None,
    sensors: Annotated[
        str,
        typer.Option(
            "--sensors", help="Outputs an observer reads: hub,tip or hub,root-strain (hub is required)."
        ),
    ] = "hub,tip",
    noise: Annotated[
        str | None,
        typer.Option(
            "--noise",
            help="'default' or KEY=VALUE,...: hub, tip, root-strain, "
            "torque densities [SI/sqrt(Hz)], adc, dac [bits], *-range [SI].",
        ),
    ] = None,
    observer: Annotated[
        ObserverKind, typer.Option("--observer", help="none (exact state), luenberger, kalman.")
    ] = ObserverKind.none,
    t_end: Annotated[float, typer.Option("--t-end", help="Horizon of the hybrid run [s].")] = 3e-3,
    q_f0: Annotated[float, typer.Option("--q-f0", help="Initial first-mode deflection [m].")] = 1e-7,
    modes: ModesOpt = None,
    kinetics: KineticsOpt = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the noise (>= 0).")] = 0,
    monte_carlo: Annotated[
        int, count_option("--monte-carlo", "Chains of a Monte Carlo check of the noise RMS (0: none).", 0)
    ] = 0,
    find_min_rate: Annotated[
        bool, typer.Option("--find-min-rate", help="Print min_sample_rate_hz alone.")
    ] = False,
    as_map: Annotated[
        bool, typer.Option("--map", help="Stability map over --fs LO HI N and --delay LO HI N.")
    ] = False,
    out: Annotated[Path | None, typer.Option("--out", help="Write the run or the map (NetCDF).")] = None,
    plot: FigureOpt = None,
    as_json: JsonOpt = False,
    values: Annotated[list[str] | None, typer.Argument(hidden=True, help="HI N of the --map axes.")] = None,
) -> None:
    """Implement the CL law digitally: sample rate, delay, saturation, sensors, noise and observer.

    Prints whether the linearised sampled loop is stable (spectral radius), the minimum stable
    sample rate for the same delay, the RMS tip deflection and torque under noise (discrete
    Lyapunov equation) and the status of a hybrid nonlinear run (continuous plant, sampled law).
    Exit status 4 when the hybrid run diverges.
    """
    from microbeam.implement import Implementation, NoiseSpec
    from microbeam.model.plant import Plant

    if find_min_rate and as_map:
        raise ParameterError("--find-min-rate and --map are two modes; give one of them.")
    mode = "--find-min-rate" if find_min_rate else "--map" if as_map else None
    if find_min_rate and out is not None:
        raise ParameterError(
            f"--out {str(out)!r} is not written by --find-min-rate (it prints one number); drop --out, "
            "or use --map --out map.nc for a dataset."
        )
    if mode is not None and monte_carlo:
        raise ParameterError(
            f"--monte-carlo {monte_carlo} runs only with one implementation (--fs HZ), not with {mode}; "
            "drop it."
        )
    given = {"fs": fs, "delay": delay, "delay_samples": delay_samples}
    ax = _axes(ctx, given, list(values or []), as_map)
    if "delay" in ax and "delay_samples" in ax:
        raise ParameterError(
            "--delay and --delay-samples are both given; give the delay once (seconds or samples)."
        )
    if "fs" not in ax and not find_min_rate and not as_map:
        raise ParameterError(
            "--fs is required (sample rate in Hz, e.g. --fs 2e6), except with --find-min-rate."
        )
    output_file(out, "--out", NETCDF_SUFFIXES)  # the output-path policy of every command (microbeam.io)
    output_figure(plot)
    check_finite(q_f0, "--q-f0", "m", "1e-7")
    check_horizon(t_end, "--t-end", None)  # finite and > 0 before the model; the floor once it is built
    plant = Plant.from_model(scenario_model(config, modes, None, None, kinetics=kinetics))
    check_horizon(t_end, "--t-end", plant.model.omega1)
    ctrl = design_from_cli(config, a, eps, omega, si, gains_file, n_plant=plant.model.n_modes).controller
    spec = NoiseSpec.parse(noise) if noise is not None else None
    common = {"sensors": sensors, "observer": observer.value, "noise": spec, "tau_max": tau_max, "seed": seed}
    if as_map:
        _map(plant, ctrl, ax, common, out, plot, as_json)
        return
    rate = ax.get("fs", 1e6)
    impl = Implementation(
        rate, delay_seconds=ax.get("delay"), delay_samples=ax.get("delay_samples"), **common
    )
    if find_min_rate:
        from microbeam.implement import min_sample_rate

        res = min_sample_rate(plant, ctrl, impl, progress=not as_json)
        if as_json:
            print_json({"min_sample_rate_hz": res.rate_hz})
        else:
            say(f"min_sample_rate_hz: {res.rate_hz}" + (f" ({res.reason})" if res.reason else ""))
        write_figure(res.plot().figure if plot is not None else None, plot)
        return
    _single(plant, ctrl, impl, q_f0, t_end, monte_carlo, out, plot, as_json)


def _single(plant, ctrl, impl, q_f0, t_end, monte_carlo, out, plot, as_json) -> None:
    from microbeam.implement import analyse
    from microbeam.simulate import initial_state

    rep = analyse(
        plant,
        ctrl,
        impl,
        x0=initial_state(plant, q_f=q_f0),
        t_end=t_end,
        monte_carlo=monte_carlo,
        progress=not as_json,
    )
    summary = rep.to_dict()
    written = write_outputs(rep.hybrid.dataset, out, rep.plot() if plot is not None else None, plot)
    summary.update({k: v for k, v in written.items() if v is not None})
    if as_json:
        print_json(summary)
    else:
        keys = (
            "stable",
            "spectral_radius",
            "decay_rate_per_s",
            "min_sample_rate_hz",
            "delay_margin_s",
            "rms_tip_deflection_m",
            "rms_torque_N_m",
            "status",
            "tau_peak_N_m",
            "tau_max_over_peak",
            "monte_carlo",
            "out",
            "plot",
        )
        for k in keys:
            if k in summary:
                say(f"{k:>22}: {summary[k]}")
    if not rep.hybrid.status.success:
        raise CliExitError(4, f"the hybrid run ended with status {summary['status']}: "
                              f"{flag_advice(str(summary['message']), command_flags())}")


def _map(plant, ctrl, ax, common, out, plot, as_json) -> None:
    import numpy as np

    from microbeam.implement import Implementation, rate_map

    if not isinstance(ax.get("fs"), tuple):
        raise ParameterError("--map needs --fs LO HI N (sample rates in Hz), e.g. --fs 1e5 1e7 40.")
    unit = "samples" if "delay_samples" in ax else "s"
    lo, hi, n = ax["fs"]
    if lo <= 0:
        raise ParameterError(f"--fs {lo:g} {hi:g} {n} must have LO > 0 Hz.")
    dlo, dhi, dn = ax.get("delay_samples", ax.get("delay", (0.0, 0.0, 1)))
    rates, delays = np.geomspace(lo, hi, n), np.linspace(dlo, dhi, dn)
    ds = rate_map(
        plant, ctrl, Implementation(float(lo), **common), rates, delays, delay_unit=unit, progress=not as_json
    )
    summary = {
        "delays": delays.tolist(),
        "delay_unit": unit,
        "min_sample_rate_hz": [None if not np.isfinite(v) else float(v) for v in ds.min_sample_rate.values],
        "n_stable": int(ds.stable.sum()),
        "n_points": int(ds.stable.size),
    }
    fig = None
    if plot is not None:
        from microbeam.figures.digital import plot_rate_map

        fig = plot_rate_map(ds).figure
    written = write_outputs(ds, out, fig, plot)
    summary.update({k: v for k, v in written.items() if v is not None})
    if as_json:
        print_json(summary)
        return
    from microbeam.display import format_value

    console.print(table("Minimum stable rate per delay", (f"delay [{unit}]", "f* [Hz]"),
                        ((format_value(d), format_value(f)) for d, f in
                         zip(summary["delays"], summary["min_sample_rate_hz"], strict=True))))
    none = " (f* none: no stable rate found)" if None in summary["min_sample_rate_hz"] else ""
    say(f"stable map points: {summary['n_stable']} of {summary['n_points']}{none}")
    for k in ("out", "plot"):
        if k in summary:
            say(f"wrote {summary[k]}")
