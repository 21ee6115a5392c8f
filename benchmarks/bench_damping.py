"""Cost of structural damping in the scalar engine (a script, not a test).

The controlled Lagrangian (DEFAULT_GAINS, one-mode design) on the Table 1 plant with N = 1 and 3
modes, undamped and with ``damping_ratio = 1e-3``, integrated by the scalar DOP853 engine
(:func:`microbeam.integrate.run_method`, rtol 1e-10) over 3000 / omega_1 from ``q_f = h``. Each
case is compiled and run once, then timed ``--reps`` times; the best time and the time per
evaluation of the right-hand side are printed. An undamped one-mode plant runs the unrolled
one-mode form, a damped one the general constant-mass form (docs/high_fidelity.md).

Usage::

    python benchmarks/bench_damping.py [--reps 7]
    PYTHONPATH=/path/to/other/checkout/src python benchmarks/bench_damping.py --undamped-only
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from microbeam.closed_loop import nondim_system
from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
from microbeam.integrate import SolverOptions, run_method
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant


def main() -> None:
    """Time every case and print one line each."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=7, help="timed runs per case (the best is printed)")
    ap.add_argument("--undamped-only", action="store_true", help="for a checkout without damping_ratio")
    args = ap.parse_args()
    ctrl = design_controlled_lagrangian(HubBeamModel.from_device(), DEFAULT_GAINS)
    opts = SolverOptions(method="dop853", rtol=1e-10, atol=1e-12)
    for n in (1, 3):
        for zeta in (0.0,) if args.undamped_only else (0.0, 1e-3):
            plant = Plant.from_device(TABLE1.replace(damping_ratio=zeta) if zeta else TABLE1, n)
            system = nondim_system(plant, ctrl.feedback_law(n)).system
            y0 = np.zeros(system.n_states)
            y0[0] = 1.0
            run_method(system, y0, 10.0, np.array([0.0, 10.0]), opts)  # compile / load the cache
            best, run = np.inf, None
            for _ in range(args.reps):
                t0 = time.perf_counter()
                run = run_method(system, y0, 3000.0, np.array([0.0, 3000.0]), opts)
                best = min(best, time.perf_counter() - t0)
            print(f"N = {n}, zeta = {zeta:g}: {best * 1e3:.2f} ms, {run.n_accepted} steps, "
                  f"{best / run.n_fev * 1e9:.1f} ns per right-hand side")


if __name__ == "__main__":
    main()
