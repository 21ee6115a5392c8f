"""Tests of the baseline controllers (hub PD and LQR, control/baselines.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import control as ct
from microbeam.closed_loop import linearize
from microbeam.control import LQR, PD, design_lqr, design_pd
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.spec import ModelSpec
from microbeam.scaling import Scales


@pytest.fixture(scope="module")
def model2() -> HubBeamModel:
    """The two-mode Table-1 model (the baselines design on any N)."""
    return HubBeamModel.from_device(spec=ModelSpec(2))


@pytest.fixture(scope="module")
def models(model, model2) -> dict[int, HubBeamModel]:
    """The Table-1 design models by mode count."""
    return {1: model, 2: model2}
unit = st.floats(-1.0, 1.0, allow_nan=False)


def acceleration(model: HubBeamModel, ctrl, q, qd) -> np.ndarray:
    """q'' of M q'' = W tau - g(q) with the controller acting on its own design model."""
    w = np.zeros(model.n_dof)
    w[-1] = 1.0
    return np.linalg.solve(model.mass_matrix, w * float(ctrl.tau(q, qd)) - model.elastic_force(q))


def nondim_ab(model: HubBeamModel) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop A, B in the Scales units, built from M and K directly."""
    sc = Scales.from_model(model)
    s = sc.coordinates
    n, N = model.n_dof, model.n_modes
    w1 = 1.0 / sc.time
    m_nd = w1**2 * np.outer(s, s) * model.mass_matrix / sc.energy
    k_nd = np.zeros((n, n))
    k_nd[:N, :N] = np.outer(s[:N], s[:N]) * model.stiffness / sc.energy
    minv = np.linalg.inv(m_nd)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k_nd, np.zeros((n, n))]])
    e = np.zeros(n)
    e[-1] = s[-1] * sc.torque / sc.energy  # = 1: torque unit E0 / angle
    b = np.concatenate([np.zeros(n), minv @ e])[:, None]
    return a, b


# ----------------------------------------------------------------------------------------
# PD
# ----------------------------------------------------------------------------------------


def test_pd_gains_follow_normalisation(model):
    pd = design_pd(model, 2.0, 0.5, target_angle=1e-3)
    m22, w1 = model.mass_matrix[-1, -1], model.omega1
    assert pd.kp == pytest.approx(2.0 * m22 * w1**2)
    assert pd.kd == pytest.approx(0.5 * m22 * w1)
    q, qd = np.array([1e-7, 3e-3]), np.array([0.1, 50.0])
    assert float(pd.tau(q, qd)) == pytest.approx(-pd.kp * (3e-3 - 1e-3) - pd.kd * 50.0)
    d = pd.describe()
    assert d["controller"] == "pd"
    assert d["gains"] == pytest.approx({"kpbar": 2.0, "kdbar": 0.5})
    assert d["gains_si"] == {"kp": pd.kp, "kd": pd.kd}


@settings(max_examples=40, deadline=None)
@given(y=st.lists(unit, min_size=6, max_size=6), kpbar=st.floats(0.05, 20), kdbar=st.floats(0, 5),
       n_modes=st.sampled_from([1, 2]))
def test_pd_energy_is_a_lyapunov_function(y, kpbar, kdbar, n_modes, models):
    model = models[n_modes]
    sc = Scales.from_model(model)
    n = model.n_dof
    x = np.array(y[: 2 * n]) * sc.state
    q, qd = x[:n], x[n:]
    pd = design_pd(model, kpbar, kdbar, target_angle=2e-3)
    qdd = acceleration(model, pd, q, qd)
    gq, gv = pd.energy_gradient(q, qd)
    rate = float(gq @ qd + gv @ qdd)
    e = float(pd.energy(q, qd))
    assert e >= 0
    assert rate <= 1e-12 * e / sc.time
    assert rate == pytest.approx(-pd.kd * qd[-1] ** 2, rel=1e-7, abs=1e-9 * e / sc.time)
    # independent check of the rate: central differences of V along the flow
    h = 1e-5 * sc.time
    fd = (float(pd.energy(q + h * qd, qd + h * qdd)) - float(pd.energy(q - h * qd, qd - h * qdd))) / (2 * h)
    assert abs(fd - rate) <= 1e-6 * e / sc.time


