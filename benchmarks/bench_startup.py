"""Warm-call cost of the commands users run most (a script, not a test).

Each command runs ``--reps`` times in a fresh interpreter (``python -m microbeam ...``,
output discarded) after one untimed call that fills the numba cache; the CPU seconds
(user + system, from ``os.wait4``) and the wall seconds of every run are recorded and the
median printed. ``--modules`` runs each command once more in-process and lists which of
the heavy optional libraries it imported (scipy.optimize, scipy.signal, python-control,
xarray, dask, pint, numba, matplotlib), the ones that lazy imports keep off the path.

Usage::

    python benchmarks/bench_startup.py                     # the three default commands
    python benchmarks/bench_startup.py --reps 5 --modules --json startup.json
    python benchmarks/bench_startup.py --command "model --json" --command "design"
    python benchmarks/bench_startup.py --baseline /path/to/main   # the same runs of another checkout,
                                                                  # interleaved with these

The load average at the start is printed and stored: the machine is shared, so compare
medians from one run (before/after on the same load).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import statistics
import subprocess
import sys
import time

DEFAULT_COMMANDS = ("model --json", "simulate --json", "implement --find-min-rate")
HEAVY = ("scipy.optimize", "scipy.signal", "scipy.integrate", "control", "xarray", "dask",
         "pint", "numba", "matplotlib", "pandas", "zarr")

_PROBE = """
import contextlib, io, runpy, sys
sys.argv = ["microbeam"] + {args!r}
with contextlib.redirect_stdout(io.StringIO()):
    try:
        runpy.run_module("microbeam", run_name="__main__")
    except SystemExit:
        pass
heavy = {heavy!r}
print(",".join(h for h in heavy if h in sys.modules))
"""


HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _env(root: str = HERE) -> dict[str, str]:
    env = dict(os.environ)
    src = os.path.join(root, "src")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def run_once(args: list[str], root: str = HERE) -> tuple[float, float, int]:
    """CPU seconds (user + system), wall seconds and exit status of one fresh call."""
    t0 = time.perf_counter()
    with open(os.devnull, "wb") as null:
        proc = subprocess.Popen([sys.executable, "-m", "microbeam", *args], stdout=null,
                                stderr=subprocess.PIPE, env=_env(root))
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        proc.stderr.close()
    return usage.ru_utime + usage.ru_stime, time.perf_counter() - t0, proc.returncode


def heavy_modules(args: list[str], root: str = HERE) -> list[str]:
    """The heavy optional libraries one in-process call of the command imports."""
    out = subprocess.run([sys.executable, "-c", _PROBE.format(args=args, heavy=HEAVY)],
                         capture_output=True, text=True, env=_env(root), check=False)
    lines = out.stdout.strip().splitlines()
    return [m for m in lines[-1].split(",") if m] if lines else []


def main(argv: list[str] | None = None) -> int:
    """Time each command and print (and optionally store) the medians."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--command", action="append", help="microbeam arguments, quoted (repeatable)")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--modules", action="store_true", help="list the heavy libraries imported")
    ap.add_argument("--baseline", help="root of another checkout, run interleaved with this one")
    ap.add_argument("--json", help="write the results here")
    a = ap.parse_args(argv)
    commands = a.command or list(DEFAULT_COMMANDS)
    roots = {"this": HERE, **({"baseline": os.path.abspath(a.baseline)} if a.baseline else {})}
    results = {"load_average": os.getloadavg(), "python": sys.version.split()[0], "roots": roots,
               "commands": {}}
    print(f"load average {results['load_average'][0]:.2f}; {a.reps} runs per command (median)")
    for cmd in commands:
        args = shlex.split(cmd)
        runs = {}
        for root in roots.values():
            run_once(args, root)  # fills the numba cache: the warm call is what is measured
        for _ in range(a.reps):
            for tag, root in roots.items():
                runs.setdefault(tag, []).append(run_once(args, root))
        for tag, rs in runs.items():
            row = {"cpu_s": [r[0] for r in rs], "wall_s": [r[1] for r in rs],
                   "exit": sorted({r[2] for r in rs}),
                   "cpu_median_s": statistics.median(r[0] for r in rs),
                   "wall_median_s": statistics.median(r[1] for r in rs)}
            if a.modules:
                row["heavy_modules"] = heavy_modules(args, roots[tag])
            results["commands"].setdefault(cmd, {})[tag] = row
            extra = f"  imports: {', '.join(row['heavy_modules']) or '-'}" if a.modules else ""
            print(f"{cmd:28s} {tag:8s} cpu {row['cpu_median_s']:6.2f} s  wall {row['wall_median_s']:6.2f} s"
                  f"  exit {row['exit']}{extra}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
