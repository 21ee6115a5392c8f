"""The figures layer leaves the user's matplotlib backend alone (a notebook's inline backend, a
``MPLBACKEND=TkAgg`` choice) and its figures still draw and save."""

from __future__ import annotations

import os
import re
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


NOTEBOOK_CELLS = [
    "%matplotlib inline\nimport microbeam.figures\nimport matplotlib\nmatplotlib.get_backend()",
    "import matplotlib.pyplot as plt\nfig, ax = plt.subplots()\nax.plot([0, 1], [1, 0])\nplt.show()",
    "from microbeam.figures import plot_robustness\n"
    "from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian\n"
    "from microbeam.model import HubBeamModel\n"
    "from microbeam.robustness import critical_perturbations\n"
    "model = HubBeamModel.from_device()\n"
    "res = critical_perturbations(model, design_controlled_lagrangian(model, DEFAULT_GAINS), 'length',"
    " n_grid=21)\n"
    "plot_robustness(res).figure",
    "from microbeam.progress import progress_bar\n"
    "with progress_bar(True, 3, 'work', unit='items', first_label='compiling') as advance:\n"
    "    advance(1); advance(2)",
]


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::PendingDeprecationWarning")
def test_a_notebook_shows_figures_and_progress_bars(ensure_packages, execute_notebook):
    """In a Jupyter kernel with ``%matplotlib inline``: pyplot figures still show after importing the
    figures layer, a returned figure shows, and a progress bar is displayed (rich's notebook form)."""
    ensure_packages("nbformat", "nbclient", "ipykernel", "ipywidgets")
    import nbformat

    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(c) for c in NOTEBOOK_CELLS]
    nb = execute_notebook(nb)
    outputs = [[o for o in c.outputs] for c in nb.cells]
    assert not [o for out in outputs for o in out if o.output_type == "error"], outputs
    assert "inline" in outputs[0][0]["data"]["text/plain"]
    for i in (1, 2):
        assert any("image/png" in o.get("data", {}) for o in outputs[i]), (i, outputs[i])
    widget = "application/vnd.jupyter.widget-view+json"
    assert any(widget in o.get("data", {}) for o in outputs[3]), outputs[3]


def test_progress_bar_labels_its_first_phase():
    """On a terminal: the first label (e.g. compilation) until the first item, no '0 .../s' rate."""
    code = ("import time\nfrom microbeam.progress import progress_bar\n"
            "with progress_bar(True, 3, 'work', unit='items', first_label='compiling',\n"
            "                  transient=False) as a:\n"
            "    time.sleep(0.3); a(1); a(2)\n")
    env = {**os.environ, "TTY_COMPATIBLE": "1", "COLUMNS": "120", "NO_COLOR": "1"}
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300,
                       check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    plain = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", r.stderr)
    frames = [f for f in plain.replace("\r", "\n").splitlines() if "/3" in f]
    assert frames and frames[0].startswith("compiling") and "0/3" in frames[0]
    assert "work" in frames[-1] and "3/3" in frames[-1]
    assert not any(" 0 items/s" in f for f in frames) and "-- items/s" in frames[0]
