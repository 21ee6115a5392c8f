"""Tests of the controlled-Lagrangian controller (section 3 of the paper: eqs. 5-20) and its gains."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from microbeam.control import (
    DEFAULT_GAINS,
    ControlledLagrangian,
    Gains,
    GainsSI,
    check_gains,
    design_controlled_lagrangian,
    design_pd,
)
from microbeam.errors import GainConditionError, ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.spec import ModelSpec

W = np.array([0.0, 1.0])  # the torque acts on the hub angle

HYP = settings(max_examples=40, deadline=None)

unit = st.floats(-1.0, 1.0, allow_nan=False)


def rho(model: HubBeamModel) -> float:
    """(M^-1)_11 (M^-1)_22 / (M^-1)_12^2 = m11 m22 / m12^2: abar2^2 < rho abar1 abar3 <=> M-hat > 0."""
    m = model.mass_matrix
    return float(m[0, 0] * m[1, 1] / m[0, 1] ** 2)


@st.composite
def gain_draws(draw, min_omegabar: float = 0.0) -> tuple[float, float, float, float, float]:
    """(abar1, t, abar3, epsbar, omegabar) for :func:`valid_gains` (abar2 = t sqrt(rho abar1 abar3))."""
    a1 = draw(st.floats(0.2, 5.0))
    a3 = draw(st.floats(0.2, 5.0))
    t = draw(st.floats(-0.95, 0.95))
    return a1, t, a3, draw(st.floats(0.05, 20.0)), draw(st.floats(min_omegabar, 5.0))


def valid_gains(model: HubBeamModel, drawn: tuple[float, ...]) -> Gains:
    """Gains satisfying eq. (26) on the Table 1 model (abar2 drawn inside the admissible range)."""
    a1, t, a3, epsbar, omegabar = drawn
    g = Gains(abar=(a1, t * math.sqrt(rho(model) * a1 * a3), a3), epsbar=epsbar, omegabar=omegabar)
    assume(check_gains(model, g).valid)
    return g


#: A nondimensional state, entries up to one unit (q_f up to h: strongly nonlinear).
states = st.lists(unit, min_size=4, max_size=4).map(np.array)


def si_state(scales, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The SI (q, qdot) of the nondimensional state ``y``."""
    x = y * scales.state
    return x[:2], x[2:]


def plant_acceleration(model, ctrl, q, qd) -> np.ndarray:
    """q'' of the plant M q'' = W tau - g(q) (eq. 4) under the controller's torque."""
    tau = float(ctrl.tau(q, qd))
    return np.linalg.solve(model.mass_matrix, W * tau - model.elastic_force(q))


# ----------------------------------------------------------------------------------------
# Gains: the normalisation of docs/gains.md
# ----------------------------------------------------------------------------------------


def test_gains_to_si_follows_design_normalisation(model):
    M = model.mass_matrix
    g = Gains(abar=(1.5, -0.7, 2.0), epsbar=3.0, omegabar=0.4)
    si = g.to_si(model)
    minv = np.linalg.inv(M)
    w1 = math.sqrt(model.K1 / M[0, 0])  # one mode, hub locked: omega_1^2 = K1 / m11
    assert model.omega1 == pytest.approx(w1, rel=1e-12)
    assert si.a1 == pytest.approx(1.5 * minv[0, 0], rel=1e-12)
    assert si.a2 == pytest.approx(-0.7 * minv[0, 1], rel=1e-12)
    assert si.a3 == pytest.approx(2.0 * minv[1, 1], rel=1e-12)
    assert si.eps == pytest.approx(3.0 * M[1, 1] * w1**2, rel=1e-12)
    assert si.omega == pytest.approx(0.4 * M[1, 1] * w1, rel=1e-12)
    assert set(si.to_dict()) == {"a1", "a2", "a3", "eps", "omega"}


def test_unit_abar_gives_shaped_mass_equal_to_plant_mass(model, scales):
    M = model.mass_matrix
    ctrl = design_controlled_lagrangian(model, Gains())
    np.testing.assert_allclose(ctrl.m_hat, M, rtol=1e-10)
    assert abs(ctrl.D - 1.0) < 1e-12
    assert abs(ctrl.c) * scales.length / scales.angle < 1e-12
    np.testing.assert_allclose(ctrl.w_hat, W, atol=1e-12)


