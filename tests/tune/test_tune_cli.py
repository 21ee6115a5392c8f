"""``microbeam tune``: a real process, the JSON contract (``--gains-file``), the figure and the errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from microbeam.control.gains_file import load_gains_file

QUICK = ("--maxiter", "5", "--restarts", "1")


def test_tune_in_a_real_process_feeds_the_gains_file(tmp_path, repo_root):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "microbeam",
            "tune",
            "--uncertainty",
            "length=-0.1:0.1",
            "--seed",
            "3",
            *QUICK,
            "--json",
        ],
        capture_output=True,
        text=True,
        cwd=repo_root,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    for key in (
        "gains",
        "gains_si",
        "worst_case_decay_rate_1_s",
        "worst_case_point",
        "nonlinear_confirmation",
        "conditions",
        "evaluations",
        "seconds",
    ):
        assert key in out, key
    assert set(out["gains"]) == {"abar", "epsbar", "omegabar"}
    assert set(out["gains_si"]) == {"a1", "a2", "a3", "eps", "omega"}
    assert set(out["worst_case_point"]) == {"length"}
    assert out["nonlinear_confirmation"]["verdict"] == "confirmed"
    assert {c["name"] for c in out["conditions"]} >= {"eq22", "eq26_D"}
    assert out["worst_case_decay_rate_1_s"] > 0 > out["defaults"]["worst_case_decay_rate_1_s"]
    path = tmp_path / "tuned.json"
    path.write_text(proc.stdout, encoding="utf-8")
    g = load_gains_file(path)
    assert list(g.abar) == out["gains"]["abar"] and g.epsbar == out["gains"]["epsbar"]


def test_tune_prints_the_certificate_and_the_closing_note(run):
    code, out, err = run("tune", "--uncertainty", "length=-0.1:0.1", *QUICK)
    assert code == 0, err
    assert "Certificate over length=-0.1:0.1" in out and "vertices" in out and "local" in out
    assert "Closing note: the tuned gains are stable over the whole set" in " ".join(out.split())
    assert "nominal decay rate of 2363.88 1/s" in " ".join(out.split())
    flat = " ".join(out.split())
    assert "Certificate computed on: 1-mode plant" in flat and "one-mode model only" in flat
    assert "Search: best found, not a proven optimum" in flat


def test_tune_checks_hardware_constraints(run_json):
    d = run_json("tune", "--uncertainty", "length=-0.05:0.05", *QUICK, "--min-disk-margin", "5",
                 "--max-sample-rate", "1e8", "--delay-samples", "1")
    assert d["constraints"]["min_disk_margin"]["holds"] is False and d["feasible"] is False
    assert d["constraints"]["max_sample_rate"]["holds"] is True
    assert d["objective"]["delay_samples"] == 1.0 and d["certified_on"]["n_modes"] == 1


def test_tune_writes_the_pareto_figure_and_compares_designs_on_n_modes(run_json, tmp_path):
    plot = tmp_path / "pareto.png"
    out = run_json(
        "tune",
        "--uncertainty",
        "length=0.02",
        "--modes",
        "2",
        "--plot",
        str(plot),
        "--maxiter",
        "3",
        "--restarts",
        "1",
    )
    assert plot.stat().st_size > 10_000 and out["plot"] == str(plot)
    assert len(out["pareto"]["scales"]) == 4
    names = [d["name"] for d in out["comparison"]["designs"]]
    assert names == ["one-mode CL (default gains)", "tuned paper CL", "LQR (Q = I, R = 1)"]
    assert out["n_modes_plant"] == 2 and out["n_modes_design"] == 1


def test_tune_nmode_family(run_json):
    out = run_json(
        "tune",
        "--uncertainty",
        "length=0.02",
        "--modes",
        "2",
        "--design-modes",
        "2",
        "--max-gain",
        "20",
        "--bounds",
        "sigmabar=-5:5",
        *QUICK,
    )
    assert out["family"] == "nmode" and set(out["gains"]) == {
        "kappabar",
        "sigmabar",
        "betabar",
        "epsbar",
        "omegabar",
    }
    assert out["search_space"]["bounds"]["sigmabar"] == [-5.0, 5.0]
    assert {c["name"] for c in out["conditions"]} == {"nmode_eps", "nmode_kappa", "nmode_beta", "nmode_Delta"}


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (("--uncertainty", "lenght=0.1"), ("Unknown uncertain parameter 'lenght'",)),
        (("--uncertainty", "length=0.1", "--objective", "size"), ("--objective size needs --min-decay",)),
        (("--uncertainty", "length=0.1", "--plot", "x.gif"), ("--plot 'x.gif' has suffix '.gif'",)),
        (
            ("--uncertainty", "length=0.1", "--bounds", "epsbar"),
            ("--bounds item 'epsbar' must be NAME=LO:HI",),
        ),
        (
            ("--uncertainty", "length=0.1", "--design-modes", "0"),
            ("'--design-modes': 0 must be a whole number >= 1",),
        ),
        (
            ("--uncertainty", "length=0.1", "--min-damping", "2"),
            ("min_damping_ratio = 2.0 must lie in (0, 1)",),
        ),
    ],
)
def test_tune_errors_are_one_line(cli_error, args, fragments):
    cli_error(("tune", *args), 2, *fragments)


def test_tune_without_uncertainty_is_a_usage_error(cli_error):
    cli_error(("tune",), 2, "--uncertainty")


def _microbeam(args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "microbeam", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout, check=False)


def test_tune_gains_out_feeds_a_sweep_spec_in_real_processes(tmp_path, repo_root):
    """``tune --gains-out g.json`` then a sweep spec with ``[gains] file = "g.json"`` (relative to the
    spec) runs, and its samples carry the tuned gains; ``--epsbar`` and its alias ``--eps`` are one flag."""
    gains = tmp_path / "g.json"
    proc = _microbeam(["tune", "--uncertainty", "length=-0.1:0.1", "--seed", "3", *QUICK, "--json",
                       "--gains-out", gains], repo_root)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["gains_file"] == str(gains)
    assert json.loads(gains.read_text(encoding="utf-8")) == out["gains"]
    spec = tmp_path / "sweep.toml"
    spec.write_text('[sweep]\nchunk_size = 2\n[horizon]\nperiods = 2\n[gains]\nfile = "g.json"\n'
                    "omegabar = { values = [0.2, 0.3] }\n", encoding="utf-8")
    store = tmp_path / "s.zarr"
    proc = _microbeam(["sweep", spec, "--store", store, "--workers", "1", "--json"], tmp_path.parent)
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["complete"] and rep["status_counts"] == {"success": 2}
    import xarray as xr

    ds = xr.open_zarr(store)
    for i, name in enumerate(("abar1", "abar2", "abar3")):
        assert np.all(ds[name].values == out["gains"]["abar"][i])
    assert np.all(ds["epsbar"].values == out["gains"]["epsbar"])
    np.testing.assert_array_equal(ds["omegabar"].values, [0.2, 0.3])
    runs = [_microbeam(["design", flag, "0.7", "--json"], repo_root) for flag in ("--epsbar", "--eps")]
    assert [r.returncode for r in runs] == [0, 0], [r.stderr for r in runs]
    eps = [json.loads(r.stdout)["gains"]["epsbar"] for r in runs]
    assert eps == [0.7, 0.7]


def test_tune_takes_the_kinetics_of_the_plant_in_a_real_process(repo_root):
    proc = _microbeam(["tune", "--uncertainty", "length=-0.05:0.05", "--kinetics", "full", "--nonlinearity",
                       "inextensible", "--maxiter", "2", "--restarts", "1", "--json"], repo_root)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["plant"] == {"n_modes": 1, "theory": "paper", "kinetics": "full",
                            "nonlinearity": "inextensible", "clamp": "natural"}
    assert out["nonlinear_confirmation"] is not None and out["gains_valid"]
