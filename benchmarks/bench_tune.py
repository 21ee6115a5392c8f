"""Benchmark of the gain synthesis ``microbeam.control.tune`` (a script, not a unit test).

Scenario (the issue's target: one uncertain parameter, five gains, under a minute on 2 cores):
Table 1 device, one-mode design and plant, uncertainty ``length=-0.1:0.1``, objective ``decay``,
default search (differential evolution, 3 restarts x 300 generations x 75 candidates, 21 set
points per candidate, Nelder-Mead polish), the certificate (401-point grid, local search,
nonlinear confirmation), the proof of the final design (ball arithmetic, ``microbeam.certify``) and
the default gains certified beside it. Reported: wall time, CPU count, candidates, linearisations per
second, the certified worst-case decay rate and the defaults', the proof's verdict, sub-boxes and time.

``--nmode`` also times the N-mode family on the 8-mode plant (``--modes 8 --design-modes 8``,
``length=-0.05:0.05``, max nondimensional feedback gain 100).

Usage::

    python benchmarks/bench_tune.py            # the one-parameter, five-gain search
    python benchmarks/bench_tune.py --nmode    # and the 8-mode N-mode search
    python benchmarks/bench_tune.py --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time


def run(label: str, **kwargs) -> dict:
    """Time one :func:`microbeam.control.tune` call and summarise it."""
    from microbeam.control.tune import tune

    t0 = time.perf_counter()
    res = tune(**kwargs)
    wall = time.perf_counter() - t0
    out = {
        "case": label,
        "wall_s": wall,
        "candidates": res.evaluations,
        "linearisations": res.linearisations,
        "linearisations_per_s": res.linearisations / wall,
        "worst_case_decay_rate_1_s": res.worst_case_decay_rate,
        "worst_case_point": res.certificate.worst_case_point,
        "nominal_decay_rate_1_s": res.certificate.nominal_decay_rate,
        "verdict": None if res.certificate.nonlinear is None else res.certificate.nonlinear.verdict,
        "defaults_nominal_decay_rate_1_s": None
        if res.defaults is None
        else res.defaults["nominal_decay_rate_1_s"],
        "defaults_worst_case_decay_rate_1_s": None
        if res.defaults is None
        else res.defaults["worst_case_decay_rate_1_s"],
        "gains": res.gains.to_dict(),
        "bounds_active": res.search["bounds_active"],
        "proof_verdict": res.proof["verdict"],
        "proof_sub_boxes": sum(lp["sub_boxes"] for lp in res.proof["loops"]),
        "proof_s": res.proof["seconds"],
    }
    d_nom, d_worst = out["defaults_nominal_decay_rate_1_s"], out["defaults_worst_case_decay_rate_1_s"]
    print(f"{label}: {wall:.1f} s wall, {res.evaluations} candidates, {res.linearisations} linearisations "
          f"({out['linearisations_per_s']:.0f}/s); certified worst-case decay "
          f"{res.worst_case_decay_rate:.6g} 1/s at {res.certificate.worst_case_point} ({out['verdict']}); "
          f"defaults: nominal {d_nom:.6g} 1/s, worst case {d_worst:.6g} 1/s; proof {out['proof_verdict']} "
          f"in {out['proof_sub_boxes']} sub-boxes, {out['proof_s']:.2f} s")
    return out


def main() -> None:
    """Run the benchmark (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nmode", action="store_true", help="also time the 8-mode N-mode search")
    ap.add_argument("--json", help="write the figures as JSON to this file")
    args = ap.parse_args()
    from microbeam.control import TuneObjective
    from microbeam.control.tune import tune

    tune("length=-0.1:0.1", maxiter=2, restarts=1, confirm=False)  # compile the engines first (numba cache)
    info = {
        "cpu_count": os.cpu_count(),
        "affinity": len(os.sched_getaffinity(0)),
        "python": platform.python_version(),
    }
    print(f"machine: {info}")
    cases = [run("1 parameter, 5 gains (length=-0.1:0.1)", uncertainty="length=-0.1:0.1", seed=0)]
    if args.nmode:
        cases.append(
            run(
                "8-mode N-mode family (length=-0.05:0.05, max gain 100)",
                uncertainty="length=-0.05:0.05",
                n_modes=8,
                design_modes=8,
                objective=TuneObjective(max_feedback_gain=100.0),
                seed=0,
            )
        )
    if args.json:
        from microbeam.io import write_json_atomic

        write_json_atomic({"machine": info, "cases": cases}, args.json)
    else:
        print(json.dumps({"machine": info}, indent=1))


if __name__ == "__main__":
    main()
