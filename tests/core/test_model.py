"""Rayleigh-Ritz hub-beam model (:mod:`microbeam.model.assembly`, eqs. 1-4 of the paper in N modes)."""

from __future__ import annotations

import io
import itertools
import json
import math
import runpy
from contextlib import redirect_stdout
from functools import cache
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest
import sympy as sp

from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.integrals import modal_integrals
from microbeam.model.modes import clamped_free_betas, free_hub_betas
from microbeam.model.params import TABLE1
from microbeam.model.spec import ModelSpec

ROOT = Path(__file__).resolve().parents[2]  # the repository root (tests/core/..)
DPS = 40

# --------------------------------------------------------------------------------------------------
# Independent exact modal integrals (sympy + mpmath, no quadrature)
#
# Each mode is cosh z - cos z - sigma (sinh z - sin z), z = beta xi, i.e. a sum of four
# exponentials c_j e^{lambda_j xi} with lambda = beta (1, -1, i, -i). A product of mode
# derivatives is then a finite sum of exponentials, each integrated exactly with the
# antiderivatives that sympy derives below, in 40-digit arithmetic with the root beta refined
# in mpmath.
# --------------------------------------------------------------------------------------------------
_xi, _lam = sp.Symbol("xi", real=True), sp.Symbol("lam", nonzero=True)
_INT_EXP = sp.lambdify(_lam, sp.integrate(sp.exp(_lam * _xi), (_xi, 0, 1)), "mpmath")
_INT_XI_EXP = sp.lambdify(_lam, sp.integrate(_xi * sp.exp(_lam * _xi), (_xi, 0, 1)), "mpmath")


@cache
def _beta_sigma(r: int) -> tuple[mp.mpf, mp.mpf]:
    with mp.workdps(DPS):
        b = mp.findroot(lambda x: mp.cos(x) + mp.sech(x), mp.mpf(clamped_free_betas(r)[-1]))
        s = (mp.cosh(b) + mp.cos(b)) / (mp.sinh(b) + mp.sin(b))
    return b, s


@cache
def _expo(r: int, k: int) -> tuple[tuple[mp.mpc, mp.mpc], ...]:
    """k-th xi-derivative of mode r (1-based) as ((coefficient, exponent), ...)."""
    with mp.workdps(DPS):
        b, s = _beta_sigma(r)
        lam = (b, -b, mp.mpc(0, b), mp.mpc(0, -b))
        coef = ((1 - s) / 2, (1 + s) / 2, mp.mpc(-1, -s) / 2, mp.mpc(-1, s) / 2)
        return tuple((c * l**k, l) for c, l in zip(coef, lam, strict=True))


def _exact(factors: list[tuple[int, int]], weight_xi: bool = False) -> float:
    """int_0^1 [xi] prod phi_r^(k) dxi for factors [(r, k), ...], exactly."""
    with mp.workdps(DPS):
        total = mp.mpc(0)
        for terms in itertools.product(*(_expo(r, k) for r, k in factors)):
            c = mp.fprod(t[0] for t in terms)
            lam = mp.fsum(t[1] for t in terms)
            if abs(lam) < mp.mpf(10) ** (-25):  # e^{0 xi}
                total += c * (mp.mpf(1) / 2 if weight_xi else 1)
            else:
                total += c * (_INT_XI_EXP(lam) if weight_xi else _INT_EXP(lam))
        assert abs(total.imag) < 1e-20 * max(1.0, abs(total.real))
        return float(total.real)


def _sym4(t: np.ndarray) -> np.ndarray:
    return sum(np.transpose(t, p) for p in itertools.permutations(range(4))) / 24.0


@cache
def _exact_integrals(n: int) -> dict[str, np.ndarray]:
    r = range(1, n + 1)
    out = {
        "phi_phi": np.array([[_exact([(a, 0), (b, 0)]) for b in r] for a in r]),
        "xi_phi": np.array([_exact([(a, 0)], weight_xi=True) for a in r]),
        "d2d2": np.array([[_exact([(a, 2), (b, 2)]) for b in r] for a in r]),
        "d3d3": np.array([[_exact([(a, 3), (b, 3)]) for b in r] for a in r]),
    }
    d24 = np.array([[_exact([(a, 2), (b, 4)]) for b in r] for a in r])
    out["d2d4"] = 0.5 * (d24 + d24.T)
    for name, ks in (("q1111", (1, 1, 1, 1)), ("q1122", (1, 1, 2, 2)), ("q1113", (1, 1, 1, 3))):
        t = np.empty((n,) * 4)
        for idx in itertools.product(r, repeat=4):
            t[tuple(i - 1 for i in idx)] = _exact(list(zip(idx, ks, strict=True)))
        out[name] = _sym4(t)
    return out


