"""Tests of plant + controller -> closed loop (closed_loop.py): nondimensional system and linearisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from microbeam.closed_loop import linearize, nondim_system
from microbeam.control import (
    DEFAULT_GAINS,
    Gains,
    check_gains,
    design_controlled_lagrangian,
    design_lqr,
    design_pd,
)
from microbeam.errors import ParameterError
from microbeam.feedback import FeedbackLaw, embed_coordinates
from microbeam.integrate import PolySystem
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant, as_plant
from microbeam.model.spec import ModelSpec
from microbeam.scaling import Scales


def rho(model: HubBeamModel) -> float:
    """m11 m22 / m12^2: abar2^2 < rho abar1 abar3 <=> M-hat > 0 (eq. 26)."""
    m = model.mass_matrix
    return float(m[0, 0] * m[1, 1] / m[0, 1] ** 2)


def plant_rhs_si(model: HubBeamModel, law: FeedbackLaw, x: np.ndarray) -> np.ndarray:
    """x' of M q'' + g(q) = W tau (eq. 4, N modes) in SI, straight from the model."""
    n = model.n_dof
    q, qd = x[:n], x[n:]
    tau = float(law.torque(q, qd))
    w = np.zeros(n)
    w[-1] = 1.0
    qdd = np.linalg.solve(model.mass_matrix, w * tau - model.elastic_force(q))
    return np.concatenate([qd, qdd])


def direct_state_matrix(plant_model: HubBeamModel, ctrl, step: float = 1e-6) -> np.ndarray:
    """SI state matrix from the plant's M, K and the torque Jacobian of ``ctrl.tau`` (finite differences)."""
    n, nd = plant_model.n_dof, ctrl.model.n_dof
    sc = Scales.from_model(ctrl.model)
    x_ref = np.zeros(2 * nd)
    x_ref[nd - 1] = ctrl.target_angle
    jac = np.zeros(2 * nd)
    for i in range(2 * nd):
        dx = np.zeros(2 * nd)
        dx[i] = step * sc.state[i]
        xp, xm = x_ref + dx, x_ref - dx
        jac[i] = (float(ctrl.tau(xp[:nd], xp[nd:])) - float(ctrl.tau(xm[:nd], xm[nd:]))) / (2 * dx[i])
    # the controller sees plant modes 1..N_design and the hub angle
    kq, kv = np.zeros(n), np.zeros(n)
    idx = [*range(nd - 1), n - 1]
    kq[idx], kv[idx] = jac[:nd], jac[nd:]
    k = np.zeros((n, n))
    k[:-1, :-1] = plant_model.stiffness
    w = np.zeros(n)
    w[-1] = 1.0
    minv = np.linalg.inv(plant_model.mass_matrix)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = minv @ (np.outer(w, kq) - k)
    a[n:, n:] = minv @ np.outer(w, kv)
    return a


def sorted_eigs(a: np.ndarray) -> np.ndarray:
    ev = np.linalg.eigvals(a)
    return ev[np.lexsort((ev.imag, -ev.real))]


def nondim(a_si: np.ndarray, model: HubBeamModel) -> np.ndarray:
    x = Scales.from_model(model).state
    return a_si / model.omega1 / x[:, None] * x[None, :]


