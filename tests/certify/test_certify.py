"""Interval certificates of the linearised loop (microbeam.certify; docs/theory/proof.md)."""

from __future__ import annotations

import itertools

import flint
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from microbeam.certify import certify
from microbeam.certify.dual import Dual, variable
from microbeam.certify.loop import INTEGRAL_REL_ERROR, BoxLoop
from microbeam.certify.polynomials import bilinear, routh_column
from microbeam.closed_loop import linearize
from microbeam.control.gains import DEFAULT_GAINS
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.basis import basis
from microbeam.model.integrals import ModalIntegrals, modal_integrals
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant

CRIT = -0.0750013  # critical relative length change of DEFAULT_GAINS (tests/robustness/test_critical.py)


@pytest.fixture(scope="module")
def model():
    return HubBeamModel.from_device(TABLE1, 1)


@pytest.fixture(scope="module")
def ctrl(model):
    return design_controlled_lagrangian(model, DEFAULT_GAINS)


def _mid(a) -> np.ndarray:
    return np.array([[float(x.mid()) if hasattr(x, "mid") else float(x) for x in row] for row in a])


def test_routh_column_counts_roots_in_the_right_half_plane():
    rng = np.random.default_rng(0)
    for _ in range(200):
        roots = rng.normal(size=5) + 1j * rng.normal(size=5)
        roots = np.concatenate([roots[:2], roots[:2].conj(), [roots[4].real]])
        c = np.poly(roots).real[::-1]
        col = routh_column([flint.arb(x) for x in c])
        changes = sum((a > 0) != (b > 0) for a, b in itertools.pairwise(col))
        assert changes == int(np.sum(roots.real > 0))


def test_bilinear_map_takes_the_unit_disc_to_the_left_half_plane():
    z = np.array([0.5, -0.9, 0.3 + 0.8j, 0.3 - 0.8j])
    q = bilinear(list(np.poly(z).real[::-1]))
    s = np.roots(q[::-1])
    assert np.all(s.real < 0)
    np.testing.assert_allclose(np.sort_complex((1 + s) / (1 - s)), np.sort_complex(z), atol=1e-9)


def test_dual_encloses_value_and_derivative():
    x = variable(2.0, 0, (0.1,), (0.05,))  # 2 (1 + [0.05, 0.15])
    f = (x * x + 1.0) / x.sqrt()
    for d in np.linspace(0.05, 0.15, 11):
        p = 2.0 * (1 + d)
        assert f.value.contains(flint.arb((p * p + 1) / np.sqrt(p)))
        assert f.grad[0].contains(flint.arb(2.0 * (2 * p / np.sqrt(p) - 0.5 * (p * p + 1) * p**-1.5)))
    assert isinstance(f, Dual) and f.centre.rad() < 1e-12


def test_quadrature_error_is_inside_the_stated_bound():
    coarse = modal_integrals(2)
    fine = ModalIntegrals.from_basis(basis(2))
    for name in ("phi_phi", "xi_phi", "d2d2", "tip"):
        a, b = np.asarray(getattr(coarse, name)), np.asarray(getattr(fine, name))
        assert np.all(np.abs(a - b) <= INTEGRAL_REL_ERROR * np.abs(a) + 1e-13)


@pytest.mark.parametrize("n_modes", [1, 3])
def test_ball_matrix_contains_the_float_linearisation(model, ctrl, n_modes):
    plant = Plant.from_model(model, n_modes)
    loop = BoxLoop.build(plant, ctrl, ("length", "youngs_modulus"))
    a = loop.closed((0.1, -0.05), (0.0, 0.0))
    lin = linearize(plant.with_changes({"length": 0.1, "youngs_modulus": -0.05}), ctrl)
    ev_ball = np.sort_complex(np.linalg.eigvals(_mid(a)))
    ev = np.sort_complex(lin.eigenvalues * loop.time_unit)
    np.testing.assert_allclose(ev_ball, ev, rtol=1e-7, atol=1e-9)
    box = loop.closed((0.1, -0.05), (0.01, 0.01), derivatives=True)
    for d in ((0.09, -0.06), (0.11, -0.04), (0.1, -0.05)):
        pt = loop.closed(d, (0.0, 0.0))
        assert all(b.value.contains(p) for b, p in zip(box.ravel(), pt.ravel(), strict=True)
                   if isinstance(b, Dual))


def test_paper_plant_default_gains_proved(model, ctrl):
    c = certify(model, ctrl, "length=-0.07:0.5")
    assert c.verdict == "proved" and c.undecided_volume == 0.0 and c.counterexample is None
    assert all(b.verdict == "proved" for b in c.boxes)
    assert sum(b.hi[0] - b.lo[0] for b in c.boxes) == pytest.approx(0.57)


def test_length_below_the_critical_value_is_a_counterexample(model, ctrl):
    c = certify(model, ctrl, "length=-0.1:0.0")
    assert c.verdict == "counterexample"
    assert c.counterexample["length"] < -0.0750 and c.counterexample["max_real_s"] > 0


@pytest.mark.parametrize("margin", [5e-4])
def test_agrees_with_the_exact_critical_length(model, ctrl, margin):
    assert certify(model, ctrl, f"length={CRIT + margin}:0.2").verdict == "proved"
    c = certify(model, ctrl, f"length={CRIT - margin}:0.0")
    assert c.verdict == "counterexample" and CRIT - margin <= c.counterexample["length"] < CRIT


def test_undecided_when_the_depth_runs_out(model, ctrl):
    c = certify(model, ctrl, "length=-0.07:0.5", max_depth=1)
    assert c.verdict == "undecided" and 0 < c.undecided_volume <= 1
    assert c.to_dict()["verdict"] == "undecided"


def test_refuses_bad_options(model, ctrl):
    with pytest.raises(ParameterError, match="max_depth"):
        certify(model, ctrl, "length=0.1", max_depth=0)
    with pytest.raises(ParameterError, match="uncertainty"):
        certify(model, ctrl, 3.0)


@pytest.fixture(scope="module")
def proved_2d(model, ctrl):
    c = certify(model, ctrl, "length=-0.05:0.2,youngs_modulus=-0.1:0.1")
    assert c.verdict == "proved"
    return c


@settings(max_examples=25, deadline=None)
@given(st.data())
def test_no_proved_box_holds_an_unstable_sample(proved_2d, model, ctrl, data):
    box = proved_2d.boxes[data.draw(st.integers(0, len(proved_2d.boxes) - 1))]
    t = [data.draw(st.floats(0, 1)) for _ in box.lo]
    point = {n: a + s * (b - a) for n, a, b, s in zip(("length", "youngs_modulus"), box.lo, box.hi, t,
                                                       strict=True)}
    assert linearize(Plant.from_model(model).with_changes(point), ctrl).max_real < 0
