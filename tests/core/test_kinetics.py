"""The kinetic energy of the rotating beam (issue 11): paper, conventional and full kinematics.

* the tensors of :mod:`microbeam.model.kinetics` against a symbolic derivation from the kinematics
  (sympy, a polynomial basis with exact integrals, N = 1 and 2, hub radius and tip mass);
* the limits: ``paper`` with r_h = m_t = 0 is eq. (2) as before, r_h, m_t -> 0 continuously;
* the tip mass against the exact clamped-free-with-tip-mass frequency equation;
* in-plane frequencies on a spinning hub against the published rotating-cantilever table;
* the inextensible nonlinearity against the expansion of the exact curvature energy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.integrals import ModalIntegrals, modal_integrals, symmetrize4
from microbeam.model.kinetics import (
    KINETICS,
    angular_momentum,
    inertia_terms,
    kinetic_energy_at,
    mass_matrix_at,
)
from microbeam.model.modes import tip_mass_betas
from microbeam.model.params import TABLE1, Device
from microbeam.model.spec import ModelSpec

XI = sp.Symbol("xi", real=True)


# --------------------------------------------------------------------------------------------------
# Symbolic reference: kinematics -> kinetic energy, expanded to fourth order
# --------------------------------------------------------------------------------------------------
def exact_integrals(basis: list[sp.Expr]) -> ModalIntegrals:
    """Every modal integral of a polynomial basis on [0, 1], exactly (sympy)."""
    n = len(basis)
    d = [[sp.diff(f, XI, k) for f in basis] for k in range(5)]
    integ = sp.integrate

    def one(f):
        return float(integ(f, (XI, 0, 1)))

    def g(s, t):
        return integ((d[1][s] * d[1][t]).subs(XI, sp.Symbol("z")), (sp.Symbol("z"), 0, XI))

    gm = [[g(s, t) for t in range(n)] for s in range(n)]
    r = range(n)
    arr = np.array
    p1 = d[1]
    f4 = [[[[p1[a] * p1[b] * p1[c] * p1[e] for e in r] for c in r] for b in r] for a in r]
    return ModalIntegrals(
        phi_phi=arr([[one(basis[a] * basis[b]) for b in r] for a in r]),
        xi_phi=arr([one(XI * basis[a]) for a in r]),
        d2d2=arr([[one(d[2][a] * d[2][b]) for b in r] for a in r]),
        d3d3=arr([[one(d[3][a] * d[3][b]) for b in r] for a in r]),
        d2d4=arr([[one(d[2][a] * d[4][b]) for b in r] for a in r]),
        q1111=symmetrize4(arr([[[[one(f4[a][b][c][e]) for e in r] for c in r] for b in r] for a in r])),
        q1122=np.zeros((n,) * 4),
        q1113=np.zeros((n,) * 4),
        tip=arr([float(f.subs(XI, 1)) for f in basis]),
        phi_int=arr([one(f) for f in basis]),
        dd=arr([[one(p1[a] * p1[b]) for b in r] for a in r]),
        cf_radius=arr([[one((1 - XI) * p1[a] * p1[b]) for b in r] for a in r]),
        cf_length=arr([[one((1 - XI**2) / 2 * p1[a] * p1[b]) for b in r] for a in r]),
        coriolis=arr([[[one(basis[a] * gm[b][c]) for c in r] for b in r] for a in r]),
        foreshortening=arr([[[[one(gm[a][b] * gm[c][e]) for e in r] for c in r] for b in r] for a in r]),
        cf4_radius=arr([[[[one((1 - XI) * f4[a][b][c][e]) for e in r] for c in r] for b in r] for a in r]),
        cf4_length=arr([[[[one((1 - XI**2) / 2 * f4[a][b][c][e]) for e in r] for c in r] for b in r]
                        for a in r]),
    )


def symbolic_kinetic_energy(basis, kinetics, L, rho_a, J_h, r_h, m_t):
    """T(q, qdot, theta_dot) from the kinematics of the module docstring, to fourth order."""
    n = len(basis)
    q = sp.symbols(f"q0:{n}")
    qd = sp.symbols(f"qd0:{n}")
    thd, eps = sp.symbols("thd eps")
    z = sp.Symbol("z")
    w = sum(eps * q[r] * basis[r] for r in range(n))  # w(x = L xi), eps counts the order
    wd = sum(eps * qd[r] * basis[r] for r in range(n))
    wx = sp.diff(w, XI) / L
    wxd = sp.diff(wd, XI) / L
    x = L * XI
    alpha, beta = KINETICS[kinetics]
    # foreshortening u(x) = -1/2 int_0^x w'^2 - 1/8 int_0^x w'^4 and its rate (x' = L z)
    u = -L * sp.integrate((wx**2 / 2 + wx**4 / 8).subs(XI, z), (z, 0, XI)) * beta
    ud = -L * sp.integrate((wx * wxd + wx**3 * wxd / 2).subs(XI, z), (z, 0, XI)) * beta
    v1 = ud - thd * w * (alpha if beta == 0 else 1)
    v2 = wd + thd * (r_h + x + u)
    dens = (v1**2 if (alpha or beta) else 0) + v2**2
    beam = rho_a * L * sp.integrate(sp.expand(dens), (XI, 0, 1)) / 2
    tip = m_t * (dens.subs(XI, 1)) / 2
    t = sp.expand(beam + tip + J_h * thd**2 / 2)
    t4 = sum(t.coeff(eps, k) for k in range(5))  # orders 0..4
    return sp.lambdify((q, qd, thd), t4, "numpy")


BASES = {1: [XI**2], 2: [XI**2, XI**3 - XI**2 / 3]}


@pytest.mark.parametrize("n", [1, 2])
@pytest.mark.parametrize("kinetics", list(KINETICS))
def test_kinetic_tensors_match_the_kinematics(n, kinetics):
    L, rho_a, J_h, r_h, m_t = 0.7, 1.3, 0.4, 0.25, 0.35
    device = Device(length=L, width=1.0, thickness=0.1, youngs_modulus=1e3, density=rho_a / 0.1,
                    hub_inertia=J_h, hub_radius=r_h, tip_mass=m_t)
    terms = inertia_terms(device, n, kinetics, integrals=exact_integrals(BASES[n]))
    ref = symbolic_kinetic_energy(BASES[n], kinetics, L, rho_a, J_h, r_h, m_t)
    rng = np.random.default_rng(n)
    for _ in range(5):
        qf, qfd, thd = rng.normal(scale=0.3, size=n), rng.normal(size=n), rng.normal()
        got = kinetic_energy_at(terms, np.append(qf, 0.2), np.append(qfd, thd))
        want = ref(tuple(qf), tuple(qfd), thd)
        assert got == pytest.approx(want, rel=1e-12, abs=1e-14)


def test_paper_kinetics_is_eq2_and_the_mass_is_constant(model):
    t = model.inertia
    assert t.kinetics == "paper" and t.constant_mass
    d = model.device
    expected = np.array([[d.beam_mass, d.mass_per_length * d.length**2 * modal_integrals(1).xi_phi[0]],
                         [0.0, d.hub_inertia + d.mass_per_length * d.length**3 / 3]])
    expected[1, 0] = expected[0, 1]
    np.testing.assert_allclose(model.mass_matrix, expected, rtol=1e-15)
    q = np.array([1e-6, 0.3])
    np.testing.assert_array_equal(mass_matrix_at(t, q), model.mass_matrix)


@pytest.mark.parametrize("kinetics", ["conventional", "full"])
def test_rotation_terms_are_second_order_so_m0_is_the_paper_mass(kinetics):
    full = HubBeamModel.from_device(TABLE1.replace(tip_mass=1e-9, hub_radius=20e-6),
                                    ModelSpec(3, kinetics=kinetics))
    paper = HubBeamModel.from_device(TABLE1.replace(tip_mass=1e-9, hub_radius=20e-6), ModelSpec(3))
    np.testing.assert_array_equal(full.mass_matrix, paper.mass_matrix)
    q = np.array([2e-6, -1e-7, 3e-8, 0.0])
    m = mass_matrix_at(full.inertia, q)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    assert not np.allclose(m, paper.mass_matrix, rtol=1e-13, atol=0)


def test_hub_radius_and_tip_mass_enter_continuously():
    base = HubBeamModel.from_device(TABLE1, ModelSpec(2, kinetics="full"))
    for eps in (1e-6, 1e-9):
        small = HubBeamModel.from_device(TABLE1.replace(hub_radius=eps * TABLE1.length,
                                                        tip_mass=eps * TABLE1.beam_mass),
                                         ModelSpec(2, kinetics="full"))
        for a, b in ((small.mass_matrix[:-1, :-1], base.mass_matrix[:-1, :-1]),
                     (small.mass_matrix[:-1, -1], base.mass_matrix[:-1, -1]),
                     (small.inertia.Kc, base.inertia.Kc), (small.inertia.Ct, base.inertia.Ct)):
            assert np.abs(a - b).max() <= 10 * eps * np.abs(b).max()  # norm-wise: O(eps) change
        np.testing.assert_allclose(small.frequencies_free_hub, base.frequencies_free_hub, rtol=10 * eps)


@pytest.mark.parametrize("mu", [0.5, 1.0])
def test_tip_mass_frequencies_converge_to_the_exact_equation(mu):
    device = TABLE1.replace(tip_mass=mu * TABLE1.beam_mass)
    exact = tip_mass_betas(mu, 2) ** 2 * device.clamped_frequency_scale
    errs = []
    for n in (4, 8, 12):
        w = HubBeamModel.from_device(device, ModelSpec(n, "classical")).frequencies_locked[:2]
        errs.append((w - exact) / exact)
    errs = np.array(errs)
    assert np.all(errs >= -1e-12)  # Rayleigh-Ritz bounds from above
    assert np.all(np.diff(errs[:, 0]) <= 1e-15)  # and converges monotonically
    assert errs[-1, 0] < 2e-5 and errs[-1, 1] < 5e-4  # the slow convergence the free-end basis has


def test_tip_mass_equation_reduces_to_clamped_free():
    np.testing.assert_allclose(tip_mass_betas(0.0, 3), [1.87510407, 4.69409113, 7.85475744], atol=1e-8)
    with pytest.raises(ParameterError, match="mass_ratio = -1 must be finite and >= 0"):
        tip_mass_betas(-1, 2)


# Rotating uniform cantilever, hub radius 0: flapwise (out-of-plane) lambda = omega sqrt(rhoA L^4/EI)
# against the rotation parameter gamma = Omega sqrt(rhoA L^4/EI): five-digit values that agree with the
# published table (Wright et al. 1982, as tabulated by Bir 2009, Table 3a) to its last printed digit.
# Our hub turns in the plane of w: in-plane bending, lambda_in^2 = lambda^2 - gamma^2.
FLAPWISE = {0: (3.5160, 22.0345, 61.6972), 6: (7.3604, 26.8091, 66.6840), 12: (13.1702, 37.6031, 79.6145)}


def krb_like_device() -> Device:
    L, b, h = 1.0, 0.01, 0.01
    return Device(length=L, width=b, thickness=h, youngs_modulus=1e9, density=1000.0, hub_inertia=1.0)


@pytest.mark.parametrize("gamma", sorted(FLAPWISE))
def test_in_plane_frequencies_on_a_spinning_hub_match_the_published_table(gamma):
    d = krb_like_device()
    scale = d.clamped_frequency_scale  # sqrt(EI / (rhoA L^4))
    m = HubBeamModel.from_device(d, ModelSpec(12, "classical", kinetics="full", nonlinearity="inextensible"))
    lam = m.frequencies_rotating(gamma * scale)[:3] / scale
    published = np.sqrt(np.array(FLAPWISE[gamma]) ** 2 - gamma**2)
    np.testing.assert_allclose(lam, published, rtol=2e-4)  # the table's 5 digits


def test_conventional_kinetics_softens_to_the_critical_speed():
    d = krb_like_device()
    scale = d.clamped_frequency_scale
    m = HubBeamModel.from_device(d, ModelSpec(8, "classical", kinetics="conventional"))
    lam1 = m.frequencies_rotating(2.0 * scale)[0] / scale
    assert lam1 == pytest.approx(math.sqrt(1.87510407**4 - 4.0), rel=1e-7)
    assert m.frequencies_rotating(3.6 * scale)[0] < 0  # beyond gamma = (beta_1 L)^2 = 3.516
    paper = HubBeamModel.from_device(d, ModelSpec(8, "classical"))
    np.testing.assert_array_equal(paper.frequencies_rotating(50.0), paper.frequencies_locked)


def test_zero_rate_gives_the_locked_frequencies():
    for kin in KINETICS:
        m = HubBeamModel.from_device(TABLE1, ModelSpec(4, kinetics=kin))
        np.testing.assert_allclose(m.frequencies_rotating(0.0), m.frequencies_locked, rtol=1e-13)


def test_angular_momentum_is_the_hub_row_of_m_qdot():
    m = HubBeamModel.from_device(TABLE1, ModelSpec(2, kinetics="full"))
    q, qd = np.array([1e-6, 2e-7, 0.1]), np.array([0.01, -0.02, 3.0])
    h = angular_momentum(m.inertia, q, qd)
    assert h == pytest.approx(mass_matrix_at(m.inertia, q)[-1] @ qd, rel=1e-14)


def test_inextensible_nonlinearity_is_the_curvature_expansion():
    """1/2 EI int kappa^2 with kappa = w''(1 + w'^2/2): the quartic is 1/2 EI int w''^2 w'^2."""
    m = HubBeamModel.from_device(TABLE1, ModelSpec(2, "classical", nonlinearity="inextensible"))
    ei = TABLE1.youngs_modulus * TABLE1.second_moment
    ints = modal_integrals(2)
    L = TABLE1.length
    np.testing.assert_allclose(m.quartic, 0.5 * ei * ints.q1122 / L**5, rtol=1e-14)
    lin = HubBeamModel.from_device(TABLE1, ModelSpec(2, "classical", nonlinearity="linear"))
    assert not lin.quartic.any()
    np.testing.assert_array_equal(lin.stiffness, m.stiffness)
    # a cantilever's curvature nonlinearity is orders of magnitude below mid-plane stretching
    stretching = HubBeamModel.from_device(TABLE1, ModelSpec(1, "classical"))
    inextensible = HubBeamModel.from_device(TABLE1, ModelSpec(1, "classical", nonlinearity="inextensible"))
    ratio = inextensible.K2 / stretching.K2
    assert 0 < ratio < 1e-4


def test_unknown_options_are_refused():
    with pytest.raises(ParameterError, match="Unknown kinetics 'fast'; valid kinetics are paper, conv"):
        HubBeamModel.from_device(TABLE1, ModelSpec(1, kinetics="fast"))
    with pytest.raises(ParameterError, match="Unknown nonlinearity 'cubic'; valid nonlinearities are"):
        HubBeamModel.from_device(TABLE1, ModelSpec(1, nonlinearity="cubic"))
    with pytest.raises(ParameterError, match=r"Device.tip_mass = -1.0 kg is a mass and must be >= 0"):
        TABLE1.replace(tip_mass=-1.0)
    with pytest.raises(ParameterError, match=r"Device.hub_radius = -1.0 m is a radius and must be >= 0"):
        TABLE1.replace(hub_radius=-1.0)
