"""In-process sweep throughput: samples/s and cores busy, per chunk size and method (a script, not a test).

The spec is the one of ``docs/tutorials/05-sweep.md`` (random design, 12 periods, ``abar2``,
``omegabar`` and the length varied) with ``--samples`` samples (default 48,000, the tutorial's). Each
configuration (chunk size x method) runs :func:`microbeam.sweep.runner.run_sweep` into a
fresh store in a temporary directory after one small untimed sweep that loads the kernels;
it records the wall time, samples/s, the CPU time per sample (all threads; on a loaded machine
the least disturbed figure) and the cores kept busy (process CPU time / wall time). The
machine's core count and load average are printed: on a shared machine compare rows from one run.

Usage::

    python benchmarks/bench_sweep.py          # 48,000 samples; chunk 500 ... 10000; dopri5 and dop853
    python benchmarks/bench_sweep.py --samples 20000 --chunk 2000 --method dopri5
    python benchmarks/bench_sweep.py --repeat 2   # each configuration twice, interleaved; the fastest kept
    PYTHONPATH=/path/to/other/checkout/src python benchmarks/bench_sweep.py ...   # another version
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

SPEC = """
[sweep]
design = "random"
samples = {samples}
seed = 7
chunk_size = {chunk}

[horizon]
periods = 12

[solver]
method = "{method}"

[gains]
abar2 = {{ min = 1.5, max = 2.0 }}
omegabar = {{ min = 0.05, max = 0.5, scale = "log" }}

[device]
length = {{ min = -0.12, max = 0.06 }}

[initial]
q_f0 = "1e-7 m"
"""


def run(samples: int, chunk: int, method: str) -> dict:
    """One sweep into a fresh store: wall seconds, samples/s, cores busy."""
    from microbeam.sweep.runner import run_sweep
    from microbeam.sweep.spec.parse import spec_from_toml

    spec = spec_from_toml(SPEC.format(samples=samples, chunk=chunk, method=method))
    with tempfile.TemporaryDirectory() as tmp:
        c0, w0 = time.process_time(), time.perf_counter()
        rep = run_sweep(spec, os.path.join(tmp, "s.zarr"), progress=False)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    assert rep.complete
    return {"samples": samples, "chunk": chunk, "method": method, "wall_s": wall, "cpu_s": cpu,
            "samples_per_s": samples / wall, "cpu_us_per_sample": 1e6 * cpu / samples,
            "cores_busy": cpu / wall}


def main(argv: list[str] | None = None) -> int:
    """Run every configuration and print one row each."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=48_000)
    ap.add_argument("--chunk", type=int, nargs="+", default=[500, 1000, 2000, 5000, 10_000])
    ap.add_argument("--method", nargs="+", default=["dopri5", "dop853"])
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs of each configuration, interleaved; the fastest is reported")
    ap.add_argument("--json", help="write the rows here")
    a = ap.parse_args(argv)
    import microbeam

    for m in a.method:  # compile / load the kernels of each method outside the timing
        run(200, 100, m)
    print(f"microbeam from {os.path.dirname(microbeam.__file__)}; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f}")
    best: dict[tuple[str, int], dict] = {}
    for rep in range(a.repeat):
        for m in a.method:
            for c in a.chunk:
                r = run(a.samples, c, m)
                r["load_average"] = os.getloadavg()[0]
                if (m, c) not in best or r["samples_per_s"] > best[m, c]["samples_per_s"]:
                    best[m, c] = r
                print(f"  {m:7s} chunk {c:6d} (run {rep + 1}): {r['wall_s']:7.2f} s  "
                      f"{r['samples_per_s']:8.0f} samples/s  {r['cores_busy']:.2f} cores busy  "
                      f"load {r['load_average']:.2f}", flush=True)
    rows = list(best.values())
    print("fastest of each:")
    for r in rows:
        print(f"  {r['method']:7s} chunk {r['chunk']:6d}: {r['samples_per_s']:8.0f} samples/s  "
              f"{r['cpu_us_per_sample']:6.1f} CPU us/sample  {r['cores_busy']:.2f} cores busy")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"load_average": os.getloadavg(), "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
