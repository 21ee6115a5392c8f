"""The robust static state feedback and its controller (microbeam.control.robust, .state_feedback)."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.closed_loop import linearize
from microbeam.control.baselines import design_lqr
from microbeam.control.robust import design_robust_feedback
from microbeam.control.state_feedback import StateFeedback
from microbeam.control.tune.sampled import sampled_certificate
from microbeam.control.tune.uncertainty import parse_uncertainty
from microbeam.errors import ParameterError
from microbeam.implement.implementation import Implementation
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec


def test_state_feedback_with_lqr_gains_is_the_lqr_loop(model, plant) -> None:
    lqr = design_lqr(model)
    law = lqr.feedback_law(1)
    sf = StateFeedback(model=model, kq=law.kq, kv=law.kv, label="copy")
    np.testing.assert_allclose(linearize(plant, sf).eigenvalues, linearize(plant, lqr).eigenvalues,
                               rtol=1e-12)
    assert sf.name == "copy" and sf.describe()["gains_si"]["kq"] == list(law.kq)


def test_state_feedback_energy_is_a_lyapunov_function_of_the_nominal_loop(model, plant) -> None:
    law = design_lqr(model).feedback_law(1)
    sf = StateFeedback(model=model, kq=law.kq, kv=law.kv)
    a = linearize(plant, sf).state_matrix  # SI
    rng = np.random.default_rng(1)
    sc = np.array([1e-7, 1e-4, 1e-3, 1.0])
    for _ in range(5):
        x = rng.normal(size=4) * sc
        gq, gv = sf.energy_gradient(x[:2], x[2:])
        vdot = np.concatenate([gq, gv]) @ (a @ x)
        assert sf.energy(x[:2], x[2:]) > 0 and vdot < 0
        h = 1e-6 * sc  # the gradient is that of the energy (central differences)
        e = np.eye(4)
        num = [(sf.energy(*np.split(x + h[i] * e[i], 2)) - sf.energy(*np.split(x - h[i] * e[i], 2)))
               / (2 * h[i]) for i in range(4)]
        np.testing.assert_allclose(num, np.concatenate([gq, gv]), rtol=1e-5)


def test_state_feedback_refuses_wrong_gains(model) -> None:
    with pytest.raises(ParameterError, match=r"kq = .* must be 2 finite gains"):
        StateFeedback(model=model, kq=[1.0], kv=[0.0, 0.0])
    with pytest.raises(ParameterError, match=r"kv = .* must be 2 finite gains"):
        StateFeedback(model=model, kq=[0.0, 0.0], kv=[np.nan, 0.0])


def test_the_robust_design_improves_on_its_starts_within_the_budget(model, ctrl) -> None:
    plant = Plant.from_device(spec=ModelSpec(2))
    unc = parse_uncertainty("length=-0.1:0.1")
    hw = Implementation(rate_hz=2e6, delay_samples=1, tau_max=1e-10)
    r = design_robust_feedback(plant, model, unc, hw, {"paper": ctrl}, points_per_axis=5, maxfev=200)
    start = r.starts["paper"]
    assert r.worst_decay_on_search_points_1_s >= start["start_worst_decay_1_s"]
    assert r.worst_decay_on_search_points_1_s > 0 > start["start_worst_decay_1_s"]  # the default is unstable
    assert r.peak_torque_N_m <= 1e-10 * (1 + 1e-6)
    assert "not a proven optimum" in r.optimality
    cert = sampled_certificate(plant, r.controller, unc, hw, n_grid=21)  # the whole set, finer
    assert cert["worst_case_decay_rate_1_s"] <= r.worst_decay_on_search_points_1_s + 1e-6
    assert r.to_dict()["gains_si"]["kq"] == list(r.controller.kq)


def test_the_robust_design_needs_a_torque_limit_and_a_start(model, ctrl, plant) -> None:
    unc = parse_uncertainty("length=-0.1:0.1")
    with pytest.raises(ParameterError, match="needs the actuator limit"):
        design_robust_feedback(plant, model, unc, Implementation(rate_hz=2e6), {"paper": ctrl})
    with pytest.raises(ParameterError, match="starts is empty"):
        design_robust_feedback(plant, model, unc, Implementation(rate_hz=2e6, tau_max=1e-10), {})
