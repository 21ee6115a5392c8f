"""``microbeam spinup``: the beam under a prescribed hub motion (:mod:`microbeam.prescribed`).

The hub is driven, not controlled: a smooth spin-up to ``--omega-s`` over ``--t-ramp`` (the
benchmark of Kane, Ryan & Banerjee 1987), a rest-to-rest ``--motion slew`` by ``--angle``, or
a ``--motion constant-rate``. The plant's kinetics default to ``full`` and its nonlinearity to
``inextensible`` unless the scenario or the flags say otherwise
(:data:`microbeam.prescribed.PRESCRIBED_DEFAULTS`): the spin-up is the test of the
rotating-frame kinetics (docs/theory/kinematics.md). A run whose tip deflection exceeds the beam
length is ``diverged`` (exit status 4); its finite samples are still written.
"""

from __future__ import annotations

import enum
import math
from typing import Annotated

import typer

from microbeam.cli.checks import check_horizon, command_flags, flag_advice
from microbeam.cli.common import (
    DEFAULT_CLI_METHOD,
    NETCDF_SUFFIXES,
    AtolOpt,
    CliExitError,
    ConfigOpt,
    DatasetOutOpt,
    FigureOpt,
    JsonOpt,
    MethodOpt,
    ModesOpt,
    RtolOpt,
    output_figure,
    output_file,
    print_summary,
    write_outputs,
)

__all__ = ["Motion", "spinup_cmd"]


class Motion(enum.StrEnum):
    """Prescribed hub motions selectable on the command line."""

    spin_up = "spin-up"
    slew = "slew"
    constant_rate = "constant-rate"


def _positive(value: float, flag: str, example: str) -> None:
    if not (math.isfinite(value) and value > 0):
        raise CliExitError(2, f"error: {flag} {value!r} must be a finite number > 0, e.g. {flag} {example}.")


def spinup_cmd(
    config: ConfigOpt = None,
    omega_s: Annotated[float | None, typer.Option("--omega-s", help="Final hub rate Omega_s [rad/s] "
                                                  "(spin-up, constant-rate).")] = None,
    t_ramp: Annotated[float | None, typer.Option("--t-ramp", help="Duration T of the spin-up or slew [s].")]
    = None,
    t_end: Annotated[float | None, typer.Option("--t-end", help="Horizon [s]; default 4/3 of --t-ramp.")]
    = None,
    motion: Annotated[Motion, typer.Option("--motion", help="spin-up (theta_t = Omega_s/T (t - T/(2 pi) "
                                           "sin(2 pi t/T)), then Omega_s), slew (rest to rest by --angle) "
                                           "or constant-rate.")] = Motion.spin_up,
    angle: Annotated[float | None, typer.Option("--angle", help="Slew angle [rad] (--motion slew).")] = None,
    modes: ModesOpt = None,
    kinetics: Annotated[str | None, typer.Option("--kinetics", help="paper, conventional or full "
                                                 "(default: the scenario's, else full).")] = None,
    nonlinearity: Annotated[str | None, typer.Option("--nonlinearity", help="stretching, inextensible or "
                                                     "linear (default: the scenario's, else inextensible).")]
    = None,
    method: MethodOpt = DEFAULT_CLI_METHOD,
    rtol: RtolOpt = 1e-10,
    atol: AtolOpt = 1e-12,
    out: DatasetOutOpt = None,
    plot: FigureOpt = None,
    as_json: JsonOpt = False,
) -> None:
    """Drive the hub through a prescribed motion (spin-up, slew) and report the beam and torque.

    Example (Kane, Ryan & Banerjee's beam in a scenario file): microbeam spinup --config krb.toml
    --omega-s 10 --t-ramp 15 --t-end 20 --modes 5.
    """
    from microbeam.integrate import SolverOptions, Status
    from microbeam.model.plant import Plant
    from microbeam.model.plausibility import check_hub_rate
    from microbeam.model.scenario import load_config
    from microbeam.prescribed import PRESCRIBED_DEFAULTS, HubMotion, simulate_prescribed

    output_file(out, "--out", NETCDF_SUFFIXES)
    output_figure(plot)
    opts = SolverOptions(method=method, rtol=rtol, atol=atol)
    if motion is Motion.slew:
        if angle is None or omega_s is not None:
            raise CliExitError(2, "error: --motion slew takes --angle [rad] and --t-ramp [s], not --omega-s; "
                                  "e.g. --motion slew --angle 1 --t-ramp 0.5.")
        value = angle
    else:
        if omega_s is None or angle is not None:
            raise CliExitError(2, f"error: --motion {motion.value} takes --omega-s [rad/s], not --angle; "
                                  f"e.g. --omega-s 10.")
        value = omega_s
    if not math.isfinite(value):
        raise CliExitError(2, f"error: the {'angle' if motion is Motion.slew else 'rate'} {value!r} must be "
                              f"a finite number.")
    if t_ramp is None:
        if motion is not Motion.constant_rate:
            raise CliExitError(2, f"error: --motion {motion.value} needs --t-ramp, the duration of the "
                                  f"manoeuvre [s]; e.g. --t-ramp 15.")
        if t_end is None:
            raise CliExitError(2, "error: --motion constant-rate needs --t-end, the horizon [s].")
        t_ramp = 1.0
    _positive(t_ramp, "--t-ramp", "15")
    t_end = 4.0 / 3.0 * t_ramp if t_end is None else t_end
    _positive(t_end, "--t-end", "20")
    scenario = load_config(config)
    spec = scenario.model_spec(PRESCRIBED_DEFAULTS, n_modes=modes, kinetics=kinetics,
                               nonlinearity=nonlinearity)
    if motion is not Motion.slew:  # a tip at the speed of sound is no beam (1e308 overflowed the run)
        check_hub_rate(scenario.device, value, "--omega-s")
    plant = Plant.from_device(scenario.device, spec)
    if motion is not Motion.constant_rate:
        check_horizon(t_ramp, "--t-ramp", plant.model.omega1, "15")
    check_horizon(t_end, "--t-end", plant.model.omega1, "20")
    ds = simulate_prescribed(plant, HubMotion(motion.value, value, t_ramp), t_end, options=opts)
    fig = None
    if plot is not None:
        from microbeam.figures.hubmotion import plot_prescribed

        fig = plot_prescribed(ds)
    written = write_outputs(ds, out, fig, plot)
    a = ds.attrs
    summary = {
        "status": a["status"],
        "message": a["message"],
        "motion": HubMotion(motion.value, value, t_ramp).to_dict(),
        "n_modes": spec.n_modes,
        "kinetics": str(spec.kinetics),
        "nonlinearity": str(spec.nonlinearity),
        "t_final_s": a["t_final_s"],
        "tip_deflection_min_m": a["tip_deflection_min_m"],
        "tip_deflection_max_m": a["tip_deflection_max_m"],
        "tip_deflection_final_m": a["tip_deflection_final_m"],
        "torque_max_N_m": a["torque_max_N_m"],
        "n_accepted": a["n_accepted"],
        "max_slope": a["max_slope"],
        "validity": a["validity"],
        **written,
    }
    print_summary(summary, as_json, width=22, skip=("motion",))
    if not Status.of(ds).success:
        raise CliExitError(4, f"spin-up ended with status {a['status']}: "
                              f"{flag_advice(a['message'], command_flags())}")