# ----------------------------------------------------------------------------------------
# Nondimensional system
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("n_modes", [1, 3])
def test_nondim_rhs_equals_si_equations_of_motion(n_modes, model):
    """The polynomial system the integrators run is eq. (4) + the torque, rescaled."""
    plant = Plant.from_device(spec=ModelSpec(n_modes)).perturbed("length", -0.05)
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS, target_angle=1e-3)
    law = ctrl.feedback_law(n_modes)
    loop = nondim_system(plant, law)
    assert (loop.plant, loop.law) == (plant, law)
    sysnd, sc = loop.system, loop.scales
    ref = Scales.from_model(plant.model)
    assert (sc.time, sc.length, sc.angle, sc.energy) == (ref.time, ref.length, ref.angle, ref.energy)
    rng = np.random.default_rng(5)
    n = plant.model.n_dof
    for _ in range(5):
        y = rng.uniform(-1, 1, 2 * n)
        x = sc.to_si(y)
        q, v = y[:n], y[n:]
        tau = sysnd.kq @ (q - sysnd.qref) + sysnd.kv @ v + sysnd.kc * (sysnd.cm @ q) ** 3 + sysnd.tau0
        force = sysnd.K @ q + np.einsum("rstu,s,t,u->r", sysnd.C, q, q, q)
        dy = np.concatenate([v, sysnd.Minv @ (sysnd.b * tau - force)])
        want = plant_rhs_si(plant.model, law, x) * sc.time / sc.state
        np.testing.assert_allclose(dy, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
        assert tau * sc.torque == pytest.approx(float(law.torque(x[:n], x[n:])), rel=1e-9)


def test_nondim_mass_matrix_is_order_one(model):
    M = model.mass_matrix
    sysnd = nondim_system(model, design_controlled_lagrangian(model, DEFAULT_GAINS).feedback_law()).system
    m_nd = np.linalg.inv(sysnd.Minv)
    d = model.device
    mb, L = d.beam_mass, d.length
    # m11 = m_b (mode normalisation), m12 = m_b L int xi phi, m22 = J_h + m_b L^2 / 3
    want = np.array([[1.0, M[0, 1] / (mb * L)], [M[0, 1] / (mb * L), d.hub_inertia / (mb * L**2) + 1 / 3]])
    np.testing.assert_allclose(m_nd, want, rtol=1e-9)
    assert 0.5 < m_nd[0, 1] < 0.6
    assert sysnd.K[0, 0] == pytest.approx(1.0, rel=1e-9)


def test_nondim_system_refuses_mismatched_law_and_bad_plant(model):
    law = design_controlled_lagrangian(model, DEFAULT_GAINS).feedback_law(1)
    with pytest.raises(ParameterError, match=r"feedback_law\(2\)"):
        nondim_system(Plant.from_device(spec=ModelSpec(2)), law)
    with pytest.raises(ParameterError, match="plant must be"):
        as_plant("table1")
    p = Plant.from_model(model)
    assert as_plant(p) is p
    assert as_plant(model).model is model


def test_embed_coordinates():
    p = embed_coordinates(1, 3)
    np.testing.assert_array_equal(p, [[1, 0, 0, 0], [0, 0, 0, 1]])
    np.testing.assert_array_equal(embed_coordinates(2, 2), np.eye(3))
    with pytest.raises(ParameterError, match="at least 2 modes"):
        embed_coordinates(2, 1)


# ----------------------------------------------------------------------------------------
# Linearisation
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("n_modes", [1, 2, 3])
def test_linearize_shape_and_direct_si_construction(n_modes, model):
    plant = Plant.from_device(spec=ModelSpec(n_modes))
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS, target_angle=2e-3)
    lin = linearize(plant, ctrl)
    n = 2 * (n_modes + 1)
    assert lin.state_matrix.shape == (n, n)
    assert lin.state_matrix_nondim.shape == (n, n)
    assert lin.eigenvalues.shape == (n,)
    a = direct_state_matrix(plant.model, ctrl)
    # compare in the plant's nondimensional units (the SI matrix spans many decades)
    np.testing.assert_allclose(nondim(lin.state_matrix, plant.model), nondim(a, plant.model),
                               rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(lin.state_matrix_nondim, nondim(lin.state_matrix, plant.model),
                               rtol=1e-10, atol=1e-12)
    ev = sorted_eigs(a)
    scale = np.abs(ev).max()
    np.testing.assert_allclose(lin.eigenvalues, ev, rtol=0, atol=1e-6 * scale)
    assert np.all(np.diff(lin.eigenvalues.real) <= 0)
    assert lin.max_real == float(lin.eigenvalues.real.max())


def test_linearize_perturbed_plant_uses_plant_matrices(model, ctrl):
    plant = Plant.from_model(model).perturbed("length", -0.09)
    lin = linearize(plant, ctrl)
    a = direct_state_matrix(plant.model, ctrl)
    np.testing.assert_allclose(lin.eigenvalues, sorted_eigs(a), atol=1e-6 * np.abs(lin.eigenvalues).max())
    assert not np.allclose(lin.eigenvalues, linearize(model, ctrl).eigenvalues, rtol=1e-3)


def test_linearize_matches_jacobian_of_nonlinear_rhs(model):
    plant = Plant.from_device(spec=ModelSpec(2))
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS, target_angle=1e-3)
    law = ctrl.feedback_law(2)
    sc = Scales.from_model(plant.model)
    x_ref = np.zeros(6)
    x_ref[2] = 1e-3
    jac = np.zeros((6, 6))
    for j in range(6):
        dx = np.zeros(6)
        dx[j] = 1e-6 * sc.state[j]
        jac[:, j] = (plant_rhs_si(plant.model, law, x_ref + dx)
                     - plant_rhs_si(plant.model, law, x_ref - dx)) / (2 * dx[j])
    lin = linearize(plant, ctrl)
    np.testing.assert_allclose(nondim(lin.state_matrix, plant.model), nondim(jac, plant.model),
                               rtol=1e-6, atol=1e-8)


