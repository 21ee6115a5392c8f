"""The Dask runners give the in-process results exactly (real LocalCluster, worker processes).

Port 8787 (distributed's default dashboard port) is kept busy during every test of this module:
no test and no default may need a fixed port (warnings are errors, and distributed warns when it
falls back from a busy port).
"""

from __future__ import annotations

import os
import socket

import numpy as np
import pytest
import xarray as xr

from microbeam.sweep.runner import run_sweep
from microbeam.sweep.spec.reader import spec_from_toml

SPEC = """
[sweep]
design = "random"
samples = 90
seed = 3
chunk_size = 30

[horizon]
t_end = "0.2 ms"

[solver]
coarse_points = 3

[gains]
abar2 = { min = 1.0, max = 2.6 }
omegabar = { min = 0.0, max = 0.4 }

[device]
length = { min = -0.05, max = 0.05 }

[initial]
q_f0 = { min = "0.5e-7 m", max = "1.5e-7 m" }
"""


def assert_same_results(a: xr.Dataset, b: xr.Dataset) -> None:
    assert set(a.variables) == set(b.variables)
    for name in a.variables:
        if name == "chunk_seconds":  # wall times differ
            continue
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    assert a.attrs["spec_hash"] == b.attrs["spec_hash"]


@pytest.fixture(scope="module", autouse=True)
def port_8787_busy():
    """Hold port 8787 on every interface (if something else holds it already, that will do)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        s.bind(("", 8787))
        s.listen(1)
    except OSError:
        pass  # already in use: busy either way
    try:
        yield
    finally:
        s.close()


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    spec = spec_from_toml(SPEC)
    path = tmp_path_factory.mktemp("inproc") / "a.zarr"
    rep = run_sweep(spec, path, progress=False)
    assert rep.complete
    return spec, xr.open_zarr(path)


@pytest.mark.slow
def test_local_cluster_of_two_processes_gives_identical_results(tmp_path, in_process) -> None:
    spec, ref = in_process
    seen = []
    rep = run_sweep(
        spec, tmp_path / "b.zarr", cluster="local:2", progress=False, on_commit=lambda r: seen.append(r)
    )
    assert rep.complete and rep.runner == "local:2" and rep.chunks_computed == spec.n_chunks
    assert sorted(r.chunk for r in seen) == list(range(spec.n_chunks))
    assert all(r.pid != os.getpid() for r in seen)  # computed in the worker processes
    assert all(r.threads == 1 for r in seen)  # one Numba thread per worker
    assert_same_results(xr.open_zarr(tmp_path / "b.zarr"), ref)


@pytest.mark.slow
def test_scheduler_address_runs_on_its_workers(tmp_path, in_process) -> None:
    from distributed import LocalCluster

    spec, ref = in_process
    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # no fixed port (8787 is busy)
        env={"NUMBA_NUM_THREADS": "1"},
    ) as cluster:
        seen = []
        rep = run_sweep(
            spec,
            tmp_path / "c.zarr",
            scheduler=cluster.scheduler_address,
            progress=False,
            on_commit=seen.append,
        )
    assert rep.complete and rep.runner == cluster.scheduler_address
    assert {r.threads for r in seen} == {1} and all(r.pid != os.getpid() for r in seen)
    assert_same_results(xr.open_zarr(tmp_path / "c.zarr"), ref)


@pytest.mark.slow
def test_cli_local_cluster_prints_no_port_warning(tmp_path, small_grid_spec, run) -> None:
    """The issue: with 8787 busy the CLI printed distributed's four-line UserWarning."""
    code, out, err = run("sweep", small_grid_spec, "--store", tmp_path / "w.zarr", "--cluster", "local:1",
                         "--no-progress")
    assert code == 0, err
    assert err == "" and "complete." in out
