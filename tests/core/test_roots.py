"""microbeam.roots.brentq: scipy's algorithm step for step, and its refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq as scipy_brentq

from microbeam.errors import ConvergenceError, ParameterError
from microbeam.roots import brentq


def test_same_roots_as_scipy_bit_for_bit():
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(300):
        c = rng.normal(size=4)

        def f(x, c=c):
            return c[0] + c[1] * x + c[2] * x**3 + math.sin(c[3] * x)

        if f(-4.0) * f(4.0) >= 0:
            continue
        for xtol in (1e-14, 2e-12, 1e-5):
            assert brentq(f, -4.0, 4.0, xtol=xtol) == scipy_brentq(f, -4.0, 4.0, xtol=xtol)
            checked += 1
    assert checked > 100


def test_clamped_free_root_and_endpoint_roots():
    root = brentq(lambda x: math.cos(x) * math.cosh(x) + 1.0, 1.0, 2.5, xtol=1e-15)
    assert root == pytest.approx(1.8751040687119611, abs=1e-14)
    assert brentq(lambda x: x - 1.0, 1.0, 3.0) == 1.0
    assert brentq(lambda x: x - 3.0, 1.0, 3.0) == 3.0


def test_refusals():
    with pytest.raises(ParameterError, match="does not bracket a root"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(ParameterError, match="xtol > 0"):
        brentq(lambda x: x, -1.0, 1.0, xtol=0.0)
    with pytest.raises(ConvergenceError, match="did not converge in 2 iterations"):
        brentq(lambda x: x**3 - 0.3, 0.0, 1.0, xtol=1e-15, maxiter=2)
