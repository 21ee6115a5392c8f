"""Cost of the rigorous certificates of :mod:`microbeam.certify` (a script, not a test).

Three cases (issue 21's targets in brackets), each run once and reported with its verdict, the
number of sub-boxes enclosed and the wall time:

* ``one`` -- one parameter, the one-mode continuous loop under the paper's default gains,
  ``length=-0.07:0.5`` [< 1 s];
* ``two`` -- two parameters, ``length=-0.05:0.2,youngs_modulus=-0.1:0.1`` [< 30 s];
* ``sampled4`` -- the four-mode plant under the one-mode controller, sampled at ``--fs`` with
  ``--delay``, over ``length=-W:W`` (``--width``) [< 5 min on two cores], at most ``--max-boxes``;
* ``attraction`` -- the proved region of attraction of the nonlinear one-mode loop with
  ``tau_max = 1e-10`` N m (:func:`microbeam.certify.region_of_attraction`, bisection to 1e-3).

Usage::

    python benchmarks/bench_certify.py                 # all four
    python benchmarks/bench_certify.py --only one two --json certify.json
"""

from __future__ import annotations

import argparse
import json
import os
import time


def _case(name: str, args) -> dict:
    from microbeam.certify import certify
    from microbeam.control.gains import DEFAULT_GAINS
    from microbeam.control.lagrangian import design_controlled_lagrangian
    from microbeam.model.assembly import HubBeamModel
    from microbeam.model.plant import Plant

    model = HubBeamModel.from_device(n_modes=1)
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS)
    if name == "attraction":
        from microbeam.certify import region_of_attraction

        t0 = time.perf_counter()
        est = region_of_attraction(ctrl, 1e-10)
        wall = time.perf_counter() - t0
        return {"case": name, "uncertainty": "tau_max=1e-10 (region of attraction)", "n_modes": 1,
                "sample_rate_hz": None, "verdict": "proved", "sub_boxes": est.n_boxes,
                "undecided_volume": 0.0, "seconds": wall, **est.to_dict()}
    if name == "one":
        kw = {"plant": Plant.from_model(model), "uncertainty": "length=-0.07:0.5"}
    elif name == "two":
        kw = {"plant": Plant.from_model(model), "uncertainty": "length=-0.05:0.2,youngs_modulus=-0.1:0.1"}
    else:
        kw = {"plant": Plant.from_model(model, 4), "uncertainty": f"length={args.width}",
              "sample_rate_hz": args.fs, "delay_s": args.delay, "max_boxes": args.max_boxes}
    t0 = time.perf_counter()
    res = certify(controller=ctrl, **kw)
    wall = time.perf_counter() - t0
    return {"case": name, "uncertainty": kw["uncertainty"], "n_modes": kw["plant"].n_modes,
            "sample_rate_hz": kw.get("sample_rate_hz"), "verdict": res.verdict,
            "sub_boxes": res.evaluations, "undecided_volume": res.undecided_volume, "seconds": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    cases = ("one", "two", "sampled4", "attraction")
    ap.add_argument("--only", nargs="+", choices=cases, default=cases)
    ap.add_argument("--fs", type=float, default=2e6, help="sample rate [Hz] of the sampled case")
    ap.add_argument("--delay", type=float, default=0.25e-6, help="computation delay [s] of the sampled case")
    ap.add_argument("--width", type=float, default=0.001, help="half-width of the sampled case's length box")
    ap.add_argument("--max-boxes", type=int, default=400, help="most sub-boxes of the sampled case")
    ap.add_argument("--json", help="write the results to this JSON file")
    args = ap.parse_args()
    rows = []
    for name in args.only:
        row = _case(name, args)
        rows.append(row)
        print(f"{row['case']:9s} N={row['n_modes']} {row['uncertainty']:45s} {row['verdict']:14s} "
              f"{row['sub_boxes']:6d} sub-boxes  undecided {row['undecided_volume']:.3g}  "
              f"{row['seconds']:.2f} s", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"load_average": os.getloadavg(), "results": rows}, f, indent=2)


if __name__ == "__main__":
    main()
