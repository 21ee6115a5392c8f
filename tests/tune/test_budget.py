"""Designs at an equal torque budget (microbeam.control.budget): the numbers of issue 20."""

from __future__ import annotations

import math

import pytest

from microbeam.control import design_lqr, parse_uncertainty
from microbeam.control.budget import compare_at_equal_budget, lqr_at_peak_torque
from microbeam.control.tune.scores import nominal_peak_torque
from microbeam.errors import ParameterError
from microbeam.model.plant import Plant


@pytest.fixture(scope="module")
def comparison():
    from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
    from microbeam.model.assembly import HubBeamModel

    model = HubBeamModel.from_device()
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS)
    return compare_at_equal_budget(
        Plant.from_model(model), {"cl_default": ctrl}, parse_uncertainty("length=-0.1:0.1")
    )


def test_lqr_meets_the_budget(plant, ctrl):
    budget = nominal_peak_torque(plant, ctrl, 1e-7, 3.0)
    lqr = lqr_at_peak_torque(plant, budget)
    assert nominal_peak_torque(plant, lqr, 1e-7, 3.0) == pytest.approx(budget, rel=1e-5)
    # a larger input weight pushes less: the budget is bracketed by its neighbours
    softer = design_lqr(plant.model, input_weight=2 * lqr.input_weight)
    assert nominal_peak_torque(plant, softer, 1e-7, 3.0) < budget


def test_issue_numbers_at_equal_peak_torque(comparison):
    cl, lqr = comparison.row("cl_default"), comparison.row("lqr")
    assert lqr.peak_torque_N_m == pytest.approx(cl.peak_torque_N_m, rel=1e-5)
    assert cl.peak_torque_N_m == pytest.approx(3.06e-11, rel=1e-2)
    # issue 20: LQR disk margin 1.28, delay margin 6.7 us, worst decay 17,711 1/s, 84 kHz; CL -763, 317 kHz
    assert lqr.margins.disk_margin == pytest.approx(1.28, abs=0.01)
    assert lqr.margins.delay_margin_s == pytest.approx(6.7e-6, rel=0.02)
    assert lqr.worst_case_decay_rate_1_s == pytest.approx(17_711, rel=0.01)
    assert cl.worst_case_decay_rate_1_s == pytest.approx(-763, rel=0.01)
    assert lqr.min_sample_rate_hz == pytest.approx(84e3, rel=0.01)
    assert cl.min_sample_rate_hz == pytest.approx(317e3, rel=0.01)
    v = comparison.verdicts()
    assert len(v) == 4 and all(s.startswith("lqr beats cl_default") for s in v)
    d = comparison.to_dict()
    assert d["reference"] == "cl_default" and [r["name"] for r in d["designs"]] == ["cl_default", "lqr"]
    assert d["plant"]["n_modes"] == 1 and math.isfinite(d["designs"][1]["margins"]["disk_margin"])


def test_bad_input(plant, ctrl):
    unc = parse_uncertainty("length=-0.1:0.1")
    with pytest.raises(ParameterError, match="must be finite and > 0"):
        lqr_at_peak_torque(plant, -1.0)
    with pytest.raises(ParameterError, match="no LQR input weight"):
        lqr_at_peak_torque(plant, 1e3)
    with pytest.raises(ParameterError, match="designs is empty"):
        compare_at_equal_budget(plant, {}, unc)
    with pytest.raises(ParameterError, match="reference 'x' is not one of"):
        compare_at_equal_budget(plant, {"cl": ctrl}, unc, reference="x")
    with pytest.raises(ParameterError, match="UncertaintySet"):
        compare_at_equal_budget(plant, {"cl": ctrl}, "length=-0.1:0.1")