@HYP
@given(
    a=st.tuples(*[st.floats(-10, 10).filter(lambda v: abs(v) > 1e-3)] * 3),
    epsbar=st.floats(-10, 10),
    omegabar=st.floats(0, 10),
)
def test_gains_si_round_trip(a, epsbar, omegabar, model):
    g = Gains(abar=a, epsbar=epsbar, omegabar=omegabar)
    back = Gains.from_si(model, g.to_si(model))
    np.testing.assert_allclose(back.abar, g.abar, rtol=1e-12)
    assert back.epsbar == pytest.approx(g.epsbar, rel=1e-12, abs=1e-300)
    assert back.omegabar == pytest.approx(g.omegabar, rel=1e-12, abs=1e-300)


def test_gains_from_si_of_explicit_si_values(model):
    M = model.mass_matrix
    si = GainsSI(a1=1e10, a2=-2e13, a3=4e16, eps=2e-7, omega=5e-13)
    g = Gains.from_si(model, si)
    minv = np.linalg.inv(M)
    assert g.abar[0] == pytest.approx(1e10 / minv[0, 0])
    assert g.abar[1] == pytest.approx(-2e13 / minv[0, 1])
    assert g.epsbar == pytest.approx(2e-7 / (M[1, 1] * model.omega1**2))
    assert g.omegabar == pytest.approx(5e-13 / (M[1, 1] * model.omega1))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"omegabar": -0.1}, "omegabar = -0.1 must be >= 0"),
        ({"epsbar": math.inf}, "not finite"),
        ({"abar": (1.0, math.nan, 1.0)}, "not finite"),
        ({"abar": (1.0, 1.0)}, "has 2 entries"),
        ({"abar": "abc"}, "must be three numbers"),
    ],
)
def test_gains_refuse_bad_values(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Gains(**kwargs)


def test_default_gains_are_valid_and_documented(model):
    assert DEFAULT_GAINS.abar == (1.0, 1.9136, 1.0)
    assert DEFAULT_GAINS.omegabar > 0
    assert check_gains(model, DEFAULT_GAINS).valid
    assert DEFAULT_GAINS.replace(omegabar=0.0).omegabar == 0.0
    assert DEFAULT_GAINS.to_dict() == {"abar": [1.0, 1.9136, 1.0], "epsbar": 1.0, "omegabar": 0.2}


# ----------------------------------------------------------------------------------------
# The shaped system (eqs. 10-12, 17-20)
# ----------------------------------------------------------------------------------------


def test_w_hat_is_eq12(model, ctrl):
    M = model.mass_matrix
    g = ctrl.gains_si
    m11, m12, m22 = M[0, 0], M[0, 1], M[1, 1]
    den = (g.a1 * g.a3 - g.a2**2) * (m11 * m22 - m12**2)
    p_qf = -m12 * g.a3 / den - m11 * g.a2 / den
    p_qt = m12 * g.a2 / den + m11 * g.a1 / den
    np.testing.assert_allclose(ctrl.w_hat, [p_qf, p_qt], rtol=1e-9)
    np.testing.assert_allclose(ctrl.minv_hat @ ctrl.m_hat, np.eye(2), atol=1e-9)


@HYP
@given(drawn=gain_draws(), y=states, theta_d=st.floats(-0.01, 0.01))
def test_energies_are_eqs_18_and_19(drawn, y, theta_d, model, scales):
    M = model.mass_matrix
    gains = valid_gains(model, drawn)
    q, qd = si_state(scales, y)
    ctrl = design_controlled_lagrangian(model, gains, target_angle=theta_d)
    g = ctrl.gains_si
    m11, m12 = M[0, 0], M[0, 1]
    qf, qt = q[0], q[1] - theta_d
    den = m11 * g.a1 + m12 * g.a2
    arg = (-qf * m11 * g.a2 - qf * m12 * g.a3 + qt * m11 * g.a1 + qt * m12 * g.a2) / den
    u19 = (-0.25 * model.K2 * qf**4 / den + 0.5 * model.K1 * qf**2 / den + 0.5 * g.eps * arg**2)
    det = g.a1 * g.a3 - g.a2**2
    t18 = 0.5 * (g.a3 * qd[0] ** 2 - 2 * g.a2 * qd[0] * qd[1] + g.a1 * qd[1] ** 2) / det
    scale = abs(u19) + abs(t18) + 1e-300
    assert abs(float(ctrl.shaped_potential(q)) - u19) <= 1e-9 * scale
    assert abs(float(ctrl.shaped_kinetic(qd)) - t18) <= 1e-9 * scale
    assert float(ctrl.energy(q, qd)) == pytest.approx(u19 + t18, rel=1e-9)


# ----------------------------------------------------------------------------------------
# Matching (eqs. 7/9) and the energy balance (eq. 16)
# ----------------------------------------------------------------------------------------


@HYP
@given(drawn=gain_draws(), y=states, theta_d=st.floats(-0.01, 0.01))
def test_matching_residual_vanishes(drawn, y, theta_d, model, scales):
    gains = valid_gains(model, drawn)
    q, _ = si_state(scales, y)
    ctrl = design_controlled_lagrangian(model, gains, target_angle=theta_d)
    g_f = model.elastic_force(q)[0]
    # W-perp M M-hat^-1 g-hat = D g-hat_f + c D eps s: besides g_f, the eps s terms cancel too,
    # so round-off is relative to both magnitudes
    s = q[1] - theta_d - ctrl.c * q[0]
    eps_term = abs(ctrl.gains_si.eps * ctrl.c * ctrl.D * s)
    res = float(ctrl.matching_residual(q))
    assert abs(res) <= 1e-12 * (abs(g_f) + eps_term) + 1e-300


def test_matching_residual_vectorised(model, scales, ctrl):
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, size=(7, 3, 2)) * scales.coordinates
    res = ctrl.matching_residual(q)
    assert res.shape == (7, 3)
    g_f = model.elastic_force(q)[..., 0]
    assert np.all(np.abs(res) <= 1e-11 * (np.abs(g_f) + ctrl.gains_si.eps * scales.angle))


