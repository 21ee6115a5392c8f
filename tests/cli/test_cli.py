"""Tests of the ``microbeam`` command line: ``model``, ``design``, ``simulate`` and ``reproduce``."""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from microbeam.control import DEFAULT_GAINS, check_gains
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import Device

# ----------------------------------------------------------------------------------------
# model
# ----------------------------------------------------------------------------------------


def test_model_json_one_mode(run, model):
    code, out, err = run("model", "--json")
    assert code == 0, err
    d = json.loads(out)
    for key in ("mass_matrix", "stiffness", "cubic", "frequencies_locked_rad_s",
                "frequencies_free_hub_rad_s", "K1", "K2"):
        assert key in d, key
    np.testing.assert_allclose(d["mass_matrix"], model.mass_matrix, rtol=1e-12)
    assert d["K1"] == pytest.approx(model.K1, rel=1e-12)
    assert d["K2"] == pytest.approx(model.K2, rel=1e-12)
    assert d["K2"] < 0  # hardening, sign kept (docs/model.md)
    assert d["frequencies_locked_rad_s"][0] == pytest.approx(model.omega1, rel=1e-12)
    assert np.shape(d["cubic"]) == (1, 1, 1, 1)


def test_model_json_two_modes_has_no_k1(run):
    code, out, _ = run("model", "--json", "--modes", "2")
    assert code == 0
    d = json.loads(out)
    assert "K1" not in d and "K2" not in d
    assert np.shape(d["mass_matrix"]) == (3, 3)
    assert np.shape(d["cubic"]) == (2, 2, 2, 2)
    assert len(d["frequencies_locked_rad_s"]) == 2
    assert len(d["frequencies_free_hub_rad_s"]) == 2


def test_model_table_mentions_hz(run, model):
    code, out, _ = run("model")
    assert code == 0
    assert "Hz" in out
    assert "K1 =" in out and "K2 =" in out
    assert f"{model.omega1:.6g}" in out  # locked frequency in rad/s
    assert f"{model.omega1 / (2 * np.pi):.6g}" in out  # and in Hz


def test_model_theory_and_length_scale(run, model):
    code, out, _ = run("model", "--json", "--theory", "couple-stress", "--length-scale", "1e-6")
    assert code == 0
    d = json.loads(out)
    assert d["theory"] == "couple-stress"
    assert d["device"]["length_scale"] == 1e-6
    assert d["frequencies_locked_rad_s"][0] > model.omega1


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["model", "--bogus"], "--bogus"),
        (["model", "--modes", "0"], "'--modes': 0 must be a whole number >= 1"),
        (["model", "--modes", "two"], "--modes"),
        (["model", "--theory", "nonlocal"], "Unknown theory 'nonlocal'"),
        (["design", "--a", "1", "1"], "--a"),
        (["simulate", "--controller", "mpc"], "--controller"),
    ],
)
def test_bad_input_exits_2_with_one_line(run, args, needle, one_line_error):
    code, out, err = run(*args)
    assert code == 2
    one_line_error(err)
    assert needle in err
    assert "Traceback" not in out


# ----------------------------------------------------------------------------------------
# design
# ----------------------------------------------------------------------------------------