def test_exact_integrator_is_exact_on_known_values():
    # Guards the reference itself: orthonormality, int xi phi = 2/beta^2, int phi''^2 = beta^4.
    b1 = float(_beta_sigma(1)[0])
    assert _exact([(1, 0), (1, 0)]) == pytest.approx(1.0, rel=1e-15)
    assert _exact([(1, 0), (2, 0)]) == pytest.approx(0.0, abs=1e-15)
    assert _exact([(1, 0)], weight_xi=True) == pytest.approx(2 / b1**2, rel=1e-15)
    assert _exact([(1, 2), (1, 2)]) == pytest.approx(b1**4, rel=1e-15)


def test_direct_sympy_integration_of_closed_form():
    """Two integrals by sympy.integrate of the cosh/cos closed form itself (kept cheap)."""
    exact = {}
    for r in (1, 2):
        b, s = (sp.Float(v, DPS) for v in _beta_sigma(r))
        z = b * _xi
        phi = sp.cosh(z) - sp.cos(z) - s * (sp.sinh(z) - sp.sin(z))
        exact[r] = float(sp.integrate(_xi * phi, (_xi, 0, 1)).evalf(30))
    ints = modal_integrals(2)
    b = clamped_free_betas(2)
    np.testing.assert_allclose([exact[1], exact[2]], 2.0 / b**2, rtol=1e-14)
    np.testing.assert_allclose(ints.xi_phi, [exact[1], exact[2]], rtol=1e-13)


@pytest.mark.parametrize("n", [1, 2])
def test_modal_integrals_match_exact_integration(n):
    ints = modal_integrals(n)
    ref = _exact_integrals(n)
    for name, value in ref.items():
        got = getattr(ints, name)
        assert got.shape == value.shape, name
        np.testing.assert_allclose(got, value, rtol=1e-12, atol=1e-12 * np.max(np.abs(value)), err_msg=name)
    if n == 1:
        # Values quoted in docs/model.md (beta_1 L = 1.8751...).
        assert ref["q1111"][0, 0, 0, 0] == pytest.approx(28.799862875146768, rel=1e-14)
        assert ref["d2d4"][0, 0] == pytest.approx(10.609919490, rel=1e-9)
    else:
        # cross terms of the symmetric quartic tensor are not zero
        assert abs(ref["q1111"][0, 0, 0, 1]) > 10 and abs(ref["q1122"][0, 0, 1, 1]) > 10


def test_xi_phi_analytic_all_modes():
    b = clamped_free_betas(12)
    np.testing.assert_allclose(modal_integrals(12).xi_phi, 2.0 / b**2, rtol=1e-12)


def test_integration_by_parts_identities_n12():
    """Identities every clamped-free basis must satisfy (they catch quadrature or sign errors).

    int phi_r'' phi_s'''' = -phi_r''(0) phi_s'''(0) - int phi_r''' phi_s'''   (phi''(1) = 0)
    sym int w'^3 w''' = -3 sym int w'^2 w''^2                                  (w'(0) = w''(1) = 0)
    """
    n = 12
    ints = modal_integrals(n)
    b = clamped_free_betas(n)
    from microbeam.model.modes import mode_shapes

    d0 = mode_shapes(n, np.array([0.0]))[:, :, 0]
    bnd = -np.outer(d0[2], d0[3])
    expected = 0.5 * (bnd + bnd.T) - ints.d3d3
    scale = np.outer(b**3, b**3)
    np.testing.assert_allclose(ints.d2d4 / scale, expected / scale, atol=1e-12)
    np.testing.assert_allclose(ints.d2d2 / np.outer(b**2, b**2), np.eye(n), atol=1e-11)
    q = ints.q1113 + 3.0 * ints.q1122
    assert np.max(np.abs(q)) < 1e-10 * np.max(np.abs(ints.q1122))
    np.testing.assert_allclose(ints.tip, 2.0 * (-1.0) ** np.arange(n), atol=1e-12)


