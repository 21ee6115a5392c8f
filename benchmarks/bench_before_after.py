"""N-mode cost before and after the engine work, and ``full`` vs ``paper`` kinetics (a script, not a test).

Two measurements, each in one run with interleaved rounds (every case once per round,
``--reps`` rounds, the median per case):

* ``modes`` -- the Fig. 3 closed loop (``paper`` kinetics) at N = 1, 2, 4, 8 with the
  engines of commit e0b787f ("before": scalar DOPRI5 ``integrate_dopri5`` and its
  lane-batched ``integrate_batch``) against today's (scalar and batched, DOPRI5 and
  DOP853). The before engines run in a worker process importing a checkout of that commit
  (``--before``, made with ``git worktree add /tmp/wt_before e0b787f``) that stays alive for
  the whole run, so its rounds interleave with today's; it receives the same arrays (the
  fields of today's ``PolySystem``), the same initial states, tolerances, lanes and chunk.
  Every engine's final state is checked against scipy's DOP853 at ``--ref-rtol`` on the
  package's numpy right-hand side.
* ``kinetics`` -- the same closed loop with the plant's ``full`` kinetic energy
  (configuration-dependent mass, centrifugal and Coriolis forces) against ``paper``, today's
  scalar and batched DOP853, N = 1, 2, 4, 8, the cost ratio full/paper per engine and N, and
  each final-state error against its own scipy reference (``rhs_full_np`` for ``full``).

Usage::

    git -C . worktree add /tmp/wt_before e0b787f        # once
    python benchmarks/bench_before_after.py --json before_after.json
    python benchmarks/bench_before_after.py --only kinetics --reps 3

Times are seconds per trajectory (batched: wall time of the batch over its lanes, on all
numba threads). The load average at the start is in the JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from microbeam.model.spec import ModelSpec

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

T_END = 50.0
RTOL, ATOL = 1e-8, 1e-10
FIELDS = ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm", "kc", "tau0", "tip")


# ------------------------------------------------------------------------------------------
# the worker: the engines of the before commit, driven over stdin/stdout (one JSON line each)
# ------------------------------------------------------------------------------------------


def worker(data_dir: str) -> int:
    """Serve ``{"N", "engine", "lanes", "chunk"}`` requests with the engines importable here."""
    import microbeam
    from microbeam.integrate import PolySystem, integrate_batch, integrate_dopri5

    systems = {}
    print(json.dumps({"ready": microbeam.__file__}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        N = req["N"]
        if N not in systems:
            z = np.load(os.path.join(data_dir, f"modes{N}.npz"))
            s = PolySystem(**{k: z[k] for k in FIELDS})
            systems[N] = (s, z["y0"], z["Y0"], s.rhs_np(0.0, z["y0"]))
        s, y0, Y0, f0 = systems[N]
        lanes = req["lanes"]
        t0 = time.perf_counter()
        if req["engine"] == "scalar":
            r = integrate_dopri5(s, y0, T_END, rtol=RTOL, atol=ATOL)
            out = {"y": r.y_final.tolist(), "fev": int(r.n_fev), "status": int(r.status)}
        else:
            b = integrate_batch(s, Y0[:lanes], T_END, rtol=RTOL, atol=ATOL, chunk=req["chunk"])
            out = {"y": b.y_final[[0, lanes - 1]].tolist(), "fev": float(np.mean(b.n_fev)),
                   "status": int(np.max(b.status))}
        out["dt"] = time.perf_counter() - t0
        out["f0"] = f0.tolist()
        print(json.dumps(out), flush=True)
    return 0


class Before:
    """A worker process running the engines of a checkout of the before commit."""

    def __init__(self, checkout: str, data_dir: str):
        src = os.path.join(checkout, "src")
        if not os.path.isdir(os.path.join(src, "microbeam")):
            raise SystemExit(f"{checkout} is not a checkout of microbeam; run "
                             f"`git worktree add {checkout} e0b787f` first.")
        env = {**os.environ, "PYTHONPATH": src}
        self.proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", data_dir],
                                     env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        ready = json.loads(self.proc.stdout.readline())["ready"]
        if not ready.startswith(os.path.abspath(src)):
            raise SystemExit(f"the worker imported {ready}, not the checkout {src}")
        self.where = ready

    def __call__(self, **req) -> dict:
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


# ------------------------------------------------------------------------------------------
# the problems
# ------------------------------------------------------------------------------------------


def closed_loop(N: int, kinetics: str = "paper"):
    """The Fig. 3 closed loop with an N-mode plant of the given kinetics: ``(system, y0)``."""
    from microbeam.closed_loop import nondim_system
    from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
    from microbeam.model.assembly import HubBeamModel
    from microbeam.model.plant import Plant
    from microbeam.simulate import initial_state

    design = HubBeamModel.from_device(spec=ModelSpec(1))
    plant = Plant.from_device(design.device, ModelSpec(N, "paper", kinetics=kinetics))
    ctrl = design_controlled_lagrangian(design, DEFAULT_GAINS)
    loop = nondim_system(plant, ctrl.feedback_law(N))
    return loop.system, loop.scales.to_nondim(initial_state(plant, q_f=1e-7))


def lane_states(y0: np.ndarray, lanes: int) -> np.ndarray:
    """``lanes`` initial states: ``q_f(0)`` scaled by 0.99 ... 1.01."""
    Y0 = np.tile(y0, (lanes, 1))
    Y0[:, 0] *= np.linspace(0.99, 1.01, lanes)
    return Y0


def reference(system, y0, rtol: float) -> np.ndarray:
    from scipy.integrate import solve_ivp

    sol = solve_ivp(system.rhs_np, (0.0, T_END), y0, method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    return sol.y[:, -1]


def rel_error(y, ref) -> float:
    y, ref = np.atleast_2d(y), np.atleast_2d(ref)
    return float(np.max(np.abs(y - ref)) / np.max(np.abs(ref)))


def _today(system, y0, Y0, engine: str, method: str, lanes: int, chunk: int) -> dict:
    from microbeam.integrate import integrate_batch, integrate_rk

    t0 = time.perf_counter()
    if engine == "scalar":
        r = integrate_rk(system, y0, T_END, method=method, rtol=RTOL, atol=ATOL)
        out = {"y": r.y_final, "fev": r.n_fev, "status": int(r.status)}
    else:
        b = integrate_batch(system, Y0[:lanes], T_END, method=method, rtol=RTOL, atol=ATOL, chunk=chunk)
        out = {"y": b.y_final[[0, lanes - 1]], "fev": float(np.mean(b.n_fev)),
               "status": int(np.max(b.status))}
    out["dt"] = time.perf_counter() - t0
    return out


def _median_rounds(cases: dict, reps: int) -> dict:
    """Every case once to warm up, then ``reps`` interleaved rounds; the last result and median time."""
    for fn in cases.values():
        fn()
    times = {k: [] for k in cases}
    last = {}
    for _ in range(reps):
        for k, fn in cases.items():
            last[k] = fn()
            times[k].append(last[k]["dt"])
    return {k: {**last[k], "dt": float(np.median(times[k]))} for k in cases}


def run_modes(args, data_dir: str) -> list[dict]:
    """Before vs after, N = ``args.modes``, ``paper`` kinetics."""
    problems = {}
    for N in args.modes:
        s, y0 = closed_loop(N)
        lanes = args.lanes[N]
        Y0 = lane_states(y0, lanes)
        np.savez(os.path.join(data_dir, f"modes{N}.npz"), y0=y0, Y0=Y0,
                 **{k: np.asarray(getattr(s, k)) for k in FIELDS})
        ref = reference(s, y0, args.ref_rtol)
        ref_lanes = np.array([reference(s, Y0[0], args.ref_rtol), reference(s, Y0[-1], args.ref_rtol)])
        problems[N] = (s, y0, Y0, np.array([ref]), ref_lanes, lanes)
    before = Before(args.before, data_dir)
    try:
        cases = {}
        for N, (s, y0, Y0, _, _, lanes) in problems.items():
            cases[(N, "before", "scalar", "dopri5")] = lambda N=N, L=lanes: before(
                N=N, engine="scalar", lanes=L, chunk=args.chunk)
            cases[(N, "before", "batched", "dopri5")] = lambda N=N, L=lanes: before(
                N=N, engine="batched", lanes=L, chunk=args.chunk)
            for method in ("dopri5", "dop853"):
                for engine in ("scalar", "batched"):
                    cases[(N, "after", engine, method)] = (
                        lambda s=s, y0=y0, Y0=Y0, e=engine, m=method, L=lanes: _today(
                            s, y0, Y0, e, m, L, args.chunk))
        res = _median_rounds(cases, args.reps)
    finally:
        before.close()
    rows = []
    for (N, when, engine, method), r in res.items():
        s, y0, _, ref1, ref2, lanes = problems[N]
        f_today = s.rhs_np(0.0, y0)
        rec = {"n_modes": N, "version": when, "engine": engine, "method": method,
               "lanes": 1 if engine == "scalar" else lanes,
               "s_per_traj": r["dt"] / (1 if engine == "scalar" else lanes), "fev": r["fev"],
               "status": r["status"], "rel_error": rel_error(r["y"], ref1 if engine == "scalar" else ref2)}
        if when == "before":
            rec["rhs_mismatch"] = rel_error(np.array(r["f0"]), f_today)  # same problem: ~1e-16
        rows.append(rec)
    for N in problems:
        for engine in ("scalar", "batched"):
            b = next(r for r in rows
                     if r["n_modes"] == N and r["version"] == "before" and r["engine"] == engine)
            for r in rows:
                if r["n_modes"] == N and r["engine"] == engine:
                    r["speedup_vs_before"] = b["s_per_traj"] / r["s_per_traj"]
    return rows


def run_kinetics(args) -> list[dict]:
    """``full`` vs ``paper`` kinetics with today's DOP853, N = ``args.modes``."""
    problems = {}
    for N in args.modes:
        for kin in ("paper", "full"):
            s, y0 = closed_loop(N, kin)
            lanes = args.lanes[N]
            Y0 = lane_states(y0, lanes)
            refs = np.array([reference(s, y, args.ref_rtol) for y in (y0, Y0[0], Y0[-1])])
            problems[(N, kin)] = (s, y0, Y0, refs, lanes)
    cases = {}
    for (N, kin), (s, y0, Y0, _, lanes) in problems.items():
        for engine in ("scalar", "batched"):
            cases[(N, kin, engine)] = lambda s=s, y0=y0, Y0=Y0, e=engine, L=lanes: _today(
                s, y0, Y0, e, "dop853", L, args.chunk)
    res = _median_rounds(cases, args.reps)
    rows = []
    for (N, kin, engine), r in res.items():
        s, y0, _, refs, lanes = problems[(N, kin)]
        n = 1 if engine == "scalar" else lanes
        rows.append({"n_modes": N, "kinetics": kin, "engine": engine, "lanes": n, "s_per_traj": r["dt"] / n,
                     "fev": r["fev"], "status": r["status"],
                     "rel_error": rel_error(r["y"], refs[:1] if engine == "scalar" else refs[1:])})
    for r in rows:
        p = next(q for q in rows if q["n_modes"] == r["n_modes"] and q["engine"] == r["engine"]
                 and q["kinetics"] == "paper")
        r["full_over_paper"] = r["s_per_traj"] / p["s_per_traj"]
    return rows


