"""Figures of a study: plain matplotlib figures whose lines and bars are the data they were given.

Every value drawn is checked against the input, converted by hand to the unit on the axis label
(pN m for a 100 pN m actuator, ms for a 10 ms run), and the bars against ratios computed here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.figure import Figure

from microbeam.errors import ParameterError
from microbeam.figures.study import comparison_bars, confirmation, decay_over_set, json_number


def _is_plain(fig) -> bool:
    return isinstance(fig, Figure) and getattr(fig.canvas, "manager", None) is None


def test_decay_over_set_draws_one_line_per_design_and_the_zero_line():
    d = np.linspace(-0.1, 0.1, 9)
    deltas = {"tuned": d, "lqr": d[::-1].copy()}
    decay = {"tuned": 5200.0 + 1e4 * d, "lqr": 17711.0 - 3e4 * d[::-1]}
    fig = decay_over_set(deltas, decay, "length")
    assert _is_plain(fig) and len(fig.axes) == 1
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")}
    assert sorted(lines) == ["lqr", "tuned"]
    assert ax.get_ylabel() == "decay rate [1/s]" and ax.get_xlabel() == "relative change of length [%]"
    order = np.argsort(d[::-1])
    np.testing.assert_allclose(lines["lqr"].get_xdata(), 100 * d[::-1][order])
    np.testing.assert_allclose(lines["lqr"].get_ydata(), (17711.0 - 3e4 * d[::-1])[order])
    zero = [ln for ln in ax.get_lines() if ln.get_label().startswith("_") and set(ln.get_ydata()) == {0.0}]
    assert len(zero) == 1
    assert ax.get_ylim()[0] < 0 < ax.get_ylim()[1]
    assert [t.get_text() for t in ax.texts] == ["unstable below 0"]


def test_decay_over_set_refuses_mismatched_input():
    with pytest.raises(ParameterError, match="the same designs"):
        decay_over_set({"a": np.zeros(3)}, {"b": np.zeros(3)}, "length")
    with pytest.raises(ParameterError, match="1-d arrays of one length"):
        decay_over_set({"a": np.zeros(3)}, {"a": np.zeros(4)}, "length")


def test_confirmation_has_three_panels_and_the_actuator_limit():
    t = np.linspace(0.0, 0.01, 101)
    tip = 2e-7 * np.exp(-400 * t) * np.cos(2e4 * t)
    tau = np.clip(-3e-10 * np.sin(2e4 * t), -1e-10, 1e-10)
    energy = 1e-15 * np.exp(-800 * t)
    fig = confirmation(t, tip, tau, energy, 1e-10)
    assert _is_plain(fig) and len(fig.axes) == 3
    a_tip, a_tau, a_e = fig.axes
    assert a_tip.get_ylabel() == "tip deflection [nm]" and a_tau.get_ylabel() == "hub torque [pN m]"
    assert a_e.get_xlabel() == "time [ms]" and a_e.get_yscale() == "log"
    np.testing.assert_allclose(a_tip.get_lines()[0].get_xdata(), t * 1e3)
    np.testing.assert_allclose(a_tip.get_lines()[0].get_ydata(), tip * 1e9)
    np.testing.assert_allclose(a_tau.get_lines()[0].get_ydata(), tau * 1e12)
    dashed = [ln for ln in a_tau.get_lines() if ln.get_linestyle() == "--"]
    assert sorted(float(ln.get_ydata()[0]) for ln in dashed) == pytest.approx([-100.0, 100.0])
    np.testing.assert_allclose(a_e.get_lines()[0].get_ydata(), energy)
    no_limit = confirmation(t, tip, tau, energy, None)
    assert [ln for ln in no_limit.axes[1].get_lines() if ln.get_linestyle() == "--"] == []
    with pytest.raises(ParameterError, match="1-d arrays of one length"):
        confirmation(t, tip[:-1], tau, energy, 1e-10)
    with pytest.raises(ParameterError, match="tau_max must be a positive torque"):
        confirmation(t, tip, tau, energy, -1.0)


def _design(name, decay, disk, rate, torque, delay=1e-6):
    return {"name": name, "worst_case_decay_rate_1_s": decay, "peak_torque_N_m": torque,
            "min_sample_rate_hz": rate, "margins": {"disk_margin": disk, "delay_margin_s": delay}}


def test_comparison_bars_are_ratios_to_the_best_design():
    rows = [_design("tuned", 5200.0, 0.6, 1.2e6, 1e-10), _design("lqr", 17711.0, 1.28, 84e3, 1e-10),
            _design("default", -763.0, 0.151, None, 2e-12, delay="inf")]
    fig = comparison_bars(rows)
    assert _is_plain(fig) and len(fig.axes) == 1
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == ["worst-case decay", "disk margin", "delay margin", "min. sample rate", "peak torque"]
    assert [c.get_label() for c in ax.containers] == ["tuned", "lqr", "default"]
    assert ax.get_yscale() == "log"  # 84e3 / 1.2e6 = 0.07 and 2e-12 / 1e-10 = 0.02
    floor = ax.get_ylim()[0]
    top = {c.get_label(): [b.get_y() + b.get_height() for b in c.patches] for c in ax.containers}
    expect = {"tuned": [5200 / 17711, 0.6 / 1.28, math.nan, 84e3 / 1.2e6, 2e-12 / 1e-10],
              "lqr": [1.0, 1.0, math.nan, 1.0, 2e-12 / 1e-10],
              "default": [math.nan, 0.151 / 1.28, 1.0, math.nan, 1.0]}
    for name, want in expect.items():
        np.testing.assert_allclose(np.array(top[name]), np.array(want), rtol=1e-12)
        assert all(b.get_y() == floor for b in ax.containers[list(expect).index(name)].patches)
    notes = sorted(t.get_text() for t in ax.texts)
    assert notes == ["finite (best: inf)", "finite (best: inf)", "n/a", "unstable"]


def test_comparison_bars_linear_when_close_and_refuses_empty_rows():
    rows = [_design("a", 100.0, 0.5, 1e5, 1e-10), _design("b", 80.0, 0.45, 1.1e5, 1e-10)]
    ax = comparison_bars(rows).axes[0]
    assert ax.get_yscale() == "linear" and ax.get_ylim()[0] == 0.0
    with pytest.raises(ParameterError, match="non-empty list"):
        comparison_bars([])
    with pytest.raises(ParameterError, match="no design has a value"):
        comparison_bars([{"name": "x"}])


def test_json_numbers():
    assert json_number("inf") == math.inf and json_number("-inf") == -math.inf
    assert math.isnan(json_number(None)) and math.isnan(json_number(True)) and json_number(2) == 2.0
