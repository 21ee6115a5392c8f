"""Margins at the plant input (microbeam.control.margins): analytic loops, python-control, exact checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

import control as ct
from microbeam.control import design_lqr, design_nmode_controlled_lagrangian
from microbeam.control.frequency import disk_ranges, loop_margins
from microbeam.control.margins import stability_margins
from microbeam.control.nmode.gainset import NModeGains
from microbeam.errors import ParameterError
from microbeam.implement.continuous import linear_loop
from microbeam.implement.implementation import Implementation
from microbeam.implement.rates import spectral_radii
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant


def test_integrator_loop_is_analytic():
    # L(s) = k / s: PM 90 deg at w_c = k, delay margin pi / (2 k), |S - 1/2| = 1/2 (alpha = 2), no GM
    k = 2.0
    m = loop_margins(np.zeros((1, 1)), np.ones(1), -k * np.ones(1), time_unit_s=1e-3)
    assert m.phase_margin_deg == pytest.approx(90.0, abs=1e-9)
    assert m.gain_crossover_rad_s == pytest.approx(k / 1e-3, rel=1e-9)
    assert m.delay_margin_s == pytest.approx(math.pi / (2 * k) * 1e-3, rel=1e-9)
    assert m.disk_margin == pytest.approx(2.0, rel=1e-9)
    assert m.gain_margin_upper == math.inf and m.gain_margin_lower == 0.0


def test_discrete_integrator_loop_is_analytic():
    # x[k+1] = x + T u, u = -g x: pole 1 - g T, stable for 0 < g T < 2; |L| = 1 at w = 2 asin(gT/2)
    t, g = 0.1, 3.0
    m = loop_margins(np.ones((1, 1)), t * np.ones(1), -g * np.ones(1), sampled=True, time_unit_s=1e-6)
    assert m.gain_margin_upper == pytest.approx(2 / (g * t), rel=1e-9)
    wc = 2 * math.asin(g * t / 2)
    assert m.gain_crossover_rad_s == pytest.approx(wc / 1e-6, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(math.degrees(math.pi / 2 - wc / 2), rel=1e-9)
    # the peak of |S - 1/2| = |(z - 1 - gT)/(2(z - 1 + gT))| is at z = -1: (2 + gT) / (2 (2 - gT))
    assert m.disk_margin == pytest.approx(2 * (2 - g * t) / (2 + g * t), rel=1e-9)


def test_disk_ranges():
    assert disk_ranges(0.151)[0] == pytest.approx(1.31, abs=0.01)
    assert disk_ranges(0.151)[1] == pytest.approx(8.6, abs=0.05)
    assert disk_ranges(2.0)[0] == math.inf
    with pytest.raises(ParameterError, match="must be >= 0"):
        disk_ranges(-1.0)


def test_default_cl_matches_issue_and_python_control(plant, ctrl):
    m = stability_margins(plant, ctrl)
    # issue 20: GM 0.717 (-2.9 dB), disk margin 0.151 (+-1.3 dB / +-8.6 deg), delay margin 1.55 us
    assert m.gain_margin == pytest.approx(0.717, abs=5e-4)
    assert 20 * math.log10(m.gain_margin) == pytest.approx(-2.9, abs=0.05)
    assert m.disk_margin == pytest.approx(0.151, abs=1e-3)
    assert m.disk_gain_db == pytest.approx(1.3, abs=0.05) and m.disk_phase_deg == pytest.approx(8.6, abs=0.1)
    assert m.delay_margin_s == pytest.approx(1.55e-6, rel=5e-3)
    # python-control's own algorithms on the same loop
    loop = linear_loop(plant, ctrl)
    sys = ct.ss(loop.a, loop.b[:, None], -loop.k[None, :], 0)
    gm, pm, *_ = ct.stability_margins(sys)
    assert m.gain_margin == pytest.approx(gm, rel=1e-6)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-6)
    dm = ct.disk_margins(sys, np.geomspace(1e-1, 1e1, 40001), skew=0.0)
    assert m.disk_margin == pytest.approx(float(dm[0]), rel=1e-4)
    assert m.to_dict()["computed_on"]["n_modes"] == 1


def test_gain_margin_is_where_the_closed_loop_changes_stability(plant, ctrl):
    m = stability_margins(plant, ctrl)
    loop = linear_loop(plant, ctrl)

    def max_real(g):
        return np.linalg.eigvals(loop.a + g * loop.b[:, None] * loop.k[None, :]).real.max()

    assert max_real(m.gain_margin_lower * 1.001) < 0 < max_real(m.gain_margin_lower * 0.999)


def test_continuous_delay_margin_on_four_modes_is_exact(model, ctrl):
    # a lightly damped higher mode sets the margin (not the first crossover); checked by sampling fast
    p4 = Plant.from_model(model, 4)
    m = stability_margins(p4, ctrl)
    assert m.delay_margin_s < 1e-6 and m.model["n_modes"] == 4
    fast = Implementation(rate_hz=2e8)
    below = spectral_radii(p4, ctrl, Implementation(rate_hz=2e8, delay_seconds=0.9 * m.delay_margin_s), [2e8])
    above = spectral_radii(p4, ctrl, Implementation(rate_hz=2e8, delay_seconds=1.1 * m.delay_margin_s), [2e8])
    assert below[0] < 1.0 < above[0]
    assert fast.delay == 0.0


def test_sampled_delay_margin_is_exact_and_tends_to_continuous(plant, ctrl):
    impl = Implementation(rate_hz=2e6, delay_samples=1)
    m = stability_margins(plant, ctrl, impl)
    assert m.model["sample_rate_hz"] == 2e6 and m.model["delay_s"] == pytest.approx(5e-7)
    extra = m.delay_margin_s
    r = spectral_radii(plant, ctrl, Implementation(rate_hz=2e6, delay_seconds=5e-7 + 0.99 * extra), [2e6])
    s = spectral_radii(plant, ctrl, Implementation(rate_hz=2e6, delay_seconds=5e-7 + 1.01 * extra), [2e6])
    assert r[0] < 1.0 < s[0]
    # at a high rate without delay the hold costs T/2 of the continuous margin
    cont = stability_margins(plant, ctrl).delay_margin_s
    fast = stability_margins(plant, ctrl, Implementation(rate_hz=1e7)).delay_margin_s
    assert fast == pytest.approx(cont - 0.5e-7, rel=2e-3)


def test_lqr_has_its_guaranteed_margins(model):
    # the Kalman inequality |1 + L| >= 1: GM in (1/2, inf), PM >= 60 deg, on the design model
    lqr = design_lqr(model)
    m = stability_margins(Plant.from_model(model), lqr)
    assert m.gain_margin_lower <= 0.5 + 1e-9 and m.gain_margin_upper == math.inf
    assert m.phase_margin_deg >= 60.0 - 1e-9


def test_nmode_design_has_margins():
    model2 = HubBeamModel.from_device(n_modes=2)
    nm = design_nmode_controlled_lagrangian(model2, NModeGains(1.0, 2.106, 7.593, 2.04689, 275.193))
    m = stability_margins(Plant.from_model(model2), nm)
    assert m.stable and m.disk_margin > 0 and math.isfinite(m.delay_margin_s)


def test_unstable_loop_has_no_margins(model, ctrl):
    m = stability_margins(Plant.from_model(model, 4), ctrl, Implementation(rate_hz=2e6, delay_samples=1))
    assert not m.stable and m.to_dict()["disk_margin"] is None


def test_observer_implementation_is_refused(plant, ctrl):
    with pytest.raises(ParameterError, match="state-feedback implementation"):
        stability_margins(plant, ctrl, Implementation(rate_hz=2e6, observer="kalman"))


def test_bad_shapes_are_refused():
    with pytest.raises(ParameterError, match="expected"):
        loop_margins(np.zeros((2, 2)), np.ones(1), np.ones(2))


def test_implement_delay_margin_shares_the_grid(model, ctrl):
    from microbeam.implement.continuous import delay_margin

    p4 = Plant.from_model(model, 4)
    assert delay_margin(linear_loop(p4, ctrl)).delay_s == pytest.approx(
        stability_margins(p4, ctrl).delay_margin_s, rel=1e-9
    )
