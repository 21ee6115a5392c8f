"""Structural (modal) damping of the beam modes: the device field, the damping matrix, the energy balance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

from microbeam.closed_loop import linearize, nondim_system
from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
from microbeam.errors import ParameterError
from microbeam.feedback import FeedbackLaw
from microbeam.integrate import SolverOptions, run_method
from microbeam.model.assembly import HubBeamModel
from microbeam.model.kinetics import kinetic_energy_at
from microbeam.model.params import TABLE1, Device
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.simulate import initial_state, simulate


def _open_loop(plant: Plant):
    zero = np.zeros(plant.model.n_dof)
    return nondim_system(plant, FeedbackLaw(kq=zero, kv=zero, q_ref=zero, cm=zero))


@pytest.mark.parametrize("zeta", [1e-3, 0.05])
def test_hub_locked_limit_decays_at_zeta_omega(zeta: float) -> None:
    """A huge hub inertia locks the hub: the flexible eigenvalues are -zeta w_i +- i w_i sqrt(1 - zeta^2)."""
    device = TABLE1.replace(damping_ratio=zeta, hub_inertia=TABLE1.hub_inertia * 1e10)
    plant = Plant.from_device(device, ModelSpec(4))
    loop = _open_loop(plant)
    ev = np.linalg.eigvals(loop.system.state_matrix()) / loop.scales.time
    ev = ev[(np.abs(ev) > 1.0) & (ev.imag > 0)]  # drop the rigid hub mode (a double zero)
    ev = ev[np.argsort(ev.imag)]
    w = plant.model.frequencies_locked
    np.testing.assert_allclose(ev.real, -zeta * w, rtol=1e-6)
    np.testing.assert_allclose(ev.imag, w * np.sqrt(1 - zeta**2), rtol=1e-6)


def test_damping_matrix_is_modal_and_batched() -> None:
    zetas = np.array([0.0, 1e-3, 2e-2])
    batch = HubBeamModel.from_device(TABLE1.replace(damping_ratio=zetas), ModelSpec(3))
    assert batch.damping.shape == (3, 3, 3)
    for i, z in enumerate(zetas):
        one = HubBeamModel.from_device(TABLE1.replace(damping_ratio=float(z)), ModelSpec(3))
        np.testing.assert_array_equal(batch.damping[i], one.damping)
        # orthogonal clamped-free modes: D_ii = 2 zeta w_i M_ii (K_ii = w_i^2 M_ii)
        m = np.diag(one.mass_matrix[:-1, :-1])
        np.testing.assert_allclose(np.diag(one.damping), 2 * z * one.frequencies_locked * m, rtol=1e-12)
        assert one.damped == (z > 0)
    assert not np.any(HubBeamModel.from_device(TABLE1, ModelSpec(3)).damping)
    assert _open_loop(Plant.from_device(TABLE1)).system.D is None


@pytest.mark.parametrize("bad", [-1e-3, 1.0, float("nan")])
def test_damping_ratio_is_validated(bad: float) -> None:
    with pytest.raises(ParameterError, match=r"Device.damping_ratio = .*(must lie in \[0, 1\)|not finite)"):
        Device(damping_ratio=bad)


def test_relative_change_of_damping() -> None:
    with pytest.raises(ParameterError, match="A relative change of damping_ratio needs a damped device"):
        TABLE1.with_changes({"damping_ratio": 0.5})
    damped = TABLE1.replace(damping_ratio=1e-3)
    assert damped.with_changes({"damping_ratio": 0.5}).damping_ratio == pytest.approx(1.5e-3, rel=1e-15)
    with pytest.raises(ParameterError, match=r"Device.damping_ratio = .* must lie in \[0, 1\)"):
        TABLE1.replace(damping_ratio=0.6).perturbed("damping_ratio", 1.0)
    assert "damping_ratio" in TABLE1.to_dict() and Device.units()["damping_ratio"] == "1"


def test_energy_balance_closes_with_damping() -> None:
    """Torque-free, hub free, full kinetics: E(t) - E(0) = integral of -qdot_f.D qdot_f (to the tolerance)."""
    device = TABLE1.replace(damping_ratio=2e-3, hub_radius=25e-6, tip_mass=2e-12)
    plant = Plant.from_device(device, ModelSpec(2, kinetics="full", nonlinearity="inextensible"))
    model = plant.model
    n = model.n_dof
    loop = _open_loop(plant)
    x0 = np.zeros(2 * n)
    x0[0] = 1.5 * device.thickness
    x0[1] = 0.2 * device.thickness
    x0[-1] = 0.4 * model.frequencies_locked[0]
    s_end = 40 * 2 * np.pi
    opts = SolverOptions(method="dop853", rtol=1e-11, atol=1e-13, bound=1e12, max_steps=10**7)
    run = run_method(loop.system, loop.scales.to_nondim(x0), s_end, np.linspace(0.0, s_end, 16001), opts)
    assert run.status.outcome == "success"
    x = loop.scales.to_si(run.y_save[: run.n_valid])
    t = run.t_save[: run.n_valid] * loop.scales.time
    q, qd = x[:, :n], x[:, n:]
    energy = kinetic_energy_at(model.inertia, q, qd) + model.potential_energy(q)
    power = -np.einsum("tr,rs,ts->t", qd[:, :-1], model.damping, qd[:, :-1])
    dissipated = cumulative_simpson(power, x=t, initial=0.0)
    lost = energy[0] - energy[-1]
    elastic0 = model.potential_energy(q[0])
    assert lost > 0.3 * elastic0, (lost, elastic0)  # the damping takes a visible share of the vibration
    residual = np.max(np.abs(energy - energy[0] - dissipated))
    assert residual < 1e-6 * lost, residual / lost


def test_simulate_reports_the_damping_power_and_its_share_of_the_energy_rate() -> None:
    device = TABLE1.replace(damping_ratio=1e-2)
    plant = Plant.from_device(device, ModelSpec(1))
    ctrl = design_controlled_lagrangian(HubBeamModel.from_device(device), DEFAULT_GAINS)
    ds = simulate(plant, ctrl, initial_state(plant, q_f=1e-7), 2e-4, n_save=401,
                  options=SolverOptions(rtol=1e-11, atol=1e-13))
    qd = ds.qdot_f.values[:, 0]
    d = plant.model.damping[0, 0]
    np.testing.assert_allclose(ds.damping_power.values, -d * qd**2, rtol=1e-14, atol=0)
    # the chain rule along the computed states (vector field with -D qdot) equals the prediction
    scale = np.abs(ds.energy_rate.values).max()
    np.testing.assert_allclose(ds.energy_rate_predicted.values, ds.energy_rate.values, rtol=0,
                               atol=1e-6 * scale)
    ctrl0 = design_controlled_lagrangian(HubBeamModel.from_device(), DEFAULT_GAINS)
    undamped = simulate(Plant.from_device(TABLE1), ctrl0, initial_state(plant, q_f=1e-7), 2e-4, n_save=401)
    assert "damping_power" not in undamped
    assert linearize(plant, ctrl).max_real < linearize(Plant.from_device(TABLE1), ctrl).max_real


def test_prescribed_spin_up_energy_balance_with_damping() -> None:
    """Under a prescribed spin-up: d(T + U)/dt = theta_t tau + damping_power (the outputs close)."""
    from microbeam.prescribed import HubMotion, simulate_prescribed

    h = float(np.sqrt(12 * 2e-7 / 4e-4))  # the Kane-Ryan-Banerjee beam (tests/core/test_prescribed.py)
    krb = TABLE1.replace(length=10.0, width=4e-4 / h, thickness=h, youngs_modulus=7e10, density=3000.0,
                         hub_inertia=1.0, damping_ratio=0.02)
    plant = Plant.from_device(krb, ModelSpec(3, kinetics="full", nonlinearity="inextensible"))
    ds = simulate_prescribed(plant, HubMotion("spin-up", 4.0, 15.0), 20.0, n_save=4001,
                             options=SolverOptions(rtol=1e-11, atol=1e-13))
    t = ds.time.values
    supplied = cumulative_simpson(ds.power.values + ds.damping_power.values, x=t, initial=0.0)
    gained = ds.mechanical_energy.values - ds.mechanical_energy.values[0]
    taken = -cumulative_simpson(ds.damping_power.values, x=t, initial=0.0)[-1]
    assert taken > 1e-6 * np.ptp(gained)
    # without the damping's share the balance would miss by `taken` (2.5e-2 J here; residual ~1e-8 J)
    assert np.max(np.abs(gained - supplied)) < 1e-4 * taken
