"""The high-fidelity plant from the command line (issue 11): model, simulate, robustness, reproduce."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel


def test_model_rotating_frequencies(run_json):
    rest = run_json("model", "--modes", "3")
    full = run_json("model", "--modes", "3", "--kinetics", "full", "--hub-rate", "3e4")
    conv = run_json("model", "--modes", "3", "--kinetics", "conventional", "--hub-rate", "3e4")
    locked = np.array(rest["frequencies_locked_rad_s"])
    w_full = np.array(full["frequencies_rotating_rad_s"])
    w_conv = np.array(conv["frequencies_rotating_rad_s"])
    assert full["kinetics"] == "full" and full["hub_rate_rad_s"] == 3e4
    assert np.all(np.diff(w_full) > 0)
    assert w_full[0] > locked[0]  # centrifugal stiffening wins over the in-plane softening
    assert w_conv[0] < locked[0]  # the conventional model only softens
    # in the plane of rotation the conventional model subtracts Omega^2 from omega^2 for every mode
    # of the locked beam (its M0 is the modal mass): check the first mode to 1e-6
    np.testing.assert_allclose(w_conv[0] ** 2, locked[0] ** 2 - 3e4**2, rtol=1e-6)
    still = run_json("model", "--modes", "3", "--kinetics", "full", "--hub-rate", "0")
    np.testing.assert_allclose(still["frequencies_rotating_rad_s"], locked, rtol=1e-12)


def test_model_hub_rate_not_finite(cli_error):
    cli_error(("model", "--hub-rate", "inf"), 2, "--hub-rate inf must be a finite hub rate [rad/s]")


def test_simulate_on_the_full_plant(run_json):
    s = run_json("simulate", "--kinetics", "full", "--nonlinearity", "inextensible", "--modes", "2",
                 "--t-end", "1e-3")
    assert (s["kinetics"], s["nonlinearity"]) == ("full", "inextensible")
    assert s["design_nonlinearity"] == "stretching"
    assert s["status"] == "success"
    paper = run_json("simulate", "--modes", "2", "--t-end", "1e-3")
    # small amplitudes: the kinetics barely matter, the cubic does (the paper's is 120x harder)
    np.testing.assert_allclose(s["q_f_final_m"], paper["q_f_final_m"], rtol=0.3)
    m = run_json("simulate", "--kinetics", "full", "--nonlinearity", "inextensible",
                 "--design-nonlinearity", "inextensible", "--t-end", "1e-4")
    assert m["design_nonlinearity"] == "inextensible"


def test_scenario_kinetics_apply_to_the_plant_only(run_json, write_file):
    cfg = write_file("""
        [model]
        kinetics = "full"
        nonlinearity = "inextensible"
    """)
    s = run_json("simulate", "--config", cfg, "--t-end", "1e-4")
    assert (s["kinetics"], s["nonlinearity"], s["design_nonlinearity"]) == ("full", "inextensible",
                                                                            "inextensible")
    d = run_json("design", "--config", cfg)  # the design model keeps eq. 2
    assert all(c["holds"] for c in d["conditions"])


def test_simulate_unknown_nonlinearity(cli_error):
    cli_error(("simulate", "--nonlinearity", "soft"), 2, "Unknown nonlinearity 'soft'")


def test_robustness_on_the_full_plant(run_json):
    r = run_json("robustness", "--param", "length", "--kinetics", "full", "--nonlinearity", "inextensible",
                 "--modes", "2")
    assert r["kinetics"] == "full"
    np.testing.assert_allclose(r["critical_lower"], -0.0749, atol=2e-4)
    one = run_json("robustness", "--param", "length", "--kinetics", "full")
    # about rest the linearisation does not depend on the kinetics: the paper's -0.0750 exactly
    np.testing.assert_allclose(one["critical_lower"], -0.0750013, atol=1e-6)
    assert one["paper_condition"]["applicable"]


def test_reproduce_passes_the_plant(run, tmp_path, monkeypatch):
    calls = []

    def fake(out, **kwargs):
        calls.append(kwargs)
        return {"claims": [], "elapsed_s": 0.0}

    monkeypatch.setattr("microbeam.paper.reproduce.reproduce", fake)
    monkeypatch.setattr("microbeam.paper.reproduce.main_summary_lines", lambda s: [])
    code, _, err = run("reproduce", "--out", tmp_path / "r", "--kinetics", "full", "--nonlinearity",
                       "inextensible", "--json")
    assert code == 0, err
    assert (calls[0]["kinetics"], calls[0]["nonlinearity"]) == ("full", "inextensible")


def test_reproduce_unknown_kinetics(cli_error, tmp_path):
    cli_error(("reproduce", "--out", tmp_path / "r", "--kinetics", "exact"), 2, "Unknown kinetics 'exact'")


def test_design_refuses_a_configuration_dependent_mass():
    model = HubBeamModel.from_device(n_modes=1, kinetics="full")
    with pytest.raises(ParameterError, match=r"derived for the paper's kinetic energy .* kinetics = 'full'"):
        design_controlled_lagrangian(model, DEFAULT_GAINS)