# --------------------------------------------------------------------------------------------------
# Mass matrix, K1, K2 (eq. 4)
# --------------------------------------------------------------------------------------------------
def test_mass_matrix_table1_one_mode():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(1))
    d = TABLE1
    rho_a, L = d.density * d.width * d.thickness, d.length
    b1 = clamped_free_betas(1)[0]
    M = m.mass_matrix
    assert M.shape == (2, 2)
    assert M[0, 0] == pytest.approx(rho_a * L, rel=1e-13)
    assert M[0, 1] == M[1, 0] == pytest.approx(rho_a * L**2 * 2.0 / b1**2, rel=1e-13)
    assert M[1, 1] == pytest.approx(d.hub_inertia + rho_a * L**3 / 3.0, rel=1e-14)
    # magnitudes of docs/model.md and docs/architecture.md: m22 ~ 1e-17 kg m^2
    assert 1e-17 < M[1, 1] < 1e-16


@pytest.mark.parametrize("n", [2, 5])
def test_mass_matrix_n_modes(n):
    m = HubBeamModel.from_device(TABLE1, ModelSpec(n, "classical"))
    d = TABLE1
    rho_a, L = d.mass_per_length, d.length
    b = clamped_free_betas(n)
    expected = np.zeros((n + 1, n + 1))
    expected[:n, :n] = rho_a * L * np.eye(n)
    expected[:n, n] = expected[n, :n] = rho_a * L**2 * 2.0 / b**2
    expected[n, n] = d.hub_inertia + rho_a * L**3 / 3
    np.testing.assert_allclose(m.mass_matrix, expected, rtol=1e-12, atol=1e-12 * rho_a * L)
    assert m.n_dof == n + 1
    # the mass matrix does not depend on the theory
    for theory in ("paper", "couple-stress", "strain-gradient"):
        other = HubBeamModel.from_device(TABLE1.replace(length_scale=1e-6, l0=1e-6), ModelSpec(n, theory))
        np.testing.assert_array_equal(other.mass_matrix, m.mass_matrix)


def test_k1_k2_table1():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(1))  # default theory "paper", l = 0
    d = TABLE1
    ei, ea, L = d.youngs_modulus * d.second_moment, d.youngs_modulus * d.area, d.length
    b1 = clamped_free_betas(1)[0]
    k1, k2_model = m.K1, m.K2
    assert k1 == pytest.approx(ei * b1**4 / L**3, rel=1e-12)
    assert m.stiffness.shape == (1, 1) and m.quartic.shape == (1, 1, 1, 1)
    # U4 = EA/8 int w'^4 dx = EA/(8 L^3) q^4 int phi'^4 dxi, and K2 = -4 Q_1111 (hardening: K2 < 0)
    k2 = -ea / (2 * L**3) * 28.799862875146768
    assert k2_model == pytest.approx(k2, rel=1e-12)
    assert k2_model < 0
    assert 1e11 < abs(k2_model) < 1e13  # "cubic ~ 1e12" of docs/architecture.md
    np.testing.assert_allclose(m.cubic_coefficients, 4 * m.quartic, rtol=0)


def test_eq4_force_convention_one_mode():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(1))
    q = np.array([2e-6, 0.3])
    g = m.elastic_force(q)
    assert g[0] == pytest.approx(m.K1 * q[0] - m.K2 * q[0] ** 3, rel=1e-14)
    assert g[1] == 0.0
    # hardening: the cubic term adds to the linear restoring force
    assert g[0] > m.K1 * q[0]


def test_k1_k2_only_for_one_mode():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(2))
    with pytest.raises(ParameterError, match="K1 is defined for the one-mode model"):
        _ = m.K1
    with pytest.raises(ParameterError, match="K2 is defined for the one-mode model"):
        _ = m.K2


