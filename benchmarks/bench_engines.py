"""Honest benchmark of the integration engines on the Fig. 3 scenario (a script, not a unit test).

One run, the same problem for every engine, interleaved repetitions (every engine once per
round, ``--reps`` rounds, the median per engine), the final-state error of every engine --
batched lanes included -- against a tight DOP853 reference (scipy, rtol 1e-13), and the fair
baselines: scipy RK45 with a hand-written right-hand side, numbalsoda's DOP853 (C, optional:
``pip install numbalsoda``, which builds with cmake and a Fortran compiler, e.g. Debian's
``gfortran``) and diffrax's Dopri5 under ``jax.vmap`` (optional: ``pip install jax diffrax``).
Scenario: Table 1 device, one mode, ``DEFAULT_GAINS``, ``q_f(0) = 1e-7 m``, horizon 50/omega_1,
rtol 1e-8, atol 1e-10 (nondimensional). The heterogeneous lanes draw their gains, beam length
and initial deflection at random (the closed loops are assembled as a sweep assembles them).
FLOPs are useful FLOPs: the nonzero terms of the right-hand side as the engines evaluate them
plus the Runge-Kutta stage arithmetic, never the structural zeros of the tensors.

Usage::

    python benchmarks/bench_engines.py --json engines.json   # records (list) + machine, see --help
    python benchmarks/bench_engines.py --cold                # compile time of a first run (fresh cache)

The JSON is ``{"machine": ..., "records": [{"engine", "threads", "lanes", "traj_per_s",
"rel_error", "steps", ...}]}`` with the engine names of docs/benchmarks.md. The N-mode scaling
against the engines of the previous version and the cost of ``full`` kinetics are measured by
``benchmarks/bench_before_after.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

from microbeam.model.spec import ModelSpec

T_END = 50.0
RTOL, ATOL = 1e-8, 1e-10
Q_F0 = 1e-7


def machine() -> dict:
    """CPU, cores, clock, SIMD width and the assumed FMA peak [GFLOP/s]."""
    model, mhz, flags = platform.processor() or "unknown", 2000.0, set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                key, _, val = line.partition(":")
                if key.strip() == "model name":
                    model = val.strip()
                elif key.strip() == "cpu MHz":
                    mhz = float(val)
                elif key.strip() == "flags" and not flags:
                    flags = set(val.split())
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0))
    per_cycle = 32 if "avx512f" in flags else 16 if "avx2" in flags and "fma" in flags else 4
    import numba

    return {"cpu": model, "cores": cores, "ghz": mhz / 1000.0, "flop_per_cycle_per_core": per_cycle,
            "peak_gflops": cores * mhz / 1000.0 * per_cycle, "loadavg_1min_at_start": os.getloadavg()[0],
            "python": sys.version.split()[0], "numba": numba.__version__,
            "numba_threads": numba.get_num_threads()}


def fig3(n_modes: int = 1):
    """Plant, controller, closed loop and nondimensional initial state of Fig. 3 (N plant modes)."""
    from microbeam.closed_loop import nondim_system
    from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
    from microbeam.model.assembly import HubBeamModel
    from microbeam.model.plant import Plant
    from microbeam.simulate import initial_state

    design = HubBeamModel.from_device(spec=ModelSpec(1))
    plant = Plant.from_device(design.device, ModelSpec(n_modes, "paper"))
    ctrl = design_controlled_lagrangian(design, DEFAULT_GAINS)
    loop = nondim_system(plant, ctrl.feedback_law(n_modes))
    x0 = initial_state(plant, q_f=Q_F0)
    return plant, ctrl, loop, x0, loop.scales.to_nondim(x0)


def reference(system, y0, t_end=T_END) -> np.ndarray:
    from scipy.integrate import solve_ivp

    return solve_ivp(system.rhs_np, (0.0, t_end), y0, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]


def rel_error(y, ref) -> float:
    y, ref = np.atleast_2d(y), np.atleast_2d(ref)
    return float(np.max(np.abs(y - ref)) / np.max(np.abs(ref)))


def handwritten_rhs(system):
    """The closed loop of one mode written out by hand (what a fair scipy user writes)."""
    Mi, K, C = system.Minv, system.K, system.C
    kq0, kq1 = system.kq
    kv0, kv1 = system.kv
    qr0, qr1 = system.qref
    cm0, cm1 = system.cm
    kc, tau0, k00, c0 = system.kc, system.tau0, K[0, 0], C[0, 0, 0, 0]
    m00, m01, m10, m11 = Mi.ravel()

    def f(t, y):
        q, th, v, w = y
        s = cm0 * q + cm1 * th
        tau = kq0 * (q - qr0) + kq1 * (th - qr1) + kv0 * v + kv1 * w + kc * s * s * s + tau0
        f0 = -k00 * q - c0 * q * q * q
        return np.array([v, w, m00 * f0 + m01 * tau, m10 * f0 + m11 * tau])

    return f


def useful_flops(system, method: str, steps: float, fev: float) -> float:
    """Useful FLOPs of one trajectory: nonzero right-hand-side terms plus the stage arithmetic."""
    from microbeam.integrate import RK_METHODS

    n = system.n
    p = system.packed
    nz = lambda a: int(np.count_nonzero(np.asarray(a)))  # noqa: E731
    # torque, forces b tau - K q, the pair products, the nonzero cubic terms (c * p) * q_u, Minv f
    rhs = (3 * nz(system.kq) + 2 * nz(system.kv) + 2 * nz(system.cm) + 4 + nz(system.b)
           + 2 * nz(system.K) + p[6].size // 2 + 3 * nz(p[4]) + 2 * nz(system.Minv) - n)
    m = 2 * n
    if method == "rk4":
        return rhs * fev + 11 * m * steps
    a = RK_METHODS[method]
    stage = 2 * np.count_nonzero(a.A[: a.n_stages + 1]) + 2 * a.n_stages
    err = 2 * np.count_nonzero(a.E) + (2 * np.count_nonzero(a.E_aux) if a.two_estimators else 0) + 6
    return rhs * fev + (stage + err) * m * steps


def lanes_identical(system, y0, B: int):
    from microbeam.integrate import PolySystem

    s = system
    batch = PolySystem(Minv=s.Minv, K=s.K, C=s.C, b=s.b, kq=s.kq, kv=s.kv, qref=s.qref, cm=s.cm, kc=s.kc,
                       tau0=np.full(B, s.tau0), tip=s.tip)
    Y0 = np.tile(y0, (B, 1))
    Y0[:, 0] *= np.linspace(0.99, 1.01, B)
    return batch, Y0


def lanes_heterogeneous(B: int, seed: int = 7):
    """Random gains (abar2, epsbar, omegabar), beam length (+-5 %) and q_f(0): a sweep's closed loops."""
    from microbeam.sweep.evaluate import assemble
    from microbeam.sweep.spec.reader import spec_from_toml

    spec = spec_from_toml(f"""
[sweep]
design = "random"
samples = {B}
seed = {seed}
[horizon]
periods = 8
[gains]
abar2 = {{ min = 1.6, max = 2.0 }}
epsbar = {{ min = 0.5, max = 2.0 }}
omegabar = {{ min = 0.1, max = 0.3 }}
[device]
length = {{ min = -0.05, max = 0.05 }}
[initial]
q_f0 = {{ min = "0.5e-7 m", max = "1.5e-7 m" }}
""")
    inputs = spec.inputs()
    sw = assemble(spec, {k: v for k, v in inputs.items() if not k.startswith("q_")})
    keep = sw.rows
    system = sw.loop.system
    x0 = np.zeros((keep.size, 4))
    x0[:, 0] = inputs["q_f0"][keep]
    return system, x0 / sw.lane_values(sw.loop.scales.state, np.arange(keep.size))


