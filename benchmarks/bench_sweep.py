"""In-process sweep throughput: samples/s and cores busy, per chunk size and method (a script, not a test).

The spec is the one of ``docs/tutorials/05-sweep.md`` (random design, 12 periods, ``abar2``,
``omegabar`` and the length varied) with ``--samples`` samples (default 1e5). Each
configuration (chunk size x method) runs :func:`microbeam.sweep.runner.run_sweep` into a
fresh store in a temporary directory after one small untimed sweep that loads the kernels;
it records the wall time, samples/s and the cores kept busy (process CPU time / wall time,
all threads). The machine's core count and load average are printed: on a shared machine
compare rows from one run.

Usage::

    python benchmarks/bench_sweep.py          # 1e5 samples; chunk 1000, 2000, 10000; dopri5 and dop853
    python benchmarks/bench_sweep.py --samples 20000 --chunk 2000 --method dopri5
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
    return {"samples": samples, "chunk": chunk, "method": method, "wall_s": wall,
            "samples_per_s": samples / wall, "cores_busy": cpu / wall}


def main(argv: list[str] | None = None) -> int:
    """Run every configuration and print one row each."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--chunk", type=int, nargs="+", default=[1000, 2000, 10_000])
    ap.add_argument("--method", nargs="+", default=["dopri5", "dop853"])
    ap.add_argument("--json", help="write the rows here")
    a = ap.parse_args(argv)
    import microbeam

    for m in a.method:  # compile / load the kernels of each method outside the timing
        run(200, 100, m)
    print(f"microbeam from {os.path.dirname(microbeam.__file__)}; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f}")
    rows = []
    for m in a.method:
        for c in a.chunk:
            r = run(a.samples, c, m)
            rows.append(r)
            print(f"  {m:7s} chunk {c:6d}: {r['wall_s']:7.2f} s  {r['samples_per_s']:8.0f} samples/s  "
                  f"{r['cores_busy']:.2f} cores busy")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"load_average": os.getloadavg(), "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