class _DetunedCL(ControlledLagrangian):
    """A controller whose shaped-potential gradient is 0.1 % off (not a solution of eq. 9)."""

    def potential_gradient(self, q):
        g = super().potential_gradient(q)
        g[..., 0] *= 1.001
        return g


def test_matching_residual_detects_an_unmatched_potential(model, scales, ctrl):
    """The residual is a real test: a U-hat that does not solve eq. (9) leaves W-perp[...] != 0."""
    bad = _DetunedCL(model=model, gains=ctrl.gains, gains_si=ctrl.gains_si)
    q = np.array([0.5, 0.0]) * scales.coordinates
    q[1] = ctrl.c * q[0]  # s = 0: only the elastic part of g-hat remains
    g_f = model.elastic_force(q)[0]
    assert abs(float(ctrl.matching_residual(q))) < 1e-12 * abs(g_f)
    assert float(bad.matching_residual(q)) == pytest.approx(-1e-3 * g_f, rel=1e-6)


@HYP
@given(drawn=gain_draws(), y=states, theta_d=st.floats(-0.01, 0.01))
def test_closed_loop_is_the_shaped_lagrangian_system(drawn, y, theta_d, model, scales):
    """Plant + eq. (15) gives M-hat q'' + g-hat = W-hat u_diss (the matched system)."""
    M = model.mass_matrix
    gains = valid_gains(model, drawn)
    q, qd = si_state(scales, y)
    ctrl = design_controlled_lagrangian(model, gains, target_angle=theta_d)
    qdd = plant_acceleration(model, ctrl, q, qd)
    u_diss = -ctrl.gains_si.omega * float(qd @ ctrl.w_hat)
    qdd_hat = ctrl.minv_hat @ (ctrl.w_hat * u_diss - ctrl.potential_gradient(q))
    scale = (np.abs(np.linalg.solve(M, model.elastic_force(q))) + np.abs(qdd)
             + 1e-12 * scales.coordinates / scales.time**2)
    assert np.all(np.abs(qdd - qdd_hat) <= 1e-8 * scale)


@HYP
@given(drawn=gain_draws(min_omegabar=0.05), y=states, theta_d=st.floats(-0.01, 0.01))
def test_energy_rate_is_eq16_finite_differences(drawn, y, theta_d, model, scales):
    gains = valid_gains(model, drawn)
    q, qd = si_state(scales, y)
    ctrl = design_controlled_lagrangian(model, gains, target_angle=theta_d)
    qdd = plant_acceleration(model, ctrl, q, qd)
    h = 1e-5 * scales.time
    e_plus = float(ctrl.energy(q + h * qd, qd + h * qdd))
    e_minus = float(ctrl.energy(q - h * qd, qd - h * qdd))
    fd = (e_plus - e_minus) / (2 * h)
    predicted = float(ctrl.energy_rate(qd))
    e = float(ctrl.energy(q, qd))
    assert predicted <= 0
    assert abs(fd - predicted) <= 1e-6 * e / scales.time + 1e-300
    # chain rule with the analytic gradient agrees as well
    gq, gv = ctrl.energy_gradient(q, qd)
    chain = float(gq @ qd + gv @ qdd)
    assert abs(chain - predicted) <= 1e-9 * e / scales.time + 1e-300


