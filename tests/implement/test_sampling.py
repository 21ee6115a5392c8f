"""Exact discretisation (ZOH + fractional delay) against scipy, a fine hybrid simulation, f_s -> inf."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from microbeam.closed_loop import linearize
from microbeam.errors import ParameterError
from microbeam.implement import (
    Implementation,
    digital_loop,
    linear_loop,
    sample,
    simulate_hybrid,
    spectral_radius,
    state_feedback,
    zoh,
)
from microbeam.simulate import initial_state


def test_linear_loop_reproduces_the_package_linearisation(model, ctrl):
    lin = linear_loop(model, ctrl)
    ref = linearize(model, ctrl)
    assert np.allclose(lin.eigenvalues, ref.eigenvalues, rtol=1e-12, atol=0)
    assert np.allclose(lin.closed, ref.state_matrix_nondim, rtol=1e-13, atol=1e-13)
    assert np.allclose(np.sort(np.abs(lin.open_loop_eigenvalues))[:2], 0.0, atol=1e-6)  # the free hub


@pytest.mark.parametrize("period", [0.05, 0.7, 2.5])
def test_zoh_without_delay_is_scipy_cont2discrete(model, ctrl, period):
    lin = linear_loop(model, ctrl)
    phi, g0, g1 = zoh(lin.a, lin.b, period)
    ad, bd, *_ = scipy.signal.cont2discrete(
        (lin.a, lin.b[:, None], np.eye(4), np.zeros((4, 1))), period, "zoh"
    )
    assert np.allclose(phi, ad, rtol=1e-13, atol=1e-14)
    assert np.allclose(g0, bd[:, 0], rtol=1e-13, atol=1e-14)
    assert np.all(g1 == 0)


def test_fractional_parts_add_up_to_the_plain_hold_and_stack(model, ctrl):
    lin = linear_loop(model, ctrl)
    periods = np.array([0.1, 0.4, 1.3])
    phi, g0, g1 = zoh(lin.a, lin.b, periods, 0.35)
    phi_ref, gamma, _ = zoh(lin.a, lin.b, periods)
    assert np.allclose(phi, phi_ref, rtol=1e-13, atol=1e-14)
    assert np.allclose(g0 + g1, gamma, rtol=1e-12, atol=1e-14)
    sp = sample(lin.a, lin.b, periods, 2, 0.35)
    assert sp.aa.shape == (3, 7, 7) and sp.n_registers == 3
    assert np.all(sp.ba[:, sp.register(1)] == 1.0) and np.all(sp.aa[:, sp.register(2), sp.register(1)] == 1.0)


@pytest.mark.parametrize(("d", "theta"), [(0, 0.0), (0, 0.4), (1, 0.0), (1, 0.3), (2, 0.7)])
def test_exact_discretisation_matches_a_fine_hybrid_simulation(model, ctrl, d, theta):
    """z[k+1] = F z[k] against RK4 with 64 steps per sample of the same (linearised) loop."""
    impl = Implementation(5e5, delay_samples=d + theta)
    loop = digital_loop(model, ctrl, impl)
    x0 = initial_state(model, q_f=1e-7)
    n = 150
    run = simulate_hybrid(model, ctrl, impl, x0, n / impl.rate_hz, linear=True, substeps=64).dataset
    z = np.zeros(loop.f.shape[0])
    z[:4] = x0 / loop.plant.state_unit
    exact = [z[:4]]
    for _ in range(n):
        z = loop.f @ z
        exact.append(z[:4])
    exact = np.array(exact) * loop.plant.state_unit
    sim = np.column_stack(
        [run.q_f.values[:, 0], run.q_theta.values, run.qdot_f.values[:, 0], run.qdot_theta.values]
    )
    assert np.max(np.abs(sim - exact) / np.max(np.abs(exact), axis=0)) < 1e-9


@pytest.mark.parametrize("d", [0, 1])
def test_fast_sampling_recovers_the_continuous_eigenvalues(model, ctrl, d):
    """ln(z) f_s -> lambda, first order in T (the hold and the delay add O(lambda^2 T))."""
    lam = linearize(model, ctrl).eigenvalues
    errors = []
    for fs in (1e8, 1e9):
        ev = digital_loop(model, ctrl, Implementation(fs, delay_samples=d)).eigenvalues[:4]
        s = np.log(ev) * fs
        errors.append(max(np.min(np.abs(s - x)) / abs(x) for x in lam))
    assert errors[1] < 2e-4
    assert 8 < errors[0] / errors[1] < 12


def test_spectral_radius_tends_to_one_and_the_decay_rate_to_max_re_lambda(model, ctrl):
    loop = digital_loop(model, ctrl, Implementation(1e8))
    assert 0.9999 < loop.spectral_radius < 1.0
    assert loop.decay_rate == pytest.approx(linearize(model, ctrl).max_real, rel=5e-3, abs=0)


def test_state_feedback_known_values(model, ctrl):
    """The value docs/implement.md quotes: 2 MHz, one sample of delay, rho = 0.999348 (-1304 1/s)."""
    lin = linear_loop(model, ctrl)
    f = state_feedback(sample(lin.a, lin.b, 1 / (2e6 * lin.time_unit), 1), lin.k)
    assert spectral_radius(f) == pytest.approx(0.9993483, abs=1e-7)


def test_sample_refuses_bad_delays(model, ctrl):
    lin = linear_loop(model, ctrl)
    with pytest.raises(ParameterError, match=r"theta = 1.2 must satisfy 0 <= theta < 1"):
        zoh(lin.a, lin.b, 0.1, 1.2)
    with pytest.raises(ParameterError, match=r"d = -1 must be a whole number of samples >= 0"):
        sample(lin.a, lin.b, 0.1, -1)
