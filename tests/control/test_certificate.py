"""Tests of the stability certificate (section 4: eqs. 21-26) and of the linearised closed loop."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from microbeam.control import (
    DEFAULT_GAINS,
    Gains,
    check_gains,
    design_controlled_lagrangian,
    shaped_hessian,
)
from microbeam.control.certificate import convex_interval
from microbeam.errors import GainConditionError, ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1
from microbeam.model.spec import ModelSpec
from microbeam.model.theories import with_length_scale
from microbeam.scaling import Scales

NAMES = ["eq22", "eq23", "eq24", "eq25", "eq26_eps", "eq26_a3", "eq26_det", "eq26_D"]

#: The ``paper`` theory with a large length scale: the l^2 part of the quartic energy of eq. (1)
#: is negative and wins, so the beam softens (K2 > 0 in eq. 4's sign convention).
SOFT = HubBeamModel.from_device(with_length_scale(TABLE1, "paper", 5e-4), ModelSpec(1, "paper"))


def paper_conditions(model: HubBeamModel, gains: Gains) -> dict[str, float]:
    """Left-hand sides of eqs. (22)-(26), written out from the paper."""
    si = gains.to_si(model)
    m = model.mass_matrix
    m11, m12 = m[0, 0], m[0, 1]
    a1, a2, a3, eps, k1 = si.a1, si.a2, si.a3, si.eps, model.K1
    d = a1 * m11 + a2 * m12
    det = a1 * a3 - a2**2
    return {
        "eq22": eps * k1 / (d * det),
        "eq23": eps * k1 * a3 / (d * det),
        "eq24": k1 / d + eps * (a2 * m11 + a3 * m12) ** 2 / d**2,
        "eq25": eps * k1 / d,
        "eq26_eps": eps,
        "eq26_a3": a3,
        "eq26_det": det,
        "eq26_D": d,
    }


def paper_hessian(model: HubBeamModel, gains: Gains, q_f: float = 0.0) -> np.ndarray:
    """Eq. (21) as printed (with the -3 K2 q_f^2 term of h1)."""
    si = gains.to_si(model)
    m = model.mass_matrix
    mff, mft = m[0, 0], m[0, 1]
    a1, a2, a3, eps = si.a1, si.a2, si.a3, si.eps
    d = a1 * mff + a2 * mft
    h1 = -3 * model.K2 * q_f**2 / d + model.K1 / d + eps * (a2 * mff + a3 * mft) ** 2 / d**2
    off = -eps * (a2 * mff + a3 * mft) / d
    det = a1 * a3 - a2**2
    return np.array([
        [h1, off, 0, 0],
        [off, eps, 0, 0],
        [0, 0, a3 / det, -a2 / det],
        [0, 0, -a2 / det, a1 / det],
    ])


def numerical_hessian(ctrl, x0: np.ndarray, step: float = 1e-4) -> np.ndarray:
    """Central-difference Hessian of ctrl.energy at x0 in the nondimensional state of ctrl.model."""
    s = Scales.from_model(ctrl.model).state

    def f(y):
        x = x0 + y * s
        return float(ctrl.energy(x[:2], x[2:]))

    h = np.zeros((4, 4))
    e = np.eye(4) * step
    for i in range(4):
        for j in range(4):
            h[i, j] = (f(e[i] + e[j]) - f(e[i] - e[j]) - f(-e[i] + e[j]) + f(-e[i] - e[j])) / (4 * step**2)
    return h


# ----------------------------------------------------------------------------------------
# check_gains
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "gains",
    [DEFAULT_GAINS, Gains(), Gains(abar=(2.0, 0.3, 0.7), epsbar=3.0), Gains(abar=(1.0, 2.5, 1.0)),
     Gains(epsbar=-1.0), Gains(abar=(1.0, 5.0, 10.0))],
)
def test_check_gains_lists_every_condition_with_value_margin_holds(gains, model):
    chk = check_gains(model, gains)
    assert [c.name for c in chk.conditions] == NAMES
    want = paper_conditions(model, gains)
    ref = paper_conditions(model, Gains())
    for c in chk.conditions:
        assert c.value == pytest.approx(want[c.name], rel=1e-9)
        assert c.margin == pytest.approx(want[c.name] / ref[c.name], rel=1e-9)
        assert c.holds is bool(want[c.name] > 0)
        assert c.equation == ("(26)" if c.name.startswith("eq26") else f"({c.name[2:]})")
        assert c.expression.endswith("> 0")
        assert c.hint
    assert chk.valid is all(v > 0 for v in want.values())
    assert [c.name for c in chk.violated] == [n for n in NAMES if want[n] <= 0]
    d = json.loads(json.dumps(chk.to_dict()))
    assert d["valid"] is chk.valid
    assert [c["name"] for c in d["conditions"]] == NAMES
    assert all(set(c) >= {"name", "value", "holds", "margin", "unit"} for c in d["conditions"])


def test_reference_design_has_unit_margins(model):
    chk = check_gains(model, Gains())
    np.testing.assert_allclose([c.margin for c in chk.conditions], 1.0, rtol=1e-12)


def test_eq22_to_25_reduce_to_eq26(model):
    """The paper's claim: with K1 > 0, eqs. (22)-(25) hold iff the four inequalities of (26) hold."""
    rng = np.random.default_rng(7)
    n_valid = 0
    for _ in range(300):
        g = Gains(abar=tuple(rng.uniform(-3, 6, 3)), epsbar=float(rng.uniform(-2, 5)))
        chk = check_gains(model, g)
        by = {c.name: c.holds for c in chk.conditions}
        eq26 = all(by[n] for n in NAMES[4:])
        assert all(by[n] for n in NAMES[:4]) == eq26
        n_valid += eq26
    assert 10 < n_valid < 290  # both outcomes sampled


