"""``microbeam spinup``: Kane, Ryan & Banerjee's spin-up from the command line (issue 11)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parents[2]

KRB = ROOT / "examples" / "krb_beam.toml"
ARGS = ("spinup", "--config", str(KRB), "--omega-s", "10", "--t-ramp", "15", "--t-end", "20")


def test_spinup_full_is_bounded(run_json, tmp_path):
    out = tmp_path / "run.nc"
    s = run_json(*ARGS, "--modes", "3", "--out", out, "--plot", tmp_path / "p.png")
    assert s["status"] == "success"
    assert (s["kinetics"], s["nonlinearity"]) == ("full", "inextensible")  # from the scenario file
    assert s["t_final_s"] == 20.0
    np.testing.assert_allclose(s["tip_deflection_min_m"], -0.858, atol=3e-3)  # N = 8: -0.8579 m
    assert abs(s["tip_deflection_final_m"]) < 1e-2
    # the torque peaks near the rigid value J0 theta_dd_max = (rho A L^3 / 3 + J_h) 2 Omega_s / T
    rigid = (1.2 * 10**3 / 3 + 1.0) * 2 * 10 / 15
    assert rigid < s["torque_max_N_m"] < 1.02 * rigid
    with xr.open_dataset(out) as ds:
        assert float(ds.tip_deflection.min()) == s["tip_deflection_min_m"]
        assert ds.tau.attrs["units"] == "N m"
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_spinup_conventional_diverges_and_keeps_its_samples(run, tmp_path, one_line_error):
    out = tmp_path / "conv.nc"
    code, stdout, err = run(*ARGS, "--modes", "2", "--kinetics", "conventional", "--nonlinearity", "linear",
                            "--out", out, "--json")
    assert code == 4
    one_line_error(err)
    assert "exceeded the beam length L = 10 m" in err
    s = json.loads(stdout)
    assert s["status"] == "diverged"
    assert s["t_final_s"] < 20.0
    assert abs(s["tip_deflection_final_m"]) > 10.0
    with xr.open_dataset(out) as ds:
        assert np.all(np.isfinite(ds.tip_deflection.values))
        assert float(ds.time[-1]) == s["t_final_s"]


def test_spinup_slew_as_a_real_process(tmp_path):
    """A rest-to-rest slew of the Table-1 microbeam in a separate process (console entry point)."""
    cmd = [sys.executable, "-m", "microbeam", "spinup", "--motion", "slew", "--angle", "0.5", "--t-ramp",
           "2e-3", "--t-end", "3e-3", "--modes", "2", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["motion"]["kind"] == "slew" and s["motion"]["value_unit"] == "rad"
    assert s["status"] == "success"
    assert 0 < abs(s["tip_deflection_min_m"]) < 1e-6


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (("--motion", "slew", "--t-ramp", "1"), "--motion slew takes --angle [rad] and --t-ramp [s]"),
        (("--t-ramp", "1"), "--motion spin-up takes --omega-s [rad/s], not --angle"),
        (("--omega-s", "4"), "--motion spin-up needs --t-ramp, the duration of the manoeuvre [s]"),
        (("--omega-s", "4", "--t-ramp", "0"), "--t-ramp 0.0 must be a finite number > 0"),
        (("--omega-s", "4", "--t-ramp", "1", "--t-end", "-1"), "--t-end -1.0 must be a finite number > 0"),
        (("--omega-s", "nan", "--t-ramp", "1"), "the rate nan must be a finite number"),
        (("--motion", "constant-rate", "--omega-s", "4"), "--motion constant-rate needs --t-end"),
        (("--omega-s", "4", "--t-ramp", "1", "--kinetics", "fast"), "Unknown kinetics 'fast'"),
        (("--omega-s", "4", "--t-ramp", "1", "--nonlinearity", "soft"), "Unknown nonlinearity 'soft'"),
        (("--omega-s", "4", "--t-ramp", "1", "--out", "run.txt"), "--out"),
    ],
)
def test_spinup_bad_input(cli_error, extra, fragment):
    cli_error(("spinup", *extra), 2, fragment)