@pytest.mark.parametrize(
    ("theory", "changes"),
    [
        ("classical", {}),
        ("paper", {"length_scale": 3e-6}),
        ("strain-gradient", {"l0": 1e-6, "l1": 2e-6, "l2": 3e-6}),
    ],
)
def test_quartic_tensor_fully_symmetric(theory, changes):
    m = HubBeamModel.from_device(TABLE1.replace(**changes), ModelSpec(3, theory))
    q = m.quartic
    for p in itertools.permutations(range(4)):  # symmetric to round-off
        np.testing.assert_allclose(np.transpose(q, p), q, rtol=0, atol=1e-14 * np.abs(q).max())
    np.testing.assert_array_equal(m.stiffness, m.stiffness.T)
    np.testing.assert_array_equal(m.mass_matrix, m.mass_matrix.T)
    assert q[0, 0, 0, 0] > 0 and q[0, 0, 0, 1] != 0


def test_paper_theory_assembly_matches_exact_integrals_n2():
    """K and Q of eq. (1) with l > 0, assembled from the exact N = 2 integrals."""
    l = 3e-6
    d = TABLE1.replace(length_scale=l)
    m = HubBeamModel.from_device(d, ModelSpec(2, "paper"))
    ref = _exact_integrals(2)
    L, ei, ea = d.length, d.youngs_modulus * d.second_moment, d.youngs_modulus * d.area
    k = ei / L**3 * (ref["d2d2"] + (l / L) ** 2 * ref["d2d4"])
    q = ea / (8 * L**3) * ref["q1111"] + ea * l**2 / (4 * L**5) * (ref["q1122"] + ref["q1113"])
    np.testing.assert_allclose(m.stiffness, k, rtol=1e-12, atol=1e-12 * np.abs(k).max())
    np.testing.assert_allclose(m.quartic, q, rtol=1e-11, atol=1e-12 * np.abs(q).max())


# --------------------------------------------------------------------------------------------------
# Energies and forces
# --------------------------------------------------------------------------------------------------
def _fd_gradient(f, q: np.ndarray, h: float) -> np.ndarray:
    """Fourth-order central differences (exact up to round-off for quartic polynomials)."""
    g = np.zeros_like(q)
    for i in range(q.size):
        e = np.zeros_like(q)
        e[i] = h
        g[i] = (f(q - 2 * e) - 8 * f(q - e) + 8 * f(q + e) - f(q + 2 * e)) / (12 * h)
    return g


@pytest.mark.parametrize(
    ("theory", "changes"),
    [
        ("classical", {}),
        ("paper", {"length_scale": 3e-6}),
        ("couple-stress", {"length_scale": 3e-6}),
        ("strain-gradient", {"l0": 1e-6, "l1": 2e-6, "l2": 3e-6}),
    ],
)
def test_elastic_force_is_gradient_of_potential(theory, changes):
    m = HubBeamModel.from_device(TABLE1.replace(**changes), ModelSpec(3, theory))
    rng = np.random.default_rng(1234)
    h = TABLE1.thickness
    for _ in range(5):
        # deflections ~ h make the quartic energy comparable to the quadratic one
        q = np.concatenate([rng.normal(scale=h, size=3), rng.normal(size=1)])
        g = m.elastic_force(q)
        fd = _fd_gradient(lambda x: float(m.potential_energy(x)), q, 1e-2 * h)
        assert fd[-1] == pytest.approx(0.0, abs=1e-14 * np.abs(g).max())
        assert g[-1] == 0.0
        np.testing.assert_allclose(g[:-1], fd[:-1], rtol=1e-8, atol=1e-9 * np.abs(g).max())
        # the nonlinear part matters at these amplitudes (so a wrong factor would fail)
        lin = m.stiffness @ q[:-1]
        assert np.linalg.norm(g[:-1] - lin) > 1e-2 * np.linalg.norm(lin)


def test_energies_batched_and_kinetic():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(3))
    rng = np.random.default_rng(7)
    q = rng.normal(scale=1e-6, size=(4, 2, 4))
    u = m.potential_energy(q)
    assert u.shape == (4, 2)
    assert u[1, 1] == pytest.approx(float(m.potential_energy(q[1, 1])), rel=1e-14)
    assert m.elastic_force(q).shape == q.shape
    qd = rng.normal(size=4)
    assert m.kinetic_energy(qd) == pytest.approx(0.5 * qd @ m.mass_matrix @ qd, rel=1e-14)
    assert float(m.potential_energy(np.zeros(4))) == 0.0
    # potential energy is independent of the hub angle
    q0 = q[0, 0].copy()
    q1 = q0.copy()
    q1[-1] += 1.0
    assert m.potential_energy(q0) == m.potential_energy(q1)


