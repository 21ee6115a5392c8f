"""``microbeam sweep``: summary and JSON output, resume, and exit 2 with one line for bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from microbeam.cli import main


def test_sweep_writes_the_store_and_prints_a_summary(tmp_path, small_grid_spec, run) -> None:
    store = tmp_path / "s.zarr"
    code, out, err = run("sweep", str(small_grid_spec), "--store", str(store), "--workers", "1")
    assert code == 0, err
    assert "10 samples in 3 chunks" in out and "complete." in out
    assert "success 5" in out and "skipped_invalid_gains 5" in out
    ds = xr.open_zarr(store)
    np.testing.assert_array_equal(ds["status"].values, [0] * 5 + [-1] * 5)
    np.testing.assert_allclose(ds["q_f0"].values[:5], [1e-7, 2e-7, 3e-7, 4e-7, 5e-7])
    code, out, err = run("sweep", str(small_grid_spec), "--store", str(store), "--resume", "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert rep["complete"] and rep["chunks_computed"] == 0 and rep["chunks_skipped"] == 3
    assert rep["samples_per_second"] is None  # nothing computed
    assert rep["status_counts"] == {"skipped_invalid_gains": 5, "success": 5}


def test_resume_after_a_partial_run(tmp_path, small_grid_spec, run) -> None:
    from microbeam.sweep.evaluate import evaluate_chunk
    from microbeam.sweep.spec.reader import load_spec
    from microbeam.sweep.store import SweepStore

    store = tmp_path / "p.zarr"
    spec = load_spec(small_grid_spec)
    st = SweepStore.create(store, spec)
    st.write_chunk(evaluate_chunk(spec, 1))
    code, out, err = run("sweep", str(small_grid_spec), "--store", str(store), "--resume", "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert rep["chunks_computed"] == 2 and rep["chunks_skipped"] == 1 and rep["samples_computed"] == 6


BAD = [
    (["missing.toml", "--store", "{tmp}/a.zarr"], "does not exist"),
    (["{bad}", "--store", "{tmp}/a.zarr"], "unknown section [gain]"),
    (["{spec}", "--store", "{tmp}/a.zarr", "--cluster", "local:x"], "write local:N"),
    (["{spec}", "--store", "{tmp}/a.zarr", "--cluster", "local:2", "--scheduler", "tcp://h:1"], "both given"),
    (["{spec}", "--store", "{tmp}/a.zarr", "--cluster", "local:2", "--workers", "2"], "cannot be combined"),
    (["{spec}", "--store", "{tmp}/a.zarr", "--workers", "0"], "'--workers': 0 must be a whole number >= 1"),
    (["{spec}", "--store", "{tmp}/exists.zarr"], "already exists; pass --resume"),
    (["{other}", "--store", "{tmp}/exists.zarr", "--resume"], "differ in dimensions.abar2"),
    (["{spec}", "--store", "{tmp}/plain", "--resume"], "is not a microbeam sweep store"),
    (["{spec}"], "Missing option '--store'"),
    (["{spec}", "--store", "{tmp}/a.zarr", "--scheduler", "no-port"], "cannot connect to the Dask scheduler"),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory, small_grid_spec_text):
    tmp = tmp_path_factory.mktemp("cli")
    (tmp / "spec.toml").write_text(small_grid_spec_text)
    (tmp / "bad.toml").write_text("[gain]\nabar2 = 1\n")
    (tmp / "other.toml").write_text(small_grid_spec_text.replace("9.0", "8.0"))
    (tmp / "plain").mkdir()
    assert main(["sweep", str(tmp / "spec.toml"), "--store", str(tmp / "exists.zarr"), "--no-progress"]) == 0
    return tmp


@pytest.mark.parametrize(("argv", "fragment"), BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_input_exits_2_with_one_line(files, cli_error, argv, fragment) -> None:
    subs = {
        "{tmp}": str(files),
        "{spec}": str(files / "spec.toml"),
        "{bad}": str(files / "bad.toml"),
        "{other}": str(files / "other.toml"),
    }
    args = []
    for a in argv:
        for k, v in subs.items():
            a = a.replace(k, v)
        args.append(a)
    cli_error(["sweep", *args], 2, fragment)
    assert not (files / "a.zarr").exists()


def test_a_scheduler_that_cannot_be_reached_leaves_no_default_scheduler_behind(files, cli_error) -> None:
    """A failed ``--scheduler`` connection must not leave dask's default scheduler set to it.

    Regression: ``distributed.Client`` sets ``scheduler="dask.distributed"`` in its constructor
    before it connects and never undoes it when the connection fails; every later netCDF write in
    the process then took a distributed lock on the dead address and failed.
    """
    import dask

    before = dask.config.get("scheduler", None)
    cli_error(["sweep", str(files / "spec.toml"), "--store", str(files / "b.zarr"), "--scheduler", "no-port"],
              2, "cannot connect to the Dask scheduler")
    assert dask.config.get("scheduler", None) == before
    xr.Dataset({"x": ("t", np.arange(3.0))}).to_netcdf(files / "after.nc")  # the write that failed in CI
    assert xr.open_dataset(files / "after.nc")["x"].size == 3
