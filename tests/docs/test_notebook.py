"""The example notebook ``docs/tutorials/displays.ipynb`` runs from top to bottom in a Jupyter kernel
(nbclient + ipykernel, installed by the test if missing), and its results show as HTML tables."""

from __future__ import annotations

from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[2] / "docs" / "tutorials" / "displays.ipynb"

# jupyter_client / traitlets deprecations are theirs, not the package's
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::PendingDeprecationWarning")


def test_example_notebook_executes(ensure_packages, execute_notebook, tmp_path):
    ensure_packages("nbformat", "nbclient", "ipykernel")
    import nbformat

    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit it without outputs"
    nb = execute_notebook(nb)
    html = {}
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        assert not [o for o in cell.outputs if o.output_type == "error"], cell.outputs
        for o in cell.outputs:
            if "text/html" in o.get("data", {}):
                html[cell.source.splitlines()[-1]] = o["data"]["text/html"]
    tables = {k: v for k, v in html.items() if 'class="microbeam-result"' in v}
    assert set(tables) == {"DEFAULT_GAINS", "check_gains(model, DEFAULT_GAINS)",
                           'critical_perturbations(model, ctrl, "length", n_grid=101)', "mc"}, list(html)
    assert "valid: yes" in tables["check_gains(model, DEFAULT_GAINS)"]
    assert "eq26_det" in tables["check_gains(model, DEFAULT_GAINS)"]
    assert "rad/s" in tables['critical_perturbations(model, ctrl, "length", n_grid=101)']
    assert "P(stable)" in tables["mc"]
    assert (tmp_path / "model.mat").is_file()
