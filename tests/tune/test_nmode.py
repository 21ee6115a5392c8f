"""The N-mode controlled Lagrangian (docs/nmode.md): matching, N = 1 reduction, certificate, energy rate."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from microbeam.closed_loop import nondim_system
from microbeam.control import (
    DEFAULT_GAINS,
    Gains,
    NModeGains,
    check_gains,
    check_nmode_gains,
    design_controlled_lagrangian,
    design_nmode_controlled_lagrangian,
)
from microbeam.control.nmode.conditions import nmode_shaped_hessian
from microbeam.control.nmode.gainset import coupling_constants
from microbeam.errors import GainConditionError, ParameterError
from microbeam.feedback import FeedbackLaw
from microbeam.integrate.options import SolverOptions
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.scaling import Scales
from microbeam.simulate import initial_state, simulate

HYP = settings(max_examples=30, deadline=None)

#: The tuned 8-mode design of docs/nmode.md (plant form etabar 5.487, k_g -1.106, ksbar 23.49, dsbar 23.98).
G100 = NModeGains(1.0, 2.106, 7.593, 2.04689, 275.193)


@pytest.fixture(scope="module")
def model3() -> HubBeamModel:
    return HubBeamModel.from_device(spec=ModelSpec(3))


@pytest.fixture(scope="module")
def model8() -> HubBeamModel:
    return HubBeamModel.from_device(spec=ModelSpec(8))


def random_states(model: HubBeamModel, rng: np.random.Generator, k: int, amplitude: float = 1.0):
    """k SI states with nondimensional entries of size ``amplitude`` (q_f ~ h: strongly nonlinear)."""
    sc = Scales.from_model(model)
    y = amplitude * rng.normal(size=(k, 2 * model.n_dof))
    x = sc.to_si(y)
    return x[:, : model.n_dof], x[:, model.n_dof :]


# ------------------------------------------------------------------------------------------------
# N = 1: the paper's law
# ------------------------------------------------------------------------------------------------
def test_one_mode_nmode_law_is_the_papers_law(model):
    rng = np.random.default_rng(3)
    for gains in (DEFAULT_GAINS, Gains(abar=(1.3, 0.4, 2.2), epsbar=3.0, omegabar=0.7)):
        paper = design_controlled_lagrangian(model, gains)
        nm = design_nmode_controlled_lagrangian(model, NModeGains.from_paper(model, gains))
        q, v = random_states(model, rng, 50)
        scale_tau = np.max(np.abs(paper.tau(q, v)))
        assert np.max(np.abs(nm.tau(q, v) - paper.tau(q, v))) < 1e-12 * scale_tau
        assert np.max(np.abs(nm.energy(q, v) - paper.energy(q, v))) < 1e-12 * np.max(
            np.abs(paper.energy(q, v))
        )
        law_p, law_n = paper.feedback_law(3), nm.feedback_law(3)  # on a 3-mode plant (modal filter)
        qp, vp = random_states(HubBeamModel.from_device(spec=ModelSpec(3)), rng, 20)
        assert np.max(np.abs(law_n.torque(qp, vp) - law_p.torque(qp, vp))) < 1e-12 * np.max(
            np.abs(law_p.torque(qp, vp))
        )
        np.testing.assert_allclose(nm.m_hat, paper.m_hat, rtol=1e-12)
        np.testing.assert_allclose(nm.w_hat, paper.w_hat, rtol=1e-12)
        np.testing.assert_allclose(
            nmode_shaped_hessian(model, nm.gains), check_gains(model, gains).hessian, rtol=1e-12, atol=0
        )


def test_one_mode_kappabar_is_the_papers_D(model):
    g = NModeGains.from_paper(model, DEFAULT_GAINS)
    paper = design_controlled_lagrangian(model, DEFAULT_GAINS)
    assert g.kappabar == pytest.approx(paper.D, rel=1e-13)
    assert (g.sigmabar, g.betabar) == (DEFAULT_GAINS.abar[1], DEFAULT_GAINS.abar[2])


@given(
    st.floats(0.2, 5.0),
    st.floats(-6.0, 6.0),
    st.floats(0.2, 5.0),
    st.floats(0.01, 2.0) | st.floats(-2.0, -0.01),
)
@HYP
def test_one_mode_certificate_agrees_with_eq26(a1, a2, a3, eps):
    model = HubBeamModel.from_device()
    g = Gains(abar=(a1, a2, a3), epsbar=eps, omegabar=0.1)
    assert check_nmode_gains(model, NModeGains.from_paper(model, g)).valid == check_gains(model, g).valid


# ------------------------------------------------------------------------------------------------
# matching (eq. 9) and the control law (eqs. 12-15) for N modes
# ------------------------------------------------------------------------------------------------
@given(st.integers(0, 2**31), st.floats(-3.0, 8.0), st.floats(0.05, 20.0))
@HYP
def test_matching_residual_vanishes_at_random_states(seed, sigmabar, betabar):
    model = HubBeamModel.from_device(spec=ModelSpec(3))
    ctrl = design_nmode_controlled_lagrangian(
        model, NModeGains(1.3, sigmabar, betabar, 2.0, 5.0), check=False
    )
    q, _ = random_states(model, np.random.default_rng(seed), 8, amplitude=2.0)
    scale = np.max(np.abs(model.elastic_force(q)))
    assert np.max(np.abs(ctrl.matching_residual(q))) < 1e-12 * scale


def test_matching_residual_and_closed_form_on_eight_modes(model8):
    ctrl = design_nmode_controlled_lagrangian(model8, G100)
    q, v = random_states(model8, np.random.default_rng(0), 20)
    assert np.max(np.abs(ctrl.matching_residual(q))) < 1e-13 * np.max(np.abs(model8.elastic_force(q)))
    generic = ctrl.u_es(q)[..., -1] - ctrl.gains_si.omega * np.sum(v * ctrl.w_hat, axis=-1)
    assert np.max(np.abs(ctrl.tau(q, v) - generic)) < 1e-12 * np.max(np.abs(generic))
    assert np.max(np.abs(ctrl.feedback_law(8).torque(q, v) - generic)) < 1e-12 * np.max(np.abs(generic))
    np.testing.assert_allclose(ctrl.m_hat @ ctrl.minv_hat, np.eye(9), atol=1e-9)
    w = np.linalg.solve(model8.mass_matrix, np.eye(9)[-1])
    np.testing.assert_allclose(
        ctrl.m_hat @ w, ctrl.w_hat, rtol=1e-10, atol=1e-12 * np.max(np.abs(ctrl.w_hat))
    )


def test_the_law_measures_only_its_modes_on_a_larger_plant(model3):
    ctrl = design_nmode_controlled_lagrangian(model3, NModeGains(1.0, 2.0, 6.0, 2.0, 50.0))
    law = ctrl.feedback_law(6)
    q6, v6 = random_states(HubBeamModel.from_device(spec=ModelSpec(6)), np.random.default_rng(1), 10)
    sel = [0, 1, 2, 6]
    np.testing.assert_allclose(law.torque(q6, v6), ctrl.tau(q6[:, sel], v6[:, sel]), rtol=1e-12)


def test_a_batch_of_controllers_equals_the_single_ones(model3):
    sig = np.array([0.5, 2.0, 3.0])
    batch = design_nmode_controlled_lagrangian(model3, NModeGains(1.0, sig, 7.0, 2.0, 30.0))
    q, v = random_states(model3, np.random.default_rng(2), 3)
    for i, s in enumerate(sig):
        one = design_nmode_controlled_lagrangian(model3, NModeGains(1.0, float(s), 7.0, 2.0, 30.0))
        assert batch.tau(q[i], v[i])[i] == pytest.approx(one.tau(q[i], v[i]), rel=1e-13)
        assert batch.take([i]).energy(q[i], v[i])[0] == pytest.approx(one.energy(q[i], v[i]), rel=1e-13)


# ------------------------------------------------------------------------------------------------
# certificate (eq. 21 and the conditions of eq. 26 for N modes)
# ------------------------------------------------------------------------------------------------
# gains below 1e-6 make a Hessian whose entries span 400 decades: its eigenvalues are not computable,
# while the conditions (closed form) still are; keep the gains where the reference itself is sound
_GAIN = st.floats(-8.0, 8.0).filter(lambda x: x == 0.0 or abs(x) > 1e-6)


@given(
    st.floats(-3.0, 3.0),
    _GAIN,
    _GAIN,
    st.floats(0.01, 2.0) | st.floats(-2.0, -0.01),
)
@HYP
def test_conditions_are_positive_definiteness_of_the_hessian(kappabar, sigmabar, betabar, epsbar):
    model = HubBeamModel.from_device(spec=ModelSpec(3))
    g = NModeGains(kappabar, sigmabar, betabar, epsbar, 1.0)
    if abs(kappabar) < 1e-3:
        return
    chk = check_nmode_gains(model, g)
    hess_pd = bool(np.all(np.linalg.eigvalsh(chk.hessian) > 0)) if np.all(np.isfinite(chk.hessian)) else False
    delta = coupling_constants(model).delta
    si = g.to_si(model)
    if abs(chk.conditions[3].value) < 1e-9 * max(abs(si.kappa * si.beta), 1e-300) or abs(delta) == 0:
        return  # on the boundary Delta = 0 the sign is round-off
    assert chk.valid == hess_pd
    assert chk.valid == (epsbar > 0 and kappabar > 0 and betabar > 0 and g.plant_form(model)["gammabar"] > 0)


def test_the_shaped_potential_is_convex_everywhere_for_the_hardening_beam(model8):
    ctrl = design_nmode_controlled_lagrangian(model8, G100)
    assert check_nmode_gains(model8, G100).convex_interval == (-np.inf, np.inf)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q_f = 5 * model8.device.thickness * rng.normal(size=8)
        assert np.linalg.eigvalsh(nmode_shaped_hessian(model8, ctrl.gains, q_f))[0] > 0


# ------------------------------------------------------------------------------------------------
# the nonlinear flow: dE-hat/dt = -(omega / gamma^2) s'^2, and a general cubic feedback in the engines
# ------------------------------------------------------------------------------------------------
def test_energy_rate_along_the_nonlinear_flow():
    model = HubBeamModel.from_device(spec=ModelSpec(2))
    plant = Plant.from_model(model)
    ctrl = design_nmode_controlled_lagrangian(model, NModeGains(1.0, 2.1, 7.6, 2.0, 20.0))
    x0 = initial_state(plant, q_f=3e-6)  # q_1(0) = h: the quartic coupling matters
    x0[1] = -1e-6
    ds = simulate(plant, ctrl, x0, t_end=4e-4, options=SolverOptions(rtol=1e-11, atol=1e-13), n_save=8001)
    assert ds.attrs["status"] == "success"
    v = np.column_stack([ds.qdot_f.values, ds.qdot_theta.values])
    sdot = v[:, -1] - ctrl.shaping.eta * v[:, :-1] @ coupling_constants(model).m
    expected = -ctrl.gains_si.omega / ctrl.shaping.gamma**2 * sdot**2
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(ds.energy_rate_predicted.values, expected, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(
        ds.energy_rate.values, expected, rtol=0, atol=1e-8 * scale
    )  # chain rule, eq. 16
    e = ds.energy.values
    t = ds.time.values
    from scipy.integrate import cumulative_simpson

    integral = cumulative_simpson(expected, x=t, initial=0.0)
    assert np.max(np.abs(e - e[0] - integral)) < 1e-5 * e[0]
    assert e[-1] < 0.5 * e[0]


def test_shaped_energy_is_conserved_without_damping_and_the_cubic_feedback_matters():
    model = HubBeamModel.from_device(spec=ModelSpec(2))
    plant = Plant.from_model(model)
    ctrl = design_nmode_controlled_lagrangian(model, NModeGains(1.0, 2.1, 7.6, 2.0, 0.0))
    x0 = initial_state(plant, q_f=3e-6)
    ds = simulate(plant, ctrl, x0, t_end=3e-4, options=SolverOptions(rtol=1e-11, atol=1e-13))
    e = ds.energy.values
    assert np.max(np.abs(e - e[0])) < 1e-8 * e[0]

    class WithoutCubic(type(ctrl)):
        def feedback_law(self, n_plant_modes=None):
            return dataclasses.replace(super().feedback_law(n_plant_modes), kcubic=None)

    cut = WithoutCubic(model=model, gains=ctrl.gains, gains_si=ctrl.gains_si)
    e2 = simulate(plant, cut, x0, t_end=3e-4, options=SolverOptions(rtol=1e-11, atol=1e-13)).energy.values
    assert np.max(np.abs(e2 - e2[0])) > 1e-3 * e2[0]  # the root moment's cubic part is needed


def test_a_general_cubic_feedback_is_the_hub_row_of_the_cubic_tensor(model3):
    rng = np.random.default_rng(4)
    n = 4
    kc = rng.normal(size=(n, n, n))
    kc = (
        sum(np.transpose(kc, p) for p in [(0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)])
        / 6
    )
    kc[-1, :, :] = kc[:, -1, :] = kc[:, :, -1] = 0.0
    kc *= 1e6
    law = FeedbackLaw(
        kq=rng.normal(size=n) * 1e-6,
        kv=rng.normal(size=n) * 1e-11,
        q_ref=np.zeros(n),
        cm=np.zeros(n),
        kcubic=kc,
    )
    loop = nondim_system(model3, law)
    q, v = random_states(model3, rng, 1)
    x = np.concatenate([q[0], v[0]])
    tau = law.torque(q[0], v[0])
    acc = np.linalg.solve(model3.mass_matrix, np.eye(n)[-1] * tau - model3.elastic_force(q[0]))
    y_dot = loop.system.rhs_np(0.0, loop.scales.to_nondim(x))
    si_dot = y_dot * loop.scales.state / loop.scales.time
    np.testing.assert_allclose(si_dot[n:], acc, rtol=1e-10, atol=1e-12 * np.max(np.abs(acc)))


# ------------------------------------------------------------------------------------------------
# errors: one per message
# ------------------------------------------------------------------------------------------------
def test_negative_omegabar_is_refused():
    with pytest.raises(ParameterError, match=r"omegabar = -1\.0 must be >= 0"):
        NModeGains(omegabar=-1.0)


def test_non_finite_gain_is_refused():
    with pytest.raises(ParameterError, match="sigmabar = nan is not finite"):
        NModeGains(sigmabar=float("nan"))


def test_design_needs_a_model_and_nmode_gains(model3):
    with pytest.raises(ParameterError, match="needs a HubBeamModel"):
        design_nmode_controlled_lagrangian("model", NModeGains())
    with pytest.raises(ParameterError, match=r"gains must be a microbeam\.control\.NModeGains"):
        design_nmode_controlled_lagrangian(model3, DEFAULT_GAINS)
    with pytest.raises(ParameterError, match="target_angle = inf must be finite"):
        design_nmode_controlled_lagrangian(model3, NModeGains(), target_angle=float("inf"))


def test_violated_certificate_names_the_condition(model3):
    with pytest.raises(
        GainConditionError, match=r"Delta = kappa beta - sigma \(sigma \+ beta\) rho > 0 fails"
    ):
        design_nmode_controlled_lagrangian(model3, NModeGains(1.0, 3.0, 0.5, 1.0, 1.0))
    with pytest.raises(GainConditionError, match="eps > 0 fails"):
        design_nmode_controlled_lagrangian(model3, NModeGains(epsbar=-1.0))


def test_singular_shaped_mass_is_refused(model3):
    with pytest.raises(ParameterError, match="M-hat is singular"):
        design_nmode_controlled_lagrangian(model3, NModeGains(kappabar=0.0), check=False)


def test_from_paper_needs_the_one_mode_model(model3):
    with pytest.raises(ParameterError, match="derived for the one-mode model"):
        NModeGains.from_paper(model3, DEFAULT_GAINS)


def test_check_nmode_gains_refuses_paper_gains(model3):
    with pytest.raises(ParameterError, match="for the one-mode design use check_gains"):
        check_nmode_gains(model3, DEFAULT_GAINS)
    with pytest.raises(ParameterError, match="check_nmode_gains needs a HubBeamModel"):
        check_nmode_gains(None, NModeGains())


def test_wrong_coordinates_are_refused(model3):
    ctrl = design_nmode_controlled_lagrangian(model3, NModeGains())
    with pytest.raises(ParameterError, match="q has 2 entries in its last axis"):
        ctrl.tau(np.zeros(2), np.zeros(2))


def test_feedback_law_refuses_a_misshaped_cubic():
    with pytest.raises(ParameterError, match=r"FeedbackLaw.kcubic has shape \(2, 2\)"):
        FeedbackLaw(
            kq=np.zeros(2), kv=np.zeros(2), q_ref=np.zeros(2), cm=np.zeros(2), kcubic=np.zeros((2, 2))
        )
    with pytest.raises(ParameterError, match=r"FeedbackLaw\.kcubic has non-finite entries"):
        FeedbackLaw(
            kq=np.zeros(2),
            kv=np.zeros(2),
            q_ref=np.zeros(2),
            cm=np.zeros(2),
            kcubic=np.full((2, 2, 2), np.nan),
        )


# ------------------------------------------------------------------------------------------------
# Theorem 2 of docs/nmode.md on the package's quartic: only A_ff = kappa I matches
# ------------------------------------------------------------------------------------------------
def _admissible_dimension(k: np.ndarray, slices: list[np.ndarray]) -> int:
    """Dimension of {A : A K and every A Q_tu symmetric} (kernel of the linear map on vec A)."""
    n = k.shape[0]
    rows = []
    for mat in [k, *slices]:
        op = np.zeros((n * n, n * n))
        for idx in range(n * n):
            a = np.zeros(n * n)
            a[idx] = 1.0
            am = a.reshape(n, n) @ mat
            op[:, idx] = (am - am.T).ravel() / max(np.max(np.abs(mat)), 1e-300)
        rows.append(op)
    s = np.linalg.svd(np.vstack(rows), compute_uv=False)
    return int(np.sum(s < 1e-10 * s[0]))


def test_only_kappa_identity_matches_the_dense_quartic(model8):
    k, q = model8.stiffness, model8.quartic
    slices = [q[:, :, t, u] for t in range(8) for u in range(t, 8)]
    assert _admissible_dimension(k, slices) == 1  # A_ff = kappa I
    assert _admissible_dimension(k, []) == 36  # Q = 0: N(N+1)/2
    ident = np.eye(8)
    assert all(np.allclose(ident @ s, (ident @ s).T) for s in slices)


def test_every_locked_mode_couples_to_the_hub(model8):
    """The PBH condition of Theorem 4.3: simple locked spectrum and m^T v_r != 0 (no undampable mode)."""
    import scipy.linalg

    lam, v = scipy.linalg.eigh(model8.stiffness, model8.mass_matrix[:-1, :-1])
    assert np.min(np.diff(lam)) > 1e-6 * lam[-1]
    m = coupling_constants(model8).m
    assert np.min(np.abs(m @ v) / np.linalg.norm(m)) > 1e-3
