"""Clamped-free eigenvalues and eigenfunctions (:mod:`microbeam.model.modes`, eq. 3 of the paper)."""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from scipy.special import roots_legendre

from microbeam.errors import ParameterError
from microbeam.model.basis import basis
from microbeam.model.modes import clamped_free_betas, mode_shapes

# Reference roots of 1 + cos x cosh x = 0 (docs/model.md, textbook values to 8 decimals).
REFERENCE_BETAS = (1.87510407, 4.69409113, 7.85475744, 10.99554073, 14.13716839)


def _mp_betas(n: int, dps: int = 50) -> list[mp.mpf]:
    """Roots of 1 + cos x cosh x (as cos x + sech x) refined in mpmath from asymptotic guesses."""
    with mp.workdps(dps):
        guesses = [mp.mpf("1.875")] + [(2 * r - 1) * mp.pi / 2 for r in range(2, n + 1)]
        return [mp.findroot(lambda x: mp.cos(x) + mp.sech(x), g) for g in guesses]


def _textbook_mp(beta: mp.mpf, xi: float, k: int) -> mp.mpf:
    """k-th xi-derivative of cosh z - cos z - sigma (sinh z - sin z), z = beta xi, in mpmath."""
    sigma = (mp.cosh(beta) + mp.cos(beta)) / (mp.sinh(beta) + mp.sin(beta))
    z = beta * mp.mpf(xi)
    ch = (mp.cosh(z), mp.sinh(z))[k % 2]
    sh = (mp.sinh(z), mp.cosh(z))[k % 2]
    c = (mp.cos(z), -mp.sin(z), -mp.cos(z), mp.sin(z))[k % 4]
    s = (mp.sin(z), mp.cos(z), -mp.sin(z), -mp.cos(z))[k % 4]
    return beta**k * (ch - c - sigma * (sh - s))


def _textbook_float(beta: float, xi: np.ndarray) -> np.ndarray:
    """The same textbook form evaluated naively in double precision."""
    sigma = (math.cosh(beta) + math.cos(beta)) / (math.sinh(beta) + math.sin(beta))
    z = beta * xi
    return np.cosh(z) - np.cos(z) - sigma * (np.sinh(z) - np.sin(z))


# Eigenvalues -----------------------------------------------------------------------------------
def test_first_five_betas_match_reference_values():
    np.testing.assert_allclose(clamped_free_betas(5), REFERENCE_BETAS, rtol=0, atol=5e-9)


def test_betas_are_roots_to_double_precision():
    betas = clamped_free_betas(40)
    mp_betas = _mp_betas(40)
    np.testing.assert_allclose(betas, [float(b) for b in mp_betas], rtol=4e-16, atol=0)
    assert np.all(np.diff(betas) > 2.8)  # distinct, one root per half-period


def test_betas_asymptotics():
    betas = clamped_free_betas(40)
    n = np.arange(1, 41)
    asym = (2 * n - 1) * np.pi / 2
    # First correction: beta_n - (2n-1) pi/2 ~ 2 (-1)^(n+1) exp(-(2n-1) pi/2).
    corr = 2.0 * (-1.0) ** (n + 1) * np.exp(-asym)
    for i in range(2, 8):
        assert betas[i] - asym[i] == pytest.approx(corr[i], rel=1e-3)
    # For large n the roots are (2n-1) pi / 2 to round-off.
    np.testing.assert_allclose(betas[15:], asym[15:], rtol=5e-16, atol=0)
    # ... but not for the low ones (the test can tell them apart).
    assert abs(betas[0] - asym[0]) > 0.3


def test_betas_prefix_consistent_and_array_fresh():
    b12 = clamped_free_betas(12)
    np.testing.assert_array_equal(clamped_free_betas(3), b12[:3])
    b12[0] = 0.0  # the returned array must be a copy, not the cache
    assert clamped_free_betas(12)[0] == pytest.approx(REFERENCE_BETAS[0])


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "3", None])
def test_bad_n_modes_rejected(bad):
    with pytest.raises(ParameterError, match="must be a positive integer"):
        clamped_free_betas(bad)
    with pytest.raises(ParameterError, match="must be a positive integer"):
        mode_shapes(bad, [0.5])


def test_numpy_integer_n_modes_accepted():
    assert clamped_free_betas(np.int64(3)).shape == (3,)


# Eigenfunctions --------------------------------------------------------------------------------
N_HIGH = 12


@pytest.fixture(scope="module")
def high_order_quadrature():
    """Independent single-panel Gauss-Legendre rule (scipy) with 400 points on [0, 1]."""
    x, w = roots_legendre(400)
    return 0.5 * (x + 1.0), 0.5 * w


def test_shape_and_derivative_layout():
    xi = np.linspace(0, 1, 7)
    d = mode_shapes(4, xi)
    assert d.shape == (5, 4, 7)
    assert mode_shapes(4, xi, max_derivative=2).shape == (3, 4, 7)
    np.testing.assert_array_equal(mode_shapes(4, xi, 2), d[:3])
    assert mode_shapes(2, 0.5).shape == (5, 2, 1)


def test_orthonormality_n12(high_order_quadrature):
    x, w = high_order_quadrature
    p = mode_shapes(N_HIGH, x, 0)[0]
    gram = (p * w) @ p.T
    np.testing.assert_allclose(gram, np.eye(N_HIGH), rtol=0, atol=1e-10)


def test_second_derivatives_orthogonal_with_beta4_norm(high_order_quadrature):
    # int phi_r'' phi_s'' = beta_r^4 delta_rs (self-adjointness of d^4 with the clamped-free BCs).
    x, w = high_order_quadrature
    b = clamped_free_betas(N_HIGH)
    p2 = mode_shapes(N_HIGH, x, 2)[2] / b[:, None] ** 2
    np.testing.assert_allclose((p2 * w) @ p2.T, np.eye(N_HIGH), rtol=0, atol=1e-10)


