"""N-mode gains files (``tune --design-modes K --gains-out``) on every command that takes gains.

Each command's numbers are compared with the library on the same controller:
``design_nmode_controlled_lagrangian`` on the 2-mode design model of the Table 1 device.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from microbeam.closed_loop import linearize
from microbeam.control.gains_file import NModeFileGains, nmode_gains_record, read_gains_file
from microbeam.control.nmode.gainset import NModeGains
from microbeam.control.nmode.law import design_nmode_controlled_lagrangian
from microbeam.errors import ConfigError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant

#: N-mode gains that satisfy the N-mode conditions (a short tune --design-modes 2 run found them).
GAINS = NModeGains(kappabar=1.0, sigmabar=19.94, betabar=19.39, epsbar=0.1868, omegabar=91.12)


@pytest.fixture
def nmode_file(tmp_path):
    path = tmp_path / "nmode.json"
    path.write_text(json.dumps(nmode_gains_record(GAINS, 2)), encoding="utf-8")
    return path


def _library(n_plant: int = 2):
    design = HubBeamModel.from_device(TABLE1, n_modes=2)
    ctrl = design_nmode_controlled_lagrangian(design, GAINS)
    return Plant.from_model(HubBeamModel.from_device(TABLE1, n_modes=n_plant)), ctrl


def _sorted(ev) -> np.ndarray:
    ev = np.asarray(ev)
    return ev[np.lexsort((ev.imag, ev.real))]


def test_the_file_round_trips_and_the_one_mode_file_is_unchanged(tmp_path, nmode_file):
    g = read_gains_file(nmode_file)
    assert isinstance(g, NModeFileGains) and g.design_modes == 2 and g.gains.to_dict() == GAINS.to_dict()
    one = tmp_path / "one.json"
    one.write_text(json.dumps({"abar": [1, 1.8, 1], "epsbar": 1, "omegabar": 0.2}), encoding="utf-8")
    p = read_gains_file(one)
    assert p.abar == (1.0, 1.8, 1.0) and p.epsbar == 1.0 and p.omegabar == 0.2


def test_design_prints_the_eigenvalues_of_the_library(run_json, nmode_file):
    d = run_json("design", "--gains-file", nmode_file)
    plant, ctrl = _library()
    got = np.array([complex(v["real"], v["imag"]) for v in d["closed_loop_eigenvalues"]])
    np.testing.assert_allclose(_sorted(got), _sorted(linearize(plant, ctrl).eigenvalues), rtol=1e-12)
    assert {c["name"] for c in d["conditions"]} and d["valid"] is True


def test_spillover_uses_the_nmode_law_on_plants_of_at_least_k_modes(run_json, nmode_file):
    d = run_json("spillover", "--max-modes", "3", "--no-simulate", "--gains-file", nmode_file)
    assert [c["n_modes"] for c in d["cases"]] == [2, 3]
    for case in d["cases"]:
        plant, ctrl = _library(case["n_modes"])
        expect = float(np.max(linearize(plant, ctrl).eigenvalues.real))
        assert case["max_real_rad_s"] == pytest.approx(expect, rel=1e-9)


def test_robustness_and_certify_take_the_nmode_law(run_json, nmode_file):
    from microbeam.certify import certify
    from microbeam.control.tune.uncertainty import parse_uncertainty
    from microbeam.robustness import critical_perturbations

    d = run_json("robustness", "--param", "length", "--modes", "2", "--grid", "21",
                 "--gains-file", nmode_file)
    plant, ctrl = _library()
    lib = critical_perturbations(ctrl.model, ctrl, "length", n_grid=21, plant=plant).to_dict()
    assert d["gains"] == GAINS.to_dict() and d["nominal_stable"] == lib["nominal_stable"] is True
    assert (d["critical_lower"], d["critical_upper"]) == (lib["critical_lower"], lib["critical_upper"])
    c = run_json("certify", "--uncertainty", "length=-0.01:0.01", "--modes", "2", "--gains-file", nmode_file)
    res = certify(plant, ctrl, parse_uncertainty("length=-0.01:0.01")).to_dict()
    assert c["verdict"] == res["verdict"] == "proved" and c["evaluations"] == res["evaluations"]


def test_simulate_runs_the_nmode_law(run_json, nmode_file):
    from microbeam.simulate import initial_state, simulate_arrays

    d = run_json("simulate", "--modes", "2", "--t-end", "2e-4", "--gains-file", nmode_file)
    plant, ctrl = _library()
    assert d["controller"] == "nmode-controlled-lagrangian"
    ds = simulate_arrays(plant, ctrl, initial_state(plant, q_f=1e-7), 2e-4)
    assert d["tau_peak_N_m"] == pytest.approx(float(np.max(np.abs(np.asarray(ds["tau"])))), rel=1e-9)
    assert d["q_f_final_m"] == pytest.approx(float(np.asarray(ds["q_f"])[-1, 0]), rel=1e-6)


def test_implement_finds_the_minimum_rate_of_the_nmode_law(run_json, nmode_file):
    from microbeam.implement import Implementation
    from microbeam.implement.rates import min_sample_rate

    d = run_json("implement", "--modes", "2", "--find-min-rate", "--gains-file", nmode_file)
    plant, ctrl = _library()
    lib = min_sample_rate(plant, ctrl, Implementation(1e6))
    assert np.isfinite(d["min_sample_rate_hz"]) and d["min_sample_rate_hz"] == pytest.approx(lib.rate_hz,
                                                                                             rel=1e-12)


def test_gains_violating_the_nmode_conditions_exit_3(run, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(nmode_gains_record(GAINS.replace(epsbar=-0.5), 2)), encoding="utf-8")
    code, _, err = run("simulate", "--modes", "2", "--gains-file", bad)
    assert code == 3 and "eps > 0" in err


@pytest.mark.parametrize(("argv", "fragment"), [
    (["simulate", "--modes", "1"], "needs a plant of at least 2 modes (--modes 2 or more)"),
    (["spillover", "--max-modes", "1"], "the plant has --max-modes 1"),
    (["simulate", "--modes", "2", "--eps", "1"], "--eps both give gains"),
    (["map", "--modes", "2"], "map (its axes are abar1..omegabar) takes the one-mode CL gains"),
    (["certify", "--attraction"], "--attraction takes the one-mode CL gains"),
])
def test_nmode_file_errors_are_one_line(cli_error, nmode_file, argv, fragment):
    cli_error([*argv, "--gains-file", nmode_file], 2, fragment)


@pytest.mark.parametrize(("change", "fragment"), [
    ({"family": "pid"}, "'family' = 'pid' must be 'paper'"),
    ({"abar": [1, 1, 1]}, "unknown key 'abar' in an N-mode gains file"),
    ({"sigmabar": [1.0, 2.0]}, "'sigmabar' = [1.0, 2.0] must be a number"),
    ({"design_modes": 1}, "'design_modes' = 1 must be an integer from 2 to 40"),
    ({"omegabar": None}, "lacks omegabar"),
    ({"family": None, "design_modes": None}, "without 'family': 'nmode' and 'design_modes': K"),
])
def test_bad_nmode_files_are_refused_before_work(tmp_path, change, fragment):
    record = {**nmode_gains_record(GAINS, 2), **change}
    record = {k: v for k, v in record.items() if v is not None}
    path = tmp_path / "g.json"
    path.write_text(json.dumps(record), encoding="utf-8")
    with pytest.raises(ConfigError) as exc:
        read_gains_file(path)
    assert fragment in str(exc.value) and "\n" not in str(exc.value)


def test_a_sweep_refuses_an_nmode_gains_file(tmp_path, nmode_file):
    from microbeam.control.gains_file import load_gains_file

    with pytest.raises(ConfigError, match="a sweep carries the one-mode law only"):
        load_gains_file(nmode_file)


def test_tune_writes_an_nmode_file_that_design_reads(run, run_json, tmp_path):
    path = tmp_path / "tuned.json"
    code, _, err = run("tune", "--uncertainty", "length=-0.02:0.02", "--modes", "2", "--design-modes", "2",
                       "--maxiter", "2", "--restarts", "1", "--no-proof", "--seed", "1", "--gains-out", path)
    assert code == 0, err
    record = json.loads(path.read_text(encoding="utf-8"))
    assert record["family"] == "nmode" and record["design_modes"] == 2
    g = read_gains_file(path)
    assert isinstance(g, NModeFileGains) and nmode_gains_record(g.gains, 2) == record
    d = run_json("design", "--gains-file", path)
    ctrl = design_nmode_controlled_lagrangian(HubBeamModel.from_device(TABLE1, n_modes=2), g.gains)
    got = np.array([complex(v["real"], v["imag"]) for v in d["closed_loop_eigenvalues"]])
    np.testing.assert_allclose(_sorted(got), _sorted(linearize(ctrl.model, ctrl).eigenvalues), rtol=1e-12)


def test_montecarlo_samples_the_nmode_loop(run_json, nmode_file):
    from microbeam.robustness import monte_carlo, parse_param_spec

    d = run_json("montecarlo", "--param", "length=uniform:-0.05:0.05", "--samples", "12", "--modes", "2",
                 "--gains-file", nmode_file)
    _, ctrl = _library()
    lib = monte_carlo(ctrl.model, ctrl, parse_param_spec(["length=uniform:-0.05:0.05"]), 12, 0,
                      n_modes=2).to_dict()
    assert d["gains"] == GAINS.to_dict() and d["n_stable"] == lib["n_stable"]
    assert d["worst"]["max_real_rad_s"] == pytest.approx(lib["worst"]["max_real_rad_s"], rel=1e-12)