def test_pd_energy_gradient_matches_finite_differences(model, scales):
    pd = design_pd(model, 1.3, 0.2, target_angle=1e-3)
    sc = scales
    x = np.array([0.4, -0.3, 0.2, 0.9]) * sc.state
    gq, gv = pd.energy_gradient(x[:2], x[2:])
    g = np.concatenate([gq, gv])
    for i in range(4):
        dx = np.zeros(4)
        dx[i] = 1e-6 * sc.state[i]
        num = (pd.energy((x + dx)[:2], (x + dx)[2:]) - pd.energy((x - dx)[:2], (x - dx)[2:])) / (2 * dx[i])
        assert g[i] == pytest.approx(float(num), rel=1e-6)


def test_pd_stabilises_nominal_plant(model, model2):
    assert linearize(model, design_pd(model)).max_real < 0
    assert linearize(model2, design_pd(model2)).max_real < 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kpbar": 0.0}, "kpbar = 0.0 must be > 0"),
        ({"kdbar": -0.1}, r"kdbar = -0.1 must be >= 0"),
        ({"kpbar": math.nan}, "kpbar = nan must be finite"),
        ({"target_angle": math.inf}, "target_angle = inf must be finite"),
    ],
)
def test_pd_refuses_bad_gains(kwargs, match, model):
    with pytest.raises(ParameterError, match=match):
        design_pd(model, **kwargs)


def test_baselines_refuse_non_model():
    with pytest.raises(ParameterError, match="design_pd needs a HubBeamModel"):
        design_pd("table1")
    with pytest.raises(ParameterError, match="design_lqr needs a HubBeamModel"):
        design_lqr(None)


