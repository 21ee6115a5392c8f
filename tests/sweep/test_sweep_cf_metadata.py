"""The sweep store's CF metadata (issues 23 and 24): Conventions, one unit per variable, a ``state``
coordinate with the unit of each state, ``status`` as CF flags, and ``to_netcdf`` works."""

from __future__ import annotations

import numpy as np
import xarray as xr

from microbeam.integrate import Status
from microbeam.sweep import runner
from microbeam.sweep.outputs import state_labels
from microbeam.sweep.spec.reader import spec_from_toml

SPEC = """
[sweep]
design = "random"
samples = 8
seed = 3
chunk_size = 4

[horizon]
periods = 2

[solver]
coarse_points = 3

[gains]
abar2 = { min = 1.5, max = 2.2 }
"""


def test_the_store_is_cf_and_converts_to_netcdf(tmp_path) -> None:
    spec = spec_from_toml(SPEC, source="cf-test")
    store = tmp_path / "cf.zarr"
    assert runner.run_sweep(spec, store, progress=False).complete
    with xr.open_zarr(store) as ds:
        assert ds.attrs["Conventions"] == "CF-1.8"
        labels = state_labels(spec.n_modes)
        assert ds["state"].values.tolist() == list(range(len(labels)))
        assert ds["state"].attrs["flag_meanings"].split() == labels
        assert ds["state"].attrs["state_units"].split() == ["m", "rad", "m/s", "rad/s"]
        assert ds["x_final"].attrs["state_units"] == "m rad m/s rad/s" and "units" not in ds["x_final"].attrs
        assert ds["x_coarse"].dims == ("sample", "coarse", "state")
        assert ds["status"].attrs["flag_values"] == [int(c) for c in Status.labels()]
        assert ds["status"].attrs["flag_meanings"].split() == list(Status.labels().values())
        for name in ("q_f_peak", "tip_peak", "tau_peak", "omega1", "t_end", "abar2"):
            assert ds[name].attrs["units"] in {"m", "N m", "rad/s", "s", "1"}, name
        nc = tmp_path / "cf.nc"
        ds.to_netcdf(nc)
        with xr.open_dataset(nc) as back:
            for name in ("status", "q_f_peak", "x_final", "x_coarse", "abar2", "state"):
                np.testing.assert_array_equal(back[name].values, ds[name].values, err_msg=name)
            assert back["status"].attrs["flag_meanings"] == ds["status"].attrs["flag_meanings"]
            assert back.attrs["Conventions"] == "CF-1.8"
