"""One physics path: a batch of devices, models, plants, gains and controllers is, lane by lane,
the scalar objects (Device -> HubBeamModel -> Plant / Gains -> ControlledLagrangian -> ClosedLoop)."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.closed_loop import nondim_system
from microbeam.control import DEFAULT_GAINS, Gains, check_gains, design_controlled_lagrangian
from microbeam.control.gains import GAIN_NAMES
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1, Device
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec

DELTAS = {"length": np.array([-0.05, 0.0, 0.04]), "youngs_modulus": np.array([0.02, -0.03, 0.0])}


def lane_changes(i: int) -> dict[str, float]:
    return {k: float(v[i]) for k, v in DELTAS.items()}


def test_device_batch_is_the_scalar_devices():
    d = TABLE1.with_changes(DELTAS)
    assert d.batch_shape == (3,) and TABLE1.batch_shape == ()
    assert d.length.shape == (3,) and d.width == TABLE1.width  # unchanged fields stay scalars
    assert not d.length.flags.writeable
    for i in range(3):
        lane = TABLE1.with_changes(lane_changes(i))
        one = d.take([i])
        assert one.batch_shape == (1,) and one.broadcast_to((1,)) == lane.broadcast_to((1,))
        assert d.second_moment == pytest.approx(lane.second_moment, rel=1e-15)
        assert one.clamped_frequency_scale[0] == pytest.approx(lane.clamped_frequency_scale, rel=1e-15)
    np.testing.assert_array_equal(d.take([2, 0]).length, d.length[[2, 0]])
    assert TABLE1.broadcast_to((4,)).batch_shape == (4,)
    assert TABLE1.with_changes({}) is TABLE1
    with pytest.raises(TypeError, match="a batched Device is not hashable"):
        hash(d)
    assert d.to_dict()["length"] == d.length.tolist()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"length": np.array([1e-4, 2e-4]), "width": np.array([1e-5, 2e-5, 3e-5])},
         r"Device fields have shapes .* that do not broadcast together"),
        ({"length": np.array(["a", "b"])},
         r"Device\.length is an array of dtype <U1; give real numbers in m"),
        ({"length": np.array([1e-4, np.inf])}, r"Device\.length = inf is not finite"),
        ({"density": np.array([2330.0, -1.0])}, r"Device\.density = -1.0 kg/m\^3 must be positive"),
    ],
)
def test_device_batch_validation(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Device(**kwargs)


def test_relative_changes_are_checked_lane_by_lane():
    with pytest.raises(ParameterError, match=r"delta = -1.5 for 'length' must be finite and > -1"):
        TABLE1.with_changes({"length": np.array([0.1, -1.5])})


@pytest.mark.parametrize(("n_modes", "theory"), [(1, "paper"), (3, "couple-stress")])
def test_model_of_a_device_batch_is_the_scalar_models(n_modes, theory):
    d = TABLE1.replace(length_scale=1e-6).with_changes(DELTAS)
    m = HubBeamModel.from_device(d, ModelSpec(n_modes, theory))
    n = n_modes + 1
    assert m.batch_shape == (3,) and m.mass_matrix.shape == (3, n, n)
    assert m.quartic.shape == (3, *(n_modes,) * 4)
    np.testing.assert_allclose(m.tip, 2.0 * (-1.0) ** np.arange(n_modes), rtol=1e-14)  # shared: modes only
    for i in range(3):
        ref = HubBeamModel.from_device(TABLE1.replace(length_scale=1e-6).with_changes(lane_changes(i)),
                                       ModelSpec(n_modes, theory))
        for name in ("mass_matrix", "stiffness", "quartic", "frequencies_locked", "frequencies_free_hub"):
            want = np.asarray(getattr(ref, name))
            np.testing.assert_allclose(np.asarray(getattr(m, name))[i], want, rtol=1e-13,
                                       atol=1e-13 * np.abs(want).max(), err_msg=name)
        np.testing.assert_array_equal(m.tip, ref.tip)
        assert m.omega1[i] == pytest.approx(ref.omega1, rel=1e-13)
        if n_modes == 1:
            assert m.K1[i] == pytest.approx(ref.K1, rel=1e-13) and m.K2[i] == pytest.approx(ref.K2, rel=1e-13)
    sub = m.take([1])
    assert sub.batch_shape == (1,) and sub.device == d.take([1])
    np.testing.assert_array_equal(sub.stiffness[0], m.stiffness[1])


def test_plant_batch_take_and_modes():
    nominal = Plant.from_device(TABLE1, ModelSpec(2))
    batch = nominal.with_changes(DELTAS)
    assert batch.batch_shape == (3,) and batch.nominal == TABLE1
    assert dict(batch.perturbation).keys() == {"length", "youngs_modulus"}
    one = batch.take([2])
    assert one.batch_shape == (1,)
    np.testing.assert_array_equal(dict(one.perturbation)["length"], [0.04])
    np.testing.assert_array_equal(one.model.mass_matrix[0], batch.model.mass_matrix[2])
    three = batch.with_modes(3)
    assert three.n_modes == 3 and three.batch_shape == (3,) and three.perturbation == batch.perturbation
    assert batch.with_modes(2) is batch
    assert nominal.take([0]) is nominal  # one plant is returned as is
    # a zero change is no change: it is not recorded
    assert Plant.from_device().with_changes({"length": 0.0}).perturbation == ()
    assert batch.describe()["perturbation"]["length"] == DELTAS["length"].tolist()


def test_gain_batches_and_the_batched_certificate(model):
    abar2 = np.array([1.5, 1.9136, 2.5, 1.0])  # 2.5 violates a1 a3 > a2^2 of eq. (26)
    g = DEFAULT_GAINS.with_gain("abar2", abar2)
    assert g.batch_shape == (4,) and GAIN_NAMES == ("abar1", "abar2", "abar3", "epsbar", "omegabar")
    assert g.with_gain("omegabar", 0.0).omegabar == 0.0
    with pytest.raises(ParameterError, match="Unknown gain 'abar4'; valid gains are abar1, abar2, abar3"):
        g.with_gain("abar4", 1.0)
    si = g.to_si(model)
    chk = check_gains(model, g)
    assert np.asarray(chk.valid).shape == (4,)
    for i, a2 in enumerate(abar2):
        lane = DEFAULT_GAINS.with_gain("abar2", float(a2))
        ref = check_gains(model, lane)
        assert bool(np.asarray(chk.valid)[i]) is ref.valid
        assert si.a2[i] == pytest.approx(lane.to_si(model).a2, rel=1e-15)
        for c, c_ref in zip(chk.conditions, ref.conditions, strict=True):
            assert c.name == c_ref.name
            assert np.asarray(c.value)[i] == pytest.approx(c_ref.value, rel=1e-12)
        np.testing.assert_allclose(chk.hessian[i], ref.hessian, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(np.asarray(chk.valid), [True, True, False, True])
    sub = g.take([1, 3])
    assert sub.batch_shape == (2,) and sub.abar[1].tolist() == [1.9136, 1.0]
    assert sub.abar[0] == 1.0 and sub.epsbar == 1.0  # unbatched gains are shared, not copied


def test_controller_batch_closed_loop_is_the_scalar_closed_loops(model):
    abar2 = np.array([1.5, 1.9136, 1.0])
    g = DEFAULT_GAINS.with_gain("abar2", abar2).with_gain("epsbar", np.array([0.5, 1.0, 3.0]))
    ctrl = design_controlled_lagrangian(model, g, target_angle=1e-3)
    assert ctrl.batch_shape == (3,)
    plant = Plant.from_model(model, 2).with_changes({"length": np.array([-0.03, 0.0, 0.02])})
    loop = nondim_system(plant, ctrl.feedback_law(2))
    assert loop.system.batch_shape == (3,)
    a = loop.system.state_matrix()
    assert a.shape == (3, 6, 6)
    for i in range(3):
        c_i = design_controlled_lagrangian(
            model, Gains(abar=(1.0, float(abar2[i]), 1.0), epsbar=float(g.epsbar[i]), omegabar=0.2),
            target_angle=1e-3)
        d_length = float(dict(plant.perturbation)["length"][i])
        ref = nondim_system(Plant.from_model(model, 2).perturbed("length", d_length), c_i.feedback_law(2))
        lane = loop.system.lane(i)
        for name in ("Minv", "K", "C", "kq", "kv", "qref", "cm", "kc", "tau0", "tip"):
            want = np.asarray(getattr(ref.system, name))
            np.testing.assert_allclose(np.asarray(getattr(lane, name)), want, rtol=1e-12,
                                       atol=1e-13 * max(np.abs(want).max(), 1e-300), err_msg=name)
        np.testing.assert_allclose(a[i], ref.system.state_matrix(), rtol=1e-10, atol=1e-12)
        sub = ctrl.take([i])
        q, qd = np.array([[1e-7, 1e-3]]), np.array([[0.3, 20.0]])
        assert sub.energy(q, qd)[0] == pytest.approx(float(c_i.energy(q[0], qd[0])), rel=1e-12)
        assert sub.tau(q, qd)[0] == pytest.approx(float(c_i.tau(q[0], qd[0])), rel=1e-12)
