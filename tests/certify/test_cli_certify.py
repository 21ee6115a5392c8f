"""``microbeam certify``: verdicts, exit statuses, JSON and the figure (docs/cli.md)."""

from __future__ import annotations

import json

import pytest


def test_default_gains_proved_exit_0(run, tmp_path):
    fig = tmp_path / "box.png"
    code, out, err = run("certify", "--uncertainty", "length=-0.07:0.5", "--json", "--figure", fig)
    assert code == 0, err
    res = json.loads(out)
    assert res["verdict"] == "proved" and res["undecided_volume"] == 0.0
    assert res["figure"] == str(fig) and fig.stat().st_size > 0


def test_counterexample_exit_3_below_the_critical_length(run, one_line_error):
    code, out, err = run("certify", "--uncertainty", "length=-0.1:0.0", "--json")
    assert code == 3
    one_line_error(err)
    res = json.loads(out)
    assert res["verdict"] == "counterexample" and res["counterexample"]["length"] < -0.0750


def test_undecided_exit_4(run, one_line_error):
    code, out, err = run("certify", "--uncertainty", "length=-0.07:0.5", "--max-depth", "1")
    assert code == 4 and "undecided" in out
    one_line_error(err)


def test_sampled_loop_with_delay(run):
    code, out, err = run("certify", "--uncertainty", "length=-0.02:0.1", "--fs", "2e6", "--delay", "0.25e-6",
                         "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["verdict"] == "proved" and res["sample_rate_hz"] == 2e6


@pytest.mark.parametrize(("argv", "fragment"), [
    (["--uncertainty", "length=0.1", "--delay", "1e-7"], "--delay"),
    (["--uncertainty", "length=0.1", "--design", "mpc"], "--design"),
    (["--uncertainty", "length=0.1", "--design", "lqr", "--eps", "2"], "takes no gains"),
    (["--uncertainty", "bogus=0.1"], "bogus"),
    (["--uncertainty", "length=0.1", "--figure", "box.xyz"], ".xyz"),
    ([], "--uncertainty is required"),
    (["--uncertainty", "length=0.1", "--tau-max", "1e-10"], "needs --attraction"),
    (["--attraction", "--uncertainty", "length=0.1"], "drop --uncertainty"),
    (["--attraction", "--tau-max", "-1"], "tau_max = -1.0 must be a finite torque"),
])
def test_bad_input_exits_2(cli_error, argv, fragment):
    cli_error(["certify", *argv], 2, fragment)


def test_attraction_with_saturation(run):
    code, out, err = run("certify", "--attraction", "--tau-max", "1e-10", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert res["tau_max_N_m"] == 1e-10 and res["upper_verdict"] == "counterexample"
    assert res["lyapunov_level_J"] < res["proved_level_J"] < res["upper_level_J"]
    code, out, err = run("certify", "--attraction", "--tau-max", "1e-10")
    assert code == 0 and "proved level" in out and "Lyapunov" in out


def test_attraction_without_saturation_is_global_on_the_hardening_beam(run):
    code, out, err = run("certify", "--attraction", "--json")
    assert code == 0, err
    assert json.loads(out)["global"] is True
