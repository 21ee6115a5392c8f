"""Fixtures of the digital-implementation tests: the default implementations of docs/implement.md."""

from __future__ import annotations

import pytest

from microbeam.implement import DEFAULT_NOISE, Implementation


@pytest.fixture(scope="session")
def kalman_2mhz() -> Implementation:
    """2 MHz, one sample of delay, Kalman predictor on the hub angle and tip deflection, default noise."""
    return Implementation(2e6, delay_samples=1, observer="kalman", noise=DEFAULT_NOISE)


@pytest.fixture(scope="session")
def state_2mhz() -> Implementation:
    """2 MHz, one sample of delay, the law on the exact state."""
    return Implementation(2e6, delay_samples=1)
