"""Hardware constraints and the honesty of the search (microbeam.control.tune.hardware)."""

from __future__ import annotations

import pytest

from microbeam.control import TuneObjective
from microbeam.control.margins import stability_margins
from microbeam.control.tune import tune
from microbeam.control.tune.hardware import certified_on, hardware_constraints, search_convergence
from microbeam.errors import ParameterError
from microbeam.implement.implementation import Implementation
from microbeam.implement.rates import min_sample_rate
from microbeam.model.plant import Plant


def test_search_convergence_says_best_found_at_the_limit():
    ok = search_convergence([-0.5, -0.5 + 1e-6, -0.5], [False, False, False])
    assert ok["converged"] and ok["optimality"].startswith("converged")
    # issue 20: restarts -0.416, -0.791, -0.773, all at the iteration limit
    bad = search_convergence([-0.416, -0.791, -0.773], [True, True, True])
    assert not bad["converged"] and bad["restarts_at_limit"] == 3
    assert bad["restart_spread"] == pytest.approx(0.375)
    assert bad["optimality"].startswith("best found, not a proven optimum")
    assert "3 of 3 restarts" in bad["optimality"] and "-0.416" in bad["optimality"]
    agree_but_limit = search_convergence([-0.5, -0.5], [True, False])
    assert not agree_but_limit["converged"] and "disagree" not in agree_but_limit["optimality"]


def test_hardware_constraints_on_the_default_gains(plant, ctrl):
    obj = TuneObjective(min_disk_margin=0.2, min_delay_margin=1e-6, max_sample_rate=5e5, delay_samples=1.0)
    c = hardware_constraints(obj, plant, ctrl)
    m = stability_margins(plant, ctrl)
    assert c["min_disk_margin"] == {"limit": 0.2, "value": m.disk_margin, "holds": False}
    assert c["min_delay_margin"]["value"] == m.delay_margin_s and c["min_delay_margin"]["holds"]
    rate = min_sample_rate(plant, ctrl, Implementation(rate_hz=5e5, delay_samples=1.0)).rate_hz
    assert c["max_sample_rate"]["value"] == pytest.approx(rate) and not c["max_sample_rate"]["holds"]
    assert hardware_constraints(TuneObjective(), plant, ctrl) == {}


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"min_disk_margin": 0.0}, "min_disk_margin = 0.0 must be a finite number > 0"),
        ({"min_delay_margin": -1e-6}, "min_delay_margin = -1e-06 must be a finite number > 0"),
        ({"max_sample_rate": float("nan")}, "max_sample_rate = nan must be a finite number > 0"),
        ({"delay_samples": -1.0}, "delay_samples = -1.0 must be a finite number >= 0"),
    ],
)
def test_bad_hardware_objectives(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        TuneObjective(**kwargs)


def test_certified_on_states_the_model(model):
    one = certified_on(Plant.from_model(model))
    assert one["n_modes"] == 1 and "one-mode model only" in one["note"]
    assert certified_on(Plant.from_model(model, 2))["note"] is None


def test_tune_reports_the_hardware_and_the_optimality():
    obj = TuneObjective(min_disk_margin=0.05, max_sample_rate=1e7)
    r = tune("length=-0.05:0.05", objective=obj, seed=0, maxiter=4, restarts=2, popsize=5, polish=False,
             confirm=False, compare_defaults=False)
    d = r.to_dict()
    assert {"min_disk_margin", "max_sample_rate"} <= set(r.constraints)
    assert r.feasible == (r.check.valid and all(c["holds"] for c in r.constraints.values()))
    assert d["converged"] is False and d["optimality"].startswith("best found, not a proven optimum")
    assert d["certified_on"]["n_modes"] == 1 and "one-mode" in d["certified_on"]["note"]
    assert d["search"]["restarts_at_limit"] == 2