def pd_state_matrix(plant_model: HubBeamModel, kp: float, kd: float) -> np.ndarray:
    """SI state matrix of M q'' + K q = W tau, hub PD tau = -kp (q_theta - theta_d) - kd qdot_theta."""
    n = plant_model.n_dof
    k = np.zeros((n, n))
    k[:-1, :-1] = plant_model.stiffness
    k[-1, -1] = kp  # -W kq^T with kq = (0, ..., 0, -kp): a torsion spring on the hub
    d = np.zeros((n, n))
    d[-1, -1] = kd
    minv = np.linalg.inv(plant_model.mass_matrix)
    return np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ d]])


@pytest.mark.parametrize("kind", ["cl", "pd", "lqr"])
def test_linearize_any_controller(kind, model):
    """The linearisation of each controller on a two-mode plant is the hand-built state matrix."""
    ctrl = {"cl": lambda m: design_controlled_lagrangian(m, DEFAULT_GAINS, target_angle=1e-3),
            "pd": lambda m: design_pd(m, 1.3, 0.4, target_angle=1e-3),
            "lqr": lambda m: design_lqr(m, target_angle=1e-3)}[kind](model)
    plant = Plant.from_device(spec=ModelSpec(2))
    lin = linearize(plant, ctrl)
    assert lin.state_matrix.shape == (6, 6)
    assert np.all(np.isfinite(lin.eigenvalues))
    # any controller: M_p, K_p of the plant and the finite-difference Jacobian of ctrl.tau
    a = direct_state_matrix(plant.model, ctrl)
    np.testing.assert_allclose(nondim(lin.state_matrix, plant.model), nondim(a, plant.model),
                               rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(lin.eigenvalues, sorted_eigs(a), atol=1e-6 * np.abs(lin.eigenvalues).max())
    if kind == "pd":  # exact: a hub spring kp and damper kd, nothing on the flexible modes
        exact = pd_state_matrix(plant.model, ctrl.kp, ctrl.kd)
        np.testing.assert_allclose(nondim(lin.state_matrix, plant.model), nondim(exact, plant.model),
                                   rtol=1e-12, atol=1e-12)
    # every controller stabilises the nominal two-mode plant (the flexible modes are not destabilised)
    assert lin.max_real < 0


def test_nominal_damped_loop_is_hurwitz(model):
    lin = linearize(model, design_controlled_lagrangian(model, DEFAULT_GAINS))
    assert lin.max_real < 0
    assert lin.max_real < -1e-3 * model.omega1  # clearly damped, not marginal
    assert np.all(np.abs(lin.eigenvalues.imag) > 0)  # a stable focus (Fig. 3)


def test_undamped_loop_is_a_centre(model):
    lin = linearize(model, design_controlled_lagrangian(model, DEFAULT_GAINS.replace(omegabar=0.0)))
    ev = lin.eigenvalues
    assert np.max(np.abs(ev.real)) <= 1e-9 * np.max(np.abs(ev))
    assert np.min(np.abs(ev.imag)) > 0.1 * model.omega1  # no zero eigenvalue: a genuine centre


@settings(max_examples=25, deadline=None)
@given(a1=st.floats(0.3, 4.0), a3=st.floats(0.3, 4.0), t=st.floats(-0.9, 0.9),
       epsbar=st.floats(0.1, 10.0), omegabar=st.floats(0.05, 3.0))
def test_valid_gains_give_hurwitz_nominal_loop_and_centre_without_damping(a1, a3, t, epsbar, omegabar, model):
    g = Gains(abar=(a1, t * math.sqrt(rho(model) * a1 * a3), a3), epsbar=epsbar, omegabar=omegabar)
    assume(check_gains(model, g).valid)
    lin = linearize(model, design_controlled_lagrangian(model, g))
    assert lin.max_real < 0
    lin0 = linearize(model, design_controlled_lagrangian(model, g.replace(omegabar=0.0)))
    assert np.max(np.abs(lin0.eigenvalues.real)) <= 1e-9 * np.max(np.abs(lin0.eigenvalues))


def test_violated_gains_give_unstable_linear_loop(model):
    """A shaped energy that is not positive definite (a1 a3 < a2^2) gives exponential growth here."""
    g = Gains(abar=(1.0, 2.5, 1.0), omegabar=0.2)
    lin = linearize(model, design_controlled_lagrangian(model, g, check=False))
    assert lin.max_real > 0


def test_state_matrix_keeps_the_linear_part_of_a_cubic_term_about_a_nonzero_set_point(model):
    sc_angle = model.device.thickness / model.device.length
    theta_d = 0.3 * sc_angle
    kc = -2.0e-7 / sc_angle**3
    law = FeedbackLaw(kq=[0.0, -2.4e-7], kv=[0.0, -5.7e-13], q_ref=[0.0, theta_d], cm=[0.0, 1.0],
                      kc=kc, tau0=-kc * theta_d**3)
    poly = nondim_system(model, law).system
    assert isinstance(poly, PolySystem) and poly.batch_shape == ()
    a = poly.state_matrix()
    # the Jacobian of the vector field the engines integrate, by central differences
    y0 = np.concatenate([poly.qref, np.zeros(2)])
    np.testing.assert_allclose(poly.rhs_np(0.0, y0), 0.0, atol=1e-12)
    h = 1e-6
    jac = np.column_stack([(poly.rhs_np(0.0, y0 + h * e) - poly.rhs_np(0.0, y0 - h * e)) / (2 * h)
                           for e in np.eye(4)])
    np.testing.assert_allclose(a, jac, rtol=1e-6, atol=1e-8)
    # without the linear part of the cubic about theta_d the matrix would differ
    assert abs(3 * poly.kc * (poly.cm @ poly.qref) ** 2) > 1e-3 * abs(poly.kq[1])


def test_state_matrix_refuses_a_set_point_that_is_not_an_equilibrium(model):
    law = FeedbackLaw(kq=[0.0, -1e-7], kv=[0.0, 0.0], q_ref=[0.0, 0.0], cm=[0.0, 0.0], tau0=1e-9)
    with pytest.raises(ParameterError, match="is not an equilibrium of the closed loop"):
        nondim_system(model, law).system.state_matrix()