def test_tip_deflection():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(3))
    q = np.array([1e-6, 2e-7, -3e-8, 0.5])
    assert m.tip_deflection(q) == pytest.approx(2 * (1e-6 - 2e-7 - 3e-8), rel=1e-12)


def test_wrong_state_shape():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(2))
    for fn in (m.elastic_force, m.potential_energy, m.kinetic_energy, m.tip_deflection):
        with pytest.raises(ParameterError, match=r"q has 2 entries .* n_dof = 3"):
            fn(np.zeros(2))


def test_from_device_errors():
    with pytest.raises(ParameterError, match=r"device must be a microbeam\.Device, got dict"):
        HubBeamModel.from_device(TABLE1.to_dict(), ModelSpec(1))  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="must be a positive integer"):
        HubBeamModel.from_device(TABLE1, ModelSpec(0))
    with pytest.raises(ParameterError, match="Unknown theory 'euler'; valid theories are paper"):
        HubBeamModel.from_device(TABLE1, ModelSpec(1, "euler"))


def test_model_arrays_read_only_and_rebuild():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(2, "couple-stress"))
    for a in (m.mass_matrix, m.stiffness, m.quartic, m.tip):
        with pytest.raises(ValueError, match="read-only"):
            a[(0,) * a.ndim] = 1.0
    p = m.rebuild(TABLE1.perturbed("length", -0.07))
    assert (p.n_modes, p.theory) == (2, "couple-stress")
    assert p.device.length == pytest.approx(0.93 * TABLE1.length)
    # shorter beam: stiffer (K ~ 1/L^3)
    assert p.stiffness[0, 0] == pytest.approx(m.stiffness[0, 0] / 0.93**3, rel=1e-12)


def test_summary_is_json_serialisable():
    s1 = HubBeamModel.from_device(TABLE1, ModelSpec(1)).summary()
    json.dumps(s1)
    assert s1["K2"] < 0 and s1["n_modes"] == 1
    assert s1["frequencies_locked_hz"][0] == pytest.approx(s1["frequencies_locked_rad_s"][0] / (2 * math.pi))
    s2 = HubBeamModel.from_device(TABLE1, ModelSpec(2)).summary()
    assert "K1" not in s2 and len(s2["frequencies_free_hub_rad_s"]) == 2


# --------------------------------------------------------------------------------------------------
# Natural frequencies
# --------------------------------------------------------------------------------------------------
def test_locked_frequencies_classical_n6():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(6, "classical"))
    expected = clamped_free_betas(6) ** 2 * TABLE1.clamped_frequency_scale
    np.testing.assert_allclose(m.frequencies_locked, expected, rtol=1e-10)
    assert m.omega1 == pytest.approx(expected[0], rel=1e-12)
    ei, rho_a, L = TABLE1.youngs_modulus * TABLE1.second_moment, TABLE1.mass_per_length, TABLE1.length
    assert m.omega1 == pytest.approx(1.87510407**2 * math.sqrt(ei / (rho_a * L**4)), rel=1e-8)


def _free_betas_of_model(m: HubBeamModel) -> np.ndarray:
    return np.sqrt(m.frequencies_free_hub / m.device.clamped_frequency_scale)


@pytest.mark.parametrize("j", [None, 0.05, 20.0])
def test_free_hub_frequencies_converge_from_above(j):
    device = (
        TABLE1 if j is None else TABLE1.replace(hub_inertia=j * TABLE1.mass_per_length * TABLE1.length**3)
    )
    exact = free_hub_betas(device.hub_inertia_ratio, 12)
    by_n = {n: _free_betas_of_model(HubBeamModel.from_device(device, ModelSpec(n, "classical")))
            for n in range(1, 13)}
    for n, bl in by_n.items():
        assert bl.shape == (n,)
        # Rayleigh-Ritz upper bounds (allowing for round-off)
        assert np.all(bl >= exact[:n] * (1 - 1e-12)), n
    for i in range(3):
        seq = np.array([by_n[n][i] for n in range(i + 1, 13)])
        assert np.all(np.diff(seq) <= 1e-12 * seq[0]), (i, seq)  # monotone non-increasing in N
    np.testing.assert_allclose(by_n[12][:3], exact[:3], rtol=1e-6)
    # the approximation really improves with N: N = 1 is visibly worse than N = 12
    assert (by_n[1][0] - exact[0]) > 100 * abs(by_n[12][0] - exact[0])


