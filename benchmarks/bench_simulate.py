"""Warm cost of one :func:`microbeam.simulate.simulate` call beside its kernel (a script, not a test).

The Fig. 3 closed loop (controlled Lagrangian on the one-mode design model, DEFAULT_GAINS,
q_f0 = 1e-7 m, 3 ms, 2,001 samples) on plants with N = 1 and 2 modes. Per round every
case runs once, interleaved, for ``--reps`` rounds; the median per case is printed:

* ``kernel``   -- :func:`microbeam.integrate.run_method` alone on the packed system (the
  integration and its dense output, nothing else);
* ``arrays``   -- :func:`microbeam.simulate.simulate_arrays` (feedback law, system packing,
  kernel, torque, energy and its rate, tip, attributes; no Dataset);
* ``simulate`` -- :func:`microbeam.simulate.simulate` (the same and the Dataset).

Usage::

    python benchmarks/bench_simulate.py [--reps 200] [--json simulate.json]
    PYTHONPATH=/path/to/other/checkout/src python benchmarks/bench_simulate.py   # another version

(``arrays`` is skipped where the checkout has no ``simulate_arrays``.) Times are
milliseconds of wall time and of process CPU time (one thread); the load average is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    """Time the cases and print the medians [ms]."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--modes", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--json", help="write the results here")
    a = ap.parse_args(argv)

    import microbeam.simulate as sim
    from microbeam.closed_loop import nondim_system
    from microbeam.control import design_controlled_lagrangian
    from microbeam.control.gains import DEFAULT_GAINS
    from microbeam.integrate import SolverOptions, run_method
    from microbeam.model import HubBeamModel, Plant

    ctrl = design_controlled_lagrangian(HubBeamModel.from_device(n_modes=1), DEFAULT_GAINS)
    t_end, n_save = 3e-3, 2001
    cases = {}
    for n in a.modes:
        plant = Plant.from_device(n_modes=n)
        x0 = sim.initial_state(plant)
        loop = nondim_system(plant, ctrl.feedback_law(n))
        y0 = loop.scales.to_nondim(x0)
        s_end = t_end / loop.scales.time
        s_save = np.linspace(0.0, s_end, n_save)
        opts = SolverOptions.resolve(None)

        def kernel(loop=loop, y0=y0, s_end=s_end, s_save=s_save, opts=opts):
            return run_method(loop.system, y0, s_end, s_save, opts)

        cases[f"N={n} kernel"] = kernel
        if hasattr(sim, "simulate_arrays"):
            cases[f"N={n} arrays"] = lambda plant=plant, x0=x0: sim.simulate_arrays(plant, ctrl, x0, t_end)
        cases[f"N={n} simulate"] = lambda plant=plant, x0=x0: sim.simulate(plant, ctrl, x0, t_end)
    for f in cases.values():  # compile / load the kernels, warm the caches
        f()
    times = {k: [] for k in cases}
    cpu = {k: [] for k in cases}
    for _ in range(a.reps):
        for k, f in cases.items():
            c0, t0 = time.process_time(), time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    print(f"load average {os.getloadavg()[0]:.2f}; {a.reps} interleaved rounds, median [ms] "
          f"(wall, and CPU of the process: on a loaded machine CPU is the fairer figure)")
    res = {"load_average": os.getloadavg(), "median_ms": {}, "median_cpu_ms": {}}
    for k in cases:
        res["median_ms"][k] = 1e3 * statistics.median(times[k])
        res["median_cpu_ms"][k] = 1e3 * statistics.median(cpu[k])
        print(f"  {k:16s} wall {res['median_ms'][k]:8.3f}  cpu {res['median_cpu_ms'][k]:8.3f}")
    for n in a.modes:
        kern = res["median_cpu_ms"][f"N={n} kernel"]
        for what in ("arrays", "simulate"):
            key = f"N={n} {what}"
            if key in res["median_cpu_ms"]:
                print(f"  N={n} {what} CPU overhead over the kernel: "
                      f"{res['median_cpu_ms'][key] - kern:.3f} ms")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
