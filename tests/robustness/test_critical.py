"""Tests of the robustness core (microbeam.robustness): critical perturbations, eq. (34), eps/omega."""

from __future__ import annotations

import math

import numpy as np
import pytest

from microbeam.closed_loop import linearize
from microbeam.control import DEFAULT_GAINS, Gains, design_controlled_lagrangian, design_pd
from microbeam.errors import ParameterError
from microbeam.integrate.options import SolverOptions
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import PARAMETER_NAMES, TABLE1
from microbeam.model.spec import ModelSpec
from microbeam.robustness import (
    critical_perturbations,
    max_real_part,
    paper_condition,
    perturbed_plant,
    undamped_line_deltas,
    undamped_line_residual,
)
from microbeam.robustness.ranges import check_delta_range
from microbeam.simulate import initial_state, simulate


@pytest.fixture(scope="module")
def res(model, ctrl):
    return critical_perturbations(model, ctrl, "length")


# ------------------------------------------------------------------------------------------------
# The key finding: default gains, beam length
# ------------------------------------------------------------------------------------------------
def test_default_gains_critical_length_is_minus_0_075_hopf(res):
    assert res.nominal_stable
    assert res.lower is not None and res.upper is None
    assert res.lower.delta == pytest.approx(-0.0750, abs=5e-5)
    assert res.lower.crossing == "hopf"
    assert res.lower.frequency_rad_s == pytest.approx(1.232e5, rel=2e-3)
    # the paper (Figure 4): stable at l~ = -0.07, unstable below -0.08
    assert -0.08 < res.lower.delta < -0.07


def test_critical_delta_is_located_to_1e_6(model, ctrl, res):
    d = res.lower.delta
    inside = max_real_part(model, ctrl, "length", d + 1e-5)[0]
    outside = max_real_part(model, ctrl, "length", d - 1e-5)[0]
    assert inside < 0 < outside
    fine = critical_perturbations(model, ctrl, "length", delta_range=(-0.1, 0.05), n_grid=16, xtol=1e-10)
    assert abs(fine.lower.delta - d) < 1e-6


def test_crossing_kind_and_frequency_match_the_eigenvalues(model, ctrl, res):
    c = res.lower
    ev = linearize(perturbed_plant(model, "length", c.delta), ctrl).eigenvalues
    lead = ev[:2]  # the crossing pair
    assert np.all(np.abs(lead.real) < 1e-5 * np.abs(lead))  # on the imaginary axis
    assert lead[0] == pytest.approx(np.conj(lead[1]))  # a complex pair: Hopf, not divergence
    assert abs(lead[0].imag) == pytest.approx(c.frequency_rad_s, rel=1e-4)
    # every other eigenvalue is stable at the crossing
    assert np.all(ev[2:].real < 0)


def test_max_real_part_is_normalised_by_omega1(model, ctrl):
    r, ev = max_real_part(model, ctrl, "length", 0.0)
    assert r == pytest.approx(ev.real / model.omega1)
    assert ev == pytest.approx(linearize(model, ctrl).eigenvalues[0])


def test_max_real_part_of_an_array_of_deltas_is_the_scalar_one_per_delta(model, ctrl):
    deltas = np.array([-0.1, -0.075, -0.02, 0.0, 0.3])
    r, ev = max_real_part(model, ctrl, "length", deltas)
    assert r.shape == ev.shape == (5,)
    for d, r_i, ev_i in zip(deltas, r, ev, strict=True):
        r_s, ev_s = max_real_part(model, ctrl, "length", float(d))
        assert isinstance(r_s, float) and isinstance(ev_s, complex)
        assert r_i == pytest.approx(r_s, rel=1e-9, abs=1e-12)
        assert ev_i == pytest.approx(ev_s, rel=1e-9)
    assert r[0] > 0 > r[2]  # beyond and inside the critical length error -0.075


# ------------------------------------------------------------------------------------------------
# Every parameter
# ------------------------------------------------------------------------------------------------
# measured with critical_perturbations(model, ctrl, name) (default range (-0.5, 0.5), 201 points)
EXPECTED = {
    "length": ("lower", -0.07500),
    "width": ("lower", -0.49601),
    "thickness": (None, None),
    "youngs_modulus": ("upper", 0.39463),
    "density": ("lower", -0.18018),
    "hub_inertia": ("upper", 0.21977),
}


