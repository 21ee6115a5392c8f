"""python-control doors of a loop: controller for ``control.feedback``, loop transfer, sampled
loop in discrete time, nondimensional systems, units of the ``.mat`` export."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.io import loadmat

from microbeam.closed_loop import linearize
from microbeam.control import design_pd
from microbeam.errors import ParameterError
from microbeam.export import (
    controller_statespace,
    digital_statespace,
    feedback_gain,
    loop_transfer,
    mass_matrix_units,
    nondimensional_statespace,
    plant_statespace,
    statespace,
    write_model_mat,
)
from microbeam.implement import Implementation, digital_loop
from microbeam.model.plant import Plant


def _sorted(ev):
    ev = np.asarray(ev)
    return ev[np.lexsort((ev.imag, ev.real))]


@pytest.mark.parametrize("n_modes", [1, 2])
def test_feedback_of_the_exported_objects_reproduces_the_closed_loop(model, ctrl, n_modes):
    import control

    plant = Plant.from_model(model, n_modes).perturbed("length", 0.02)
    lin = linearize(plant, ctrl)
    c = controller_statespace(plant, ctrl)
    assert c.nstates == 0 and c.input_labels == plant_statespace(plant).output_labels
    assert c.output_labels == ["minus_tau"]
    cl = control.feedback(plant_statespace(plant), c)
    np.testing.assert_allclose(_sorted(control.poles(cl)), _sorted(lin.eigenvalues), rtol=1e-8)
    # the sign of feedback: the controller returns -K x, K the torque row of the closed loop
    np.testing.assert_allclose(-c.D[0, :-1], statespace(lin).C[-1], rtol=1e-12)
    assert c.D[0, -1] == 0  # no feedback of the tip output


def test_loop_transfer_at_the_plant_input(model, ctrl):
    import control

    plant = Plant.from_model(model, 2)
    lt = loop_transfer(plant, ctrl)
    assert (lt.ninputs, lt.noutputs) == (1, 1) and lt.input_labels == ["tau"]
    np.testing.assert_allclose(_sorted(control.poles(control.feedback(lt))),
                               _sorted(linearize(plant, ctrl).eigenvalues), rtol=1e-7)
    # L(s) = -K (sI - A)^-1 B at one frequency
    s = 1j * abs(model.omega1)
    ps = plant_statespace(plant)
    direct = -feedback_gain(linearize(plant, ctrl)) @ np.linalg.solve(s * np.eye(ps.nstates) - ps.A, ps.B)
    np.testing.assert_allclose(lt(s), direct[0, 0], rtol=1e-9)
    _gm, pm, *_ = control.stability_margins(lt)
    assert np.isfinite(pm) and pm > 0


def test_digital_loop_as_discrete_statespace(model, ctrl):
    import control

    impl = Implementation(2e6, delay_samples=1, observer="kalman")
    loop = digital_loop(model, ctrl, impl)
    sys = statespace(loop)
    assert sys.dt == pytest.approx(impl.period_s) and control.isdtime(sys, strict=True)
    assert sys.input_labels == list(loop.noise_names) and sys.output_labels == ["tip", "tau"]
    np.testing.assert_allclose(_sorted(control.poles(sys)), _sorted(loop.eigenvalues), rtol=1e-9, atol=1e-12)
    # the response to one noise sample is the recursion z+ = F z + G nu
    z = loop.g[:, 0].copy()
    u = np.zeros((sys.ninputs, 6))
    u[0, 0] = 1.0
    y = np.asarray(control.forced_response(sys, T=np.arange(6) * impl.period_s, U=u).outputs)
    assert y[0, 0] == 0
    for k in range(1, 6):
        np.testing.assert_allclose(y[0, k], loop.tip_row @ z, rtol=1e-9, atol=1e-30)
        z = loop.f @ z
    assert digital_statespace(loop).name == "digital_loop"


def test_nondimensional_variant(model, ctrl):
    import control

    plant = Plant.from_model(model, 2)
    lin = linearize(plant, ctrl)
    cl = statespace(lin)
    nd = nondimensional_statespace(cl, plant)
    # the package's own nondimensional state matrix, and the poles times 1/omega_1
    np.testing.assert_allclose(nd.A, lin.state_matrix_nondim, rtol=1e-9, atol=1e-12)
    t0 = 1 / abs(plant.model.omega1)
    np.testing.assert_allclose(_sorted(control.poles(nd)), _sorted(lin.eigenvalues * t0), rtol=1e-8)
    spread = [np.log10(np.abs(m[m != 0]).max() / np.abs(m[m != 0]).min()) for m in (cl.A, nd.A)]
    assert spread[1] < 4 < spread[0]
    # a controller and a loop transfer scale too; the loop gain is dimensionless, hence unchanged
    lt = loop_transfer(plant, ctrl)
    s = 0.7j
    np.testing.assert_allclose(nondimensional_statespace(lt, plant)(s), lt(s / t0), rtol=1e-8)
    assert nondimensional_statespace(controller_statespace(plant, ctrl), plant).nstates == 0
    with pytest.raises(ParameterError, match="continuous-time"):
        nondimensional_statespace(statespace(digital_loop(model, ctrl, Implementation(2e6))), plant)


def test_mat_export_carries_units(tmp_path, model):
    write_model_mat(tmp_path / "m.mat", model, controller=design_pd(model, kpbar=1.0, kdbar=0.2))
    s = loadmat(tmp_path / "m.mat", simplify_cells=True)
    u = s["units"]
    assert [list(r) for r in u["M"]] == [["kg", "kg m"], ["kg m", "kg m^2"]]
    assert (u["K"], u["Q"], u["C3"]) == ("N/m", "J/m^4", "N/m^3")
    assert mass_matrix_units(3).shape == (4, 4) and mass_matrix_units(3)[0, 2] == "kg"
    with pytest.raises(ParameterError, match="n_modes"):
        mass_matrix_units(0)


def test_refusals(model, ctrl):
    with pytest.raises(ParameterError, match="statespace takes"):
        statespace("plant")
    with pytest.raises(ParameterError, match="one plant"):
        controller_statespace(Plant.from_model(model).perturbed("length", [0.0, 0.01]), ctrl)