def test_design_json(run, model):
    code, out, err = run("design", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["valid"] is True
    from microbeam.control.lagrangian import design_controlled_lagrangian
    from microbeam.control.margins import stability_margins
    from microbeam.model.plant import Plant

    want = stability_margins(Plant.from_model(model), design_controlled_lagrangian(model, DEFAULT_GAINS))
    assert d["margins"]["disk_margin"] == pytest.approx(want.disk_margin, rel=1e-12)
    assert d["margins"]["gain_margin"] == pytest.approx(0.717, abs=5e-4)  # docs/margins.md
    chk = check_gains(model, DEFAULT_GAINS)
    assert [c["name"] for c in d["conditions"]] == [c.name for c in chk.conditions]
    for c, ref in zip(d["conditions"], chk.conditions, strict=True):
        assert {"name", "value", "holds"} <= set(c)
        assert c["value"] == pytest.approx(ref.value, rel=1e-12)
        assert c["holds"] is True
    np.testing.assert_allclose(d["hessian_eigenvalues"], chk.hessian_eigenvalues, rtol=1e-12)
    ev = d["closed_loop_eigenvalues"]
    assert len(ev) == 4
    for e in ev:
        assert set(e) == {"real", "imag"}
        assert e["real"] < 0
    assert any(e["imag"] != 0 for e in ev)
    si = DEFAULT_GAINS.to_si(model).to_dict()
    assert d["gains_si"] == pytest.approx(si, rel=1e-12)
    assert d["gains"] == DEFAULT_GAINS.to_dict()


def test_design_with_gain_flags(run):
    code, out, _ = run("design", "--json", "--a", "2", "0.5", "1.5", "--eps", "3", "--omega", "0.1")
    assert code == 0
    d = json.loads(out)
    assert d["gains"] == {"abar": [2.0, 0.5, 1.5], "epsbar": 3.0, "omegabar": 0.1}


def test_design_table(run):
    code, out, _ = run("design")
    assert code == 0
    assert "Stability conditions" in out
    assert "Hessian (21) eigenvalues" in out


@pytest.mark.parametrize(
    ("flags", "expressions"),
    [
        (["--a", "1", "2.5", "1"], ["a1 a3 - a2^2 > 0"]),
        (["--eps", "-1"], ["eps > 0"]),
        (["--a", "1", "5", "10"], ["a1 m11 + a2 m12 > 0"]),
    ],
)
def test_design_invalid_gains_exit_3(run, flags, expressions):
    code, out, err = run("design", "--json", *flags)
    assert code == 3
    assert "Traceback" not in err
    assert "violated conditions" in err
    d = json.loads(out)  # the certificate is still printed
    assert d["valid"] is False
    violated = [c for c in d["conditions"] if not c["holds"]]
    assert violated
    for expr in expressions:
        assert expr in err
    # every violated condition is listed on stderr, and no condition that holds
    listed = [ln for ln in err.splitlines() if ln.startswith("  (")]
    assert len(listed) == len(violated)


# ----------------------------------------------------------------------------------------
# simulate
# ----------------------------------------------------------------------------------------


def test_simulate_writes_dataset_and_plot(run, tmp_path):
    nc, png = tmp_path / "x.nc", tmp_path / "x.png"
    code, out, err = run("simulate", "--t-end", "1e-3", "--out", str(nc), "--plot", str(png),
                         "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["status"] == "success"
    assert d["controller"] == "controlled-lagrangian"
    assert d["out"] == str(nc) and d["plot"] == str(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with xr.open_dataset(nc) as ds:
        assert ds.attrs["status"] == "success"
        assert float(ds.q_f.isel(mode=0, time=0)) == 1e-7
        assert ds.time.values[-1] == pytest.approx(1e-3)
        assert d["energy_ratio"] == pytest.approx(float(ds.energy[-1] / ds.energy[0]))
    assert 0 < d["energy_ratio"] < 1


def test_simulate_output_file_respects_umask(run, tmp_path):
    nc = tmp_path / "perm.nc"
    old = os.umask(0o022)
    try:
        code, _, _ = run("simulate", "--t-end", "1e-4", "--out", str(nc))
    finally:
        os.umask(old)
    assert code == 0
    assert stat.S_IMODE(nc.stat().st_mode) == 0o644


def test_simulate_pdf_plot(run, tmp_path):
    pdf = tmp_path / "x.pdf"
    code, _, _ = run("simulate", "--t-end", "2e-4", "--plot", str(pdf))
    assert code == 0
    assert pdf.read_bytes()[:5] == b"%PDF-"


@pytest.mark.parametrize("kind", ["pd", "lqr"])
def test_simulate_baseline_controllers(run, kind):
    code, out, err = run("simulate", "--controller", kind, "--t-end", "1e-3", "--modes", "2",
                         "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["controller"] == kind
    assert d["n_modes"] == 2
    assert d["status"] == "success"
    assert abs(d["q_f_final_m"]) < d["q_f_peak_m"]


def test_simulate_text_output(run):
    """The text table shows every entry of the JSON summary, in order, numbers to 6 digits."""
    code, out, err = run("simulate", "--t-end", "2e-4")
    assert code == 0, err
    code, js, err = run("simulate", "--t-end", "2e-4", "--json")
    assert code == 0, err
    d = json.loads(js)
    key_line = re.compile(r"^\s*(" + "|".join(map(re.escape, d)) + r"): ?(.*)$")
    fields: dict[str, str] = {}
    current = None
    for line in out.splitlines():
        m = key_line.match(line)
        if m:
            current = m.group(1)
            fields[current] = m.group(2)
        else:  # a long value (the message) wrapped onto the next line
            assert current is not None, line
            fields[current] += " " + line.strip()
    assert list(fields) == list(d)
    for key, value in d.items():
        text = " ".join(fields[key].split())
        if value is None:
            assert text == "None", key
        elif isinstance(value, int):
            assert int(text) == value, key
        elif isinstance(value, float):
            assert float(text) == pytest.approx(value, rel=5e-6), key  # 6 significant digits
            digits = text.lstrip("-").split("e")[0].replace(".", "").lstrip("0")  # significant digits
            assert len(digits) <= 7, (key, text)
        else:
            assert text == " ".join(value.split()), key
    assert d["status"] == "success" and d["controller"] == "controlled-lagrangian" and d["n_modes"] == 1
    assert d["t_final_s"] == pytest.approx(2e-4, rel=1e-12) and d["q_f_peak_m"] == 1e-7
    assert d["t_stop_s"] == pytest.approx(2e-4, rel=1e-12)
    assert 0 < d["energy_ratio"] < 1 and d["n_accepted"] > 0


def test_simulate_bad_method_exits_2(run, one_line_error):
    code, _, err = run("simulate", "--t-end", "1e-4", "--method", "euler")
    assert code == 2
    one_line_error(err)
    assert "scipy-DOP853" in err


def test_simulate_invalid_gains_exit_3(run):
    code, _, err = run("simulate", "--t-end", "1e-4", "--a", "1", "2.5", "1")
    assert code == 3
    assert "a1 a3 - a2^2 > 0" in err
    assert "Traceback" not in err


# ----------------------------------------------------------------------------------------
# --config
# ----------------------------------------------------------------------------------------


def config_text(length: str) -> str:
    """A scenario file with units; only the beam length varies."""
    return (
        "[device]\n"
        f'length = "{length}"\n'
        'thickness = "3 um"\n'
        'youngs_modulus = "107 GPa"\n'
        'hub_inertia = "2.6e-5 kg*um^2"\n'
        "\n[model]\nmodes = 1\n"
    )


def test_config_with_units(run, write_file):
    cfg = write_file(config_text("400 um"), "dev.toml")
    code, out, err = run("model", "--json", "--config", str(cfg))
    assert code == 0, err
    d = json.loads(out)
    want = HubBeamModel.from_device(Device(length=400e-6))
    assert d["device"]["length"] == pytest.approx(400e-6)
    assert d["device"]["hub_inertia"] == pytest.approx(2.6e-17)
    np.testing.assert_allclose(d["mass_matrix"], want.mass_matrix, rtol=1e-9)
    assert d["K1"] == pytest.approx(want.K1, rel=1e-9)
    code, out, err = run("simulate", "--config", str(cfg), "--t-end", "2e-4", "--json")
    assert code == 0, err
    code, out, err = run("design", "--config", str(cfg), "--json")
    assert code == 0, err
    assert json.loads(out)["gains_si"]["eps"] == pytest.approx(DEFAULT_GAINS.to_si(want).eps, rel=1e-9)


def test_config_wrong_dimension_exits_2(run, write_file, one_line_error):
    cfg = write_file(config_text("500 kg"), "bad.toml")
    for cmd in ("model", "design", "simulate"):
        code, _, err = run(cmd, "--config", str(cfg))
        assert code == 2, cmd
        one_line_error(err)
        assert "device.length" in err


def test_config_missing_file_exits_2(run, tmp_path, one_line_error):
    code, _, err = run("model", "--config", str(tmp_path / "nope.toml"))
    assert code == 2
    one_line_error(err)
    assert "does not exist" in err


# ----------------------------------------------------------------------------------------
# reproduce (the library function is exercised in test_reproduce.py; here only the wiring)
# ----------------------------------------------------------------------------------------

FAKE_SUMMARY = {
    "claims": [
        {"figure": "2", "claim": "energy constant", "quantity": "drift", "value": 1e-10, "holds": True,
         "basis": "independent"},
        {"figure": "4", "claim": "critical", "quantity": "l~", "value": {"critical": -0.075}, "holds": False,
         "basis": "calibrated"},
    ],
    "all_hold": False,
    "elapsed_s": 1.5,
}


@pytest.fixture
def fake_reproduce(monkeypatch):
    calls = []

    def fake(out, *, settings=None, gains=DEFAULT_GAINS, progress=True, on_write=None, kinetics="paper",
             nonlinearity="stretching"):
        calls.append({"out": Path(out), "progress": progress})
        return FAKE_SUMMARY

    monkeypatch.setattr("microbeam.paper.reproduce.reproduce", fake)
    return calls


def test_reproduce_command_text(run, tmp_path, fake_reproduce):
    code, out, _ = run("reproduce", "--out", str(tmp_path / "r"))
    assert code == 0
    assert fake_reproduce == [{"out": tmp_path / "r", "progress": True}]
    assert "Fig. 2: energy constant" in out and "holds" in out
    assert "DOES NOT HOLD [calibrated]" in out
    assert "1/1 of the independent ones" in out
    assert "1/2 claims hold" in out


def test_reproduce_command_json(run, tmp_path, fake_reproduce):
    code, out, _ = run("reproduce", "--out", str(tmp_path / "r"), "--json")
    assert code == 0
    assert json.loads(out) == FAKE_SUMMARY
    assert fake_reproduce[0]["progress"] is False


def test_python_dash_m_runs_every_command():
    import subprocess
    import sys

    for argv in (["-m", "microbeam", "--help"], ["-m", "microbeam.cli", "--help"]):
        out = subprocess.run([sys.executable, *argv], capture_output=True, text=True, check=True).stdout
        for command in ("model", "design", "simulate", "reproduce", "robustness", "montecarlo",
                        "spillover", "sweep"):
            assert command in out, (argv, command)
