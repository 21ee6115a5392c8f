"""Ctrl-C of a real ``microbeam sweep`` process (SIGINT to its process group, as a terminal sends it).

The process must exit with status 130 and one line on stderr saying how many chunks are
committed and the command that resumes; the resume completes the store, and the result is what
an uninterrupted sweep gives. With ``--cluster local:1`` the Dask worker processes get the SIGINT
too and must stay silent (the parent stops them).
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from microbeam.sweep.evaluate import evaluate_chunk
from microbeam.sweep.spec.reader import load_spec

CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())"]



def _default_sigint() -> None:
    """The child handles SIGINT like a program started from a shell (even if pytest's parent ignores it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _committed(store: Path) -> int:
    d = store / "chunk_commits" / "c"
    return len([f for f in d.iterdir() if f.name.isdigit()]) if d.is_dir() else 0


def _interrupt(tmp_path: Path, spec: Path, extra: list[str]) -> tuple[subprocess.CompletedProcess, Path,
                                                                      Path]:
    store = tmp_path / "s.zarr"
    proc = subprocess.Popen([*CLI, "sweep", str(spec), "--store", str(store), "--no-progress", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, NUMBA_NUM_THREADS="1"), start_new_session=True,
                            preexec_fn=_default_sigint)
    try:
        deadline = time.monotonic() + 120
        while _committed(store) < 3:
            assert proc.poll() is None, f"the sweep ended early: {proc.communicate()}"
            assert time.monotonic() < deadline, "no chunk was committed in time"
            time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal: the whole foreground group
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), spec, store


def _check_interrupted_then_resume(tmp_path: Path, spec: Path, extra: list[str]) -> None:
    r, spec_path, store = _interrupt(tmp_path, spec, extra)
    spec = load_spec(spec_path)
    assert r.returncode == 130, r.stderr
    assert r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("microbeam: interrupted (Ctrl-C): "), r.stderr
    assert "Traceback" not in r.stderr
    m = re.search(r"(\d+) of (\d+) chunks \((\d+) of (\d+) samples\) are committed", r.stderr)
    assert m, r.stderr
    done = int(m.group(1))
    assert int(m.group(2)) == spec.n_chunks and done == _committed(store) and 3 <= done < spec.n_chunks
    resume = r.stderr.split("resume with: ", 1)[1].strip().rstrip(".")
    assert resume == f"microbeam sweep {spec_path} --store {store} --resume"
    assert not list(store.rglob("*.partial"))

    again = subprocess.run([*CLI, *shlex.split(resume)[1:], "--no-progress", "--json"], capture_output=True,
                           text=True, env=dict(os.environ, NUMBA_NUM_THREADS="1"))
    assert again.returncode == 0, again.stderr
    ds = xr.open_zarr(store)
    assert ds.attrs["complete"] == 1
    np.testing.assert_array_equal(ds["evaluated_index"].values, np.arange(spec.n_samples))
    for i in (0, spec.n_chunks - 1):  # one chunk from before the interrupt, one computed after it
        ref = evaluate_chunk(spec, i)
        for name in ("status", "x_final", "q_f_peak", "energy_ratio", "n_fev"):
            np.testing.assert_array_equal(ds[name].values[ref.start:ref.stop], ref.outputs[name],
                                          err_msg=name)


def test_ctrl_c_of_an_in_process_sweep_exits_130_and_resumes(tmp_path, interruptible_spec) -> None:
    _check_interrupted_then_resume(tmp_path, interruptible_spec, [])


@pytest.mark.slow
def test_ctrl_c_of_a_dask_sweep_stops_the_workers_quietly(tmp_path, interruptible_spec) -> None:
    _check_interrupted_then_resume(tmp_path, interruptible_spec, ["--cluster", "local:1"])