@pytest.mark.parametrize("name", list(EXPECTED))
def test_every_physical_parameter(model, ctrl, name):
    r = critical_perturbations(model, ctrl, name)
    assert r.param == name and r.nominal_stable
    side, value = EXPECTED[name]
    found = {"lower": r.lower, "upper": r.upper}
    for s, c in found.items():
        if s == side:
            assert c is not None and c.delta == pytest.approx(value, abs=2e-5)
            assert c.crossing == "hopf" and c.frequency_rad_s > 0
            inside = c.delta + (1e-5 if s == "lower" else -1e-5)
            outside = c.delta - (1e-5 if s == "lower" else -1e-5)
            assert max_real_part(model, ctrl, name, inside)[0] < 0
            assert max_real_part(model, ctrl, name, outside)[0] > 0
        else:
            assert c is None
    if side is None:  # thickness: stable over the whole range
        assert np.all(r.max_real < 0)


def test_length_scale_needs_a_nonzero_nominal(model, ctrl):
    with pytest.raises(ParameterError, match=r"'length_scale' is 0 on the nominal device.*nonzero nominal"):
        critical_perturbations(model, ctrl, "length_scale")
    m = HubBeamModel.from_device(TABLE1.replace(length_scale=1e-6), ModelSpec(1, "couple-stress"))
    c = design_controlled_lagrangian(m, DEFAULT_GAINS)
    r = critical_perturbations(m, c, "length_scale", n_grid=41)
    assert r.nominal_stable and r.lower is None
    assert r.upper is not None and r.upper.delta == pytest.approx(0.46506, abs=1e-4)


def test_unknown_parameter_lists_the_valid_names(model, ctrl):
    with pytest.raises(ParameterError, match="Unknown parameter 'lenght'") as info:
        critical_perturbations(model, ctrl, "lenght")
    for name in PARAMETER_NAMES:
        assert name in str(info.value)


def test_bad_range_is_refused(model, ctrl):
    with pytest.raises(ParameterError, match=r"-1 < lo < 0 < hi"):
        critical_perturbations(model, ctrl, "length", delta_range=(0.1, 0.5))


# ------------------------------------------------------------------------------------------------
# epsbar and omegabar do not move the boundary (the paper's claim after eq. 34)
# ------------------------------------------------------------------------------------------------
def _lower(model, gains, n_modes=None):
    c = design_controlled_lagrangian(model, gains)
    return critical_perturbations(model, c, "length", delta_range=(-0.2, 0.2), n_grid=41, xtol=1e-10,
                                  n_modes=n_modes).lower


def test_critical_length_does_not_depend_on_eps_and_omega(model):
    ref = _lower(model, DEFAULT_GAINS)
    for epsbar in (0.1, 1.0, 10.0):
        for omegabar in (0.02, 0.2, 2.0):
            c = _lower(model, DEFAULT_GAINS.replace(epsbar=epsbar, omegabar=omegabar))
            assert c.crossing == "hopf"
            assert abs(c.delta - ref.delta) < 1e-8, (epsbar, omegabar)
            assert c.frequency_rad_s == pytest.approx(ref.frequency_rad_s, rel=1e-5)
    # ... while abar does move it (so the comparison above can fail)
    assert abs(_lower(model, DEFAULT_GAINS.replace(abar=(1.0, 1.7, 1.0))).delta - ref.delta) > 0.1


def test_eps_omega_independence_also_on_a_three_mode_plant(model):
    deltas = [_lower(model, DEFAULT_GAINS.replace(epsbar=e, omegabar=w), n_modes=3).delta
              for e, w in ((0.1, 0.02), (10.0, 2.0))]
    assert abs(deltas[0] - deltas[1]) < 1e-8


def test_shaped_bundle_is_parallel_to_the_eps_direction(ctrl):
    # W-hat (eq. 12) is parallel to grad s = (-c, 1): the damping and the eps-term vanish together
    w = ctrl.w_hat
    assert abs(w[0] * 1.0 - w[1] * (-ctrl.c)) < 1e-12 * np.linalg.norm(w) * np.hypot(ctrl.c, 1)


@pytest.mark.parametrize(
    "gains", [DEFAULT_GAINS, Gains((1, 1.7, 1), 1, 0.2), Gains((1.2, 2.0, 1.1), 3, 0.05)]
)
def test_critical_delta_is_the_undamped_line_oscillation(model, gains):
    c = design_controlled_lagrangian(model, gains)
    r = critical_perturbations(model, c, "length", xtol=1e-10)
    roots = undamped_line_deltas(model, c, "length")
    assert min(abs(m.delta - r.lower.delta) for m in roots) < 1e-8
    m = min(roots, key=lambda m: abs(m.delta - r.lower.delta))
    assert m.frequency_rad_s == pytest.approx(r.lower.frequency_rad_s, rel=1e-6)
    assert undamped_line_residual(model, c, "length", 0.0).residual != 0.0


def test_undamped_line_refuses_other_controllers(model):
    with pytest.raises(ParameterError, match="ControlledLagrangian"):
        undamped_line_residual(model, design_pd(model), "length", 0.0)


