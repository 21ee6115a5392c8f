"""``--plot`` of ``model``, ``montecarlo`` and ``spillover``: a real CLI process writes a PNG of the figure
that the result's ``.plot()`` gives (same pixel size at the writer's 150 dpi), named in the JSON output;
a bad figure path is refused before any work.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from microbeam.model.assembly import HubBeamModel
from microbeam.robustness import monte_carlo, parse_param_spec, spillover

CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())"]
ENV = dict(os.environ, NUMBA_NUM_THREADS="1")
DPI = 150  # microbeam.figures.save.save_figure_as


def png_size(path: Path) -> tuple[int, int]:
    """``(width, height)`` in pixels of a PNG file, checked to be one (signature and IHDR chunk)."""
    data = path.read_bytes()
    assert len(data) > 1000, len(data)
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def expected_size(fig) -> tuple[int, int]:
    w, h = fig.get_size_inches() * DPI
    return round(w), round(h)


def cli_json(tmp_path: Path, *argv: str) -> dict:
    r = subprocess.run([*CLI, *argv, "--json"], capture_output=True, text=True, cwd=tmp_path, env=ENV,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_model_plot_writes_the_figure_of_model_plot(tmp_path):
    png = tmp_path / "model.png"
    out = cli_json(tmp_path, "model", "--modes", "2", "--kinetics", "full", "--hub-rate", "2e5",
                   "--plot", png)
    assert out["plot"] == str(png)
    m = HubBeamModel.from_device(spec=HubBeamModel.from_device().spec.replace(n_modes=2, kinetics="full"))
    fig = m.plot(2e5)
    assert len(fig.axes) == 2
    assert png_size(png) == expected_size(fig)


def test_montecarlo_plot_writes_the_figure_of_the_result(tmp_path, model, ctrl):
    png = tmp_path / "mc.png"
    out = cli_json(tmp_path, "montecarlo", "--param", "length=uniform:-0.3:0.3", "--samples", "30",
                   "--seed", "2", "--plot", png)
    assert out["plot"] == str(png)
    res = monte_carlo(model, ctrl, parse_param_spec(["length=uniform:-0.3:0.3"]), 30, 2)
    assert out["n_stable"] == res.n_stable
    fig = res.plot()
    assert len(fig.axes) == 3
    assert png_size(png) == expected_size(fig)


def test_spillover_plot_writes_the_figure_of_the_result(tmp_path, model, ctrl):
    png = tmp_path / "spill.png"
    out = cli_json(tmp_path, "spillover", "--max-modes", "2", "--no-simulate", "--plot", png)
    assert out["plot"] == str(png)
    fig = spillover(model, ctrl, max_modes=2, simulate_worst=False).plot()
    assert len(fig.axes) == 2
    assert png_size(png) == expected_size(fig)


@pytest.mark.parametrize("argv", [
    ["model", "--plot", "{tmp}/m.txt"],
    ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--plot", "{tmp}/mc.csv"],
    ["spillover", "--plot", "{tmp}/s.nc"],
    ["sweep", "spec.toml", "--store", "{tmp}/s.zarr", "--plot", "{tmp}/s.jpg"],
])
def test_a_figure_path_with_another_suffix_is_refused_before_work(cli_error, tmp_path, argv):
    cli_error([a.format(tmp=tmp_path) for a in argv], 2, "--plot")
    assert not any(tmp_path.iterdir())


def test_model_plot_needs_a_nonzero_hub_rate(cli_error, tmp_path):
    cli_error(["model", "--hub-rate", "0", "--plot", str(tmp_path / "m.png")], 2, "nonzero --hub-rate")
