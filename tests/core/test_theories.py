"""Potential-energy theories (:mod:`microbeam.model.theories`) and their effect on the model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.integrals import modal_integrals
from microbeam.model.modes import clamped_free_betas
from microbeam.model.params import TABLE1, Device
from microbeam.model.spec import ModelSpec, Theory
from microbeam.model.theories import (
    THEORIES,
    EnergyCoefficients,
    energy_coefficients,
    with_length_scale,
)

ALL_THEORIES = ("paper", "classical", "couple-stress", "strain-gradient")
SIZE_THEORIES = ("paper", "couple-stress", "strain-gradient")


# Coefficients ----------------------------------------------------------------------------------
def test_registry_names():
    assert tuple(THEORIES) == ALL_THEORIES
    for name in ALL_THEORIES:
        assert Theory.parse(name) == name and isinstance(Theory.parse(name), Theory)


@pytest.mark.parametrize("bad", ["foo", "Paper", "", "couple_stress"])
def test_unknown_theory_lists_valid_ones(bad):
    msg = rf"Unknown theory '{bad}'; valid theories are paper, classical, couple-stress, strain-gradient"
    with pytest.raises(ParameterError, match=msg):
        energy_coefficients(TABLE1, bad)
    with pytest.raises(ParameterError, match=msg):
        with_length_scale(TABLE1, bad, 0.0)


def test_coefficients_of_every_theory():
    d = TABLE1.replace(length_scale=1.5e-6, l0=0.5e-6, l1=1e-6, l2=2e-6, poisson_ratio=0.3)
    E, A, I = d.youngs_modulus, d.area, d.second_moment
    mu = E / (2 * 1.3)
    l, l0, l1, l2 = 1.5e-6, 0.5e-6, 1e-6, 2e-6
    _assert_coeffs(
        energy_coefficients(d, "paper"),
        EnergyCoefficients(E * I, 0.0, E * I * l**2, E * A / 8, E * A * l**2 / 4, E * A * l**2 / 4),
    )
    _assert_coeffs(energy_coefficients(d, "classical"), EnergyCoefficients(E * I, d1111=E * A / 8))
    _assert_coeffs(
        energy_coefficients(d, "couple-stress"), EnergyCoefficients(E * I + mu * A * l**2, d1111=E * A / 8)
    )
    _assert_coeffs(
        energy_coefficients(d, "strain-gradient"),
        EnergyCoefficients(
            c22=E * I + mu * A * (2 * l0**2 + 8 / 15 * l1**2 + l2**2),
            c33=mu * I * (2 * l0**2 + 4 / 5 * l1**2),
            d1111=E * A / 8,
            d1122=mu * A * (2 * l0**2 + 4 / 5 * l1**2) / 2,
        ),
    )


def _t(c: EnergyCoefficients) -> tuple[float, ...]:
    return (c.c22, c.c33, c.c24, c.d1111, c.d1122, c.d1113)


def _assert_coeffs(a: EnergyCoefficients, b: EnergyCoefficients) -> None:
    for name, x, y in zip(("c22", "c33", "c24", "d1111", "d1122", "d1113"), _t(a), _t(b), strict=True):
        assert x == pytest.approx(y, rel=1e-14, abs=0.0), name


def test_theories_ignore_foreign_length_scales():
    # paper / couple-stress use Device.length_scale only; strain-gradient uses l0, l1, l2 only.
    d = TABLE1.replace(l0=1e-6, l1=1e-6, l2=1e-6)
    assert energy_coefficients(d, "paper") == energy_coefficients(TABLE1, "paper")
    assert energy_coefficients(d, "couple-stress") == energy_coefficients(TABLE1, "couple-stress")
    d = TABLE1.replace(length_scale=1e-6)
    assert energy_coefficients(d, "strain-gradient") == energy_coefficients(TABLE1, "strain-gradient")
    assert energy_coefficients(d, "classical") == energy_coefficients(TABLE1, "classical")


# with_length_scale -----------------------------------------------------------------------------
def test_with_length_scale_rules():
    assert with_length_scale(TABLE1, "classical", 0.0) is TABLE1
    with pytest.raises(ParameterError, match="theory 'classical' has no length scale"):
        with_length_scale(TABLE1, "classical", 1e-6)
    for theory in ("paper", "couple-stress"):
        d = with_length_scale(TABLE1, theory, 2e-6)
        assert d.length_scale == 2e-6 and (d.l0, d.l1, d.l2) == (0.0, 0.0, 0.0)
    d = with_length_scale(TABLE1, "strain-gradient", 2e-6)
    assert (d.l0, d.l1, d.l2) == (2e-6, 2e-6, 2e-6) and d.length_scale == 0.0
    with pytest.raises(ParameterError, match=r"length_scale = .* must be >= 0"):
        with_length_scale(TABLE1, "paper", -1e-6)
    with pytest.raises(ParameterError, match=r"l0 = .* must be >= 0"):
        with_length_scale(TABLE1, "strain-gradient", -1e-6)


# Couple-stress frequency ratio -----------------------------------------------------------------
@pytest.mark.parametrize("l_over_h", [0.2, 0.5, 1.0, 2.0])
@pytest.mark.parametrize("nu", [0.1, 0.27, 0.45])
def test_couple_stress_frequency_ratio(l_over_h, nu):
    base = TABLE1.replace(poisson_ratio=nu)
    d = base.replace(length_scale=l_over_h * base.thickness)
    ratio = math.sqrt(1 + 6 * l_over_h**2 / (1 + nu))
    cl = HubBeamModel.from_device(base, ModelSpec(3, "classical"))
    cs = HubBeamModel.from_device(d, ModelSpec(3, "couple-stress"))
    np.testing.assert_allclose(cs.frequencies_locked / cl.frequencies_locked, ratio, rtol=1e-12)
    np.testing.assert_allclose(cs.frequencies_free_hub / cl.frequencies_free_hub, ratio, rtol=1e-12)
    np.testing.assert_allclose(cs.quartic, cl.quartic, rtol=0)  # stretching is unchanged


# l -> 0 recovers the classical model -----------------------------------------------------------
@pytest.mark.parametrize("theory", SIZE_THEORIES)
def test_zero_length_scale_is_classical(theory):
    cl = HubBeamModel.from_device(TABLE1, ModelSpec(4, "classical"))
    m = HubBeamModel.from_device(with_length_scale(TABLE1, theory, 0.0), ModelSpec(4, theory))
    np.testing.assert_array_equal(m.mass_matrix, cl.mass_matrix)
    np.testing.assert_array_equal(m.stiffness, cl.stiffness)
    np.testing.assert_array_equal(m.quartic, cl.quartic)
    np.testing.assert_array_equal(m.frequencies_locked, cl.frequencies_locked)


@pytest.mark.parametrize("theory", SIZE_THEORIES)
def test_length_scale_to_zero_converges_like_l_squared(theory):
    cl = HubBeamModel.from_device(TABLE1, ModelSpec(4, "classical"))
    h = TABLE1.thickness
    dk, dq = [], []
    for k in range(4):
        m = HubBeamModel.from_device(with_length_scale(TABLE1, theory, h * 10.0**-k), ModelSpec(4, theory))
        dk.append(np.abs(m.stiffness - cl.stiffness).max() / np.abs(cl.stiffness).max())
        dq.append(np.abs(m.quartic - cl.quartic).max() / np.abs(cl.quartic).max())
        np.testing.assert_array_equal(m.mass_matrix, cl.mass_matrix)
    dk, dq = np.array(dk), np.array(dq)
    assert dk[0] > 1e-6  # the length scale does change K at l = h
    np.testing.assert_allclose(dk[:-1] / dk[1:], 100.0, rtol=1e-4)  # O(l^2)
    if theory == "couple-stress":
        assert np.all(dq == 0.0)
    else:
        assert dq[0] > 1e-6
        np.testing.assert_allclose(dq[:-1] / dq[1:], 100.0, rtol=1e-4)


def test_strain_gradient_with_l0_l1_zero_is_couple_stress():
    for l in (0.3e-6, 3e-6, 10e-6):
        sg = HubBeamModel.from_device(TABLE1.replace(l2=l), ModelSpec(4, "strain-gradient"))
        cs = HubBeamModel.from_device(TABLE1.replace(length_scale=l), ModelSpec(4, "couple-stress"))
        np.testing.assert_allclose(sg.stiffness, cs.stiffness, rtol=1e-15, atol=0)
        np.testing.assert_array_equal(sg.quartic, cs.quartic)
        np.testing.assert_allclose(sg.frequencies_free_hub, cs.frequencies_free_hub, rtol=1e-14)
    # ... but l0 or l1 make a difference (and stiffen)
    sg4 = ModelSpec(4, "strain-gradient")
    base = HubBeamModel.from_device(TABLE1.replace(l2=3e-6), sg4).frequencies_locked
    for name in ("l0", "l1"):
        f = HubBeamModel.from_device(TABLE1.replace(l2=3e-6, **{name: 1e-6}), sg4).frequencies_locked
        assert np.all(f > base * (1 + 1e-4)), name


# Paper theory (eq. 1 as written) ---------------------------------------------------------------
def test_paper_length_scale_softens_stretching_and_stiffens_first_mode():
    # int w'^3 w''' = -3 int w'^2 w''^2 for clamped-free w: the l^2 quartic part is -EA l^2/2 int w'^2 w''^2
    l = TABLE1.thickness
    cl = HubBeamModel.from_device(TABLE1, ModelSpec(1, "classical"))
    pa = HubBeamModel.from_device(TABLE1.replace(length_scale=l), ModelSpec(1, "paper"))
    ints = modal_integrals(1)
    L, EA = TABLE1.length, TABLE1.youngs_modulus * TABLE1.area
    expected = cl.quartic[0, 0, 0, 0] - EA * l**2 / (2 * L**5) * ints.q1122[0, 0, 0, 0]
    assert pa.quartic[0, 0, 0, 0] == pytest.approx(expected, rel=1e-12)
    assert pa.quartic[0, 0, 0, 0] < cl.quartic[0, 0, 0, 0]
    assert pa.K2 > cl.K2  # less negative: less hardening
    # int phi_1'' phi_1'''' = 10.61 > 0: the paper's l stiffens the one-mode model
    k1_paper, k1_classical = pa.K1, cl.K1
    b1 = clamped_free_betas(1)[0]
    assert k1_paper == pytest.approx(k1_classical * (1 + (l / L) ** 2 * 10.609919490 / b1**4), rel=1e-9)


def _min_eig_scaled(k: np.ndarray) -> float:
    s = 1.0 / np.sqrt(np.abs(np.diag(k)))
    return float(np.linalg.eigvalsh(k * np.outer(s, s)).min())


def test_paper_stiffness_one_mode_positive_for_any_l():
    for ratio in (0.0, 0.1, 1.0, 10.0):
        d = TABLE1.replace(length_scale=ratio * TABLE1.length)
        assert HubBeamModel.from_device(d, ModelSpec(1, "paper")).K1 > 0


@pytest.mark.parametrize("n", [2, 3, 4, 6, 8, 12])
def test_paper_stiffness_loses_definiteness_beyond_one_over_beta_n(n):
    """K of eq. (1) is PSD for l/L <= 1/beta_N and indefinite for l/L >= 1.25/beta_N (N >= 2)."""
    bn = clamped_free_betas(n)[-1]
    L = TABLE1.length
    ok = HubBeamModel.from_device(TABLE1.replace(length_scale=L / bn), ModelSpec(n, "paper"))
    bad = HubBeamModel.from_device(TABLE1.replace(length_scale=1.25 * L / bn), ModelSpec(n, "paper"))
    assert _min_eig_scaled(ok.stiffness) > 0
    assert _min_eig_scaled(bad.stiffness) < 0
    assert bad.frequencies_locked[0] < 0  # reported as -sqrt(|lambda|)
    assert np.all(ok.frequencies_locked > 0)


# Property tests --------------------------------------------------------------------------------
def _log_uniform(lo: float, hi: float):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)


@st.composite
def devices(draw) -> Device:
    """Valid devices within a few decades of Table 1, length scales up to the thickness."""
    h = draw(_log_uniform(0.3e-6, 30e-6))
    scales = [draw(st.floats(0.0, 1.0)) * h for _ in range(4)]
    return Device(
        length=draw(_log_uniform(50e-6, 5e-3)),
        width=draw(_log_uniform(3e-6, 300e-6)),
        thickness=h,
        youngs_modulus=draw(_log_uniform(1e9, 1e12)),
        density=draw(_log_uniform(500.0, 2e4)),
        hub_inertia=draw(_log_uniform(2.6e-20, 2.6e-14)),
        length_scale=scales[0],
        l0=scales[1],
        l1=scales[2],
        l2=scales[3],
        poisson_ratio=draw(st.floats(1e-3, 0.45, exclude_max=True)),
    )


def _assert_spd(m: np.ndarray) -> None:
    np.testing.assert_array_equal(m, m.T)
    s = 1.0 / np.sqrt(np.diag(m))
    scaled = m * np.outer(s, s)
    np.linalg.cholesky(scaled)  # raises LinAlgError if not positive definite
    assert np.linalg.eigvalsh(scaled).min() > 0


PROPERTY = settings(max_examples=30, deadline=None)


@PROPERTY
@given(
    device=devices(),
    n=st.sampled_from([1, 2, 3, 6]),
    theory=st.sampled_from(["classical", "couple-stress", "strain-gradient"]),
)
def test_mass_spd_and_stiffness_psd(device, n, theory):
    m = HubBeamModel.from_device(device, ModelSpec(n, theory))
    _assert_spd(m.mass_matrix)
    np.testing.assert_array_equal(m.stiffness, m.stiffness.T)
    # PSD (in fact positive definite) after diagonal scaling
    assert _min_eig_scaled(m.stiffness) > -1e-12
    assert np.all(np.diag(m.stiffness) > 0)
    assert np.all(m.frequencies_locked > 0) and np.all(m.frequencies_free_hub > 0)
    # the stretching energy of these theories is non-negative
    q = np.random.default_rng(0).normal(scale=device.thickness, size=(8, n + 1))
    quartic = m.potential_energy(q) - 0.5 * np.einsum("ir,rs,is->i", q[:, :-1], m.stiffness, q[:, :-1])
    assert np.all(quartic >= -1e-12 * np.abs(quartic).max())


@PROPERTY
@given(device=devices(), n=st.sampled_from([1, 2, 3, 6, 12]), frac=st.floats(0.0, 1.0))
def test_paper_stiffness_psd_below_threshold(device, n, frac):
    # Eq. (1) as written: PSD for l / L <= 1 / beta_N (see docs/model.md for the threshold).
    d = device.replace(length_scale=frac * device.length / clamped_free_betas(n)[-1])
    m = HubBeamModel.from_device(d, ModelSpec(n, "paper"))
    _assert_spd(m.mass_matrix)
    np.testing.assert_array_equal(m.stiffness, m.stiffness.T)
    assert _min_eig_scaled(m.stiffness) > -1e-12