def run(args) -> dict:
    import numba
    from scipy.integrate import solve_ivp

    from microbeam.integrate import SolverOptions, integrate_batch, integrate_rk
    from microbeam.integrate.fixed import integrate_fixed
    from microbeam.integrate.scalar import scalar_kernel, single_pack, variant
    from microbeam.simulate import simulate

    mach = machine()
    plant, ctrl, loop, x0, y0 = fig3(1)
    system = loop.system
    ref = reference(system, y0)
    B = args.lanes
    ident, Y0 = lanes_identical(system, y0, B)
    het, HY0 = lanes_heterogeneous(args.het_lanes)
    k_ref = np.arange(0, ident.batch_size, max(1, ident.batch_size // 20))
    ref_ident = np.array([reference(system, Y0[k]) for k in k_ref])
    h_ref = np.arange(0, het.batch_size, max(1, het.batch_size // 20))
    ref_het = np.array([reference(het.lane(k), HY0[k]) for k in h_ref])
    hand = handwritten_rhs(system)
    engines = {}

    def scipy_rk45():
        sol = solve_ivp(hand, (0, T_END), y0, method="RK45", rtol=RTOL, atol=ATOL)
        return {"n": 1, "y": sol.y[:, -1], "ref": ref, "steps": sol.t.size - 1}

    def sim():
        ds = simulate(plant, ctrl, x0, T_END * loop.scales.time, options=SolverOptions(method=args.method))
        y = loop.scales.to_nondim(np.r_[ds.q_f.values[-1], ds.q_theta.values[-1], ds.qdot_f.values[-1],
                                        ds.qdot_theta.values[-1]])
        return {"n": 1, "y": y, "ref": ref, "steps": ds.attrs["n_accepted"]}

    def scalar(method):
        from microbeam.integrate import RK_METHODS
        from microbeam.integrate.rk_codegen import METHOD_MARKERS

        P, tab = single_pack(system), RK_METHODS[method].kernel_tableau()
        ctrl_a, v, mk = RK_METHODS[method].controller.as_array(), variant(system), METHOD_MARKERS[method]
        scal = np.array([RTOL, ATOL, 1e6, 1e3, 0.0, 0.0, 1e-3])
        ts, ys, yf, pk = np.array([T_END]), np.empty((1, 4)), np.empty(4), np.empty(4)
        cnt = np.empty(3, np.int64)
        reps = args.scalar_reps

        def go():
            r = integrate_rk(system, y0, T_END, method=method)
            return {"n": 1, "y": r.y_final, "ref": ref, "steps": r.n_accepted + r.n_rejected, "fev": r.n_fev}

        def raw():
            for _ in range(reps):
                scalar_kernel(mk, v, y0, T_END, ts, scal, ctrl_a, *tab, *P, ys, yf, pk, cnt)
            return {"n": reps, "y": yf.copy(), "ref": ref, "steps": int(cnt[0] + cnt[1]), "fev": int(cnt[2])}
        return go, raw

    def batched(method, het_lanes=False):
        def go():
            sys_, y, refs, ks = (het, HY0, ref_het, h_ref) if het_lanes else (ident, Y0, ref_ident, k_ref)
            s = integrate_batch(sys_, y, T_END, method=method, chunk=args.chunk)
            return {"n": sys_.batch_size if het_lanes else B, "y": s.y_final[ks], "ref": refs,
                    "steps": float(np.mean(s.n_accepted + s.n_rejected)), "fev": float(np.mean(s.n_fev)),
                    "method": method, "system": sys_}
        return go

    def fixed():
        s = integrate_fixed(ident, Y0, T_END, steps_per_period=args.steps_per_period)
        return {"n": B, "y": s.y_final[k_ref], "ref": ref_ident, "steps": float(np.mean(s.n_accepted)),
                "fev": float(np.mean(s.n_fev)), "method": "rk4", "system": ident}

    engines["scipy-rk45-handwritten"] = (1, scipy_rk45)
    engines["simulate"] = (1, sim)
    for method in ("dopri5", "dop853"):
        front, raw = scalar(method)
        engines[f"scalar-{method}"] = (1, front)
        engines[f"scalar-{method}-raw-kernel"] = (1, raw)
    threads = numba.get_num_threads()
    engines["batched-dopri5"] = (threads, batched("dopri5"))
    engines["batched-dop853"] = (threads, batched("dop853"))
    engines["batched-heterogeneous"] = (threads, batched("dop853", het_lanes=True))
    engines["fixed-step-lanes"] = (threads, fixed)
    optional = _optional_engines(system, y0, ref, args)
    engines.update(optional)
    for _, fn in engines.values():  # compile / load the caches, outside the timings
        fn()
    times = {k: [] for k in engines}
    results = {}
    for _ in range(args.reps):  # interleaved: every engine once per round
        for name, (_, fn) in engines.items():
            t0 = time.perf_counter()
            results[name] = fn()
            times[name].append(time.perf_counter() - t0)
    records = []
    peak = mach["peak_gflops"]
    for name, (thr, _) in engines.items():
        r = results[name]
        dt = float(np.median(times[name]))
        rec = {"engine": name, "threads": thr, "lanes": r["n"], "traj_per_s": r["n"] / dt,
               "rel_error": rel_error(r["y"], r["ref"]), "steps": r["steps"]}
        if "system" in r:
            one = r["system"].lane(0) if r["system"].batch_shape else r["system"]
            fl = useful_flops(one, r["method"], r["steps"], r["fev"])
            rec["useful_gflops"] = fl * r["n"] / dt / 1e9
            rec["share_of_peak"] = rec["useful_gflops"] / peak
        records.append(rec)
    base = next(r for r in records if r["engine"] == "scipy-rk45-handwritten")["traj_per_s"]
    for r in records:
        r["x_scipy_handwritten"] = r["traj_per_s"] / base
        r["traj_per_s_per_thread"] = r["traj_per_s"] / r["threads"]
    return {"machine": mach, "scenario": {"t_end_nondim": T_END, "rtol": RTOL, "atol": ATOL, "q_f0_m": Q_F0,
                                          "reps": args.reps}, "records": records}


def _optional_engines(system, y0, ref, args) -> dict:
    """numbalsoda DOP853 and diffrax vmap, when installed."""
    out = {}
    n = system.n
    Mi, K, C, b = system.Minv, system.K, system.C, system.b
    kq, kv, qr, cm, kc, t0 = system.kq, system.kv, system.qref, system.cm, system.kc, system.tau0
    try:
        import numba
        from numbalsoda import dop853, lsoda_sig

        k00, c0 = K[0, 0], C[0, 0, 0, 0]
        m = Mi.ravel()

        @numba.cfunc(lsoda_sig)
        def f(t, y, dy, p):  # pragma: no cover - compiled
            s = cm[0] * y[0] + cm[1] * y[1]
            tau = (kq[0] * (y[0] - qr[0]) + kq[1] * (y[1] - qr[1]) + kv[0] * y[2] + kv[1] * y[3]
                   + kc * s * s * s + t0)
            f0 = -k00 * y[0] - c0 * y[0] * y[0] * y[0]
            dy[0], dy[1] = y[2], y[3]
            dy[2] = m[0] * f0 + m[1] * tau
            dy[3] = m[2] * f0 + m[3] * tau

        addr = f.address
        te = np.array([0.0, T_END])

        def nbl():  # as many calls per timing as the raw kernel (a single 30 us call is too short to time)
            for _ in range(args.scalar_reps):
                usol, _ = dop853(addr, y0.copy(), te, rtol=RTOL, atol=ATOL)
            return {"n": args.scalar_reps, "y": usol[-1], "ref": ref, "steps": -1}

        out["numbalsoda-dop853"] = (1, nbl)
    except ImportError:
        print("numbalsoda not installed: pip install numbalsoda (needs cmake and gfortran)", file=sys.stderr)
    try:
        import diffrax
        import jax
        import jax.numpy as jnp

        jax.config.update("jax_enable_x64", True)
        J = {k: jnp.asarray(v) for k, v in dict(Mi=Mi, K=K, C=C, b=b, kq=kq, kv=kv, qr=qr, cm=cm).items()}

        def vf(t, y, args_):
            q, v = y[:n], y[n:]
            tau = J["kq"] @ (q - J["qr"]) + J["kv"] @ v + kc * (J["cm"] @ q) ** 3 + t0
            f = J["b"] * tau - J["K"] @ q - jnp.einsum("rstu,s,t,u->r", J["C"], q, q, q)
            return jnp.concatenate([v, J["Mi"] @ f])

        term = diffrax.ODETerm(vf)
        ctrl = diffrax.PIDController(rtol=RTOL, atol=ATOL)

        def solve(yy):
            return diffrax.diffeqsolve(term, diffrax.Dopri5(), 0.0, T_END, None, yy,
                                       stepsize_controller=ctrl, max_steps=100_000).ys[-1]

        vsolve = jax.jit(jax.vmap(solve))
        Y0 = np.tile(y0, (args.diffrax_lanes, 1))

        def dfx():
            ys = np.asarray(vsolve(jnp.asarray(Y0)).block_until_ready())
            return {"n": args.diffrax_lanes, "y": ys[:1], "ref": ref, "steps": -1}

        out["diffrax-vmap"] = (1, dfx)
    except ImportError:
        print("diffrax/jax not installed: pip install jax diffrax", file=sys.stderr)
    return out


def run_cold() -> dict:
    """Compile time of a first run: a fresh numba cache, one scalar and one batched call."""
    code = ("import time;t0=time.perf_counter();import numpy as np;"
            "from microbeam.integrate import PolySystem, integrate_rk, integrate_batch;"
            "s=PolySystem(Minv=np.eye(2),K=np.eye(2),C=np.zeros((2,)*4),b=np.ones(2),kq=-np.ones(2),"
            "kv=-np.ones(2),qref=np.zeros(2),cm=np.zeros(2),kc=0.,tau0=0.);y=np.full(4,.1);"
            "t1=time.perf_counter();c1=time.process_time();integrate_rk(s,y,1.0);"
            "t2=time.perf_counter();c2=time.process_time();integrate_batch(s,np.tile(y,(4,1)),1.0);"
            "t3=time.perf_counter();c3=time.process_time();"
            "print(t1-t0,t2-t1,t3-t2,c2-c1,c3-c2)")
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "NUMBA_CACHE_DIR": d}
        cmd = [sys.executable, "-c", code]
        cold = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        warm = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    keys = ("import_s", "scalar_wall_s", "batched_wall_s", "scalar_cpu_s", "batched_cpu_s")
    return {"machine": machine(), "cold": dict(zip(keys, map(float, cold.stdout.split()), strict=True)),
            "cached": dict(zip(keys, map(float, warm.stdout.split()), strict=True))}


def print_records(res: dict) -> None:
    m = res["machine"]
    print(f"{m['cpu']}, {m['cores']} cores, {m['ghz']:.2f} GHz, peak {m['peak_gflops']:.0f} GFLOP/s, "
          f"load {m['loadavg_1min_at_start']:.2f}, numba threads {m['numba_threads']}")
    print(f"{'engine':24s} {'thr':>3s} {'lanes':>6s} {'traj/s':>10s} {'x scipy':>8s} {'rel err':>9s} "
          f"{'steps':>7s} {'GFLOP/s':>8s} {'% peak':>7s}")
    for r in res["records"]:
        g = f"{r['useful_gflops']:.2f}" if "useful_gflops" in r else "-"
        p = f"{100 * r['share_of_peak']:.1f}" if "share_of_peak" in r else "-"
        print(f"{r['engine']:24s} {r['threads']:3d} {r['lanes']:6d} {r['traj_per_s']:10.1f} "
              f"{r['x_scipy_handwritten']:8.1f} {r['rel_error']:9.2e} {r['steps']:7.0f} {g:>8s} {p:>7s}")


def markdown(res: dict) -> str:
    """The records of a run as the table of docs/benchmarks.md."""
    m = res["machine"]
    lines = [f"Machine: {m['cpu']}, {m['cores']} cores, {m['ghz']:.2f} GHz, {m['flop_per_cycle_per_core']} "
             f"DP FLOP/cycle/core (peak {m['peak_gflops']:.0f} GFLOP/s), Python {m['python']}, numba "
             f"{m['numba']}, {m['numba_threads']} threads; 1-minute load average "
             f"{m['loadavg_1min_at_start']:.2f} at the start.", "",
             "| engine | threads | lanes | traj/s | x scipy RK45 (hand-written) | rel. error | steps | "
             "useful GFLOP/s | share of peak |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in res["records"]:
        g = f"{r['useful_gflops']:.2f}" if "useful_gflops" in r else "–"
        p = f"{100 * r['share_of_peak']:.1f} %" if "share_of_peak" in r else "–"
        st = f"{r['steps']:.0f}" if r["steps"] >= 0 else "–"
        lines.append(f"| {r['engine']} | {r['threads']} | {r['lanes']} | {r['traj_per_s']:,.0f} | "
                     f"{r['x_scipy_handwritten']:,.1f} | {r['rel_error']:.1e} | {st} | {g} | {p} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=5, help="interleaved rounds (median per engine)")
    ap.add_argument("--lanes", type=int, default=10_000, help="identical lanes of the batched engines")
    ap.add_argument("--het-lanes", type=int, default=10_000, help="heterogeneous lanes")
    ap.add_argument("--diffrax-lanes", type=int, default=1_000)
    ap.add_argument("--scalar-reps", type=int, default=200, help="raw-kernel calls per timing")
    ap.add_argument("--chunk", type=int, default=128, help="lanes per work item of the batched engine")
    ap.add_argument("--steps-per-period", type=float, default=40.0, help="fixed-step lanes")
    ap.add_argument("--method", default="dop853", help="method of simulate()")
    ap.add_argument("--cold", action="store_true", help="compile time of a first run instead")
    ap.add_argument("--json", help="write the results to this JSON file")
    ap.add_argument("--markdown", help="print the table of docs/benchmarks.md from this JSON file and exit")
    args = ap.parse_args(argv)
    if args.markdown:
        with open(args.markdown, encoding="utf-8") as fh:
            print(markdown(json.load(fh)))
        return 0
    if args.cold:
        res = run_cold()
        print(json.dumps(res, indent=2))
    else:
        res = run(args)
        print_records(res)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=2, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
