"""GPU benchmark: :func:`microbeam.integrate.gpu.integrate_gpu` against the CPU batched engine and diffrax.

Run on a machine with an NVIDIA GPU and the ``gpu`` extra (``pip install -e .[gpu]``; for the
diffrax comparison also ``pip install "jax[cuda12]" diffrax``)::

    python benchmarks/gpu.py --lanes 100000 --json gpu.json

Same Fig. 3 scenario, tolerances and heterogeneous-lane option as ``bench_engines.py``; every
engine runs once to compile, then ``--reps`` interleaved rounds (median). Reports trajectories
per second, the final-state error against the CPU engine's lanes (the GPU lanes take the same
steps; exp/log of the device libraries may differ in the last bit) and the ratios of the
targets: GPU >= 20x the CPU batched engine, >= 5x diffrax vmap on the same GPU. Under
``NUMBA_ENABLE_CUDASIM=1`` it runs on the simulator (tiny sizes only: pure Python).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_engines import T_END, fig3, lanes_heterogeneous, lanes_identical, machine


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lanes", type=int, default=100_000)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--method", default="dop853")
    ap.add_argument("--heterogeneous", action="store_true", help="random gains, lengths and q_f(0)")
    ap.add_argument("--json")
    args = ap.parse_args(argv)

    from microbeam.integrate import integrate_batch
    from microbeam.integrate.gpu import gpu_available, integrate_gpu

    if not gpu_available():
        print("no CUDA device (and NUMBA_ENABLE_CUDASIM is not set): nothing to measure", file=sys.stderr)
        return 1
    _, _, loop, _, y0 = fig3(1)
    system, Y0 = (lanes_heterogeneous(args.lanes) if args.heterogeneous
                  else lanes_identical(loop.system, y0, args.lanes))
    B = Y0.shape[0]
    engines = {
        "gpu": lambda: integrate_gpu(system, Y0, T_END, method=args.method).y_final,
        "cpu-batched": lambda: integrate_batch(system, Y0, T_END, method=args.method).y_final,
    }
    try:
        import diffrax
        import jax
        import jax.numpy as jnp

        jax.config.update("jax_enable_x64", True)
        s = loop.system
        n = s.n
        J = {k: jnp.asarray(getattr(s, k)) for k in ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm")}

        def vf(t, y, a):
            q, v = y[:n], y[n:]
            tau = J["kq"] @ (q - J["qref"]) + J["kv"] @ v + s.kc * (J["cm"] @ q) ** 3 + s.tau0
            f = J["b"] * tau - J["K"] @ q - jnp.einsum("rstu,s,t,u->r", J["C"], q, q, q)
            return jnp.concatenate([v, J["Minv"] @ f])

        ctrl = diffrax.PIDController(rtol=1e-8, atol=1e-10)
        solve = jax.jit(jax.vmap(lambda yy: diffrax.diffeqsolve(
            diffrax.ODETerm(vf), diffrax.Dopri5(), 0.0, T_END, None, yy, stepsize_controller=ctrl,
            max_steps=100_000).ys[-1]))
        if not args.heterogeneous:
            engines["diffrax-vmap"] = lambda: np.asarray(solve(jnp.asarray(Y0)).block_until_ready())
    except ImportError:
        print("jax/diffrax not installed: no diffrax comparison", file=sys.stderr)
    ys = {k: f() for k, f in engines.items()}  # compile
    times = {k: [] for k in engines}
    for _ in range(args.reps):
        for k, f in engines.items():
            t0 = time.perf_counter()
            ys[k] = f()
            times[k].append(time.perf_counter() - t0)
    ref = ys["cpu-batched"]
    rec = [{"engine": k, "lanes": B, "traj_per_s": B / float(np.median(v)),
            "max_rel_diff_vs_cpu": float(np.max(np.abs(ys[k] - ref)) / np.max(np.abs(ref)))}
           for k, v in times.items()]
    rate = {r["engine"]: r["traj_per_s"] for r in rec}
    out = {"machine": machine(), "records": rec,
           "gpu_over_cpu_batched": rate["gpu"] / rate["cpu-batched"],
           "gpu_over_diffrax": rate["gpu"] / rate["diffrax-vmap"] if "diffrax-vmap" in rate else None}
    print(json.dumps(out, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