def test_free_hub_above_locked_for_one_mode():
    # A free hub of finite inertia stiffens the first flexible mode of the arm relative to
    # the clamped (locked) beam (the beam swings against the hub).
    m = HubBeamModel.from_device(TABLE1, ModelSpec(1, "classical"))
    assert m.frequencies_free_hub[0] > m.frequencies_locked[0]
    # N = 1 closed form: omega^2 = K1 m22 / (m11 m22 - m12^2)
    M = m.mass_matrix
    w2 = m.K1 * M[1, 1] / (M[0, 0] * M[1, 1] - M[0, 1] ** 2)
    assert m.frequencies_free_hub[0] == pytest.approx(math.sqrt(w2), rel=1e-12)
    assert m.frequencies_locked[0] == pytest.approx(math.sqrt(m.K1 / M[0, 0]), rel=1e-12)


def test_free_hub_betas_limits():
    # J = 0: pinned-free beam, tan x = tanh x
    np.testing.assert_allclose(free_hub_betas(0.0, 2), [3.92660231, 7.06858275], atol=5e-9)
    x = free_hub_betas(0.0, 6)
    np.testing.assert_allclose(np.tan(x), np.tanh(x), atol=1e-12)
    # J -> infinity: clamped-free beam
    np.testing.assert_allclose(free_hub_betas(1e10, 5), clamped_free_betas(5), rtol=1e-9)
    # monotone decreasing in J between the two limits
    prev = free_hub_betas(0.0, 3)
    for j in (1e-3, 0.1, 1.0, 10.0, 1e3):
        cur = free_hub_betas(j, 3)
        assert np.all(cur < prev) and np.all(cur > clamped_free_betas(3))
        prev = cur


def test_free_hub_betas_are_roots_of_frequency_equation():
    j = TABLE1.hub_inertia_ratio
    x = free_hub_betas(j, 8)
    with mp.workdps(30):
        for xr in x:
            xm = mp.mpf(xr)
            f = j * xm**3 * (1 + mp.cos(xm) * mp.cosh(xm))
            f += mp.sin(xm) * mp.cosh(xm) - mp.cos(xm) * mp.sinh(xm)
            scale = j * xm**3 * mp.cosh(xm)
            assert abs(f / scale) < 1e-13
    assert np.all(np.diff(x) > 2.5)
    assert x[0] == pytest.approx(2.01098895, abs=1e-8)


@pytest.mark.parametrize("bad", [-1e-3, math.nan, math.inf])
def test_free_hub_betas_bad_ratio(bad):
    with pytest.raises(ParameterError, match=r"hub_inertia_ratio = .* must be finite and >= 0"):
        free_hub_betas(bad, 2)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_free_hub_betas_bad_count(bad):
    with pytest.raises(ParameterError, match=r"n_roots = .* must be a positive integer"):
        free_hub_betas(1.0, bad)


def test_free_hub_betas_many_roots_no_overflow():
    x = free_hub_betas(1.0, 300)  # beyond x = 710, where cosh overflows a double
    assert x.shape == (300,)
    assert x[-1] == pytest.approx(599 * math.pi / 2, rel=1e-9)


# --------------------------------------------------------------------------------------------------
# The convergence table of docs/model.md
# --------------------------------------------------------------------------------------------------
def test_convergence_table_script():
    out = io.StringIO()
    with redirect_stdout(out):
        runpy.run_path(str(ROOT / "scripts" / "convergence_table.py"), run_name="__main__")
    text = out.getvalue()
    rows = [line for line in text.splitlines() if line.startswith("| ") and line[2:4].strip().isdigit()]
    assert len(rows) >= 12
    doc = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    assert "python scripts/convergence_table.py" in doc
    # The N = 1 row (far from round-off) is reproduced verbatim in the doc.
    assert rows[0] in doc
    exact = free_hub_betas(TABLE1.hub_inertia_ratio, 1)[0]
    assert f"{exact:.10f}" in text
