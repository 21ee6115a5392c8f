"""Tests of the robustness commands of the CLI (microbeam robustness / montecarlo / spillover)."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.model.params import PARAMETER_NAMES

FAST = ["--range", "-0.2", "0.2", "--grid", "41"]


# ------------------------------------------------------------------------------------------------
# microbeam robustness
# ------------------------------------------------------------------------------------------------
def test_robustness_json_keys_and_values(run_json):
    d = run_json("robustness", "--param", "length", *FAST)
    assert d["param"] == "length"
    assert d["critical_lower"] == pytest.approx(-0.0750, abs=5e-5)
    assert d["critical_upper"] is None and d["crossing_upper"] is None
    assert d["frequency_upper_rad_s"] is None
    assert d["crossing_lower"] == "hopf"
    assert d["frequency_lower_rad_s"] == pytest.approx(1.232e5, rel=2e-3)
    pc = d["paper_condition"]
    assert pc["applicable"] is True and pc["holds_everywhere"] is False
    assert pc["paper_fails_range"] == pytest.approx([-0.16, -0.08], abs=1e-9)
    assert d["n_modes_plant"] == 1 and d["delta_range"] == [-0.2, 0.2]
    assert d["gains"] == {"abar": [1.0, 1.9136, 1.0], "epsbar": 1.0, "omegabar": 0.2}
    assert d["undamped_line_deltas"][0]["delta"] == pytest.approx(d["critical_lower"], abs=1e-6)
    assert len(d["deltas"]) == len(d["max_real_over_omega1"]) == 41


def test_robustness_gains_flags_change_the_result(run_json):
    d = run_json("robustness", "--param", "length", "--a", "1", "1.7", "1", "--eps", "3",
                 "--omega", "0.05")
    assert d["critical_lower"] == pytest.approx(-0.18775, abs=1e-4)
    assert d["gains"] == {"abar": [1.0, 1.7, 1.0], "epsbar": 3.0, "omegabar": 0.05}
    # eq. (34) depends on epsbar (the eigenvalue boundary does not): it holds on the whole range
    assert d["paper_condition"]["paper_fails_range"] == pytest.approx([-0.5, -0.19], abs=1e-9)


def test_robustness_table(run):
    code, out, err = run("robustness", "--param", "length", *FAST)
    assert code == 0, err
    assert "-0.075001" in out and "hopf" in out and "none in range" in out
    assert "frequency [rad/s]" in out
    assert "Paper's condition eq. (34)" in out and "fails" in out


def test_robustness_multi_mode_plant(run_json):
    d = run_json("robustness", "--param", "length", "--modes", "3", *FAST)
    assert d["n_modes_plant"] == 3
    assert d["critical_lower"] == pytest.approx(-0.07490, abs=2e-5)
    assert d["paper_condition"]["applicable"] is False and d["paper_condition_grid"] is None


def test_robustness_modes_from_config(run_json, write_file):
    cfg = write_file('[device]\nlength = "500 um"\n[model]\nmodes = 2\n', "s.toml")
    d = run_json("robustness", "--param", "length", "--config", str(cfg), *FAST)
    assert d["n_modes_plant"] == 2


@pytest.mark.parametrize(("suffix", "magic"), [(".png", b"\x89PNG"), (".pdf", b"%PDF")])
def test_robustness_plot(run, tmp_path, suffix, magic):
    out = tmp_path / f"r{suffix}"
    code, text, err = run("robustness", "--param", "length", *FAST, "--plot", str(out))
    assert code == 0, err
    assert out.read_bytes()[:4] == magic and "Plot written" in text


def test_robustness_unknown_parameter_lists_valid_names(cli_error):
    err = cli_error(["robustness", "--param", "lenght"], 2, "Unknown parameter 'lenght'")
    for name in PARAMETER_NAMES:
        assert name in err


def test_robustness_zero_nominal_parameter(cli_error):
    cli_error(["robustness", "--param", "length_scale"], 2,
                 "'length_scale' is 0 on the nominal device", "nonzero nominal value")


def test_robustness_bad_range(cli_error):
    cli_error(["robustness", "--param", "length", "--range", "0.1", "0.2"], 2,
                 "--range 0.1 0.2 must satisfy -1 < LO < 0 < HI")


def test_robustness_bad_plot_suffix(cli_error, tmp_path):
    cli_error(["robustness", "--param", "length", "--plot", str(tmp_path / "r.txt")], 2,
                 "has suffix '.txt'; use one of .png, .pdf, .svg")


def test_robustness_unwritable_plot(cli_error, tmp_path):
    """A --plot below a file cannot be created: refused before the analysis (missing directories
    are created, tests/cli/test_cli_hardening.py)."""
    (tmp_path / "f").write_text("x")
    cli_error(["robustness", "--param", "length", *FAST, "--plot", str(tmp_path / "f" / "r.png")], 2,
              "is a file, not a directory")


def test_robustness_invalid_gains_exit_3(cli_error):
    cli_error(["robustness", "--param", "length", "--a", "1", "3", "1"], 3,
                 "invalid gains", "a1 a3 - a2^2 > 0")


def test_robustness_missing_param_flag(cli_error):
    cli_error(["robustness"], 2, "Missing option '--param'")


def test_robustness_bad_grid(cli_error):
    cli_error(["robustness", "--param", "length", "--grid", "3"], 2, "n_grid = 3 must be >= 5")


def test_robustness_bad_modes(cli_error):
    cli_error(["robustness", "--param", "length", "--modes", "0"], 2,
              "'--modes': 0 must be a whole number >= 1")


# ------------------------------------------------------------------------------------------------
# microbeam montecarlo
# ------------------------------------------------------------------------------------------------
MC = ["montecarlo", "--param", "length=uniform:-0.1:0.1", "--param", "density=truncnormal:0.05:-0.1:0.1",
      "--samples", "400", "--seed", "3"]


def test_montecarlo_json_and_reproducible(run_json):
    a = run_json(*MC)
    b = run_json(*MC)
    assert a == b
    assert a["n_samples"] == 400 and a["seed"] == 3 and a["interval"] == "wilson"
    assert a["spec"] == {"length": "uniform:-0.1:0.1", "density": "truncnormal:0:0.05:-0.1:0.1"}
    assert 0.0 < a["probability_stable"] < 1.0
    assert a["ci"][0] < a["probability_stable"] < a["ci"][1]
    c = run_json(*MC[:-1], "4")
    assert c["probability_stable"] != a["probability_stable"] or c["worst"] != a["worst"]


def test_montecarlo_clopper_pearson(run_json):
    d = run_json("montecarlo", "--param", "length=uniform:-0.05:0.05", "--samples", "100",
                 "--interval", "clopper-pearson")
    assert d["probability_stable"] == 1.0 and d["ci"][1] == 1.0
    assert d["ci"][0] == pytest.approx(0.025 ** (1 / 100))


def test_montecarlo_table(run):
    code, out, err = run(*MC)
    assert code == 0, err
    assert "P(stable)" in out and "wilson interval" in out and "uniform:-0.1:0.1" in out
    assert "Worst sample" in out


def test_montecarlo_help_documents_the_syntax(run):
    code, out, _ = run("montecarlo", "--help")
    assert code == 0
    for s in ("uniform:LO:HI", "normal:SD", "truncnormal:SD:LO:HI", "NAME=DIST"):
        assert s in out


def test_montecarlo_unknown_parameter(cli_error):
    err = cli_error(["montecarlo", "--param", "lenght=uniform:-0.1:0.1"], 2,
                       "Unknown parameter 'lenght'")
    for name in PARAMETER_NAMES:
        assert name in err


def test_montecarlo_bad_distribution(cli_error):
    cli_error(["montecarlo", "--param", "length=uniform:0.1"], 2,
                 "Distribution 'uniform:0.1' is not understood; the syntax is uniform:LO:HI")


def test_montecarlo_missing_equals(cli_error):
    cli_error(["montecarlo", "--param", "length"], 2, "must be NAME=DIST")


def test_montecarlo_bad_bounds(cli_error):
    cli_error(["montecarlo", "--param", "length=uniform:-2:0.1"], 2, "must satisfy -1 < lo < hi")


def test_montecarlo_bad_samples(cli_error):
    cli_error(["montecarlo", "--param", "length=normal:0.01", "--samples", "0"], 2,
                 "'--samples': 0 must be a whole number >= 1")


def test_montecarlo_bad_interval(cli_error):
    cli_error(["montecarlo", "--param", "length=normal:0.01", "--interval", "exact"], 2,
                 "interval = 'exact' is unknown")


def test_montecarlo_missing_param_flag(cli_error):
    cli_error(["montecarlo"], 2, "Missing option '--param'")


# ------------------------------------------------------------------------------------------------
# microbeam spillover
# ------------------------------------------------------------------------------------------------
def test_spillover_json(run_json):
    d = run_json("spillover", "--max-modes", "3", "--no-simulate", "--range", "-0.2", "0.2")
    assert [c["n_modes"] for c in d["cases"]] == [1, 2, 3]
    assert all(c["nominal_stable"] for c in d["cases"])
    assert d["cases"][0]["critical_lower"] == pytest.approx(-0.0750, abs=5e-5)
    assert d["cases"][2]["margin_rad_s"] == pytest.approx(34.25, rel=1e-3)
    assert d["worst_n_modes"] == 3 and d["worst_response"] is None


def test_spillover_table_with_simulation(run):
    code, out, err = run("spillover", "--max-modes", "2", "--t-end", "5e-4", "--param", "density")
    assert code == 0, err
    assert "margin" in out and "[rad/s]" in out and "Worst case (smallest margin): N = 2" in out
    assert "status success" in out


def test_spillover_unknown_parameter(cli_error):
    err = cli_error(["spillover", "--param", "foo"], 2, "Unknown parameter 'foo'")
    assert "hub_inertia" in err


def test_spillover_bad_max_modes(cli_error):
    cli_error(["spillover", "--max-modes", "0"], 2, "'--max-modes': 0 must be a whole number >= 1")


def test_spillover_bad_t_end(cli_error):
    cli_error(["spillover", "--max-modes", "1", "--t-end", "-1"], 2,
                 "--t-end -1 must be a finite horizon > 0")


def test_map_writes_dataset_and_figure(run_json, tmp_path):
    import xarray as xr

    nc, png = tmp_path / "map.nc", tmp_path / "map.png"
    d = run_json("map", "--x", "1.7", "1.9", "2", "--y", "0.8", "1.0", "2", "--grid", "41",
                 "--out", str(nc), "--plot", str(png))
    assert d["axes"] == ["abar2", "abar3"] and d["param"] == "length"
    crit = np.array([[np.nan if v is None else v for v in row] for row in d["critical_lower"]], dtype=float)
    assert crit.shape == (2, 2)
    # abar2 = 1.9, abar3 = 1.0 is next to the default gains: critical about -0.083
    assert crit[1, 1] == pytest.approx(-0.0829, abs=5e-4)
    ds = xr.open_dataset(nc)
    np.testing.assert_allclose(ds.critical_lower.values, crit, equal_nan=True)
    ds.close()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_map_unknown_axis_exits_2(cli_error):
    cli_error(["map", "--axes", "abar2", "kp", "--x", "1", "2", "2", "--y", "1", "2", "2"], 2,
              "Unknown gain axis 'kp'")
