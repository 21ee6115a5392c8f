"""python-control state-space objects of plants and linearised loops, and the ``.mat`` export."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.io import loadmat

from microbeam.closed_loop import LinearClosedLoop, linearize
from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian, design_pd
from microbeam.errors import ConfigError, ParameterError
from microbeam.export import model_mat_contents, signal_unit, statespace, write_model_mat
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec


@pytest.mark.parametrize("n_modes", [1, 3])
def test_plant_statespace(model, n_modes):
    import control

    plant = Plant.from_model(model, n_modes)
    sys = statespace(plant)
    assert isinstance(sys, control.StateSpace)
    q = [f"q_{r}" for r in range(1, n_modes + 1)] + ["q_theta"]
    assert sys.state_labels == q + ["qdot_" + s[2:] for s in q]
    assert sys.input_labels == ["tau"] and sys.output_labels == [*sys.state_labels, "tip"]
    # poles: the free-hub frequencies and the rigid-body double pole of the free hub at 0
    poles = control.poles(sys)
    freqs = np.sort(np.abs(poles.imag))[2::2]
    np.testing.assert_allclose(freqs, plant.model.frequencies_free_hub, rtol=1e-9)
    assert np.all(np.abs(poles.real) <= 1e-9 * np.abs(poles).max())
    # B = (0, M^-1 e_theta); tip row = w(L) = sum phi_r(1) q_r
    minv = np.linalg.inv(plant.model.mass_matrix)
    np.testing.assert_allclose(sys.B[:, 0], np.r_[np.zeros(n_modes + 1), minv[:, -1]])
    np.testing.assert_allclose(sys.C[-1, :n_modes], plant.model.tip)
    assert np.all(sys.D == 0)


@pytest.mark.parametrize("n_modes", [1, 2])
def test_closed_loop_statespace(model, ctrl, n_modes):
    import control

    plant = Plant.from_model(model, n_modes).perturbed("length", -0.03)
    lin = linearize(plant, ctrl)
    cl = statespace(lin)
    np.testing.assert_allclose(np.sort_complex(control.poles(cl)), np.sort_complex(lin.eigenvalues),
                               rtol=1e-9)
    assert cl.input_labels == ["tau_d"] and cl.output_labels[-2:] == ["tip", "tau"]
    # A_cl = A + B K exactly, with K the torque output row
    open_loop = statespace(plant)
    k = cl.C[-1]
    np.testing.assert_allclose(open_loop.A + cl.B @ k[None, :], cl.A, rtol=0,
                               atol=1e-12 * np.abs(cl.A).max())
    # K is the controller's linear feedback on the plant: q-gains and velocity gains
    law = ctrl.feedback_law(n_modes)
    np.testing.assert_allclose(k, np.r_[law.kq, law.kv], rtol=1e-8, atol=1e-12 * np.abs(k).max())


def test_statespace_of_other_controllers_and_refusals(model):
    pd = design_pd(model, kpbar=1.0, kdbar=0.2)
    cl = statespace(linearize(Plant.from_model(model), pd))
    assert cl.nstates == 4
    batch = Plant.from_model(model).with_changes({"length": np.array([-0.01, 0.01])})
    with pytest.raises(ParameterError, match="needs one plant"):
        statespace(batch)
    with pytest.raises(ParameterError, match="carries no plant"):
        statespace(LinearClosedLoop(state_matrix=np.eye(4), eigenvalues=np.ones(4),
                                    state_matrix_nondim=np.eye(4)))


def test_signal_units():
    assert [signal_unit(s) for s in ("q_3", "q_theta", "qdot_12", "qdot_theta", "tau", "tip")] == \
        ["m", "rad", "m/s", "rad/s", "N m", "m"]


@pytest.mark.parametrize("n_modes", [1, 2])
def test_mat_round_trip(tmp_path, n_modes):
    model = HubBeamModel.from_device(spec=ModelSpec(n_modes))
    written = write_model_mat(tmp_path / "m.mat", model)
    s = loadmat(tmp_path / "m.mat", simplify_cells=True)
    for key in ("M", "K", "Q", "C3", "tip"):
        np.testing.assert_array_equal(np.reshape(s[key], np.shape(written[key])), written[key])
    np.testing.assert_array_equal(np.atleast_2d(s["M"]), model.mass_matrix)
    np.testing.assert_array_equal(np.reshape(s["Q"], model.quartic.shape), model.quartic)
    plant = statespace(Plant.from_model(model))
    design = HubBeamModel.from_device(spec=ModelSpec(1))
    loop = linearize(Plant.from_model(model), design_controlled_lagrangian(design, DEFAULT_GAINS))
    cl = statespace(loop)
    for name, sys in (("plant", plant), ("closed_loop", cl)):
        for m in "ABCD":
            np.testing.assert_allclose(np.reshape(s[name][m], getattr(sys, m).shape), getattr(sys, m),
                                       rtol=1e-13)
        assert list(s[name]["state_names"]) == sys.state_labels
        assert list(s[name]["output_names"]) == sys.output_labels
        assert list(s[name]["output_units"]) == [signal_unit(x) for x in sys.output_labels]
    assert s["device"]["length"] == pytest.approx(500e-6) and s["device_units"]["hub_inertia"] == "kg*m^2"
    assert json.loads(s["controller"]["description"])["gains"]["abar"] == [1.0, 1.9136, 1.0]
    assert ("K1" in s) == (n_modes == 1)
    if n_modes == 1:
        assert s["K2"] == model.K2 < 0


def test_mat_contents_with_another_controller(model):
    pd = design_pd(model, kpbar=1.0, kdbar=0.2)
    c = model_mat_contents(model, controller=pd)
    assert c["controller"]["name"] == pd.name


def test_model_command_writes_mat(run, tmp_path, cli_error):
    code, out, err = run("model", "--modes", "2", "--mat", str(tmp_path / "cli.mat"), "--json")
    assert code == 0, err
    json.loads(out)  # --json output is unchanged by --mat
    s = loadmat(tmp_path / "cli.mat", simplify_cells=True)
    np.testing.assert_array_equal(s["M"], HubBeamModel.from_device(spec=ModelSpec(2)).mass_matrix)
    cli_error(["model", "--mat", str(tmp_path / "x.txt")], 2, ".mat")
    (tmp_path / "file").write_text("")
    cli_error(["model", "--mat", str(tmp_path / "file" / "x.mat")], 2, "x.mat")


def test_write_model_mat_errors(tmp_path, model):
    with pytest.raises(ParameterError, match=r"must end in \.mat"):
        write_model_mat(tmp_path / "m.txt", model)
    (tmp_path / "f").write_text("")
    with pytest.raises(ConfigError, match="choose a writable path"):
        write_model_mat(tmp_path / "f" / "m.mat", model)
    with pytest.raises(ParameterError, match="HubBeamModel"):
        model_mat_contents(Plant.from_model(model))