@pytest.fixture(scope="module")
def ureg():
    import pint

    return pint.UnitRegistry()


@pytest.mark.parametrize("name", NAMES)
def test_condition_units_are_dimensionally_right(name, ureg, model):
    """The unit printed next to each value is the unit of its expression (checked with pint)."""
    u = ureg
    kg, m, N, rad = u.kg, u.m, u.N, u.rad
    m11, m12 = 1.0 * kg, 0.5 * kg * m
    a1, a2, a3 = 2.0 / kg, 1.0 / (kg * m), 3.0 / (kg * m**2)
    eps, k1 = 1.0 * N * m / rad**2, 1.0 * N / m
    d = a1 * m11 + a2 * m12
    det = a1 * a3 - a2**2
    expr = {
        "eq22": eps * k1 / (d * det),
        "eq23": eps * k1 * a3 / (d * det),
        "eq24": k1 / d + eps * (a2 * m11 + a3 * m12) ** 2 / d**2,
        "eq25": eps * k1 / d,
        "eq26_eps": eps,
        "eq26_a3": a3,
        "eq26_det": det,
        "eq26_D": d,
    }[name]
    c = {c.name: c for c in check_gains(model, DEFAULT_GAINS).conditions}[name]
    stated = 1.0 * u.dimensionless if c.unit == "-" else u.Quantity(1.0, c.unit.replace("^", "**"))
    assert expr.dimensionality == stated.dimensionality


def test_check_gains_refuses_bad_inputs(model):
    with pytest.raises(ParameterError, match="n_modes = 2"):
        check_gains(HubBeamModel.from_device(spec=ModelSpec(2)), DEFAULT_GAINS)
    with pytest.raises(ParameterError, match=r"microbeam\.Gains"):
        check_gains(model, (1, 1, 1))


def test_raise_if_invalid_names_every_violated_condition(model):
    chk = check_gains(model, Gains(abar=(1.0, 2.5, 1.0), epsbar=-1.0))
    names = {c.name for c in chk.violated}
    assert {"eq26_eps", "eq26_det"} <= names
    with pytest.raises(GainConditionError) as info:
        chk.raise_if_invalid()
    msg = str(info.value)
    for c in chk.violated:
        assert c.expression in msg
        assert f"{c.value:.4g}" in msg
    assert {c.name for c in info.value.violated} == names
    check_gains(model, DEFAULT_GAINS).raise_if_invalid()  # valid: no exception


# ----------------------------------------------------------------------------------------
# Hessian of eq. (21)
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("gains", [DEFAULT_GAINS, Gains(abar=(2.0, 0.3, 0.7), epsbar=3.0),
                                   Gains(abar=(1.0, 2.5, 1.0))])
