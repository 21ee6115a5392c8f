"""The summary figure of a sweep store: ``SweepReport.plot()``, ``sweep SPEC --store S --plot`` and
``sweep STORE --plot`` (a real process drawing a complete store without computing or rewriting a chunk).
"""

from __future__ import annotations

import json
import struct
import subprocess

import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure
from sweep_cli import CLI, ENV, commit_mtimes

from microbeam.errors import ParameterError
from microbeam.figures.sweep import plot_sweep_store, plottable_outputs
from microbeam.sweep.evaluate import evaluate_chunk
from microbeam.sweep.runner import run_sweep
from microbeam.sweep.spec.reader import load_spec
from microbeam.sweep.store import SweepStore


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def _size(fig) -> tuple[int, int]:
    w, h = fig.get_size_inches() * 150
    return round(w), round(h)


@pytest.fixture(scope="module")
def spec_path(tmp_path_factory, small_grid_spec_text):
    p = tmp_path_factory.mktemp("plot") / "spec.toml"
    p.write_text(small_grid_spec_text)
    return p


@pytest.fixture(scope="module")
def store(spec_path):
    """One complete store of the 10-sample grid for the module (the tests only read it: none computes)."""
    path = spec_path.parent / "s.zarr"
    r = _cli(spec_path, "--store", path, "--no-progress")
    assert r.returncode == 0, r.stderr
    return path


def _cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "sweep", *map(str, args)], capture_output=True, text=True, env=ENV,
                          timeout=600)


def test_report_plot_draws_the_status_counts_and_the_output_per_dimension(store, spec_path):
    report = run_sweep(load_spec(spec_path), store, resume=True, progress=False)
    assert report.chunks_computed == 0
    fig = report.plot("tip_peak")
    assert isinstance(fig, Figure) and getattr(fig.canvas, "manager", None) is None
    counts_ax, out_ax = fig.axes
    bars = {t.get_text(): p.get_width() for t, p in zip(counts_ax.get_yticklabels(), counts_ax.patches,
                                                           strict=True)}
    assert bars == report.status_counts == {"success": 5, "skipped_invalid_gains": 5}
    ds = xr.open_zarr(store)
    lines = {ln.get_label(): ln for ln in out_ax.get_lines()}
    assert sorted(lines) == [f"q_f0 = {v:.4g}" for v in (1e-7, 2e-7, 3e-7, 4e-7, 5e-7)]
    for v in (1e-7, 2e-7, 3e-7, 4e-7, 5e-7):
        m = (ds.q_f0.values == v) & np.isfinite(ds.tip_peak.values)
        np.testing.assert_allclose(lines[f"q_f0 = {v:.4g}"].get_xdata(), ds.abar2.values[m])
        np.testing.assert_allclose(lines[f"q_f0 = {v:.4g}"].get_ydata(), ds.tip_peak.values[m])
    assert out_ax.get_xlabel() == "abar2 [-]" and out_ax.get_ylabel() == "tip_peak [m]"


def test_a_store_with_pending_chunks_is_drawn_with_them_counted(tmp_path, small_grid_spec):
    spec = load_spec(small_grid_spec)
    st = SweepStore.create(tmp_path / "p.zarr", spec)
    st.write_chunk(evaluate_chunk(spec, 1))  # samples 4..7: 1 success, 3 skipped
    fig = plot_sweep_store(st.path, "settling_time")
    counts_ax = fig.axes[0]
    bars = {t.get_text(): p.get_width() for t, p in zip(counts_ax.get_yticklabels(), counts_ax.patches,
                                                           strict=True)}
    assert bars == {"not_computed": 6, "success": 1, "skipped_invalid_gains": 3}
    assert "2 chunk(s) pending" in counts_ax.get_title()


def test_an_output_that_is_not_one_number_per_sample_is_refused(store, spec_path):
    assert "x_final" not in plottable_outputs(load_spec(spec_path))
    with pytest.raises(ParameterError, match="tip_peak"):
        plot_sweep_store(store, "x_final")


def test_sweep_store_plot_draws_a_complete_store_without_computing(store, tmp_path):
    before = commit_mtimes(store)
    png = tmp_path / "store.png"
    r = _cli(store, "--plot", png, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["plot"] == str(png) and out["complete"] and out["pending_chunks"] == 0
    assert commit_mtimes(store) == before
    assert _png_size(png) == _size(plot_sweep_store(store))


def test_sweep_resume_plot_writes_the_figure_of_the_report(store, spec_path, tmp_path):
    before = commit_mtimes(store)
    png = tmp_path / "resume.png"
    r = _cli(spec_path, "--store", store, "--resume", "--plot", png, "--plot-output", "settling_time",
             "--no-progress", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["chunks_computed"] == 0 and out["plot"] == str(png)
    assert commit_mtimes(store) == before
    assert _png_size(png) == _size(plot_sweep_store(store, "settling_time"))


@pytest.mark.parametrize(("argv", "fragment"), [
    (["{store}", "--plot", "{tmp}/a.png", "--resume"], "Missing option '--store'"),
    (["{store}"], "Missing option '--store'"),
    (["{store}", "--plot", "{tmp}/a.png", "--plot-output", "x_final"], "not a scalar output"),
    (["{spec}", "--store", "{tmp}/new.zarr", "--plot", "{tmp}/a.png", "--plot-output", "nope"],
     "not a scalar output"),
])
def test_bad_plot_requests_are_refused_with_one_line(cli_error, store, spec_path, tmp_path, argv, fragment):
    args = [a.format(store=store, spec=spec_path, tmp=tmp_path) for a in argv]
    cli_error(["sweep", *args], 2, fragment)
    assert not (tmp_path / "a.png").exists() and not (tmp_path / "new.zarr").exists()
