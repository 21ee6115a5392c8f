"""The one nonlinear-confirmation rule (:mod:`microbeam.verdict`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from microbeam.integrate import Status
from microbeam.verdict import envelope_ratio, nonlinear_stable


def test_ratio_compares_the_last_tenth_with_the_first():
    env = np.exp(-np.linspace(0.0, 1.0, 101))  # windows of 10 samples
    assert envelope_ratio(env) == env[-10:].max() / env[:10].max() == pytest.approx(math.exp(-0.91))
    assert envelope_ratio(np.ones(5)) == 1.0 and envelope_ratio(np.ones(5), min_points=2) == 1.0


def test_ratio_ignores_points_after_a_lane_stopped_and_reports_lanes_with_none_left():
    env = np.array([[2.0, 1.0, 1.0, np.nan], [1.0, np.nan, np.nan, np.nan]])
    np.testing.assert_array_equal(envelope_ratio(env, min_points=2), [0.5, np.inf])
    assert math.isnan(envelope_ratio(np.zeros(20)))


def test_the_verdict_needs_the_horizon_and_a_decaying_envelope():
    assert nonlinear_stable(Status.SUCCESS, 0.5) is True
    assert nonlinear_stable(Status.SUCCESS, 1.0) is False
    assert nonlinear_stable(Status.MAX_STEPS, 0.5) is False
    verdicts = nonlinear_stable(np.array([0, 1, 0]), [0.5, 0.5, math.nan])
    np.testing.assert_array_equal(verdicts, [True, False, False])
