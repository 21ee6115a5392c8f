"""CF-style ``units`` and ``long_name`` on every variable and coordinate of every dataset the package
writes: each command's NetCDF/Zarr output, and the datasets of the library's result objects.

Dimensionless quantities, flags and labels carry ``units = "1"``. A command that gains an output
option (``--out``, ``--store``) must be added to :data:`WRITERS` (the coverage test fails otherwise).
"""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
import xarray as xr

#: command -> (arguments, the dataset files it writes relative to the output directory).
WRITERS = {
    "simulate": (["simulate", "--t-end", "2e-4", "--modes", "2", "--out", "{d}/run.nc"], ["run.nc"]),
    "map": (["map", "--x", "1.8", "1.95", "2", "--y", "0.9", "1.1", "2", "--grid", "41",
             "--out", "{d}/map.nc"], ["map.nc"]),
    "sweep": (["sweep", "{spec}", "--store", "{d}/s.zarr", "--no-progress"], ["s.zarr"]),
    "implement": (["implement", "--fs", "2e6", "--t-end", "1e-4", "--out", "{d}/impl.nc"], ["impl.nc"]),
    "spinup": (["spinup", "--omega-s", "1e4", "--t-ramp", "1e-3", "--modes", "2", "--out", "{d}/spin.nc"],
               ["spin.nc"]),
    "reproduce": (None, []),  # the NetCDF files of its summary's file list
    "study": (["study", "{study}", "--out", "{d}/st", "--no-progress"],
              ["st/confirmation-tuned.nc", "st/confirmation-lqr.nc"]),
}


#: Added to the suite's small grid sweep: coarse states and a device dimension (their variables too).
SPEC_EXTRA = """
[solver]
coarse_points = 3
[device]
length = { values = [0.0, 0.02] }
"""


def missing_attributes(ds: xr.Dataset) -> list[str]:
    """``"name: attr"`` for every variable or coordinate without a nonempty ``units``/``long_name``.

    A CF flag variable (``flag_values``/``flag_meanings``: ``status``, the ``state`` index) has no
    units, and a variable whose unit changes along its ``state`` axis (``x_final``, ``x_coarse``)
    gives it per state in ``state_units`` instead (docs/sweeps.md).
    """
    out = []
    for name, var in {**ds.coords, **ds.data_vars}.items():
        unitless = "flag_values" in var.attrs or "state_units" in var.attrs
        for attr in ("long_name",) if unitless else ("units", "long_name"):
            value = var.attrs.get(attr)
            if not isinstance(value, str) or not value.strip():
                out.append(f"{name}: {attr}")
    return out


def test_every_writing_command_is_covered():
    from microbeam.cli import COMMANDS

    writers = {name for name, fn in COMMANDS.items()
               if {"out", "store"} & set(inspect.signature(fn).parameters)}
    assert writers <= set(WRITERS), f"add {sorted(writers - set(WRITERS))} to WRITERS"


@pytest.mark.parametrize("command", [pytest.param(c, marks=pytest.mark.slow) if c == "study" else c
                                     for c, (args, _) in WRITERS.items() if args])
def test_command_outputs_carry_cf_attributes(command, run, tmp_path, small_grid_spec_text, small_study_text):
    args, files = WRITERS[command]
    spec = tmp_path / "spec.toml"
    spec.write_text(small_grid_spec_text + SPEC_EXTRA)
    study = tmp_path / "study.toml"
    study.write_text(small_study_text)
    code, _, err = run(*(a.format(d=tmp_path, spec=spec, study=study) for a in args))
    assert code in ((0, 3, 4) if command == "study" else (0,)), err  # a study's verdict is its status
    for f in files:
        path = tmp_path / f
        ds = xr.open_zarr(path) if f.endswith(".zarr") else xr.open_dataset(path)
        with ds:
            assert len(ds.data_vars) >= 3
            assert missing_attributes(ds) == [], f


def test_reproduction_datasets_carry_cf_attributes(reproduction):
    _, summary = reproduction
    files = [f for f in summary["files"] if f.endswith(".nc")]
    assert len(files) == 5  # Figures 2, 3 and the three runs of Figure 4
    for f in files:
        with xr.open_dataset(f) as ds:
            assert missing_attributes(ds) == [], f


def test_library_datasets_carry_cf_attributes(model, ctrl):
    import numpy as np

    from microbeam.control import DEFAULT_GAINS
    from microbeam.robustness import Uniform, monte_carlo, stability_map

    mc = monte_carlo(model, ctrl, {"length": Uniform(-0.1, 0.1), "density": Uniform(-0.05, 0.05)},
                     n_samples=64, seed=0)
    assert missing_attributes(mc.to_dataset()) == []
    smap = stability_map(model, DEFAULT_GAINS, "length", ("abar2", "epsbar"),
                         (np.array([1.8, 1.9]), np.array([0.5, 1.0])), n_grid=21)
    assert missing_attributes(smap) == []


def test_the_check_sees_a_missing_attribute():
    ds = xr.Dataset({"a": ("t", [1.0], {"units": "m"}), "b": ("t", [2.0], {"units": "", "long_name": "b"})},
                    coords={"t": ("t", [0.0], {"units": "s", "long_name": "time"})})
    assert missing_attributes(ds) == ["a: long_name", "b: units"]
    assert Path(__file__).name.startswith("test_")
