"""The ``energy`` of a run is the plant's true energy on every kinetics (issue 23 item 6).

A PD's Lyapunov function ``T + U + kp e^2 / 2`` takes ``T = 1/2 qdot.M(q) qdot`` of its model's
kinetics: on the ``full`` plant, with no torque (kp = kd = 0), the ``energy`` variable of
:func:`~microbeam.simulate.simulate` is the conserved energy, to the solver's tolerance, while the
constant-mass ``1/2 qdot.M(0) qdot`` it used to take drifts; and ``energy_rate`` (the exact chain
rule through :func:`~microbeam.model.kinetics.kinetic_energy_gradient`) is zero to the same
accuracy.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from microbeam.control.baselines import PD
from microbeam.integrate import SolverOptions
from microbeam.model.kinetics import kinetic_energy_at, kinetic_energy_gradient
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.simulate import simulate

DEVICE = dataclasses.replace(TABLE1, hub_radius=25e-6, tip_mass=2e-12)


@pytest.mark.parametrize("kinetics", ["paper", "conventional", "full"])
def test_the_gradient_of_the_kinetic_energy_is_its_derivative(kinetics):
    terms = Plant.from_device(DEVICE, ModelSpec(2, kinetics=kinetics)).model.inertia
    rng = np.random.default_rng(7)
    q = np.append(rng.normal(size=2) * 2 * DEVICE.thickness, 0.3)
    qd = np.append(rng.normal(size=2) * 1e-2, 4e4)
    gq, gv = kinetic_energy_gradient(terms, q, qd)
    for k in range(3):
        h = 1e-3 * (DEVICE.thickness if k < 2 else 1.0)  # T is exactly quadratic in qdot, quartic in q
        e = np.zeros(3)
        e[k] = h
        fd_q = (kinetic_energy_at(terms, q + e, qd) - kinetic_energy_at(terms, q - e, qd)) / (2 * h)
        hv = 1e-6 * abs(qd[k])
        ev = np.zeros(3)
        ev[k] = hv
        fd_v = (kinetic_energy_at(terms, q, qd + ev) - kinetic_energy_at(terms, q, qd - ev)) / (2 * hv)
        scale = np.max(np.abs(gq[:2])) if kinetics != "paper" else 1.0
        assert gq[k] == pytest.approx(fd_q, rel=1e-5, abs=1e-9 * scale), (kinetics, k)
        assert gv[k] == pytest.approx(fd_v, rel=1e-7), (kinetics, k)
    assert gq[2] == 0.0  # theta is cyclic
    if kinetics == "paper":
        assert np.all(gq == 0.0)


def _torque_free_run(kinetics: str):
    plant = Plant.from_device(DEVICE, ModelSpec(2, kinetics=kinetics, nonlinearity="inextensible"))
    model = plant.model
    x0 = np.zeros(2 * model.n_dof)
    x0[0] = 1.5 * DEVICE.thickness  # a large deflection: the configuration-dependent terms matter
    x0[-1] = 0.4 * model.frequencies_locked[0]  # the hub spins freely at 0.4 omega_1
    ctrl = PD(model=model, kp=0.0, kd=0.0)  # no torque at all
    opts = SolverOptions(rtol=1e-10, atol=1e-12, bound=1e12, max_steps=10**7)
    t_end = 20 * 2 * np.pi / model.frequencies_locked[0]
    ds = simulate(plant, ctrl, x0, t_end, options=opts, n_save=2001)
    assert ds.attrs["status"] == "success"
    return model, ds


def test_the_energy_of_a_torque_free_run_on_the_full_plant_is_conserved():
    model, ds = _torque_free_run("full")
    e = ds["energy"].values
    swing = np.ptp(model.potential_energy(np.column_stack([ds["q_f"].values, ds["q_theta"].values])))
    assert np.max(np.abs(e - e[0])) < 1e-6 * swing, np.max(np.abs(e - e[0])) / swing
    # the rate the package reports is the chain rule of that energy: zero as well
    assert np.max(np.abs(ds["energy_rate"].values)) * ds["time"].values[-1] < 1e-5 * swing
    # the constant-mass kinetic energy the run used to report is not conserved on this plant
    qd = np.column_stack([ds["qdot_f"].values, ds["qdot_theta"].values])
    q = np.column_stack([ds["q_f"].values, ds["q_theta"].values])
    old = model.kinetic_energy(qd) + model.potential_energy(q)
    assert np.ptp(old) > 1e-3 * swing


def test_on_the_paper_plant_nothing_changes():
    model, ds = _torque_free_run("paper")
    qd = np.column_stack([ds["qdot_f"].values, ds["qdot_theta"].values])
    q = np.column_stack([ds["q_f"].values, ds["q_theta"].values])
    np.testing.assert_array_equal(ds["energy"].values, model.kinetic_energy(qd) + model.potential_energy(q))
