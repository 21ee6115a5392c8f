"""The implementation spec and the sensors: validation (one test per message), delays, output rows."""

from __future__ import annotations

import pytest

from microbeam.errors import ParameterError
from microbeam.implement import DEFAULT_NOISE, SENSORS, Implementation, NoiseSpec
from microbeam.implement.sensors import output_rows
from microbeam.model.modes import mode_shapes


def test_delay_in_samples_and_seconds():
    a = Implementation(2e6, delay_seconds=5e-7)
    assert a.whole_and_fraction == (1, 0.0) and a.delay_s == pytest.approx(5e-7, rel=1e-12, abs=0)
    b = Implementation(2e6, delay_samples=1.25)
    assert b.whole_and_fraction == (1, 0.25) and b.delay_s == pytest.approx(6.25e-7, rel=1e-12, abs=0)
    assert b.with_rate(4e6).delay == 1.25 and a.with_rate(4e6).delay == pytest.approx(2.0)
    d = b.to_dict()
    assert d["delay_fixed_in"] == "samples" and d["sample_rate_hz"] == 2e6 and d["seed"] == 0
    assert Implementation(1e6).whole_and_fraction == (0, 0.0) and Implementation(1e6).noiseless


def test_output_rows(model):
    rows = output_rows(model, ["hub", "tip", "root-strain"])
    assert rows[0].tolist() == [0.0, 1.0]
    assert rows[1, 0] == pytest.approx(2.0, abs=1e-12)  # phi_1(1) = 2 (eq. 3, normalised modes)
    h, length = model.device.thickness, model.device.length
    assert rows[2, 0] == pytest.approx(0.5 * h * mode_shapes(1, [0.0], 2)[2, 0, 0] / length**2)
    assert rows[2, 0] == pytest.approx(42.19, rel=1e-3, abs=0)  # root strain per metre of q_f
    assert set(SENSORS) == {"hub", "tip", "root-strain"}


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rate_hz": 0.0}, r"rate_hz = 0.0 must be finite and > 0"),
        ({"rate_hz": "fast"}, r"rate_hz = 'fast' is not a number"),
        ({"delay_samples": 1, "delay_seconds": 1e-6}, "are both given; give the computation delay once"),
        ({"delay_samples": -1}, r"delay_samples = -1 must be finite and >= 0"),
        ({"delay_samples": 2000}, r"the delay is 2000 samples at 1e\+06 Hz, more than 1000"),
        ({"sensors": ("hub", "camera")}, r"Unknown sensor 'camera'; the sensors are hub, tip, root-strain"),
        ({"sensors": "hub,hub"}, r"sensors 'hub,hub' names a sensor twice"),
        ({"observer": "ekf"}, r"Unknown observer 'ekf'; use one of none, luenberger, kalman"),
        (
            {"observer": "kalman", "sensors": "tip"},
            "An observer needs the hub-angle sensor but sensors = tip",
        ),
        ({"noise": DEFAULT_NOISE}, "observer = 'none' reads the exact state, not the sensors"),
        ({"noise": "default"}, "noise must be a NoiseSpec or None, got str"),
        ({"tau_max": 0.0}, r"tau_max = 0.0 must be finite and > 0"),
        ({"seed": -2}, r"seed = -2 must be an integer >= 0"),
        ({"observer_speed": 0}, r"observer_speed = 0 must be finite and > 0"),
    ],
)
def test_implementation_errors(kwargs, message):
    args = {"rate_hz": 1e6, **kwargs}
    with pytest.raises(ParameterError, match=message):
        Implementation(**args)


def test_actuator_noise_alone_is_allowed_on_the_exact_state():
    impl = Implementation(1e6, noise=NoiseSpec(torque=1e-16, dac_bits=16))
    assert not impl.noiseless and impl.reads == ()
