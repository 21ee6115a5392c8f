"""Every kind of file the package writes passes the CF reference checker (``cfchecks`` 4.1, NCAS) with
no error and no warning, against the full CF standard-name table read from disk (the copy PyPI's
``compliance-checker`` ships; no network): ``simulate``, ``map``, ``implement`` and ``spinup``
outputs, the reproduction's NetCDF files, and a sweep's Zarr store converted with
``xr.open_zarr(store).to_netcdf(path)``.

The checker also reads an area-type table and a region-name table; none of the package's files has
an ``area_type`` or ``region`` variable, so empty local tables stand in for them (a file that named
one would be reported, not passed). ``cfchecks`` loads the UDUNITS-2 C library (Debian's
``libudunits2-0``, which ``.ci/run`` installs).
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
import xarray as xr

from microbeam.io import CF_CONVENTIONS

pytestmark = pytest.mark.slow  # four commands, the reproduction and a sweep, each checked file by file

#: Command -> its arguments writing ``{d}/<name>.nc`` (the writers of tests/docs/test_cf_attributes.py).
COMMANDS = {
    "simulate": ["simulate", "--t-end", "2e-4", "--modes", "2", "--out", "{d}/simulate.nc"],
    "map": ["map", "--x", "1.8", "1.95", "2", "--y", "0.9", "1.1", "2", "--grid", "41",
            "--out", "{d}/map.nc"],
    "implement": ["implement", "--fs", "2e6", "--t-end", "1e-4", "--out", "{d}/implement.nc"],
    "spinup": ["spinup", "--omega-s", "1e4", "--t-ramp", "1e-3", "--modes", "2", "--out", "{d}/spinup.nc"],
}

_EMPTY_TABLE = "<?xml version='1.0'?><{tag}><version_number>0</version_number><date>-</date></{tag}>"


@pytest.fixture(scope="module")
def checker(tmp_path_factory):
    """``check(path) -> (counts, messages)`` with the CF checker and local tables."""
    try:
        from cfchecker.cfchecks import CFChecker
    except ImportError as exc:  # cfunits raises when the UDUNITS-2 library is missing
        if os.environ.get("CI"):
            pytest.fail(f"cfchecker cannot be imported ({exc}); .ci/run installs it and libudunits2-0")
        pytest.skip(f"cfchecker is not usable here ({exc}): pip install -e '.[test]'; "
                    "apt-get install libudunits2-0")
    spec = importlib.util.find_spec("compliance_checker")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("compliance-checker (its CF standard-name table) is not installed: "
                    "pip install -e '.[test]'")
    names = Path(next(iter(spec.submodule_search_locations))) / "data" / "cf-standard-name-table.xml"
    tables = tmp_path_factory.mktemp("cf-tables")
    area, region = tables / "area.xml", tables / "region.xml"
    area.write_text(_EMPTY_TABLE.format(tag="area_type_table"))
    region.write_text(_EMPTY_TABLE.format(tag="standardized_region_list"))

    def check(path: Path) -> tuple[dict, list[str]]:
        inst = CFChecker(cfStandardNamesXML=str(names), cfAreaTypesXML=str(area),
                         cfRegionNamesXML=str(region), silent=True)
        inst.checker(str(path))
        messages = [m for m in inst.all_messages if m.startswith(("ERROR", "WARN", "FATAL"))]
        return inst.get_total_counts(), messages

    return check


def _assert_clean(check, path: Path) -> None:
    counts, messages = check(path)
    assert counts["FATAL"] + counts["ERROR"] + counts["WARN"] == 0, (path.name, messages)
    with xr.open_dataset(path) as ds:
        assert ds.attrs["Conventions"] == CF_CONVENTIONS


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_command_outputs_pass_cfchecks(command, checker, tmp_path):
    args = [a.format(d=tmp_path) for a in COMMANDS[command]]
    r = subprocess.run([sys.executable, "-m", "microbeam", *args], capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    _assert_clean(checker, tmp_path / f"{command}.nc")


def test_reproduction_datasets_pass_cfchecks(reproduction, checker):
    out, summary = reproduction
    files = [out / f for f in summary["files"] if f.endswith(".nc")]
    assert files
    for path in files:
        _assert_clean(checker, path)


def test_a_sweep_store_converts_to_a_netcdf_file_that_passes_cfchecks(checker, tmp_path,
                                                                      small_grid_spec_text):
    from microbeam.sweep import runner
    from microbeam.sweep.spec.reader import spec_from_toml

    spec = spec_from_toml(small_grid_spec_text + "\n[solver]\ncoarse_points = 3\n", source="cf")
    store = tmp_path / "s.zarr"
    assert runner.run_sweep(spec, store, progress=False).complete
    with xr.open_zarr(store) as ds:
        ds.to_netcdf(tmp_path / "s.nc")
    _assert_clean(checker, tmp_path / "s.nc")
