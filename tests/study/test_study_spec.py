"""The study file: what it accepts, and one test per error message (docs/study.md)."""

from __future__ import annotations

import pytest

from microbeam.errors import ConfigError, UnitError
from microbeam.study.spec import DESIGNS, load_study, study_from_dict

BASE = {
    "model": {"modes": 2},
    "uncertainty": {"length": [-0.1, 0.1]},
    "hardware": {"tau_max": "100 pN*m", "sample_rate": "2 MHz", "delay_samples": 1},
}


def _with(**tables) -> dict:
    d = {k: dict(v) for k, v in BASE.items()}
    for k, v in tables.items():
        d[k] = {**d.get(k, {}), **v} if isinstance(v, dict) else v
    return d


def test_a_study_reads_units_and_defaults() -> None:
    s = study_from_dict(BASE, source="s.toml")
    assert s.tau_max == pytest.approx(1e-10, rel=1e-12)
    assert s.hardware.rate_hz == pytest.approx(2e6) and s.hardware.delay == 1.0
    assert s.hardware.delay_s == pytest.approx(5e-7)
    assert s.plant.n_modes == 2 and s.uncertainty.names == ("length",)
    assert set(s.designs) == set(DESIGNS) and s.designs[0] == "tuned"
    assert s.initial_deflection == 1e-7 and s.horizon_periods == 30
    assert s.torque_budget == pytest.approx(0.95 * s.tau_max)
    assert len(s.hash) == 64
    d = s.to_dict()
    assert d["hardware"]["tau_max_N_m"] == s.tau_max and d["plant"]["n_modes"] == 2


def test_the_hash_changes_with_any_input_and_not_with_key_order() -> None:
    a = study_from_dict(BASE)
    b = study_from_dict(dict(reversed(list(BASE.items()))))
    c = study_from_dict(_with(hardware={"delay_samples": 2}))
    assert a.hash == b.hash != c.hash


def test_tuned_is_always_a_design() -> None:
    s = study_from_dict(_with(design={"designs": ["lqr"]}))
    assert s.designs == ("tuned", "lqr")


def test_the_example_studies_load(repo_root) -> None:
    for name in ("table1_study.toml", "flexible_link_study.toml"):
        s = load_study(repo_root / "examples" / name)
        assert s.tau_max > 0 and s.hardware.rate_hz > 0


BAD = [
    ({**BASE, "extra": {}}, "unknown section(s) ['extra']"),
    (_with(uncertainty={"length": 0.1}), "uncertainty.length = 0.1 must be [lo, hi]"),
    ({**BASE, "uncertainty": {}}, "[uncertainty] is empty"),
    (_with(uncertainty={"colour": [-0.1, 0.1]}), "[uncertainty]:"),
    ({**BASE, "hardware": {"sample_rate": "2 MHz"}}, "hardware.tau_max is missing"),
    (_with(hardware={"tau_max": "100 pN"}), "hardware.tau_max"),
    (_with(hardware={"delay_samples": -1}), "hardware.delay_samples = -1 must be a number >= 0"),
    (_with(hardware={"sensors": 3}), "hardware.sensors = 3 must be a list of names"),
    (_with(hardware={"observer": "magic"}), "[hardware]: Unknown observer 'magic'"),
    (_with(hardware={"speed": 1}), "unknown key(s) ['hardware.speed']"),
    (_with(hardware={"min_disk_margin": -0.1}), "hardware.min_disk_margin = -0.1 must be a number > 0"),
    (_with(initial={"deflection": 0}), "initial.deflection = 0 must be finite and nonzero"),
    (_with(initial={"angle": 0}), "unknown key(s) ['initial.angle']"),
    (_with(design={"designs": ["hinf"]}), "design.designs = ['hinf'] must list some of"),
    (_with(design={"restarts": 0}), "design.restarts = 0 must be a whole number >= 1"),
    (_with(design={"horizon_periods": 0}), "design.horizon_periods = 0 must lie in (0, 1e4]"),
    (_with(design={"grid": 1}), "design.grid = 1 must be a whole number >= 2"),
    (_with(design={"torque_headroom": 1}), "design.torque_headroom = 1 must lie in [0, 1)"),
    ({**BASE, "hardware": 3}, "'hardware' must be a table"),
]


@pytest.mark.parametrize(("data", "fragment"), BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_each_bad_study_is_one_config_error(data, fragment) -> None:
    with pytest.raises((ConfigError, UnitError)) as exc:  # both exit 2 (docs/cli.md)
        study_from_dict(data, source="s.toml")
    msg = str(exc.value)
    assert fragment in msg, msg
    assert "\n" not in msg


def test_a_missing_study_file_says_so(tmp_path) -> None:
    with pytest.raises(ConfigError, match=r"Study file .* does not exist"):
        load_study(tmp_path / "none.toml")


def test_a_bad_study_file_stops_a_real_process_before_any_work(tmp_path) -> None:
    import subprocess
    import sys

    bad = tmp_path / "s.toml"
    bad.write_text('[uncertainty]\nlength = [-0.1, 0.1]\n[hardware]\nsample_rate = "2 MHz"\n')
    r = subprocess.run([sys.executable, "-m", "microbeam", "study", str(bad), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "hardware.tau_max is missing" in r.stderr
    assert not (tmp_path / "o").exists()
