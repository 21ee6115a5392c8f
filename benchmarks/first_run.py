"""First-run CPU seconds of every engine form with an empty numba cache (issue 22 item 1).

Each form of :data:`microbeam.warmup.ENGINE_FORMS` runs in a fresh process with its own empty
``NUMBA_CACHE_DIR``; the child's user + system CPU seconds are recorded, with the same for a
process that only imports the engines (the floor), so ``form - floor`` is the compiling.
``--src`` runs another checkout's ``src`` (e.g. ``/work/main/src`` for "before"); the forms
are run by this checkout's ``microbeam/warmup.py`` loaded by path, which uses only public calls.

``--warm`` instead times warm calls (cache filled first, best of 5, CPU seconds per call) of the
forms the inlining choice affects (the N-mode and general plants: scalar DOP853 over 3 ms, 64
batched lanes over 1 ms, the hybrid loop over 1 ms at 2 MHz), to check that calling rather than
inlining their right-hand side costs no run time.

Usage::

    python3 benchmarks/first_run.py [--src DIR] [--forms F ...] [--json out.json] [--warm]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
WARMUP = HERE.parent / "src" / "microbeam" / "warmup.py"

_CHILD = """
import importlib.util, sys
spec = importlib.util.spec_from_file_location("mb_warmup", {warmup!r})
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)
import microbeam.simulate, microbeam.implement, microbeam.integrate.fixed  # the floor imports these too
form = {form!r}
if form != "import":
    mod.run_form(form)
"""


_WARM = """
import time, numpy as np
from microbeam.closed_loop import nondim_system
from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
from microbeam.implement import Implementation, simulate_hybrid
from microbeam.integrate import PolySystem, SolverOptions, integrate_batch
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.simulate import initial_state, simulate
ctrl = design_controlled_lagrangian(HubBeamModel.from_device(), DEFAULT_GAINS)
def best(f):
    f()
    out = []
    for _ in range(5):
        t0 = time.process_time(); f(); out.append(time.process_time() - t0)
    return min(out)
for name, n, kin in (("n-mode", 2, "paper"), ("n-mode-4", 4, "paper"), ("general", 1, "full")):
    p = Plant.from_device(n_modes=n, kinetics=kin, nonlinearity="inextensible")
    x0 = initial_state(p, q_f=1e-7)
    loop = nondim_system(p, ctrl.feedback_law(p.n_modes))
    lanes = PolySystem.stack([loop.system] * 64)
    y0 = np.stack([loop.scales.to_nondim(x0)] * 64)
    s_end = 1e-3 / loop.scales.time
    dop853 = SolverOptions(method="dop853")
    rows = {"scalar-dop853": best(lambda: simulate(p, ctrl, x0, 3e-3, options=dop853, n_save=11)),
            "batched-dop853": best(lambda: integrate_batch(lanes, y0, s_end, options=dop853)),
            "hybrid-rk4": best(lambda: simulate_hybrid(p, ctrl, Implementation(2e6), x0, 1e-3))}
    for k, v in rows.items():
        print(f"{k + '/' + name:32s} {v * 1e3:9.2f} ms CPU per call", flush=True)
"""


def warm(src: Path) -> None:
    """Time warm calls (module docstring) in a fresh process with a persistent cache of ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src))
    env.setdefault("NUMBA_CACHE_DIR", str(Path(tempfile.gettempdir()) / f"first_run_warm_{abs(hash(src))}"))
    subprocess.run([sys.executable, "-c", _WARM], env=env, check=True)


def child_cpu(src: Path, form: str) -> tuple[float, str]:
    """CPU seconds [s] of one fresh process running ``form`` with an empty cache, and its outcome."""
    env = dict(os.environ, PYTHONPATH=str(src))
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.run([sys.executable, "-c", _CHILD.format(warmup=str(WARMUP), form=form)], env=env,
                              capture_output=True, text=True, check=False)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    outcome = "ok" if proc.returncode == 0 else (proc.stderr.strip().splitlines() or ["failed"])[-1][:100]
    return cpu, outcome


def main() -> None:
    """Measure and print one row per form (CPU seconds, less the import floor)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", type=Path, default=HERE.parent / "src")
    ap.add_argument("--forms", nargs="*", default=None)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--warm", action="store_true")
    args = ap.parse_args()
    if args.warm:
        print(f"warm calls (src {args.src}, load {os.getloadavg()[0]:.2f})")
        warm(args.src)
        return
    sys.path.insert(0, str(HERE.parent / "src"))
    from microbeam.warmup import ENGINE_FORMS

    forms = args.forms or list(ENGINE_FORMS)
    floor, _ = child_cpu(args.src, "import")
    rows = {"import": {"cpu_s": floor, "outcome": "ok"}}
    load = os.getloadavg()[0]
    print(f"{'form':32s} {'CPU s':>8s} {'- floor':>8s}  outcome   (src {args.src}, load {load:.2f})")
    print(f"{'import (floor)':32s} {floor:8.1f}")
    for form in forms:
        cpu, outcome = child_cpu(args.src, form)
        rows[form] = {"cpu_s": cpu, "outcome": outcome}
        print(f"{form:32s} {cpu:8.1f} {cpu - floor:8.1f}  {outcome}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps({"src": str(args.src), "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
