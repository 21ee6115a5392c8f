"""Structural damping from a scenario file, each a real ``microbeam`` process (issue 20, item 6)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())"]


def _run(workdir: Path, *argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *argv], capture_output=True, text=True, cwd=workdir, timeout=300)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("damping")
    files = {
        "q.toml": "[device]\nquality_factor = 1000\n",
        "z.toml": "[device]\ndamping_ratio = 5e-4\n",
        "both.toml": "[device]\ndamping_ratio = 5e-4\nquality_factor = 1000\n",
        "lowq.toml": "[device]\nquality_factor = 0.5\n",
        "bigz.toml": "[device]\ndamping_ratio = 1.5\n",
    }
    for name, text in files.items():
        (d / name).write_text(text, encoding="utf-8")
    return d


def test_quality_factor_and_damping_ratio_give_the_same_model(workdir) -> None:
    outs = []
    for name in ("q.toml", "z.toml"):
        r = _run(workdir, "model", "--config", name, "--modes", "2", "--json")
        assert r.returncode == 0, r.stderr[-2000:]
        outs.append(json.loads(r.stdout))
    q, z = outs
    assert q["device"]["damping_ratio"] == pytest.approx(5e-4, rel=1e-15)
    assert z["device"]["damping_ratio"] == 5e-4
    d = np.array(q["damping"])
    k, m = np.array(q["stiffness"]), np.array(q["mass_matrix"])[:-1, :-1]
    np.testing.assert_allclose(np.diag(d), 2 * 5e-4 * np.sqrt(np.diag(k) * np.diag(m)), rtol=1e-14)
    assert d[0, 1] == d[1, 0] == 0.0
    np.testing.assert_array_equal(d, z["damping"])
    plain = json.loads(_run(workdir, "model", "--modes", "2", "--json").stdout)
    assert plain["device"]["damping_ratio"] == 0.0 and not np.any(plain["damping"])


@pytest.mark.parametrize(("name", "fragment"), [
    ("both.toml", "device.damping_ratio and device.quality_factor are both given"),
    ("lowq.toml", "device.quality_factor = 0.5 must be > 0.5"),
    ("bigz.toml", "Device.damping_ratio = 1.5 must lie in [0, 1)"),
])
def test_bad_damping_in_a_scenario_is_one_line(workdir, name: str, fragment: str) -> None:
    r = _run(workdir, "model", "--config", name, "--json")
    assert r.returncode == 2, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("microbeam: error: "), r.stderr[-2000:]
    assert fragment in lines[0], lines[0]


@pytest.mark.parametrize("argv", [("certify", "--uncertainty", "damping_ratio=-0.5:0.5"),
                                  ("tune", "--uncertainty", "damping_ratio=-0.5:0.5"),
                                  ("robustness", "--param", "damping_ratio")])
def test_relative_change_of_an_undamped_device_is_refused(workdir, argv) -> None:
    r = _run(workdir, *argv)
    assert r.returncode == 2, r.stderr[-2000:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr[-2000:]
    assert "A relative change of damping_ratio needs a damped device" in lines[0], lines[0]


def test_damping_ratio_is_an_uncertain_parameter_of_a_damped_device(workdir) -> None:
    r = _run(workdir, "certify", "--config", "q.toml", "--uncertainty", "damping_ratio=-0.5:0.5", "--json")
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout)
    assert out["uncertainty"]["damping_ratio"] == [-0.5, 0.5]
    assert out["verdict"] == "proved"
