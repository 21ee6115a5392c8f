"""Error of the reproduction's runs with DOPRI5 and DOP853 against a tight reference (a script, not a test).

The default method changed from ``dopri5`` to ``dop853`` (``microbeam.integrate.options``), which
changes the recorded reproduction (``scripts/behaviour_snapshot.py compare ... --all``) beyond the
snapshot's 1e-9. This script shows that each method's result lies within its own integration
error of the truth: every simulation of ``microbeam reproduce`` (Figs. 2, 3, 4 with its settings:
rtol 1e-10, atol 1e-12, 4001 samples) is run with both methods and with scipy's DOP853 at
rtol 1e-13, atol 1e-15 on the numpy right-hand side; printed is ``max |x - x_ref| / max |x_ref|``
per state variable, worst over the variables, and the DOPRI5 - DOP853 difference on that scale.

Usage::

    python benchmarks/check_default_method.py [--json out.json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from microbeam.model.spec import ModelSpec

VARS = ("q_f", "q_theta", "qdot_f", "qdot_theta")


def runs():
    """``(name, plant, controller, x0, t_end)`` of every simulation of the reproduction."""
    from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
    from microbeam.model.assembly import HubBeamModel
    from microbeam.model.plant import Plant
    from microbeam.paper.reproduce import FIG4_LENGTH_ERRORS, ReproduceSettings
    from microbeam.simulate import initial_state

    s = ReproduceSettings()
    model = HubBeamModel.from_device()
    plant = Plant.from_device(model.device, ModelSpec(1, model.theory))
    x0 = initial_state(plant, q_f=s.q_f0)
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS)
    c2 = design_controlled_lagrangian(model, DEFAULT_GAINS.replace(omegabar=0.0))
    out = [("figure2", plant, c2, x0, s.t_fig2), ("figure3", plant, ctrl, x0, s.t_fig3)]
    out += [(f"figure4_{dl:+.2f}", plant.perturbed("length", dl), ctrl, x0, s.t_fig4)
            for dl in FIG4_LENGTH_ERRORS]
    return out, s


def main(argv: list[str] | None = None) -> int:
    from microbeam.integrate import SolverOptions
    from microbeam.simulate import simulate

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    cases, s = runs()
    rows = []
    print(f"{'run':16s} {'dopri5 err':>11s} {'dop853 err':>11s} {'|dopri5 - dop853|':>18s}")
    for name, plant, ctrl, x0, t_end in cases:
        kw = {"n_save": s.n_save}
        ds = {m: simulate(plant, ctrl, x0, t_end, options=s.options.replace(method=m), **kw)
              for m in ("dopri5", "dop853")}
        exact = SolverOptions(method="scipy-DOP853", rtol=1e-13, atol=1e-15)
        ref = simulate(plant, ctrl, x0, t_end, options=exact, **kw)

        def err(a, b, ref=ref):
            return max(float(np.max(np.abs(a[v].values - b[v].values)) / np.max(np.abs(ref[v].values)))
                       for v in VARS)

        row = {"run": name, "dopri5": err(ds["dopri5"], ref), "dop853": err(ds["dop853"], ref),
               "difference": err(ds["dopri5"], ds["dop853"])}
        rows.append(row)
        print(f"{name:16s} {row['dopri5']:11.2e} {row['dop853']:11.2e} {row['difference']:18.2e}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