# ------------------------------------------------------------------------------------------------
# Baseline: the hub PD (= CL with abar = (1, 1, 1)) is robust
# ------------------------------------------------------------------------------------------------
def test_pd_and_cl_with_unit_abar_are_robust_to_length(model):
    pd = design_pd(model, kpbar=1.0, kdbar=0.2)
    r_pd = critical_perturbations(model, pd, "length")
    assert r_pd.nominal_stable and r_pd.lower is None and r_pd.upper is None
    assert np.all(r_pd.max_real < 0)
    cl = design_controlled_lagrangian(model, Gains((1.0, 1.0, 1.0), 1.0, 0.2))
    r_cl = critical_perturbations(model, cl, "length")
    assert r_cl.lower is None and r_cl.upper is None
    np.testing.assert_allclose(r_cl.max_real, r_pd.max_real, rtol=1e-8, atol=1e-12)
    assert r_pd.paper_condition is None  # eq. (34) is only evaluated for the CL on one mode
    assert r_pd.agreement()["applicable"] is False


# ------------------------------------------------------------------------------------------------
# The paper's condition (eq. 34) against the eigenvalues
# ------------------------------------------------------------------------------------------------
def test_agreement_dict_default_gains(res):
    ag = res.agreement()
    assert set(ag) == {"applicable", "agree_stable", "agree_unstable", "paper_fails", "paper_fails_range",
                       "paper_fails_intervals", "paper_only_sufficient", "paper_only_sufficient_range",
                       "paper_only_sufficient_intervals"}
    np.testing.assert_allclose(ag["paper_fails_intervals"], [[-0.165, -0.08]], atol=1e-9)
    assert ag["agree_stable"] + ag["agree_unstable"] + ag["paper_fails"] + ag["paper_only_sufficient"] \
        == res.deltas.size
    # eq. (34) holds on [-0.165, 0.2]: it fails (holds, loop unstable) just beyond the critical delta ...
    assert ag["paper_fails_range"] == pytest.approx([-0.165, -0.08], abs=1e-9)
    # ... and is only sufficient (does not hold, loop stable) for large positive changes
    assert ag["paper_only_sufficient_range"] == pytest.approx([0.205, 0.5], abs=1e-9)
    d = res.to_dict()
    for key in ("param", "critical_lower", "critical_upper", "crossing_lower", "crossing_upper",
                "frequency_lower_rad_s", "frequency_upper_rad_s", "paper_condition"):
        assert key in d
    assert d["critical_upper"] is None and d["crossing_lower"] == "hopf"
    assert d["paper_condition"]["holds_everywhere"] is False


def test_paper_condition_holds_where_the_loop_is_unstable_for_abar2_1_7(model):
    c = design_controlled_lagrangian(model, Gains((1.0, 1.7, 1.0), 1.0, 0.2))
    r = critical_perturbations(model, c, "length")
    ag = r.agreement()
    assert ag["paper_fails_range"] == pytest.approx([-0.435, -0.19], abs=1e-9)
    assert ag["paper_only_sufficient"] == 0
    pc = paper_condition(model, c, "length", -0.3)
    assert pc.holds and pc.min_eig_mass > 0 and pc.min_eig_stiffness > 0
    assert max_real_part(model, c, "length", -0.3)[0] > 0
    assert pc.asymmetry > 0  # the perturbed loop is not Lagrangian


def test_paper_condition_depends_on_eps_although_the_boundary_does_not(model):
    """Eq. (34) contains the eps-term of U-hat (eq. 19): its verdict moves with epsbar."""
    out = {}
    for epsbar in (0.1, 10.0):
        c = design_controlled_lagrangian(model, DEFAULT_GAINS.replace(epsbar=epsbar))
        r = critical_perturbations(model, c, "length")
        out[epsbar] = (r.lower.delta, r.agreement(), r.deltas[r.paper_condition])
    assert abs(out[0.1][0] - out[10.0][0]) < 1e-7
    # small eps: eq. (34) is a (conservative) sufficient condition, holding on [-0.055, 0.06] only
    assert out[0.1][1]["paper_fails"] == 0
    assert [out[0.1][2].min(), out[0.1][2].max()] == pytest.approx([-0.055, 0.06], abs=1e-9)
    # large eps: it holds almost everywhere, also where the loop is unstable
    assert out[10.0][1]["paper_fails_range"] == pytest.approx([-0.41, -0.08], abs=1e-9)


