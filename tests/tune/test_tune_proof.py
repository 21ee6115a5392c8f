"""``tune`` proves its final design (microbeam.certify): agreement with certify, the budget, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from microbeam.certify import certify
from microbeam.control import DEFAULT_GAINS, TuneObjective, design_controlled_lagrangian, parse_uncertainty
from microbeam.control.tune import tune
from microbeam.control.tune.proof import combine_verdicts, proof_line, prove_design
from microbeam.errors import ParameterError
from microbeam.model.plant import Plant

#: The smallest search budget of the tune tests (test_tune.py, test_seeded_runs_are_identical).
SMALL = {"seed": 1, "maxiter": 3, "restarts": 1, "popsize": 4, "compare_defaults": False, "confirm": False}


@pytest.fixture(scope="module")
def sampled_tune():
    """A short tune with a sample-rate budget: the proof covers the continuous and the sampled loop."""
    obj = TuneObjective(max_sample_rate=2e6, delay_samples=0.5)
    return tune("length=-0.05:0.05", objective=obj, proof_boxes=64, **SMALL)


def test_tune_proof_agrees_with_certify_on_the_tuned_gains(sampled_tune):
    res = sampled_tune
    proof = json.loads(json.dumps(res.to_dict()))["proof"]
    args = (res.plant, res.controller, res.certified_set)
    direct = [certify(*args, max_boxes=64), certify(*args, sample_rate_hz=2e6, delay_s=0.25e-6, max_boxes=64)]
    assert [lp["loop"] for lp in proof["loops"]] == ["continuous", "sampled"]
    for lp, cert in zip(proof["loops"], direct, strict=True):
        assert lp["verdict"] == cert.verdict and lp["sub_boxes"] == cert.evaluations
        assert lp["undecided_volume"] == cert.undecided_volume and lp["counterexample"] == cert.counterexample
    assert proof["verdict"] == combine_verdicts([c.verdict for c in direct])
    sampled = proof["loops"][1]
    assert sampled["sample_rate_hz"] == 2e6 and sampled["delay_s"] == pytest.approx(0.25e-6)
    assert proof["model"]["n_modes"] == res.plant.n_modes == 1 and proof["model"]["linearised"] is True
    assert proof["model"]["set"] == res.certified_set.to_dict() and proof["max_boxes"] == 64
    assert proof["seconds"] >= sum(lp["seconds"] for lp in proof["loops"]) > 0


def test_no_proof_leaves_it_out():
    res = tune("length=-0.05:0.05", proof=False, **SMALL)
    assert res.proof is None and "proof" not in res.to_dict()


def test_a_spent_budget_is_undecided_never_proved(model):
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS)
    u = parse_uncertainty("length=-0.07:0.5")  # proved by certify in 47 sub-boxes (docs/theory/proof.md)
    short = prove_design(Plant.from_model(model), ctrl, u, TuneObjective(), max_boxes=4)
    assert short["verdict"] == "undecided"
    assert short["loops"][0]["sub_boxes"] == certify(model, ctrl, u, max_boxes=4).evaluations
    assert 0 < short["loops"][0]["undecided_volume"] <= 1 and short["loops"][0]["undecided_boxes"]
    assert "undecided (not proved)" in proof_line(short) and "budget 4 sub-boxes" in proof_line(short)
    full = prove_design(Plant.from_model(model), ctrl, u, TuneObjective())
    assert full["verdict"] == "proved" and full["loops"][0]["undecided_boxes"] == []


def test_a_counterexample_is_reported_with_its_point(model):
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS)
    p = prove_design(Plant.from_model(model), ctrl, parse_uncertainty("length=-0.1:0.0"), TuneObjective())
    assert p["verdict"] == "counterexample"
    assert p["loops"][0]["counterexample"]["length"] < -0.0750  # below the critical -0.0750013
    assert "REFUTED" in proof_line(p) and "length = " in proof_line(p)


def test_combine_verdicts():
    assert combine_verdicts(["proved", "proved"]) == "proved"
    assert combine_verdicts(["proved", "undecided"]) == "undecided"
    assert combine_verdicts(["undecided", "counterexample"]) == "counterexample"


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_bad_budget_is_refused_before_work(bad):
    with pytest.raises(ParameterError, match="proof_boxes"):
        tune("length=0.1", proof_boxes=bad)


def _tune(repo_root, *flags):
    proc = subprocess.run(
        [sys.executable, "-m", "microbeam", "tune", "--uncertainty", "length=-0.05:0.05", "--seed", "1",
         "--maxiter", "3", "--restarts", "1", *flags],
        capture_output=True, text=True, cwd=repo_root, timeout=300, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_cli_reports_the_proof_in_json_and_text(repo_root):
    out = json.loads(_tune(repo_root, "--proof-boxes", "32", "--json"))
    assert out["proof"]["verdict"] in ("proved", "counterexample", "undecided")
    assert out["proof"]["max_boxes"] == 32 and out["proof"]["model"]["loops"] == ["continuous"]
    text = " ".join(_tune(repo_root).split())
    assert "Proof: " in text and " for the 1-mode plant, linearised; continuous: " in text
    assert "proof" not in json.loads(_tune(repo_root, "--no-proof", "--json"))


def test_cli_refuses_a_bad_budget(cli_error):
    cli_error(["tune", "--uncertainty", "length=0.1", "--proof-boxes", "0"], 2, "--proof-boxes",
              "0 must be a whole number >= 1")
