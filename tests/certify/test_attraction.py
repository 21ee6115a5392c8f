"""The proved region of attraction of the saturated one-mode loop (microbeam.certify.attraction)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from microbeam.certify.attraction import covering_box, prove_level, region_of_attraction
from microbeam.control.gains import DEFAULT_GAINS
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.errors import ParameterError
from microbeam.implement import Implementation, saturation_region
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1
from microbeam.scaling import Scales

TAU = 1e-10


@pytest.fixture(scope="module")
def model():
    return HubBeamModel.from_device(TABLE1, 1)


@pytest.fixture(scope="module")
def ctrl(model):
    return design_controlled_lagrangian(model, DEFAULT_GAINS)


@pytest.fixture(scope="module")
def roa(ctrl):
    return region_of_attraction(ctrl, TAU, rel_tol=1e-3)


def _rate(ctrl, q, qdot, tau_max):
    """dE-hat/dt along the design model (eq. 4) with the float law clipped, and the terms' size."""
    model = ctrl.model
    law = ctrl.feedback_law(1)
    tau = float(np.clip(law.torque(q, qdot), -tau_max, tau_max)) if tau_max else float(law.torque(q, qdot))
    qdd = np.linalg.solve(model.mass_matrix, -model.elastic_force(q) + np.array([0.0, tau]))
    gq, gv = ctrl.energy_gradient(q, qdot)
    terms = gq * qdot + gv * qdd
    return float(terms.sum()), float(np.abs(terms).sum())


def _exact_level(ctrl, tau_max):
    """min U-hat on u_es = tau_max, by a dense 1-D float search along q_f (s solved from u_es)."""
    law = ctrl.feedback_law(1)
    kf, ks, kc = law.kq[0] + law.kq[1] * ctrl.c, law.kq[1], law.kc  # u_es = kf q_f + ks s + kc q_f^3
    qf = np.linspace(-3e-6, 3e-6, 600001)
    s = (tau_max - kf * qf - kc * qf**3) / ks
    return float(ctrl.shaped_potential(np.stack([qf, s + ctrl.c * qf], -1)).min())


def test_the_proof_brackets_the_exact_level_and_beats_the_lyapunov_estimate(ctrl, roa):
    exact = _exact_level(ctrl, TAU)
    assert roa.proved_level_J <= exact * (1 + 1e-6)
    assert roa.upper_verdict == "counterexample" and roa.upper_level_J >= exact * (1 - 1e-6)
    assert roa.upper_level_J - roa.proved_level_J <= 1e-3 * roa.upper_level_J
    assert roa.proved_level_J > 1.1 * roa.level_set.energy_J  # the Lyapunov level forbids any clip
    x = np.array([roa.proved_q_f0_m, ctrl.target_angle])
    assert float(ctrl.energy(x, np.zeros(2))) == pytest.approx(roa.proved_level_J, rel=1e-9)
    d = roa.to_dict()
    assert d["lyapunov_level_J"] == roa.level_set.energy_J and d["tau_max_N_m"] == TAU and not d["global"]


def test_the_counterexample_is_one_in_floating_point_too(ctrl, roa):
    p = prove_level(ctrl, roa.upper_level_J, TAU)
    assert p.verdict == "counterexample"
    qf, qt, vf, vt = p.witness
    q, qdot = np.array([qf, ctrl.target_angle + qt]), np.array([vf, vt])
    rate, size = _rate(ctrl, q, qdot, TAU)
    assert rate > 1e-6 * size
    assert float(ctrl.energy(q, qdot)) < roa.upper_level_J