def test_paper_condition_only_sees_the_stiffness_change(model, ctrl):
    """Eq. (34) here depends on the plant only through K1_p / K1 (its mass block stays PD).

    K1 is proportional to E and to L^-3, so the verdict for a length change delta equals the
    verdict for a Young's-modulus change (1 + delta)^-3 - 1; density and hub inertia leave K1
    unchanged, so eq. (34) holds over the whole range although the loop loses stability.
    """
    for d in (-0.3, -0.17, -0.16, 0.0, 0.19, 0.21, 0.4):
        e = (1 + d) ** -3 - 1
        assert paper_condition(model, ctrl, "length", d).holds == paper_condition(
            model, ctrl, "youngs_modulus", e).holds
    for name, side in (("density", "lower"), ("hub_inertia", "upper")):
        r = critical_perturbations(model, ctrl, name, n_grid=41)
        assert r.paper_condition.all()  # eq. (34): "robust" everywhere on [-0.5, 0.5] ...
        assert getattr(r, side) is not None  # ... but the loop is not
        assert r.agreement()["paper_fails"] > 0


# ------------------------------------------------------------------------------------------------
# Nonlinear confirmation (simulate just inside and just outside the boundary)
# ------------------------------------------------------------------------------------------------
def _envelope_ratio(model, ctrl, delta: float) -> float:
    plant = perturbed_plant(model, "length", delta)
    ds = simulate(plant, ctrl, initial_state(plant), 15e-3,
                  options=SolverOptions(method="dopri5"), n_save=3001)
    assert ds.attrs["status"] == "success"
    q = np.abs(ds["q_f"].values[:, 0])
    k = q.size // 10
    return float(q[-k:].max() / q[:k].max())


def test_nonlinear_response_decays_inside_and_grows_outside(model, ctrl, res):
    inside = _envelope_ratio(model, ctrl, res.lower.delta + 0.005)
    outside = _envelope_ratio(model, ctrl, res.lower.delta - 0.005)
    # linear rates at +-0.005 are about -+154 1/s: a factor e^(-+2.3) over 15 ms
    assert inside < 0.3
    assert outside > 3.0


def test_length_scale_of_a_theory_that_ignores_it_is_refused():
    model = HubBeamModel.from_device(TABLE1.replace(l0=1e-6), ModelSpec(theory="paper"))
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS)
    with pytest.raises(ParameterError, match=r"'l0' does not enter the 'paper' theory"):
        critical_perturbations(model, ctrl, "l0")


def test_nominal_model_must_be_the_design_model(ctrl):
    other = HubBeamModel.from_device(TABLE1.replace(length=450e-6))
    with pytest.raises(ParameterError, match="differs from the model the controller was designed on"):
        critical_perturbations(other, ctrl, "length")
    with pytest.raises(ParameterError, match=r"pass controller\.model as the nominal model"):
        max_real_part(other, ctrl, "length", 0.0)


def test_undamped_loop_is_marginal_and_gets_no_critical_search(model, ctrl):
    undamped = design_controlled_lagrangian(model, DEFAULT_GAINS.replace(omegabar=0.0))
    res = critical_perturbations(model, undamped, "length", n_grid=21)
    assert res.nominal == "marginal" and not res.nominal_stable
    assert res.lower is None and res.upper is None
    assert critical_perturbations(model, ctrl, "length", n_grid=21).nominal == "stable"


# ------------------------------------------------------------------------------------------------
# The one check of a range of relative changes (searches, maps, Monte Carlo, the CLI)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (((0.1, 0.5),), {}, r"delta_range = \(0.1, 0.5\) must satisfy -1 < lo < 0 < hi \(relative changes, "
                            r"p = p0 \(1 \+ delta\) > 0\); e.g. \(-0.5, 0.5\)"),
        (((-1.0, 0.5),), {}, r"delta_range = \(-1, 0.5\) must satisfy -1 < lo < 0 < hi"),
        (((-0.1, math.inf),), {}, r"delta_range = \(-0.1, inf\) must satisfy -1 < lo < 0 < hi"),
        (((0.2, 0.1),), {"around_zero": False, "name": "bounds"},
         r"bounds = \(0.2, 0.1\) must satisfy -1 < lo < hi"),
        (("wide",), {"example": "(-0.2, 0.2)"}, r"delta_range = 'wide' must be two numbers \(lo, hi\), "
                                                 r"e.g. \(-0.2, 0.2\)"),
    ],
)
def test_check_delta_range_messages(args, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        check_delta_range(*args, **kwargs)


def test_check_delta_range_accepts_valid_ranges():
    assert check_delta_range((-0.5, 0.5)) == (-0.5, 0.5)
    assert check_delta_range([0.1, 0.3], around_zero=False) == (0.1, 0.3)
    lo, hi = check_delta_range(np.array([-0.2, 0.1]))
    assert (lo, hi) == (-0.2, 0.1) and isinstance(lo, float)