# ----------------------------------------------------------------------------------------
# LQR
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("n_modes", [1, 2], ids=["N1", "N2"])
def test_lqr_gain_matches_python_control(n_modes, models):
    model = models[n_modes]
    n2 = 2 * model.n_dof
    q = np.linspace(0.5, 2.0, n2)
    lqr = design_lqr(model, state_weights=q, input_weight=0.3)
    assert isinstance(lqr, LQR)
    a, b = nondim_ab(model)
    k, p, _ = ct.lqr(a, b, np.diag(q), np.array([[0.3]]))
    np.testing.assert_allclose(lqr.gain_nondim, np.asarray(k).ravel(), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(lqr.riccati, p, rtol=1e-8, atol=1e-10 * np.abs(p).max())
    # Riccati residual A^T P + P A - P B R^-1 B^T P + Q = 0
    res = a.T @ p + p @ a - p @ b @ b.T @ p / 0.3 + np.diag(q)
    assert np.abs(res).max() < 1e-8 * np.abs(p).max()


@pytest.mark.parametrize("n_modes", [1, 2], ids=["N1", "N2"])
def test_lqr_is_stabilising(n_modes, models):
    model = models[n_modes]
    lqr = design_lqr(model)
    lin = linearize(model, lqr)
    assert lin.max_real < 0
    a, b = nondim_ab(model)
    a_cl = a - b @ lqr.gain_nondim[None, :]
    np.testing.assert_allclose(lin.state_matrix_nondim, a_cl, rtol=1e-9, atol=1e-9)


def test_lqr_cost_to_go_decreases_along_linear_closed_loop(model, scales):
    lqr = design_lqr(model, target_angle=1e-3)
    lin = linearize(model, lqr)
    sc = scales
    kk = lqr.gain_nondim
    q_plus = np.diag(lqr.state_weights) + np.outer(kk, kk) * lqr.input_weight
    rng = np.random.default_rng(11)
    for _ in range(10):
        y = rng.uniform(-1, 1, 4)
        x = y * sc.state
        x_abs = x.copy()
        x_abs[1] += 1e-3
        xdot = lin.state_matrix @ x
        gq, gv = lqr.energy_gradient(x_abs[:2], x_abs[2:])
        rate = float(gq @ xdot[:2] + gv @ xdot[2:])
        # d/ds (y^T P y) = -y^T (Q + K^T r K) y
        want = -sc.energy / sc.time * float(y @ q_plus @ y)
        assert rate == pytest.approx(want, rel=1e-7)
        e = float(lqr.energy(x_abs[:2], x_abs[2:]))
        assert e == pytest.approx(sc.energy * float(y @ lqr.riccati @ y))


def test_lqr_describe_and_feedback_law_signs(model, scales):
    lqr = design_lqr(model)
    d = lqr.describe()
    assert d["controller"] == "lqr"
    assert d["gains"]["input_weight"] == 1.0
    assert d["gains"]["state_weights"] == [1.0] * 4
    law = lqr.feedback_law()
    sc = scales
    np.testing.assert_allclose(np.concatenate([law.kq, law.kv]),
                               -sc.torque * lqr.gain_nondim / sc.state, rtol=1e-12)
    assert law.kc == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"state_weights": [1.0, 1.0, 1.0]}, "state_weights has 3 entries; expected 4"),
        ({"state_weights": [1.0, -1.0, 1.0, 1.0]}, "must be finite, >= 0 and not all zero"),
        ({"state_weights": [1.0, math.nan, 1.0, 1.0]}, "must be finite, >= 0 and not all zero"),
        ({"state_weights": [0.0, 0.0, 0.0, 0.0]}, "must be finite, >= 0 and not all zero"),
        ({"input_weight": 0.0}, r"input_weight = 0.0 must be > 0 \(R > 0\)"),
        ({"input_weight": -2.0}, r"input_weight = -2.0 must be > 0 \(R > 0\)"),
        ({"input_weight": math.inf}, "input_weight = inf must be finite"),
        ({"target_angle": math.nan}, "target_angle = nan must be finite"),
    ],
)
def test_lqr_refuses_bad_weights(kwargs, match, model):
    with pytest.raises(ParameterError, match=match):
        design_lqr(model, **kwargs)


# ----------------------------------------------------------------------------------------
# Feedback laws on larger plants
# ----------------------------------------------------------------------------------------


def test_pd_feedback_law_pads_zeros(model):
    pd = design_pd(model, 1.0, 0.2, target_angle=1e-3)
    assert isinstance(pd, PD)
    law = pd.feedback_law(3)
    np.testing.assert_array_equal(law.kq, [0.0, 0.0, 0.0, -pd.kp])
    np.testing.assert_array_equal(law.kv, [0.0, 0.0, 0.0, -pd.kd])
    np.testing.assert_array_equal(law.q_ref, [0.0, 0.0, 0.0, 1e-3])
    np.testing.assert_array_equal(law.cm, np.zeros(4))
    assert pd.feedback_law().n_dof == 2  # default: the design model's


def test_lqr_feedback_law_pads_zeros(model2):
    lqr = design_lqr(model2, target_angle=-1e-3)
    law2, law4 = lqr.feedback_law(), lqr.feedback_law(4)
    assert law2.n_dof == 3 and law4.n_dof == 5
    np.testing.assert_array_equal(law4.kq, [law2.kq[0], law2.kq[1], 0.0, 0.0, law2.kq[2]])
    np.testing.assert_array_equal(law4.kv, [law2.kv[0], law2.kv[1], 0.0, 0.0, law2.kv[2]])
    np.testing.assert_array_equal(law4.q_ref, [0.0, 0.0, 0.0, 0.0, -1e-3])
    assert np.all(law2.kq != 0)
    with pytest.raises(ParameterError, match="designed on 2"):
        lqr.feedback_law(1)
