"""Certificates of the sampled loop with its delay, of N-mode plants and of the other designs."""

from __future__ import annotations

import pytest
from scipy.optimize import brentq

from microbeam.certify import certify
from microbeam.control.baselines import design_lqr
from microbeam.control.gains import DEFAULT_GAINS
from microbeam.control.lagrangian import design_controlled_lagrangian
from microbeam.control.nmode.gainset import NModeGains
from microbeam.control.nmode.law import design_nmode_controlled_lagrangian
from microbeam.implement.implementation import Implementation
from microbeam.implement.loop import digital_loop
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant

FS, DELAY = 2e6, 0.25e-6


@pytest.fixture(scope="module")
def model():
    return HubBeamModel.from_device(TABLE1, 1)


@pytest.fixture(scope="module")
def ctrl(model):
    return design_controlled_lagrangian(model, DEFAULT_GAINS)


@pytest.fixture(scope="module")
def sampled_critical(model, ctrl):
    """The critical length change of the sampled loop, by the float path (rho = 1)."""
    impl = Implementation(rate_hz=FS, delay_seconds=DELAY)
    plant = Plant.from_model(model)

    def rho(d):
        return digital_loop(plant.with_changes({"length": d}), ctrl, impl).spectral_radius - 1.0

    return brentq(rho, -0.07, -0.03, xtol=1e-9)


def test_sampled_loop_agrees_with_its_critical_length(model, ctrl, sampled_critical):
    ok = certify(model, ctrl, f"length={sampled_critical + 1e-3}:0.1", sample_rate_hz=FS, delay_s=DELAY)
    assert ok.verdict == "proved"
    bad = certify(model, ctrl, f"length={sampled_critical - 1e-3}:0.0", sample_rate_hz=FS, delay_s=DELAY)
    assert bad.verdict == "counterexample"
    assert bad.counterexample["length"] < sampled_critical and bad.counterexample["spectral_radius"] > 1


def test_sampling_narrows_the_proved_set(model, ctrl, sampled_critical):
    """Continuous proof of a set whose sampled loop has a counterexample (the delay costs margin)."""
    box = f"length={sampled_critical - 2e-3}:0.0"
    assert certify(model, ctrl, box).verdict == "proved"
    assert certify(model, ctrl, box, sample_rate_hz=FS, delay_s=DELAY).verdict == "counterexample"


def test_two_mode_plant_under_the_one_mode_controller(model, ctrl):
    assert certify(Plant.from_model(model, 2), ctrl, "length=-0.01:0.01").verdict == "proved"


def test_lqr_on_a_two_mode_model():
    m2 = HubBeamModel.from_device(TABLE1, 2)
    assert certify(m2, design_lqr(m2), "length=-0.005:0.005").verdict == "proved"


def test_nmode_controlled_lagrangian():
    m2 = HubBeamModel.from_device(TABLE1, 2)
    nm = design_nmode_controlled_lagrangian(m2, NModeGains(1.0, 2.106, 7.593, 2.04689, 275.193))
    c = certify(m2, nm, "youngs_modulus=-0.01:0.01")
    assert c.verdict == "proved", c.to_dict()


def test_delay_without_a_sample_rate_is_refused(model, ctrl):
    with pytest.raises(Exception, match="sample rate"):
        certify(model, ctrl, "length=0.1", delay_s=1e-7)