def markdown(res: dict) -> str:
    """The tables of docs/benchmarks.md from a run."""
    out = [f"Load average (1 min) at the start: {res['loadavg_1min_at_start']:.2f}; "
           f"{res['numba_threads']} numba threads; lanes {res['lanes']}, chunk {res['chunk']}.", ""]
    if res.get("modes"):
        out += ["| N | engine | version | method | s per trajectory | x before | evaluations | rel. error |",
                "|---:|---|---|---|---:|---:|---:|---:|"]
        for r in res["modes"]:
            out.append(f"| {r['n_modes']} | {r['engine']} | {r['version']} | {r['method']} | "
                       f"{r['s_per_traj']:.3g} | {r['speedup_vs_before']:.2f} | {r['fev']:,.0f} | "
                       f"{r['rel_error']:.1e} |")
        out.append("")
    if res.get("kinetics"):
        out += ["| N | engine | kinetics | s per trajectory | full / paper | evaluations | rel. error |",
                "|---:|---|---|---:|---:|---:|---:|"]
        for r in res["kinetics"]:
            out.append(f"| {r['n_modes']} | {r['engine']} | {r['kinetics']} | {r['s_per_traj']:.3g} | "
                       f"{r['full_over_paper']:.2f} | {r['fev']:,.0f} | {r['rel_error']:.1e} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--before", default="/tmp/wt_before", help="checkout of commit e0b787f")
    ap.add_argument("--only", choices=("modes", "kinetics"), help="one of the two measurements")
    ap.add_argument("--modes", default="1,2,4,8", help="mode counts N, comma-separated")
    ap.add_argument("--lanes", default="1:256,2:256,4:64,8:64", help="batched lanes per N (N:lanes,...)")
    ap.add_argument("--chunk", type=int, default=32, help="lanes per work item (both versions)")
    ap.add_argument("--reps", type=int, default=3, help="interleaved rounds (median per case)")
    ap.add_argument("--ref-rtol", type=float, default=1e-12, help="rtol of the scipy DOP853 reference")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--markdown", help="print the tables of docs/benchmarks.md from this JSON and exit")
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.worker)
    if args.markdown:
        with open(args.markdown, encoding="utf-8") as fh:
            print(markdown(json.load(fh)))
        return 0
    import numba

    args.modes = [int(v) for v in args.modes.split(",")]
    args.lanes = {int(k): int(v) for k, v in (p.split(":") for p in args.lanes.split(","))}
    res = {"loadavg_1min_at_start": os.getloadavg()[0], "numba_threads": numba.get_num_threads(),
           "lanes": args.lanes, "chunk": args.chunk, "reps": args.reps, "ref_rtol": args.ref_rtol,
           "rtol": RTOL, "atol": ATOL, "t_end_nondim": T_END}
    if args.only in (None, "modes"):
        with tempfile.TemporaryDirectory() as d:
            res["modes"] = run_modes(args, d)
    if args.only in (None, "kinetics"):
        res["kinetics"] = run_kinetics(args)
    res["loadavg_1min_at_end"] = os.getloadavg()[0]
    print(markdown(res))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=2, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
