"""simulate_arrays: the run of simulate() without a Dataset, and the imports warm calls avoid."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian, design_pd
from microbeam.model import HubBeamModel, Plant
from microbeam.simulate import SimulationArrays, initial_state, simulate, simulate_arrays


@pytest.fixture(scope="module")
def loop():
    ctrl = design_controlled_lagrangian(HubBeamModel.from_device(n_modes=1), DEFAULT_GAINS)
    return Plant.from_device(n_modes=2), ctrl


def test_arrays_are_the_dataset_of_simulate(loop):
    plant, ctrl = loop
    x0 = initial_state(plant)
    run = simulate_arrays(plant, ctrl, x0, 2e-4, n_save=51)
    ds = simulate(plant, ctrl, x0, 2e-4, n_save=51)
    xr.testing.assert_identical(run.to_dataset(), ds)
    assert set(run.data) == set(ds.data_vars) and "energy_rate_predicted" in run
    np.testing.assert_array_equal(run["q_f"], ds.q_f.values)
    np.testing.assert_array_equal(run["time"], ds.time.values)
    assert run["q_f"].shape == (51, 2) and run.attrs["status"] == "success"


def test_assign_attrs_copies_and_unknown_names_are_refused(loop):
    plant, ctrl = loop
    run = simulate_arrays(plant, ctrl, initial_state(plant), 1e-4, n_save=11)
    other = run.assign_attrs(message="changed")
    assert isinstance(other, SimulationArrays) and other.attrs["message"] == "changed"
    assert run.attrs["message"] != "changed"
    with pytest.raises(TypeError):
        run.attrs["message"] = "x"  # read-only mapping
    with pytest.raises(KeyError, match="'nope' is not a variable of the run"):
        run["nope"]


def test_vectorised_post_processing_equals_the_controller_methods(loop):
    """Torque and shaped energy of the run are the controller's own, to round-off."""
    plant, _ = loop
    model = HubBeamModel.from_device(n_modes=1)
    for ctrl in (design_controlled_lagrangian(model, DEFAULT_GAINS), design_pd(model, 1.0, 0.3)):
        run = simulate_arrays(plant, ctrl, initial_state(plant), 2e-4, n_save=41)
        q = np.column_stack([run["q_f"][:, 0], run["q_theta"]])
        qd = np.column_stack([run["qdot_f"][:, 0], run["qdot_theta"]])
        tau = np.array([ctrl.feedback_law(1).torque(q[k], qd[k]) for k in range(q.shape[0])])
        np.testing.assert_allclose(run["tau"], tau, rtol=1e-12, atol=1e-14 * np.abs(tau).max())
        e = np.array([ctrl.energy(q[k], qd[k]) for k in range(q.shape[0])])
        np.testing.assert_allclose(run["energy"], e, rtol=1e-12)


@pytest.mark.parametrize(("args", "absent"), [
    (["model", "--json"], ["scipy.optimize", "xarray", "numba", "pint"]),
    (["simulate", "--json", "--t-end", "1e-4"], ["xarray", "dask", "pandas", "pint", "scipy.optimize"]),
])
def test_warm_commands_do_not_import_what_they_do_not_use(args, absent):
    code = (
        "import contextlib, io, sys\n"
        "from microbeam.cli import main\n"
        f"sys.argv = ['microbeam'] + {args!r}\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    rc = main()\n"
        f"print(rc, [m for m in {absent!r} if m in sys.modules])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "0 []", out.stdout + out.stderr
