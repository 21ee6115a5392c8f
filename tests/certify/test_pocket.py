"""A loop unstable only in a narrow pocket between grid points: the proof finds it, a grid does not.

The device models of the package are monotone in each parameter (their critical changes are one-
sided, so a grid's vertices see them); the pocket is constructed: the damped oscillator
``x'' + a(delta) x' + x = 0`` with ``a(delta) = 1/2 - w^2 / ((delta - delta0)^2 + w^2)``, negative
(unstable) only for ``|delta - delta0| < w``, enclosed by the same Duals, discs and Routh column as
the device loops and searched by the same branch and bound.
"""

from __future__ import annotations

import flint
import numpy as np

from microbeam.certify.dual import variable
from microbeam.certify.polynomials import charpoly, routh_column
from microbeam.certify.search import _signs, branch_and_bound
from microbeam.certify.spectrum import gershgorin_stable
from microbeam.control.tune.uncertainty import parse_uncertainty

D0, W = 0.0123, 0.002  # the pocket (0.0103, 0.0143) lies between the grid points 0 and 0.02


def _matrix(delta):
    a = 0.5 - W**2 / ((delta - D0) ** 2 + W**2)
    return np.array([[0.0, 1.0], [-1.0, -a]], dtype=object)


def _prove(centre, half):
    d = variable(1.0, 0, centre, half) - 1.0  # delta itself, with its gradient
    try:
        a = _matrix(d)
        return gershgorin_stable(a, half, discrete=False) or _signs(routh_column(charpoly(a))) == "stable"
    except ZeroDivisionError:
        return False


def _refute(point):
    x = point[0]
    if np.max(np.linalg.eigvals(np.array(_matrix(x), dtype=float)).real) <= 0:
        return None
    ball = _matrix(flint.arb(x))
    return {"delta": x} if _signs(routh_column(charpoly(ball))) == "unstable" else None


def test_the_grid_misses_the_pocket():
    grid = parse_uncertainty("length=-0.1:0.1").grid(11)[:, 0]
    rates = [np.max(np.linalg.eigvals(np.array(_matrix(x), dtype=float)).real) for x in grid]
    assert max(rates) < 0


def test_the_proof_finds_the_pocket():
    u = parse_uncertainty("length=-0.1:0.1")
    c = branch_and_bound(u, _prove, _refute, max_depth=20, max_boxes=5000)
    assert c.verdict == "counterexample"
    assert abs(c.counterexample["delta"] - D0) < W


def test_outside_the_pocket_it_is_proved():
    c = branch_and_bound(parse_uncertainty("length=-0.1:0.0"), _prove, _refute, max_depth=20, max_boxes=5000)
    assert c.verdict == "proved"