@settings(max_examples=150, deadline=None)
@given(
    st.floats(-1.3, 1.3), st.floats(-1.3, 1.3), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0),
    st.floats(-3.0, 3.0),
)
def test_no_sampled_state_below_the_proved_level_gains_energy(ctrl, roa, zf, zs, zvf, zvt, zy):
    zf, zs, zvf, zvt, zy = (round(z, 9) for z in (zf, zs, zvf, zvt, zy))  # no subnormal products
    half = covering_box(ctrl, roa.proved_level_J, TAU)
    qf, s = zf * half[0], zs * half[1]
    q = np.array([qf, ctrl.target_angle + s + ctrl.c * qf])
    u = float(ctrl.u_es(q)[1])
    w = ctrl.w_hat
    # a velocity of any size plus one along W-hat that keeps the clip active where |u_es| > tau
    base = np.array([zvf * half[2], zvt * half[3]]) * 1e-3
    y = -np.sign(u) * zy * max(abs(u) - TAU, 0.0) / float(ctrl.gains_si.omega)
    qdot = base + w * (y - float(base @ w)) / float(w @ w)
    rate, size = _rate(ctrl, q, qdot, TAU)
    if rate > 1e-9 * size:  # dE-hat/dt > 0 beyond rounding: the state lies outside the proved set
        assert float(ctrl.energy(q, qdot)) >= roa.proved_level_J


def test_the_proved_set_lies_inside_the_simulated_region(model, ctrl):
    impl = Implementation(2e6, delay_samples=1, tau_max=TAU)
    res = saturation_region(model, ctrl, impl, [1e-7, 2e-7, 2.5e-7, 3e-7], [0.0], t_end=2e-3)
    est = region_of_attraction(ctrl, TAU, region=res, rel_tol=1e-2)
    inside = res.dataset.initial_energy.values < est.proved_level_J
    assert inside.sum() == 2 and (~inside).sum() == 2
    assert est.proved_inside_simulated is True
    assert est.simulated_q_f0_m >= est.proved_q_f0_m >= est.level_set.q_f0_m
    assert est.to_dict()["proved_inside_simulated_region"] is True


def test_without_saturation_the_level_reaches_the_saddle(model):
    soft = dataclasses.replace(model, quartic=-np.asarray(model.quartic) * 1e6)  # a softening beam
    ctrl = design_controlled_lagrangian(soft, DEFAULT_GAINS)
    est = region_of_attraction(ctrl, None, rel_tol=1e-4)
    saddle = soft.K1**2 / (4 * soft.K2 * float(ctrl.D))
    assert est.saddle_level_J == pytest.approx(saddle, rel=1e-12)
    assert saddle * (1 - 1e-4) <= est.proved_level_J < saddle
    assert est.upper_verdict == "beyond_saddle" and est.level_set is None
    assert prove_level(ctrl, 1.01 * saddle).verdict == "beyond_saddle"
    assert est.proved_q_f0_m < np.sqrt(soft.K1 / soft.K2)
    sat = region_of_attraction(ctrl, 1e-7, rel_tol=1e-4)  # the saddle binds before the clip
    assert sat.upper_verdict == "beyond_saddle"
    assert sat.proved_level_J == pytest.approx(est.proved_level_J, rel=1e-3)


def test_without_saturation_a_hardening_beam_is_global(ctrl):
    est = region_of_attraction(ctrl, None)
    assert est.to_dict()["global"] and est.to_dict()["proved_level_J"] is None
    assert prove_level(ctrl, 10 * float(Scales.from_model(ctrl.model).energy)).verdict == "proved"


def test_bad_input_is_refused_before_work(ctrl):
    with pytest.raises(ParameterError, match=r"tau_max = -1\.0 must be a finite torque"):
        region_of_attraction(ctrl, -1.0)
    with pytest.raises(ParameterError, match=r"rel_tol = 0\.7 must lie in"):
        region_of_attraction(ctrl, TAU, rel_tol=0.7)
    with pytest.raises(ParameterError, match=r"level_J = 0\.0 must be a finite energy"):
        prove_level(ctrl, 0.0, TAU)
    with pytest.raises(ParameterError, match=r"one-mode controlled-Lagrangian law, got str"):
        prove_level("cl", 1e-14, TAU)
    with pytest.raises(ParameterError, match=r"max_boxes = 0 must be an integer >= 1"):
        prove_level(ctrl, 1e-14, TAU, max_boxes=0)
    with pytest.raises(ParameterError, match=r"simulated with tau_max = 2e-10, not 1e-10"):
        region_of_attraction(ctrl, TAU, region=_FakeRegion())


class _FakeRegion:
    impl = Implementation(2e6, tau_max=2e-10)