def test_energy_rate_is_not_zero_with_damping(model, scales, ctrl):
    """Eq. (16) is non-trivial: the rate is strictly negative when W-hat^T qdot != 0."""
    qd = np.array([0.0, 1.0]) * scales.coordinates / scales.time
    rate = float(ctrl.energy_rate(qd))
    assert rate == pytest.approx(-ctrl.gains_si.omega * (qd @ ctrl.w_hat) ** 2)
    assert rate < 0
    undamped = design_controlled_lagrangian(model, DEFAULT_GAINS.replace(omegabar=0.0))
    assert float(undamped.energy_rate(qd)) == 0.0


def test_energy_gradient_matches_finite_differences(model, scales):
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS, target_angle=1e-3)
    q = np.array([0.4, -0.2]) * scales.coordinates
    qd = np.array([0.3, 0.7]) * scales.coordinates / scales.time
    gq, gv = ctrl.energy_gradient(q, qd)
    for i in range(2):
        dq = np.zeros(2)
        dq[i] = 1e-6 * scales.coordinates[i]
        num = (ctrl.energy(q + dq, qd) - ctrl.energy(q - dq, qd)) / (2 * dq[i])
        assert float(gq[i]) == pytest.approx(float(num), rel=1e-6)
        dv = dq / scales.time
        num_v = (ctrl.energy(q, qd + dv) - ctrl.energy(q, qd - dv)) / (2 * dv[i])
        assert float(gv[i]) == pytest.approx(float(num_v), rel=1e-6)


# ----------------------------------------------------------------------------------------
# abar = (1, 1, 1): a collocated hub PD
# ----------------------------------------------------------------------------------------


@HYP
@given(epsbar=st.floats(0.05, 20.0), omegabar=st.floats(0.0, 5.0), y=states,
       theta_d=st.floats(-0.01, 0.01))
def test_unit_abar_reduces_to_hub_pd(epsbar, omegabar, y, theta_d, model, scales):
    q, qd = si_state(scales, y)
    ctrl = design_controlled_lagrangian(model, Gains(epsbar=epsbar, omegabar=omegabar), target_angle=theta_d)
    pd = design_pd(model, epsbar, omegabar, target_angle=theta_d)
    assert pd.kp == pytest.approx(ctrl.gains_si.eps, rel=1e-12)
    assert pd.kd == pytest.approx(ctrl.gains_si.omega, rel=1e-12, abs=1e-300)
    tq = ctrl.gains_si.eps * scales.angle
    assert abs(float(ctrl.tau(q, qd)) - float(pd.tau(q, qd))) <= 1e-9 * tq
    direct = -pd.kp * (q[1] - theta_d) - pd.kd * qd[1]
    assert abs(float(ctrl.tau(q, qd)) - direct) <= 1e-9 * tq


def test_unit_abar_feedback_law_is_pd_law(model, scales):
    ctrl = design_controlled_lagrangian(model, Gains(epsbar=2.0, omegabar=0.3), target_angle=2e-3)
    law = ctrl.feedback_law()
    pd_law = design_pd(model, 2.0, 0.3, target_angle=2e-3).feedback_law()
    s = scales.coordinates
    tq = ctrl.gains_si.eps * scales.angle
    np.testing.assert_allclose(law.kq * s, pd_law.kq * s, atol=1e-10 * tq)
    np.testing.assert_allclose(law.kv * s / scales.time, pd_law.kv * s / scales.time, atol=1e-10 * tq)
    np.testing.assert_allclose(law.q_ref, pd_law.q_ref)
    assert abs(law.kc) * scales.length**3 <= 1e-10 * tq
    assert law.kq[1] == pytest.approx(-ctrl.gains_si.eps, rel=1e-10)
    assert law.kv[1] == pytest.approx(-ctrl.gains_si.omega, rel=1e-10)


# ----------------------------------------------------------------------------------------
# The feedback law (eq. 15 in polynomial form)
# ----------------------------------------------------------------------------------------


@HYP
@given(drawn=gain_draws(), y=states, theta_d=st.floats(-0.01, 0.01))
def test_feedback_law_torque_equals_tau(drawn, y, theta_d, model, scales):
    gains = valid_gains(model, drawn)
    q, qd = si_state(scales, y)
    ctrl = design_controlled_lagrangian(model, gains, target_angle=theta_d)
    law = ctrl.feedback_law()
    tau = float(ctrl.tau(q, qd))
    # size of the individual contributions (they can cancel)
    parts = (np.abs(law.kq * (q - law.q_ref)).sum() + np.abs(law.kv * qd).sum()
             + abs(law.kc * q[0] ** 3))
    assert abs(float(law.torque(q, qd)) - tau) <= 1e-9 * parts + 1e-300


