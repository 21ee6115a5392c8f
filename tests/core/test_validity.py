"""The slope check of a run's deflection (microbeam.model.validity, issue 23 item 6): exact on a
known field, silent inside the models' validity, a warning and marked attributes beyond it."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from microbeam.errors import ModelValidityWarning
from microbeam.model.assembly import HubBeamModel
from microbeam.model.modes import mode_shapes
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.model.validity import SLOPE_LIMIT, check_slope, max_slope
from microbeam.prescribed import HubMotion, simulate_prescribed

H = float(np.sqrt(12 * 2e-7 / 4e-4))
#: The Kane-Ryan-Banerjee beam (tests/core/test_prescribed.py): L = 10 m, omega_1 = 3.798 rad/s.
KRB = TABLE1.replace(length=10.0, width=4e-4 / H, thickness=H, youngs_modulus=7e10, density=3000.0,
                     hub_inertia=1.0)


def test_the_slope_of_one_mode_is_its_derivative_at_the_tip():
    # mode 1 of a clamped-free beam has its largest slope at the free end: phi_1'(1) / L per metre of q_1
    model = HubBeamModel.from_device(TABLE1, ModelSpec(1))
    expected = abs(mode_shapes(1, np.array([1.0]), 1)[1, 0, 0]) / TABLE1.length
    q = np.array([[1e-6, 0.3], [-2e-6, 0.0]])
    np.testing.assert_allclose(max_slope(model, q), [1e-6 * expected, 2e-6 * expected], rtol=1e-3)
    # the hub angle does not enter, and the modal part alone gives the same slopes
    np.testing.assert_array_equal(max_slope(model, q), max_slope(model, q[:, :1]))


@pytest.mark.parametrize("n_modes", [1, 3])
def test_the_slope_is_linear_in_the_deflection(n_modes):
    model = HubBeamModel.from_device(TABLE1, ModelSpec(n_modes))
    rng = np.random.default_rng(4)
    q = rng.normal(size=(5, n_modes)) * 1e-6
    np.testing.assert_allclose(max_slope(model, 3.0 * q), 3.0 * max_slope(model, q), rtol=1e-12)


def test_inside_the_validity_nothing_is_said():
    model = HubBeamModel.from_device(TABLE1, ModelSpec(2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        attrs = check_slope(model, np.array([[1e-7, 0.0, 0.0]]))
    assert attrs["validity"] == "" and 0 < attrs["max_slope"] < SLOPE_LIMIT


def test_beyond_the_validity_a_warning_names_the_slope_and_the_time():
    model = HubBeamModel.from_device(TABLE1, ModelSpec(1))
    per_metre = float(max_slope(model, np.array([[1.0, 0.0]]))[0])
    q = np.array([[0.1 / per_metre, 0.0], [0.5 / per_metre, 0.0], [0.2 / per_metre, 0.0]])
    expected = r"\|w'\| = 0\.5 at t = 2 s \(first above 0\.3 at t = 2 s\)"
    with pytest.warns(ModelValidityWarning, match=expected):
        attrs = check_slope(model, q, np.array([1.0, 2.0, 3.0]))
    assert attrs["max_slope"] == pytest.approx(0.5)
    assert "beyond the models' validity" in attrs["validity"]


def test_a_spin_up_far_past_the_validity_is_marked():
    # the case: conventional x inextensible at 4 rad/s reported success with |tip| = 43 % of L
    plant = Plant.from_device(KRB, ModelSpec(3, kinetics="conventional", nonlinearity="inextensible"))
    with pytest.warns(ModelValidityWarning, match="beam slope reached"):
        ds = simulate_prescribed(plant, HubMotion("spin-up", 4.0, 15.0), 20.0)
    assert ds.attrs["max_slope"] > SLOPE_LIMIT
    assert ds.attrs["validity"].startswith("the beam slope reached")
    assert abs(ds.attrs["tip_deflection_min_m"]) > 0.3 * KRB.length


def test_the_consistent_model_of_the_same_spin_up_stays_valid():
    plant = Plant.from_device(KRB, ModelSpec(3, kinetics="full", nonlinearity="inextensible"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelValidityWarning)
        ds = simulate_prescribed(plant, HubMotion("spin-up", 4.0, 15.0), 20.0)
    assert ds.attrs["validity"] == "" and ds.attrs["max_slope"] < SLOPE_LIMIT


def test_the_cli_says_it_in_one_warning_line_and_in_the_json(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    example = Path(__file__).resolve().parents[2] / "examples" / "krb_beam.toml"
    r = subprocess.run([sys.executable, "-m", "microbeam", "spinup", "--config", str(example),
                        "--omega-s", "4", "--t-ramp", "15", "--t-end", "20", "--modes", "3",
                        "--kinetics", "conventional",
                        "--nonlinearity", "inextensible", "--json"],
                       capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("microbeam: warning: the beam slope reached |w'| = 0."), lines
    out = json.loads(r.stdout)
    assert out["max_slope"] > SLOPE_LIMIT and out["validity"] in lines[0]
