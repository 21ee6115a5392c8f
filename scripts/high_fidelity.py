"""The paper's controller judged on the high-fidelity plant: Table 1 and a macro flexible link.

For each device the controlled-Lagrangian law is designed on the paper's one-mode model (eqs.
5-15) and run on plants with other kinetics and nonlinearity (issue 11, item 5):

* ``paper x stretching, N = 1``: the paper's own plant (the reference row);
* ``full x inextensible, N = 1`` and ``N = 4``: the rotating-frame kinetics of an inextensible
  cantilever (docs/theory/kinematics.md), one mode and with spillover into three more;
* ``conventional x stretching, N = 1``: the prematurely linearised kinetics.

Per plant it reports, with horizons in units of the first clamped-free period (so that the
microbeam and the metre-scale link are run alike, Table 1's horizons of Figs. 2-4 being 1, 3 and
8 ms = 13, 39 and 105 periods):

* Fig. 2 (omegabar = 0, no damping injection): the relative change of the shaped energy E-hat
  (exactly constant on the paper's plant, eq. 16);
* Fig. 3: E-hat(t_end)/E-hat(0) and the decay rate -max Re(lambda) of the linearised loop;
* Fig. 4: the stability verdict of the linearised loop at the paper's length errors -6, -7, -9 %;
* the critical length errors (lower, upper) of the linearised loop (eqs. 27-30);
* a set-point slew theta_d = 1 rad from rest: peak |tip deflection|, peak |torque|, final angle
  error and the 2 % settling time of the hub angle.

Usage::

    python scripts/high_fidelity.py [--json out.json] [--macro-gains gains.json]

``--macro-gains`` takes the JSON of ``microbeam tune --config examples/aluminium_link.toml ...
--json`` (the paper's default gains violate eq. 26 on that device); without it the gains of
MACRO_GAINS below are used.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from microbeam.closed_loop import linearize
from microbeam.control import DEFAULT_GAINS, Gains, design_controlled_lagrangian
from microbeam.control.gains_file import load_gains_file
from microbeam.integrate import SolverOptions
from microbeam.io import to_jsonable
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.scenario import load_config
from microbeam.model.spec import ModelSpec
from microbeam.robustness import critical_perturbations
from microbeam.simulate import initial_state, simulate

ROOT = Path(__file__).resolve().parents[1]
#: Gains of the aluminium link from ``microbeam tune --config examples/aluminium_link.toml
#: --uncertainty length=-0.1:0.1 --json`` (seed 0): worst-case decay 9.29 1/s over length +-10 %
#: (the paper's default gains violate eq. 26 on this device).
MACRO_GAINS = Gains(abar=(4.51796, 4.27177, 3.87555), epsbar=0.248934, omegabar=1.52831)
#: (plant kinetics, plant nonlinearity, plant modes, nonlinearity of the design model).
PLANTS = (("paper", "stretching", 1, "stretching"), ("conventional", "stretching", 1, "stretching"),
          ("full", "stretching", 1, "stretching"), ("paper", "inextensible", 1, "stretching"),
          ("full", "inextensible", 1, "stretching"), ("full", "inextensible", 4, "stretching"),
          ("full", "inextensible", 1, "inextensible"), ("full", "inextensible", 4, "inextensible"))
PERIODS = {"fig2": 13.1, "fig3": 39.4, "fig4": 105.1, "slew": 60.0}
OPTIONS = SolverOptions(method="dopri5", rtol=1e-10, atol=1e-12, max_steps=10**7, bound=1e6)


def _settling(t: np.ndarray, x: np.ndarray, target: float, band: float) -> float:
    """Last time |x - target| exceeds band (0 if never)."""
    out = np.flatnonzero(np.abs(x - target) > band)
    return float(t[out[-1]]) if out.size else 0.0


def study(device, gains: Gains, name: str) -> dict:
    """Every metric of the module docstring for one device."""
    period = 2 * np.pi / HubBeamModel.from_device(device, ModelSpec(1)).frequencies_locked[0]
    q0 = 1e-7 / TABLE1.thickness * device.thickness  # the paper's q_f(0), relative to the thickness
    rows = []
    for kinetics, nonlinearity, n, design_nl in PLANTS:
        design = HubBeamModel.from_device(device, ModelSpec(1, nonlinearity=design_nl))
        ctrl = design_controlled_lagrangian(design, gains)
        undamped = design_controlled_lagrangian(design, gains.replace(omegabar=0.0))
        slew = design_controlled_lagrangian(design, gains, target_angle=1.0)
        plant = Plant.from_device(device, ModelSpec(n, kinetics=kinetics, nonlinearity=nonlinearity))
        x0 = initial_state(plant, q_f=q0)
        row: dict = {"kinetics": kinetics, "nonlinearity": nonlinearity, "n_modes": n,
                     "design_nonlinearity": design_nl}
        ds2 = simulate(plant, undamped, x0, PERIODS["fig2"] * period, options=OPTIONS, n_save=2001)
        e2 = ds2.energy.values
        row["fig2_energy_change"] = float(np.max(np.abs(e2 - e2[0])) / e2[0])
        ds3 = simulate(plant, ctrl, x0, PERIODS["fig3"] * period, options=OPTIONS, n_save=2001)
        row["fig3_status"] = ds3.attrs["status"]
        row["fig3_energy_ratio"] = float(ds3.energy.values[-1] / ds3.energy.values[0])
        row["decay_rate_1_s"] = float(-linearize(plant, ctrl).max_real)
        row["fig4_stable"] = {f"{dl:+.2f}": bool(linearize(plant.with_changes({"length": dl}), ctrl).max_real
                                                 < 0) for dl in (-0.06, -0.07, -0.09)}
        crit = critical_perturbations(design, ctrl, "length", delta_range=(-0.3, 0.3), plant=plant)
        row["critical_length_error"] = {"lower": crit.lower.delta if crit.lower else None,
                                        "upper": crit.upper.delta if crit.upper else None}
        dss = simulate(plant, slew, initial_state(plant, q_f=0.0), PERIODS["slew"] * period,
                       options=OPTIONS, n_save=4001)
        t, th = dss.time.values, dss.q_theta.values
        row["slew"] = {"status": dss.attrs["status"],
                       "tip_peak_m": float(np.abs(dss.tip_deflection).max()),
                       "torque_peak_N_m": float(np.abs(dss.tau).max()),
                       "final_angle_error_rad": float(th[-1] - 1.0),
                       "settling_time_s": _settling(t, th, 1.0, 0.02),
                       "horizon_s": float(t[-1])}
        rows.append(row)
    return {"device": name, "device_parameters": device.to_dict(), "gains": gains.to_dict(),
            "first_period_s": float(period), "horizons_periods": PERIODS, "plants": rows}


def _print(result: dict) -> None:
    print(f"\n{result['device']}: first period {result['first_period_s']:.4g} s, gains {result['gains']}")
    head = (f"{'plant (design nonlinearity)':48s} {'fig2 dE/E':>10s} {'fig3 E/E0':>10s} {'decay 1/s':>10s} "
            f"{'fig4 -6/-7/-9%':>15s} {'crit. lower':>11s} {'crit. upper':>11s} {'slew tip':>10s} "
            f"{'slew tau':>10s} {'settle':>8s} slew")
    print(head)
    for r in result["plants"]:
        f4 = "/".join("S" if v else "U" for v in r["fig4_stable"].values())
        c = r["critical_length_error"]
        s = r["slew"]

        def fmt(x):
            return "none" if x is None else f"{x:+.5f}"

        label = f"{r['kinetics']} x {r['nonlinearity']}, N = {r['n_modes']} ({r['design_nonlinearity']})"
        print(f"{label:48s} "
              f"{r['fig2_energy_change']:10.3g} {r['fig3_energy_ratio']:10.3g} {r['decay_rate_1_s']:10.4g} "
              f"{f4:>15s} {fmt(c['lower']):>11s} {fmt(c['upper']):>11s} {s['tip_peak_m']:10.4g} "
              f"{s['torque_peak_N_m']:10.4g} {s['settling_time_s']:8.4g} {s['status']}")


def main(argv: list[str] | None = None) -> int:
    """Run the study for Table 1 and the aluminium link; print tables (and JSON with --json)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", type=Path, help="write the results as JSON")
    parser.add_argument("--macro-gains", type=Path, help="gains JSON for the aluminium link")
    args = parser.parse_args(argv)
    macro = load_config(ROOT / "examples" / "aluminium_link.toml").device
    macro_gains = load_gains_file(args.macro_gains) if args.macro_gains else MACRO_GAINS
    results = [study(TABLE1, DEFAULT_GAINS, "Table 1 microbeam"),
               study(macro, macro_gains, "aluminium link (examples/aluminium_link.toml)")]
    for r in results:
        _print(r)
    if args.json:
        args.json.write_text(json.dumps(to_jsonable(results), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
