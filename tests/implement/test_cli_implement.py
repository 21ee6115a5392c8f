"""The ``microbeam implement`` command: JSON keys, the three modes, files, and its one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import xarray as xr


def test_real_process(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "microbeam",
            "implement",
            "--fs",
            "2e6",
            "--delay-samples",
            "1",
            "--tau-max",
            "1e-10",
            "--t-end",
            "1e-3",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["stable"] is True and d["status"] == "success"
    assert d["spectral_radius"] == pytest.approx(0.9993483, abs=1e-7)
    assert d["min_sample_rate_hz"] == pytest.approx(967.53e3, rel=2e-4, abs=0)
    assert (
        d["sample_rate_hz"] == 2e6 and d["delay_s"] == 5e-7 and d["seed"] == 0 and d["tau_max_N_m"] == 1e-10
    )
    assert "rms_tip_deflection_m" not in d  # no noise given


def test_find_min_rate_prints_the_rate_alone(run_json):
    assert run_json("implement", "--find-min-rate", "--delay-samples", "1") == {
        "min_sample_rate_hz": pytest.approx(967.53e3, rel=2e-4, abs=0)
    }
    rate = run_json("implement", "--find-min-rate")["min_sample_rate_hz"]
    assert rate == pytest.approx(317.03e3, rel=2e-4, abs=0)


def test_noise_observer_and_files(run_json, tmp_path):
    nc, png = tmp_path / "run.nc", tmp_path / "run.png"
    d = run_json(
        "implement",
        "--fs",
        "2e6",
        "--delay",
        "5e-7",
        "--observer",
        "kalman",
        "--sensors",
        "hub,tip",
        "--noise",
        "default",
        "--t-end",
        "5e-4",
        "--out",
        nc,
        "--plot",
        png,
    )
    assert d["rms_tip_deflection_m"] == pytest.approx(5.148e-10, rel=1e-3, abs=0)
    assert d["rms_torque_N_m"] == pytest.approx(9.857e-14, rel=1e-3, abs=0)
    assert d["sensors"] == ["hub", "tip"] and d["observer"] == "kalman" and d["noise"]["tip"] == 1e-13
    assert png.stat().st_size > 0
    with xr.open_dataset(nc) as ds:
        assert ds.attrs["observer"] == "kalman" and ds.attrs["seed"] == 0 and "measurement" in ds


def test_map_writes_the_dataset_and_figure(run_json, tmp_path):
    nc, png = tmp_path / "map.nc", tmp_path / "map.png"
    d = run_json(
        "implement",
        "--map",
        "--fs",
        "2e5",
        "4e6",
        "5",
        "--delay-samples",
        "0",
        "1",
        "2",
        "--out",
        nc,
        "--plot",
        png,
    )
    assert d["min_sample_rate_hz"] == pytest.approx([317.03e3, 967.53e3], rel=2e-4, abs=0)
    with xr.open_dataset(nc) as ds:
        assert ds.spectral_radius.shape == (5, 2) and ds.attrs["delay_unit"] == "samples"
    assert png.stat().st_size > 0
    d = run_json("implement", "--map", "--delay", "0", "1e-6", "2", "--fs", "2e5", "4e6", "3")
    assert d["delay_unit"] == "s" and len(d["min_sample_rate_hz"]) == 2


def test_a_diverging_run_exits_4(run, one_line_error):
    code, out, err = run("implement", "--fs", "2e4", "--t-end", "2e-2", "--json")
    assert code == 4
    d = json.loads(out)
    assert d["stable"] is False and d["status"] == "diverged" and d["spectral_radius"] > 4
    one_line_error(err)
    assert "diverged" in err


def test_implement_reports_the_margins_of_the_sampled_loop(run_json):
    d = run_json("implement", "--fs", "2e6", "--delay-samples", "1", "--t-end", "1e-4")
    m = d["margins"]
    assert m["stable"] and m["computed_on"]["sample_rate_hz"] == 2e6 and m["computed_on"]["delay_s"] == 5e-7
    # the extra delay the loop tolerates: the continuous margin less the delay and the hold's T/2
    assert m["delay_margin_s"] == pytest.approx(d["delay_margin_s"] - 5e-7 - 2.5e-7, rel=0.01)
    assert 0 < m["disk_margin"] < 0.151  # sampling with a delay erodes the continuous disk margin


def test_a_saturated_run_is_not_converged_and_exits_4(run, one_line_error):
    # issue 20: a stable sampled loop whose torque sits on the limit grows its energy; never "success"
    code, out, err = run("implement", "--fs", "2e6", "--tau-max", "1e-13", "--t-end", "1e-3", "--json")
    assert code == 4
    d = json.loads(out)
    assert d["stable"] is True and d["status"] == "not_converged"
    assert d["saturated_fraction"] > 0.5 and d["energy_ratio"] > 1.0
    one_line_error(err)
    assert "not_converged" in err and "saturated" in err


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["implement"], "--fs is required"),
        (["implement", "--fs", "2e6", "7"], "unexpected values '7'"),
        (["implement", "--fs", "fast"], "--fs 'fast' is not a number"),
        (
            ["implement", "--fs", "2e6", "--delay", "1e-7", "--delay-samples", "1"],
            "--delay and --delay-samples",
        ),
        (["implement", "--map", "--fs", "1e5", "1e6"], "--map takes LO HI N after each of --fs"),
        (["implement", "--map", "--fs", "1e6", "1e5", "3"], "must be LO <= HI and a whole number N >= 1"),
        (["implement", "--map", "--delay", "0", "1e-6", "3"], "--map needs --fs LO HI N"),
        (["implement", "--find-min-rate", "--map", "--fs", "1e5", "1e6", "3"], "two modes"),
        (["implement", "--fs", "2e6", "--plot", "p.jpg"], "--plot 'p.jpg' has suffix '.jpg'"),
        (["implement", "--fs", "2e6", "--out", "r.zarr"], "--out 'r.zarr' has suffix '.zarr'"),
        (["implement", "--fs", "2e6", "--noise", "tip"], "noise spec item 'tip' is not KEY=VALUE"),
        (["implement", "--fs", "2e6", "--noise", "default"], "observer = 'none' reads the exact state"),
        (
            ["implement", "--fs", "2e6", "--observer", "kalman", "--sensors", "tip"],
            "needs the hub-angle sensor",
        ),
        (["implement", "--fs", "2e6", "--monte-carlo", "5"], "a Monte Carlo check needs noise"),
        (["implement", "--fs", "2e6", "--tau-max", "-1"], "tau_max = -1.0 must be finite and > 0"),
        (["implement", "--find-min-rate", "--out", "r.nc"], "is not written by --find-min-rate"),
        (["implement", "--map", "--fs", "1e5", "1e6", "3", "--monte-carlo", "5"], "not with --map"),
        (
            ["implement", "--fs", "2e6", "--observer", "luenberger", "--sensors", "hub,tip,root-strain"],
            "the 3 outputs have rank 2",
        ),
    ],
)
def test_errors_are_one_line(cli_error, args, fragment):
    cli_error(args, 2, fragment)


@pytest.mark.slow
def test_full_kinetics_runs_the_hybrid_loop_on_that_plant(run_json):
    """``implement --kinetics full --fs 2e6``: the command's hybrid run is the library's on that plant."""
    from microbeam.cli.common import scenario_model
    from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
    from microbeam.implement import Implementation, simulate_hybrid
    from microbeam.model.plant import Plant
    from microbeam.simulate import initial_state

    d = run_json("implement", "--kinetics", "full", "--fs", "2e6", "--t-end", "5e-4")
    assert d["status"] == "success" and d["stable"] is True
    plant = Plant.from_model(scenario_model(None, None, None, None, kinetics="full"))
    assert plant.model.kinetics == "full"
    ctrl = design_controlled_lagrangian(scenario_model(None, 1, None, None), DEFAULT_GAINS)
    res = simulate_hybrid(plant, ctrl, Implementation(2e6), initial_state(plant, q_f=1e-7), 5e-4)
    assert d["tau_peak_N_m"] == pytest.approx(res.to_dict()["tau_peak_N_m"], rel=1e-12, abs=0)