def test_feedback_law_on_larger_plant_pads_zeros(model):
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS, target_angle=1e-3)
    law1, law3 = ctrl.feedback_law(1), ctrl.feedback_law(3)
    assert law3.n_dof == 4
    np.testing.assert_array_equal(law3.kq, [law1.kq[0], 0.0, 0.0, law1.kq[1]])
    np.testing.assert_array_equal(law3.kv, [law1.kv[0], 0.0, 0.0, law1.kv[1]])
    np.testing.assert_array_equal(law3.cm, [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(law3.q_ref, [0.0, 0.0, 0.0, 1e-3])
    assert law3.kc == law1.kc
    assert law1.kc != 0.0  # the cubic of the shaped potential is there with abar != 1
    with pytest.raises(ParameterError, match="designed on 1"):
        ctrl.feedback_law(0)


def test_tau_vectorised_and_shape_checked(scales, ctrl):
    rng = np.random.default_rng(3)
    q = rng.uniform(-1, 1, (5, 2)) * scales.coordinates
    qd = rng.uniform(-1, 1, (5, 2)) * scales.coordinates / scales.time
    tau = ctrl.tau(q, qd)
    assert tau.shape == (5,)
    np.testing.assert_allclose(tau, [float(ctrl.tau(a, b)) for a, b in zip(q, qd, strict=True)], rtol=1e-12)
    with pytest.raises(ParameterError, match="3 entries"):
        ctrl.shaped_potential(np.zeros(3))


def test_equilibrium_is_the_set_point(model):
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS, target_angle=0.01)
    q = np.array([0.0, 0.01])
    assert float(ctrl.tau(q, np.zeros(2))) == 0.0
    assert float(ctrl.energy(q, np.zeros(2))) == 0.0
    assert float(ctrl.energy(np.array([0.0, 0.0]), np.zeros(2))) > 0
    d = ctrl.describe()
    assert d["controller"] == "controlled-lagrangian"
    assert d["target_angle_rad"] == 0.01
    assert d["gains"] == DEFAULT_GAINS.to_dict()


# ----------------------------------------------------------------------------------------
# Design refusals
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("gains", "name", "expression"),
    [
        (Gains(epsbar=-1.0), "eq26_eps", "eps > 0"),
        (Gains(abar=(-1.0, -5.0, -10.0)), "eq26_a3", "a3 > 0"),
        (Gains(abar=(1.0, 2.5, 1.0)), "eq26_det", "a1 a3 - a2^2 > 0"),
        (Gains(abar=(1.0, 5.0, 10.0)), "eq26_D", "a1 m11 + a2 m12 > 0"),
    ],
)
def test_design_refuses_each_condition_of_eq26(gains, name, expression, model):
    chk = check_gains(model, gains)
    eq26 = {c.name: c for c in chk.conditions if c.name.startswith("eq26")}
    # exactly this one of the four conditions of eq. (26) fails
    assert [n for n, c in eq26.items() if not c.holds] == [name]
    with pytest.raises(GainConditionError) as info:
        design_controlled_lagrangian(model, gains)
    msg = str(info.value)
    assert expression in msg
    assert f"{eq26[name].value:.4g}" in msg
    assert "check=False" in msg
    assert name in [c.name for c in info.value.violated]
    # check=False designs anyway
    ctrl = design_controlled_lagrangian(model, gains, check=False)
    assert ctrl.gains.to_dict() == gains.to_dict()
    assert np.isfinite(float(ctrl.tau(np.array([1e-7, 0.0]), np.zeros(2))))


def test_design_refuses_multi_mode_model():
    m2 = HubBeamModel.from_device(spec=ModelSpec(2))
    with pytest.raises(ParameterError, match="n_modes = 2"):
        design_controlled_lagrangian(m2, DEFAULT_GAINS)
    with pytest.raises(ParameterError, match="n_modes = 2"):
        design_controlled_lagrangian(m2, DEFAULT_GAINS, check=False)
    with pytest.raises(ParameterError, match="HubBeamModel"):
        design_controlled_lagrangian("table1", DEFAULT_GAINS)


def test_design_refuses_bad_arguments(model):
    with pytest.raises(ParameterError, match=r"microbeam\.Gains"):
        design_controlled_lagrangian(model, {"abar": (1, 1, 1)})
    with pytest.raises(ParameterError, match="target_angle"):
        design_controlled_lagrangian(model, DEFAULT_GAINS, target_angle=math.nan)


def test_design_refuses_singular_shaped_mass_without_check(model):
    g = Gains(abar=(1.0, math.sqrt(rho(model)), 1.0))  # a1 a3 = a2^2 up to round-off
    with pytest.raises(ParameterError, match="singular"):
        design_controlled_lagrangian(model, g, check=False)
