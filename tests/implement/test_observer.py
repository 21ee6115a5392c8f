"""Observers: the Kalman gain against an independent Riccati iteration and python-control, the fast-sampling
limit, pole placement, the separation principle and its loss under plant error."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.implement import (
    DEFAULT_NOISE,
    Implementation,
    NoiseSpec,
    continuous_kalman_gain,
    critical_errors,
    design_loop,
    digital_loop,
    luenberger_gain,
    simulate_hybrid,
)
from microbeam.implement.observer import check_detectable
from microbeam.implement.sensors import output_rows
from microbeam.model.plant import Plant
from microbeam.simulate import initial_state


def _normalised(loop):
    """The sampled design model with outputs divided by their per-sample noise deviation (R = I)."""
    obs, sd, impl = loop.observer, loop.design_sampled, loop.impl
    sigma = np.sqrt(obs.design_variances[:-1])
    gamma = (sd.gamma0 + sd.gamma1) / loop.design.torque_unit
    return sd.phi, obs.c / sigma[:, None], np.outer(gamma, gamma) * obs.design_variances[-1], sigma, impl


def test_kalman_gain_is_the_riccati_fixed_point(model, ctrl, kalman_2mhz):
    """Iterate P <- Phi P Phi' - Phi P C'(C P C' + I)^-1 C P Phi' + Q to convergence (no solver shared)."""
    loop = digital_loop(model, ctrl, kalman_2mhz)
    phi, cn, q, sigma, _ = _normalised(loop)
    p = np.eye(4)
    for _ in range(14000):  # the error contracts like rho(Phi - L C)^2 = 0.9977 per step: 1e-14
        s = cn @ p @ cn.T + np.eye(2)
        p = phi @ p @ phi.T - phi @ p @ cn.T @ np.linalg.solve(s, cn @ p @ phi.T) + q
    gain = phi @ p @ cn.T @ np.linalg.inv(cn @ p @ cn.T + np.eye(2)) / sigma[None, :]
    assert np.allclose(loop.observer.gain, gain, rtol=1e-9, atol=0)
    assert np.max(np.abs(loop.observer.poles)) == pytest.approx(0.99882573, abs=1e-7)


def test_kalman_gain_tends_to_the_continuous_kalman_gain(model, ctrl):
    """dlqe at rate f_s, divided by T, tends to lqe (python-control) with intensities S^2/2: first order."""
    dl = design_loop(ctrl)
    noise = NoiseSpec(hub=DEFAULT_NOISE.hub, tip=DEFAULT_NOISE.tip, torque=DEFAULT_NOISE.torque)
    tu, tq = dl.time_unit, dl.torque_unit
    c = np.hstack([output_rows(model, ["hub", "tip"]) * dl.state_unit[:2], np.zeros((2, 2))])
    r = np.array([noise.hub, noise.tip]) ** 2 / 2 / tu
    lc = continuous_kalman_gain(
        dl.a, dl.b, c / np.sqrt(r)[:, None], noise.torque**2 / 2 / tq**2 / tu, np.ones(2)
    )
    lc = lc / np.sqrt(r)[None, :]
    errors = []
    for fs in (2e7, 2e8):
        gain = digital_loop(model, ctrl, Implementation(fs, observer="kalman", noise=noise)).observer.gain
        errors.append(np.max(np.abs(gain * fs * tu - lc) / np.max(np.abs(lc), axis=0)))
    assert errors[1] < 1e-3
    assert 8 < errors[0] / errors[1] < 12


def test_luenberger_places_the_observer_poles(model, ctrl):
    impl = Implementation(2e6, delay_samples=1, observer="luenberger", observer_speed=3.0)
    loop = digital_loop(model, ctrl, impl)
    want = np.exp(3.0 * loop.design.eigenvalues / impl.rate_hz)
    assert np.allclose(np.sort_complex(loop.observer.poles), np.sort_complex(want), rtol=0, atol=1e-12)


@pytest.mark.parametrize("observer", ["kalman", "luenberger"])
@pytest.mark.parametrize(("sensors", "delay"), [("hub,tip", 1.0), ("hub,root-strain", 1.3), ("hub", 0.0)])
def test_separation_on_the_design_model(model, ctrl, observer, sensors, delay):
    """eig F = eig(state feedback) + eig(Phi - L C) + register zeros when the plant is the design model."""
    impl = Implementation(2e6, delay_samples=delay, observer=observer, sensors=sensors, noise=DEFAULT_NOISE)
    loop = digital_loop(model, ctrl, impl)
    got, want = np.sort_complex(loop.eigenvalues), np.sort_complex(loop.separated_eigenvalues())
    assert np.max(np.abs(got - want)) < 1e-8


@pytest.mark.parametrize("length_error", [0.0, -0.03])
@pytest.mark.parametrize(("observer", "delay"), [("kalman", 1.0), ("luenberger", 1.3), ("kalman", 0.4)])
def test_observer_loop_matches_a_fine_hybrid_simulation(model, ctrl, observer, delay, length_error):
    """z[k+1] = F z[k] (plant, registers, estimate) against the compiled loop (RK4, 64 steps per sample).

    The estimate starts off the state, and the plant may differ from the design model, so every
    block of F (the observer's innovation, the torque-unit ratio, the registers) is exercised.
    """
    plant = Plant.from_model(model)
    plant = plant.perturbed("length", length_error) if length_error else plant
    impl = Implementation(5e5, delay_samples=delay, observer=observer)
    loop = digital_loop(plant, ctrl, impl)
    x0, e0 = initial_state(plant, q_f=1e-7), np.array([3e-8, 1e-6, 0.0, 0.0])
    n = 150
    run = simulate_hybrid(plant, ctrl, impl, x0, n / impl.rate_hz, linear=True, substeps=64, estimate0=e0)
    ds = run.dataset
    i_xh = loop.plant.n_states + loop.plant_sampled.n_registers
    z = np.zeros(loop.f.shape[0])
    z[:4], z[i_xh : i_xh + 4] = x0 / loop.plant.state_unit, e0 / loop.design.state_unit
    rec = [z]
    for _ in range(n):
        rec.append(loop.f @ rec[-1])
    rec = np.array(rec)
    x = rec[:, :4] * loop.plant.state_unit
    xh = rec[:, i_xh : i_xh + 2] * loop.design.state_unit[:2]
    sim = np.column_stack(
        [ds.q_f.values[:, 0], ds.q_theta.values, ds.qdot_f.values[:, 0], ds.qdot_theta.values]
    )
    est = np.column_stack([ds.q_f_estimate.values, ds.q_theta_estimate.values])
    assert np.max(np.abs(sim - x) / np.max(np.abs(x), axis=0)) < 1e-9
    assert np.max(np.abs(est - xh) / np.max(np.abs(xh), axis=0)) < 1e-9


def test_separation_is_lost_under_plant_error(model, ctrl, kalman_2mhz):
    loop = digital_loop(Plant.from_model(model).perturbed("length", -0.05), ctrl, kalman_2mhz)
    got, want = np.sort_complex(loop.eigenvalues), np.sort_complex(loop.separated_eigenvalues())
    assert np.max(np.abs(got - want)) > 1e-4


def test_output_feedback_critical_length_errors(model, ctrl, kalman_2mhz):
    """The continuous -0.075 of docs/gains.md, the sampled state feedback and the Kalman output feedback."""
    res = critical_errors(model, ctrl, kalman_2mhz, "length", n_grid=21)
    lo_c, hi_c = res.critical["continuous"]
    assert lo_c == pytest.approx(-0.0750, abs=2e-4) and hi_c is None
    lo_s, hi_s = res.critical["sampled_state"]
    assert lo_s == pytest.approx(-0.0402, abs=1e-3) and hi_s is None
    lo_o, hi_o = res.critical["sampled_output"]
    assert lo_o == pytest.approx(-0.1432, abs=1e-3) and hi_o == pytest.approx(0.0360, abs=1e-3)
    i0 = int(np.searchsorted(res.deltas, 0.0))
    assert res.radius_state[i0] == pytest.approx(res.radius_output[i0], abs=1e-12)  # separation at delta = 0
    assert res.to_dict()["critical"]["sampled_output"] == [lo_o, hi_o]


def test_beam_sensors_alone_cannot_see_the_hub(model, ctrl, kalman_2mhz):
    loop = digital_loop(model, ctrl, kalman_2mhz)
    c_tip = loop.observer.c[1:]
    with pytest.raises(ParameterError, match=r"The sensors tip cannot see the mode at z = 1\+0j"):
        check_detectable(loop.design_sampled.phi, c_tip, ["tip"])


def test_luenberger_refuses_poles_outside_the_unit_circle(model, ctrl, kalman_2mhz):
    loop = digital_loop(model, ctrl, kalman_2mhz)
    with pytest.raises(ParameterError, match="must lie inside the unit circle"):
        luenberger_gain(loop.design_sampled.phi, loop.observer.c, np.array([1.2, 0.5, 0.4, 0.3]))


def test_luenberger_refuses_redundant_sensors(model, ctrl):
    """On the one-mode design model the tip and the root strain both read q_f: no unique placement."""
    impl = Implementation(2e6, observer="luenberger", sensors="hub,tip,root-strain")
    with pytest.raises(ParameterError, match="the 3 outputs have rank 2 on the design model"):
        digital_loop(model, ctrl, impl)
    kalman = Implementation(2e6, observer="kalman", sensors="hub,tip,root-strain")
    assert digital_loop(model, ctrl, kalman).stable  # redundant sensors are fine for the Kalman filter
