"""Configuration-dependent mass matrix and prescribed hub motion: compiled == numpy, limits, engines."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.integrate import HubProfile, PolySystem, integrate_batch, integrate_rk, run_method
from microbeam.integrate.options import SolverOptions
from microbeam.integrate.rhs import rhs_full_np
from microbeam.integrate.scalar import state_derivatives


def random_system(rng, N: int, alpha=0, beta=0, profile=None, mass=True, scale=0.1) -> PolySystem:
    """A random plant with N modes; Et made such that Mff(q) is symmetric (as the physics is)."""
    n = N + 1
    a = rng.normal(size=(n, n))
    M = a @ a.T + n * np.eye(n)
    Ct = rng.normal(size=(N, N, N))
    Ct = 0.5 * (Ct + Ct.transpose(0, 2, 1))
    Z = rng.normal(size=(N,) * 4)
    Z = sum(Z.transpose(p) for p in itertools.permutations(range(4))) / 24
    E = rng.normal(size=(N,) * 4)
    Et = 0.25 * (E + E.transpose(2, 1, 0, 3) + E.transpose(0, 3, 2, 1) + E.transpose(2, 3, 0, 1))
    kw = dict(Minv=np.linalg.inv(M), K=rng.normal(size=(n, n)), C=rng.normal(size=(n,) * 4),
              b=rng.normal(size=n), kq=rng.normal(size=n), kv=rng.normal(size=n), qref=rng.normal(size=n),
              cm=rng.normal(size=n), kc=0.3, tau0=0.1)
    if mass:
        Kc = rng.normal(size=(N, N))
        kw.update(M0=M[:N, :N], mb=M[N, :N], J0=M[N, N], Kc=scale * (Kc + Kc.T), Ct=scale * Ct, Et=scale * Et,
                  Z=scale * Z, alpha=alpha, beta=beta)
    return PolySystem(**kw, profile=profile)


PROFILES = [None, HubProfile.constant_rate(0.4), HubProfile.spin_up(1.3, 5.0), HubProfile.slew(0.7, 3.0)]


@pytest.mark.parametrize("N", [1, 2, 3])
@pytest.mark.parametrize("ab", [(0, 0), (1, 0), (1, 1)])
@pytest.mark.parametrize("profile", PROFILES, ids=["free", "rate", "spin-up", "slew"])
def test_compiled_equals_numpy(N, ab, profile) -> None:
    rng = np.random.default_rng(10 * N + ab[0] + 2 * ab[1])
    s = random_system(rng, N, *ab, profile=profile)
    Y = rng.normal(scale=0.5, size=(6, 2 * (N + 1)))
    t = rng.uniform(0.0, 6.0, 6)
    ydot, tau = state_derivatives(s, t, Y)
    for k in range(6):
        ref, tref = rhs_full_np(t[k], Y[k], s)
        np.testing.assert_allclose(ydot[k], ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
        assert tau[k] == pytest.approx(tref, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("N", [1, 2, 3])
def test_constant_mass_limit_is_todays_rhs(N) -> None:
    rng = np.random.default_rng(N)
    s = random_system(rng, N, 0, 0, mass=True)
    plain = random_system(np.random.default_rng(N), N, mass=False)
    Y = rng.normal(size=(5, 2 * (N + 1)))
    a, ta = state_derivatives(s, np.zeros(5), Y)
    b, tb = state_derivatives(plain, np.zeros(5), Y)
    np.testing.assert_array_equal(a, b)  # the mass fields with alpha = beta = 0 change nothing
    np.testing.assert_array_equal(ta, tb)
    for k in range(5):  # the numpy reference of the constant-mass right-hand side
        ref, tau = rhs_full_np(0.0, Y[k], plain)
        np.testing.assert_allclose(b[k], ref, rtol=1e-13, atol=1e-13)
        assert tb[k] == pytest.approx(tau, rel=1e-14)


def test_profiles_are_consistent() -> None:
    for p in PROFILES[1:]:
        for t in (0.3, 1.7, 2.9, 4.0, 7.0):
            _, thd, thdd = p.motion(t)
            d = 1e-6
            fd0 = (p.motion(t + d)[0] - p.motion(t - d)[0]) / (2 * d)
            fd1 = (p.motion(t + d)[1] - p.motion(t - d)[1]) / (2 * d)
            assert fd0 == pytest.approx(thd, rel=1e-6, abs=1e-8)
            assert fd1 == pytest.approx(thdd, rel=1e-5, abs=1e-7)
    spin = HubProfile.spin_up(2.0, 4.0)
    assert spin.motion(4.0) == pytest.approx((4.0, 2.0, 0.0))
    assert HubProfile.slew(0.5, 2.0).motion(9.0) == (0.5, 0.0, 0.0)
    with pytest.raises(ParameterError, match="needs a duration T > 0"):
        HubProfile.slew(0.5, 0.0)
    with pytest.raises(ParameterError, match="Unknown hub profile kind"):
        HubProfile("wobble")


@pytest.mark.parametrize("method", ["dopri5", "dop853"])
def test_engines_integrate_full_and_prescribed(method) -> None:
    rng = np.random.default_rng(5)
    for profile in (None, HubProfile.spin_up(0.5, 4.0)):
        s = random_system(rng, 2, 1, 1, profile=profile, scale=0.02)
        names = ("Minv", "M0", "mb", "J0", "Kc", "Ct", "Et", "Z", "b", "qref", "cm")
        keep = {f: getattr(s, f) for f in names}
        s = PolySystem(**keep, K=np.diag([1.0, 2.0, 0.0]), C=np.zeros((3,) * 4), kq=np.array([0, 0, -1.0]),
                       kv=np.array([0, 0, -1.0]), kc=0.0, tau0=0.0, alpha=1, beta=1, profile=profile)
        y0 = np.array([0.05, -0.02, 0.0, 0.0, 0.0, 0.0])
        opts = SolverOptions(method=method, rtol=1e-10, atol=1e-12)
        r = integrate_rk(s, y0, 8.0, options=opts)
        ref = run_method(s, y0, 8.0, np.array([8.0]), SolverOptions(method="scipy-DOP853", rtol=1e-12,
                                                                     atol=1e-14))
        assert r.success and ref.status.label == "success"
        np.testing.assert_allclose(r.y_final, ref.y_final, rtol=1e-7, atol=1e-9)
        batch = integrate_batch(PolySystem.stack([s, s]), np.stack([y0, 0.5 * y0]), 8.0, options=opts)
        np.testing.assert_array_equal(batch.y_final[0], r.y_final)  # batched lane == scalar
        if profile is not None:
            assert r.y_final[2] == pytest.approx(profile.motion(8.0)[0], rel=1e-8)  # the hub follows
            assert batch.tau_peak[0] > 0.0  # the torque the motion needs is reported


def test_callable_profile_runs_with_scipy_only() -> None:
    rng = np.random.default_rng(1)
    coded = HubProfile.constant_rate(0.3)
    user = HubProfile.from_callable(lambda t: (0.3 * t, 0.3, 0.0))
    s1 = random_system(rng, 1, 1, 0, profile=coded)
    names = ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm", "kc", "tau0", "M0", "mb", "J0", "Kc", "Ct",
             "Et", "Z")
    s2 = PolySystem(**{f: getattr(s1, f) for f in names}, alpha=1, beta=0, profile=user)
    y0 = np.array([0.01, 0.0, 0.0, 0.3])
    o = SolverOptions(method="scipy-DOP853", rtol=1e-10, atol=1e-12)
    a = run_method(s1, y0, 2.0, np.array([2.0]), o)
    b = run_method(s2, y0, 2.0, np.array([2.0]), o)
    np.testing.assert_allclose(a.y_final, b.y_final, rtol=1e-12)
    with pytest.raises(ParameterError, match="callable hub profile runs with the scipy methods only"):
        integrate_rk(s2, y0, 2.0)


def test_mass_fields_are_validated() -> None:
    rng = np.random.default_rng(2)
    s = random_system(rng, 2, mass=False)
    base = {f: getattr(s, f) for f in ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm", "kc", "tau0")}
    with pytest.raises(ParameterError, match="M0, mb, J0 are missing"):
        PolySystem(**base, alpha=1)
    with pytest.raises(ParameterError, match="mb, J0 missing"):
        PolySystem(**base, M0=np.eye(2))
    with pytest.raises(ParameterError, match="do not match Minv"):
        PolySystem(**base, M0=np.eye(2), mb=np.zeros(2), J0=1.0)
    with pytest.raises(ParameterError, match="alpha = 2 must be 0 or 1"):
        PolySystem(**base, alpha=2)
