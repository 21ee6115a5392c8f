"""Issue 10: Monte Carlo verdicts confirmed by nonlinear simulation (batched engine); disagreements."""

from __future__ import annotations

import json

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.model.plant import Plant
from microbeam.robustness import Uniform, monte_carlo
from microbeam.robustness.confirm import choose_samples, confirm_nonlinear

SPEC = {"length": Uniform(-0.12, 0.05)}


@pytest.fixture(scope="module")
def mc(model, ctrl):
    return monte_carlo(model, ctrl, SPEC, 300, 2, confirm="all", confirm_periods=40)


def test_every_sample_is_simulated_and_the_verdicts_agree(mc):
    nl = mc.nonlinear
    assert nl is not None and not nl.stratified
    np.testing.assert_array_equal(nl.indices, np.arange(300))
    np.testing.assert_array_equal(nl.linear_stable, mc.stable)
    d = mc.to_dict()["nonlinear"]
    assert d["n_simulated"] == 300 and d["n_agree"] + d["n_disagree"] == 300
    assert d["n_disagree_decisive"] == 0  # at q_f = 1e-7 m the linear verdict is the nonlinear one
    for x in d["disagreements"]:  # any disagreement sits at the boundary
        assert not x["decisive"] and abs(x["max_real_rad_s"]) * 40 * 2 * np.pi / 8.25e4 < 1.0
    assert 0 < d["n_nonlinear_stable"] < 300  # both verdicts occur over this range
    # the unstable tail grows in the nonlinear runs, the stable bulk decays
    assert np.all(nl.envelope_ratio[mc.max_real[nl.indices] > 500] > 1)
    assert np.all(nl.envelope_ratio[mc.max_real[nl.indices] < -500] < 1)


def test_a_stratified_subset_covers_the_margin(model, ctrl, mc):
    sub = monte_carlo(model, ctrl, SPEC, 300, 2, confirm=15, confirm_periods=40)
    nl = sub.nonlinear
    assert nl.stratified and nl.indices.size == 15 and np.unique(nl.indices).size == 15
    margin = np.sort(sub.max_real)
    chosen = sub.max_real[nl.indices]
    assert chosen.min() <= margin[20] and chosen.max() >= margin[-21]  # lowest and highest strata
    # the same seed, the same subset; and the verdicts of the subset are those of the full run
    again = monte_carlo(model, ctrl, SPEC, 300, 2, confirm=15, confirm_periods=40).nonlinear
    np.testing.assert_array_equal(again.indices, nl.indices)
    np.testing.assert_array_equal(nl.nonlinear_stable, mc.nonlinear.nonlinear_stable[nl.indices])


def test_choose_samples_strata():
    mr = np.arange(100.0)[::-1]
    idx = choose_samples(mr, 10, 0)
    assert idx.size == 10
    assert sorted(np.floor(mr[idx] / 10).astype(int)) == list(range(10))  # one per decile
    np.testing.assert_array_equal(choose_samples(mr, None, 0), np.arange(100))
    np.testing.assert_array_equal(choose_samples(mr, 500, 0), np.arange(100))
    with pytest.raises(ParameterError, match="positive number of samples"):
        choose_samples(mr, 0, 0)


def test_a_disagreement_is_reported(model, ctrl, mc):
    """From 20 thicknesses the nonlinear runs leave the bound although the loops are linearly stable."""
    nominal = Plant.from_model(model)
    idx = np.flatnonzero(mc.stable)[:5]
    chk = confirm_nonlinear(nominal, ctrl, mc.names, mc.samples, mc.max_real, idx, periods=5, q_f0=6e-5)
    assert chk.linear_stable.all() and not chk.nonlinear_stable.any()
    assert all(s.diverged for s in chk.status) and chk.to_dict()["disagreements"][0]["status"] == "diverged"
    d = chk.to_dict()
    assert d["n_disagree"] == 5 and [x["sample"] for x in d["disagreements"]] == idx.tolist()


def test_bad_confirm_values(model, ctrl):
    for bad in (0, -3, "some", 2.5, True):
        with pytest.raises(ParameterError, match="confirm"):
            monte_carlo(model, ctrl, SPEC, 20, 0, confirm=bad)


def test_cli_confirm(run, cli_error):
    code, out, err = run("montecarlo", "--param", "length=uniform:-0.12:0.05", "--samples", "100",
                         "--confirm", "10", "--json")
    assert code == 0, err
    nl = json.loads(out)["nonlinear"]
    assert nl["n_simulated"] == 10 and nl["stratified"] is True
    code, out, err = run("montecarlo", "--param", "length=uniform:-0.12:0.05", "--samples", "100",
                         "--confirm", "all")
    assert code == 0, err
    assert "Nonlinear confirmation (100 samples, 50 periods" in " ".join(out.split())
    cli_error(["montecarlo", "--param", "length=uniform:-0.1:0.1", "--confirm", "0"], 2, "--confirm '0'")
    cli_error(["montecarlo", "--param", "length=uniform:-0.1:0.1", "--confirm", "half"], 2, "'all'")
