"""Benchmark of the hybrid simulation's compiled inner loop (a script, not a unit test).

Scenario: Table 1 device, one mode, ``DEFAULT_GAINS``, ``x0 = initial_state(plant, q_f=1e-7)``,
``f_s = 2 MHz``, one sample of computation delay. Timed, after one warm-up call (numba compiles
or loads its cache):

* ``simulate_hybrid`` for 10^5 samples with the law on the exact state (1 RK4 step per sample);
* the same with the Kalman predictor on the hub-angle and tip sensors, the default noise,
  18-bit ADCs, 16-bit DAC and ``tau_max = 100 pN m``;
* the same with 8 RK4 steps per sample;
* ``monte_carlo_rms`` (20 chains of about 46,000 samples each).

For each: wall time, samples per second and the cost per sample. ``--samples N`` changes the run
length, ``--json out.json`` also writes the numbers.

Usage::

    python benchmarks/bench_implement.py
"""

from __future__ import annotations

import argparse
import json
import platform
import time


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100_000, help="samples per timed run")
    ap.add_argument("--json", default=None, help="write the results to this JSON file")
    args = ap.parse_args(argv)

    from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
    from microbeam.implement import DEFAULT_NOISE, Implementation, monte_carlo_rms, simulate_hybrid
    from microbeam.model.assembly import HubBeamModel
    from microbeam.simulate import initial_state

    model = HubBeamModel.from_device()
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS)
    x0 = initial_state(model, q_f=1e-7)
    fs = 2e6
    t_end = args.samples / fs
    cases = {
        "exact state": (Implementation(fs, delay_samples=1), None),
        "Kalman, noise, ADC/DAC, saturation": (
            Implementation(fs, delay_samples=1, observer="kalman", noise=DEFAULT_NOISE, tau_max=1e-10), None),
        "Kalman, noise, 8 RK4 steps per sample": (
            Implementation(fs, delay_samples=1, observer="kalman", noise=DEFAULT_NOISE, tau_max=1e-10), 8),
    }
    rows = []
    for name, (impl, substeps) in cases.items():
        simulate_hybrid(model, ctrl, impl, x0, 1e-5, substeps=substeps)  # warm-up: compile / load the cache
        t0 = time.perf_counter()
        res = simulate_hybrid(model, ctrl, impl, x0, t_end, substeps=substeps)
        wall = time.perf_counter() - t0
        n = res.to_dict()["n_samples"]
        rows.append({"case": name, "samples": n, "substeps": res.to_dict()["substeps"], "wall_s": wall,
                     "samples_per_s": n / wall, "us_per_sample": 1e6 * wall / n})
    impl = Implementation(fs, delay_samples=1, observer="kalman", noise=DEFAULT_NOISE)
    t0 = time.perf_counter()
    mc = monte_carlo_rms(model, ctrl, impl, n_chains=20)
    wall = time.perf_counter() - t0
    n = mc.n_chains * (mc.n_burn + mc.n_record)
    rows.append({"case": "Monte Carlo, 20 chains", "samples": n, "substeps": 1, "wall_s": wall,
                 "samples_per_s": n / wall, "us_per_sample": 1e6 * wall / n})
    print(f"microbeam hybrid simulation benchmark ({platform.processor() or platform.machine()}, "
          f"python {platform.python_version()})")
    head = ('case', 'samples', 'RK4/sample', 'wall [s]', 'samples/s', 'us/sample')
    print(f"{head[0]:<42} {head[1]:>9} {head[2]:>10} {head[3]:>9} {head[4]:>11} {head[5]:>9}")
    for r in rows:
        print(f"{r['case']:<42} {r['samples']:>9d} {r['substeps']:>10d} {r['wall_s']:>9.3f} "
              f"{r['samples_per_s']:>11.3g} {r['us_per_sample']:>9.3f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
