"""A real ``microbeam sweep`` process is SIGKILLed mid-run, then resumed with ``--resume``."""

from __future__ import annotations

import json
import os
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

# The console script's entry point (microbeam.cli.main), in a process of its own.
CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())", "sweep"]



def committed(store: Path) -> dict[int, int]:
    """Committed chunks -> modification time [ns] of their commit record."""
    d = store / "chunk_commits" / "c"
    if not d.is_dir():
        return {}
    return {int(f.name): f.stat().st_mtime_ns for f in d.iterdir() if f.name.isdigit()}


def output_mtimes(store: Path, chunks) -> dict[str, int]:
    out = {}
    for var in ("status", "q_f_peak", "energy_ratio", "evaluated_index"):
        for i in chunks:
            f = store / var / "c" / str(i)
            out[f"{var}/{i}"] = f.stat().st_mtime_ns
    for i in chunks:
        f = store / "x_final" / "c" / str(i) / "0"
        out[f"x_final/{i}"] = f.stat().st_mtime_ns
    return out


@pytest.mark.slow
def test_sigkilled_sweep_resumes_exactly_once(tmp_path, interruptible_spec) -> None:
    spec_path = interruptible_spec
    spec = load_spec(spec_path)
    store = tmp_path / "kill.zarr"
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    proc = subprocess.Popen(
        [*CLI, str(spec_path), "--store", str(store), "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
    )
    try:
        deadline = time.monotonic() + 90
        while len(committed(store)) < 3:
            assert proc.poll() is None, f"the sweep ended early: {proc.stderr.read().decode()}"
            assert time.monotonic() < deadline, "no chunk was committed in time"
            time.sleep(0.01)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    time.sleep(0.05)
    before = committed(store)
    assert 3 <= len(before) < spec.n_chunks, "the kill must come mid-run"
    outputs_before = output_mtimes(store, before)

    r = subprocess.run(
        [*CLI, str(spec_path), "--store", str(store), "--resume", "--no-progress", "--json"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["complete"] and not rep["created"]
    assert rep["chunks_skipped"] == len(before)
    assert rep["chunks_computed"] == spec.n_chunks - len(before)

    after = committed(store)
    assert sorted(after) == list(range(spec.n_chunks))
    assert {i: after[i] for i in before} == before  # finished chunks were not recommitted
    assert output_mtimes(store, before) == outputs_before  # nor their outputs rewritten

    assert not list(store.rglob("*.partial"))  # leftovers of the killed writer are gone
    ds = xr.open_zarr(store)
    np.testing.assert_array_equal(ds["chunk_commits"].values, np.ones(spec.n_chunks))
    np.testing.assert_array_equal(ds["evaluated_index"].values, np.arange(spec.n_samples))  # each once
    assert ds.attrs["complete"] == 1 and ds.attrs["spec_hash"] == spec.hash
    assert np.all(ds["status"].values >= -1) and np.all(ds["n_accepted"].values[ds["status"].values == 0] > 0)
    # a chunk finished before the kill and one computed after it equal a fresh evaluation
    for i in (min(before), max(set(range(spec.n_chunks)) - set(before))):
        ref = evaluate_chunk(spec, i)
        for name in ("status", "x_final", "q_f_peak", "tau_peak", "energy_ratio", "n_fev"):
            np.testing.assert_array_equal(
                ds[name].values[ref.start : ref.stop], ref.outputs[name], err_msg=name
            )