def test_hessian_is_eq21_and_the_numerical_hessian_of_e_hat(gains, model, scales):
    chk = check_gains(model, gains)
    h = chk.hessian
    assert h.shape == (4, 4)
    t = np.diag(scales.state)  # SI Hessian -> Hessian in nondimensional state (same energy unit)
    ref = paper_hessian(model, gains)
    np.testing.assert_allclose(t @ h @ t, t @ ref @ t, rtol=1e-9, atol=1e-12 * np.abs(t @ ref @ t).max())
    ctrl = design_controlled_lagrangian(model, gains, check=False, target_angle=1e-3)
    num = numerical_hessian(ctrl, np.array([0.0, 1e-3, 0.0, 0.0]))
    hn = t @ h @ t
    np.testing.assert_allclose(num, hn, rtol=1e-6, atol=1e-7 * np.abs(hn).max())
    np.testing.assert_allclose(np.sort(chk.hessian_eigenvalues), chk.hessian_eigenvalues)
    # eigenvalues of the mixed-unit SI matrix: those of its two blocks, each to full relative accuracy
    blocks = np.sort(np.concatenate([np.linalg.eigvalsh(ref[:2, :2]), np.linalg.eigvalsh(ref[2:, 2:])]))
    np.testing.assert_allclose(chk.hessian_eigenvalues, blocks, rtol=1e-6)
    # the scaled eigenvalues are those of T H T with T = diag(state / sqrt(E0)): same inertia
    ts = t / math.sqrt(scales.energy)
    np.testing.assert_allclose(chk.hessian_eigenvalues_scaled, np.linalg.eigvalsh(ts @ ref @ ts), rtol=1e-8)
    assert np.sum(chk.hessian_eigenvalues_scaled < 0) == np.sum(chk.hessian_eigenvalues < 0)
    assert bool(np.all(chk.hessian_eigenvalues > 0)) is chk.valid


def test_hessian_away_from_equilibrium_keeps_cubic_term(model, scales, ctrl):
    q_f = 0.5 * scales.length
    h = shaped_hessian(model, DEFAULT_GAINS, q_f=q_f)
    ref = paper_hessian(model, DEFAULT_GAINS, q_f=q_f)
    np.testing.assert_allclose(h, ref, rtol=1e-9, atol=0)
    t = np.diag(scales.state)
    num = numerical_hessian(ctrl, np.array([q_f, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(num, t @ h @ t, rtol=1e-6, atol=1e-7 * np.abs(t @ h @ t).max())
    # a hardening beam stiffens: h1 grows with |q_f|
    assert h[0, 0] > shaped_hessian(model, DEFAULT_GAINS)[0, 0]


def test_scaled_hessian_eigenvalues_are_order_one(model):
    ev = check_gains(model, DEFAULT_GAINS).hessian_eigenvalues_scaled
    assert np.all(ev > 1e-2) and np.all(ev < 1e2)


# ----------------------------------------------------------------------------------------
# Convexity interval of U-hat
# ----------------------------------------------------------------------------------------


def test_hardening_table1_beam_is_convex_everywhere(model):
    assert model.K2 < 0
    assert check_gains(model, DEFAULT_GAINS).convex_interval == (-math.inf, math.inf)
    d = check_gains(model, DEFAULT_GAINS).to_dict()
    assert d["convex_interval_m"] == ["-inf", "inf"]


def test_softening_beam_has_finite_symmetric_interval():
    assert SOFT.K1 > 0
    assert SOFT.K2 > 0, "the `paper` theory with l = 500 um should soften the first mode"
    gains = Gains(abar=(1.0, 1.5, 1.0))
    chk = check_gains(SOFT, gains)
    assert chk.valid
    lo, hi = chk.convex_interval
    r = math.sqrt(SOFT.K1 / (3 * SOFT.K2))
    assert hi == pytest.approx(r, rel=1e-12)
    assert lo == -hi
    # the potential block of eq. (21) is positive definite inside, indefinite just outside
    for sign in (1, -1):
        inside = np.linalg.eigvalsh(shaped_hessian(SOFT, gains, q_f=sign * r * (1 - 1e-6))[:2, :2])
        outside = np.linalg.eigvalsh(shaped_hessian(SOFT, gains, q_f=sign * r * (1 + 1e-6))[:2, :2])
        assert np.all(inside > 0)
        assert np.any(outside < 0)
    assert json.loads(json.dumps(chk.to_dict()))["convex_interval_m"] == pytest.approx([-r, r])


def test_convex_interval_empty_when_not_convex_at_equilibrium(model):
    assert convex_interval(model, Gains(epsbar=-1.0)) == (0.0, 0.0)
    assert convex_interval(model, Gains(abar=(1.0, 5.0, 10.0))) == (0.0, 0.0)  # D < 0
