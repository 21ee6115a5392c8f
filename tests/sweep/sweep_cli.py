"""Helpers of the real-process store tests (durability, silent corruption): the CLI, damage, checks."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import xarray as xr

from microbeam.sweep.evaluate import evaluate_chunk
from microbeam.sweep.outputs import output_variables
from microbeam.sweep.spec.reader import load_spec

CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())"]
ENV = dict(os.environ, NUMBA_NUM_THREADS="1")


def sweep(*args: str) -> subprocess.CompletedProcess:
    """Run ``microbeam sweep ARGS --no-progress`` in a real process (one Numba thread)."""
    return subprocess.run([*CLI, "sweep", *map(str, args), "--no-progress"], capture_output=True, text=True,
                          env=ENV)


def commit_mtimes(store: Path) -> dict[int, int]:
    """Chunk -> modification time [ns] of its commit record."""
    d = store / "chunk_commits" / "c"
    return {int(f.name): f.stat().st_mtime_ns for f in d.iterdir()} if d.is_dir() else {}


def alter(f: Path) -> None:
    """Flip the bits of the middle byte of a file."""
    b = bytearray(f.read_bytes())
    b[len(b) // 2] ^= 0xFF
    f.write_bytes(bytes(b))


def assert_matches_fresh_evaluation(store: Path, spec_path: Path) -> None:
    """The store is complete and every output equals a fresh evaluation of its chunk."""
    spec = load_spec(spec_path)
    with xr.open_zarr(store) as ds:
        assert ds.attrs["complete"] == 1
        np.testing.assert_array_equal(ds["chunk_commits"].values, np.ones(spec.n_chunks))
        for i in range(spec.n_chunks):
            ref = evaluate_chunk(spec, i)
            for name in output_variables(spec):
                np.testing.assert_array_equal(ds[name].values[ref.start:ref.stop], ref.outputs[name],
                                              err_msg=f"{name}, chunk {i}")
