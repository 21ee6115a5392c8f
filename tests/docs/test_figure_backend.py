"""The figures layer leaves the user's matplotlib backend alone (a notebook's inline backend, a
``MPLBACKEND=TkAgg`` choice) and its figures still draw and save."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

CHECK = """
import matplotlib
before = matplotlib.get_backend()
import microbeam.figures
from microbeam.figures import responses, hubmotion, digital, margins, tradeoff, save
after = matplotlib.get_backend()
print(repr(before), repr(after))
assert after == before, (before, after)
"""


@pytest.mark.parametrize("backend", ["svg", "module://matplotlib_inline.backend_inline", None])
def test_importing_the_figures_keeps_the_backend(backend):
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    if backend is not None:
        env["MPLBACKEND"] = backend
    r = subprocess.run([sys.executable, "-c", CHECK], env=env, capture_output=True, text=True, timeout=300,
                       check=False)
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]
    if backend is not None:
        assert backend in r.stdout


def test_the_figures_are_not_pyplot_figures(tmp_path, plant, ctrl):
    from matplotlib.figure import Figure

    from microbeam.figures import plot_response, save_figure_as
    from microbeam.simulate import initial_state, simulate

    ds = simulate(plant, ctrl, initial_state(plant), 1e-4, n_save=101)
    fig = plot_response(ds)
    assert type(fig) is Figure and fig.canvas.manager is None
    assert len(fig.axes) == 4
    out = save_figure_as(fig, tmp_path / "r.png")
    assert (tmp_path / "r.png").stat().st_size > 1000 and out.endswith("r.png")