def test_boundary_conditions_n12():
    b = clamped_free_betas(N_HIGH)
    d0 = mode_shapes(N_HIGH, np.array([0.0]))[:, :, 0]
    d1 = mode_shapes(N_HIGH, np.array([1.0]))[:, :, 0]
    scale = b[None, :] ** np.arange(5)[:, None]  # beta^k
    s0, s1 = d0 / scale, d1 / scale
    np.testing.assert_allclose(s0[0], 0.0, atol=1e-12)  # phi(0) = 0
    np.testing.assert_allclose(s0[1], 0.0, atol=1e-12)  # phi'(0) = 0
    np.testing.assert_allclose(s1[2], 0.0, atol=1e-12)  # phi''(1) = 0
    np.testing.assert_allclose(s1[3], 0.0, atol=1e-12)  # phi'''(1) = 0
    # the non-vanishing ones are O(1): phi''(0) = 2 beta^2, phi'''(0) = -2 sigma beta^3
    np.testing.assert_allclose(s0[2], 2.0, rtol=1e-13)
    assert np.all(np.abs(s0[3]) > 1.0)


def test_tip_values_n12():
    tip = mode_shapes(N_HIGH, np.array([1.0]), 0)[0, :, 0]
    r = np.arange(1, N_HIGH + 1)
    np.testing.assert_allclose(tip, 2.0 * (-1.0) ** (r + 1), rtol=0, atol=1e-12)


def test_fourth_derivative_is_beta4_phi():
    xi = np.linspace(0.0, 1.0, 201)
    b = clamped_free_betas(N_HIGH)
    d = mode_shapes(N_HIGH, xi)
    np.testing.assert_allclose(d[4] / b[:, None] ** 4, d[0], rtol=0, atol=1e-12)


def test_derivatives_consistent_with_finite_differences():
    # Each returned derivative is the xi-derivative of the previous one (4th-order central FD).
    xi = np.linspace(0.05, 0.95, 19)
    h = 1e-4
    n = 6
    b = clamped_free_betas(n)
    stencil = [mode_shapes(n, xi + j * h, 4) for j in (-2, -1, 1, 2)]
    d = mode_shapes(n, xi)
    for k in range(4):
        fd = (stencil[0][k] - 8 * stencil[1][k] + 8 * stencil[2][k] - stencil[3][k]) / (12 * h)
        np.testing.assert_allclose(fd / b[:, None] ** (k + 1), d[k + 1] / b[:, None] ** (k + 1), atol=1e-6)


def test_stable_form_matches_high_precision_textbook_form_n12():
    """The stable form agrees with the cosh/cos form evaluated in 50-digit arithmetic.

    At N = 12 (beta L ~ 36.9, e^{beta L} ~ 1e16) the same textbook form evaluated in
    double precision has lost every digit near the tip, which is why the package uses
    the stable form.
    """
    xi = np.linspace(0.0, 1.0, 21)
    betas_mp = _mp_betas(N_HIGH)
    d = mode_shapes(N_HIGH, xi)
    b = clamped_free_betas(N_HIGH)
    with mp.workdps(50):
        for r in (0, 4, 8, 11):
            ref = np.array([[float(_textbook_mp(betas_mp[r], x, k)) for x in xi] for k in range(5)])
            scale = b[r] ** np.arange(5)[:, None]
            np.testing.assert_allclose(d[:, r] / scale, ref / scale, rtol=0, atol=2e-13)
        ref12 = np.array([float(_textbook_mp(betas_mp[-1], x, 0)) for x in xi])
    naive_err = np.max(np.abs(_textbook_float(b[-1], xi) - ref12))
    stable_err = np.max(np.abs(d[0, -1] - ref12))
    assert stable_err < 1e-13
    assert naive_err > 1e-3  # catastrophic cancellation of the float textbook form


def test_moderate_n_textbook_float_still_fine():
    # At moderate N both forms agree (the textbook float form is only bad at high order).
    xi = np.linspace(0.0, 1.0, 21)
    b = clamped_free_betas(4)
    d = mode_shapes(4, xi, 0)[0]
    for r in range(4):
        np.testing.assert_allclose(d[r], _textbook_float(b[r], xi), atol=1e-10)


@pytest.mark.parametrize("bad", [[-0.1], [1.0 + 1e-9], [np.nan], [np.inf]])
def test_xi_outside_unit_interval_rejected(bad):
    with pytest.raises(ParameterError, match=r"must lie in \[0, 1\]"):
        mode_shapes(2, bad)


@pytest.mark.parametrize("bad", [-1, 5])
def test_bad_max_derivative_rejected(bad):
    with pytest.raises(ParameterError, match="max_derivative"):
        mode_shapes(2, [0.5], bad)


# Quadrature grid ----------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 5, 12])
def test_gauss_legendre_grid(n):
    b = basis(n)
    x, w = b.nodes, b.weights
    assert np.all((x > 0) & (x < 1)) and np.all(w > 0)
    assert w.sum() == pytest.approx(1.0, abs=1e-14)
    assert float(w @ x**7) == pytest.approx(1 / 8, rel=1e-13)
    # exact enough for the most oscillatory quartic product: int cos(4 beta_N xi)
    k = 4 * clamped_free_betas(n)[-1]
    assert float(w @ np.cos(k * x)) == pytest.approx(math.sin(k) / k, abs=1e-13)
    with pytest.raises(ValueError):
        x[0] = 0.5  # read-only
    # the running integral is spectrally accurate too
    np.testing.assert_allclose(b.cumulative @ np.cos(k * x), np.sin(k * x) / k, atol=1e-13)
