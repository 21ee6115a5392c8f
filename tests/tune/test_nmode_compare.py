"""The 8-mode comparison of docs/nmode.md: one-mode design, N-mode design and LQR on the 8-mode plant."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.control import (
    DEFAULT_GAINS,
    NModeGains,
    TuneObjective,
    compare_designs,
    design_controlled_lagrangian,
    design_lqr,
    design_nmode_controlled_lagrangian,
)
from microbeam.control.nmode.compare import mode_table
from microbeam.control.tune import tune
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec

#: The tuned N-mode design of docs/nmode.md (plant form etabar 5.487, k_g -1.106, ksbar 23.49, dsbar 23.98).
G100 = NModeGains(1.0, 2.106, 7.593, 2.04689, 275.193)


@pytest.fixture(scope="module")
def comparison():
    model1 = HubBeamModel.from_device()
    model8 = HubBeamModel.from_device(spec=ModelSpec(8))
    designs = {
        "one-mode": design_controlled_lagrangian(model1, DEFAULT_GAINS),
        "nmode": design_nmode_controlled_lagrangian(model8, G100),
        "lqr": design_lqr(model8),
    }
    res = compare_designs(Plant.from_model(model8), designs, n_grid=41)
    return {r.name: r for r in res.rows}


def decays(row) -> dict[str, float]:
    return {m["label"]: m["decay_rate_1_s"] for m in row.modes if m["label"].startswith("mode")}


def test_one_mode_design_leaves_the_spilled_modes_barely_damped(comparison):
    row = comparison["one-mode"]
    assert row.margin_1_s == pytest.approx(0.4219, rel=1e-3)
    d = decays(row)
    assert d["mode 8"] == pytest.approx(0.4219, rel=1e-3) and d["mode 1"] == pytest.approx(2357.7, rel=1e-3)
    assert all(d[f"mode {r}"] > d[f"mode {r + 1}"] for r in range(1, 8))  # monotone: the higher, the worse
    assert row.critical_lower == pytest.approx(-0.0749, abs=5e-4) and row.critical_upper is None


def test_nmode_design_damps_every_mode_at_the_lqr_margin(comparison):
    row = comparison["nmode"]
    assert row.margin_1_s == pytest.approx(149.8, abs=0.5)
    d = decays(row)
    assert min(d.values()) == pytest.approx(row.margin_1_s)
    assert d["mode 3"] == pytest.approx(581.8, rel=2e-3) and d["mode 8"] == pytest.approx(149.8, abs=0.5)
    assert row.critical_lower is None and row.critical_upper is None  # stable for length changes of +-50 %
    assert row.max_feedback_gain == pytest.approx(100.0, rel=0.01)


def test_lqr_baseline(comparison):
    row = comparison["lqr"]
    assert row.margin_1_s == pytest.approx(149.90, abs=0.05)
    assert decays(row)["mode 1"] == pytest.approx(22974, rel=1e-3)
    assert row.critical_lower is None and row.critical_upper is None
    # LQR reaches the same margin with a feedback gain 44 times smaller and far less torque
    assert row.max_feedback_gain == pytest.approx(2.26, abs=0.01)
    assert row.peak_torque_N_m < 0.05 * comparison["nmode"].peak_torque_N_m


def test_mode_labels():
    ev = np.array([-1.0 + 10j, -1.0 - 10j, -2.0 + 1j, -2.0 - 1j, -5.0, -3.0 + 50j, -3.0 - 50j])
    rows = mode_table(ev, 2)
    assert [r["label"] for r in rows] == ["hub", "hub", "mode 1", "mode 2"]
    assert rows[-1]["decay_rate_1_s"] == 3.0 and rows[-1]["frequency_rad_s"] == 50.0


def test_nmode_tuning_beats_the_one_mode_design_on_a_three_mode_plant():
    res = tune(
        "length=-0.02:0.02",
        n_modes=3,
        design_modes=3,
        maxiter=12,
        restarts=1,
        popsize=6,
        objective=TuneObjective(max_feedback_gain=20.0),
        compare_defaults=True,
        confirm=False,
    )
    assert res.space.family == "nmode" and res.check.valid and res.feasible
    assert res.worst_case_decay_rate > 10 * res.defaults["worst_case_decay_rate_1_s"]
    assert res.to_dict()["gains"]["kappabar"] == 1.0


def test_compare_designs_refuses_bad_input():
    with pytest.raises(ParameterError, match=r"plant must be a microbeam\.Plant"):
        compare_designs(HubBeamModel.from_device(), {"x": None})
    with pytest.raises(ParameterError, match="designs is empty"):
        compare_designs(Plant.from_device(), {})
