"""Several ``microbeam sweep --resume`` processes started together on a NEW store path (issue 24).

Each process imports everything first, then waits for a common start time, so their store
creations overlap as closely as real processes allow. Whatever the interleaving, exactly one
process runs the sweep, every other one is refused with a one-line message (exit 2) or finds
the store complete, and the store left behind is bit-identical to one written alone.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

SPEC = """
[sweep]
design = "random"
samples = 60
seed = 5
chunk_size = 10

[horizon]
periods = 2

[gains]
abar2 = { min = 1.5, max = 2.2 }
"""

# microbeam.cli.main in a process of its own, started at the time given as its first argument
LAUNCH = ("import sys, time; from microbeam.cli import main; t0 = float(sys.argv.pop(1)); "
          "time.sleep(max(0.0, t0 - time.time())); sys.exit(main())")
VARIABLES = ("status", "q_f_peak", "energy_ratio", "evaluated_index", "x_final", "abar2", "chunk_commits")


def _sweep(spec: Path, store: Path, start: float, extra: tuple[str, ...] = ()) -> list[str]:
    return [sys.executable, "-c", LAUNCH, repr(start), "sweep", str(spec), "--store", str(store),
            "--no-progress", *extra]


def _values(store: Path) -> dict[str, np.ndarray]:
    with xr.open_zarr(store) as ds:
        return {v: np.asarray(ds[v].values) for v in VARIABLES}


@pytest.mark.slow
def test_concurrent_resumes_on_a_new_path_never_corrupt_the_store(tmp_path) -> None:
    spec = tmp_path / "race.toml"
    spec.write_text(SPEC)
    reference = tmp_path / "alone.zarr"
    subprocess.run(_sweep(spec, reference, 0.0), check=True, capture_output=True)
    expected = _values(reference)
    for attempt in range(4):
        store = tmp_path / f"race{attempt}.zarr"
        start = time.time() + 6.0  # every process has imported microbeam by then
        procs = [subprocess.Popen(_sweep(spec, store, start, ("--resume",)), stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for _ in range(3)]
        outs = [(*p.communicate(timeout=300), p.returncode) for p in procs]
        outs = [(rc, out, err) for out, err, rc in outs]
        codes = [rc for rc, _, _ in outs]
        for rc, _, err in outs:
            assert "Traceback" not in err, err
            assert rc in (0, 2), (rc, err)
            if rc == 2:
                assert len(err.strip().splitlines()) == 1 and "another sweep process" in err, err
        assert 0 in codes, outs
        assert not list(tmp_path.glob(f".{store.name}.*")), "a creation directory was left behind"
        got = _values(store)
        for name, want in expected.items():
            np.testing.assert_array_equal(got[name], want, err_msg=f"{name} (attempt {attempt})")
        again = subprocess.run(_sweep(spec, store, 0.0, ("--resume",)), capture_output=True, text=True)
        assert again.returncode == 0 and "computed 0 chunk(s)" in again.stdout, again
