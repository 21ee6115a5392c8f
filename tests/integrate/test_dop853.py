"""DOP853 (and the shared stepping loop): against scipy, exact solutions, order, dense output, statuses."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate._ivp.dop853_coefficients as scipy853
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.integrate._ivp.rk import Dop853DenseOutput
from test_integrate_engine import expm_solution, linear_system, nonlinear_system

from microbeam.integrate import (
    RK_METHODS,
    PIController,
    PolySystem,
    SolverOptions,
    Status,
    integrate_batch,
    integrate_dop853,
    integrate_rk,
)
from microbeam.integrate import tableau_dop853 as tab

#: scipy's controller: I control with exponent 1/(7 + 1), no stretching of the last step
SCIPY_LIKE = PIController(alpha=0.125, beta=0.0, reject_exponent=0.125, stretch=1.0)


def test_tableau_is_scipys_dop853() -> None:
    for name in ("A", "B", "C", "D", "E3", "E5"):
        np.testing.assert_array_equal(getattr(tab, name), getattr(scipy853, name))
    m = RK_METHODS["dop853"]
    assert (m.order, m.error_order, m.n_stages, m.n_dense_stages) == (8, 7, 12, 16)
    np.testing.assert_allclose(m.A[:12].sum(axis=1), m.C[:12], atol=1e-14)
    assert m.B.sum() == pytest.approx(1.0, abs=1e-14)
    assert not m.P.flags.writeable


def test_dense_output_form_is_scipys() -> None:
    """The nested continuous extension equals scipy's Dop853DenseOutput for any stages."""
    m = RK_METHODS["dop853"]
    rng = np.random.default_rng(0)
    K, y0, h = rng.normal(size=(16, 3)), rng.normal(size=3), 0.7
    yn = y0 + h * (m.B @ K[:12])
    F = np.empty((7, 3))
    F[0], F[1], F[2] = yn - y0, h * K[0] - (yn - y0), 2 * (yn - y0) - h * (K[12] + K[0])
    F[3:] = h * scipy853.D @ K
    ref = Dop853DenseOutput(0.0, h, y0, F)
    Q = K.T @ m.P
    for x in (0.0, 0.13, 0.5, 0.91, 1.0):
        val = np.zeros(3)
        for p in range(6, -1, -1):
            val = (val + Q[:, p]) * (x if m.dense_factors[p] == 0 else 1.0 - x)
        np.testing.assert_allclose(y0 + h * val, ref(x * h), rtol=0, atol=1e-14)


@pytest.mark.parametrize("rtol", [1e-6, 1e-8, 1e-10])
def test_same_steps_as_scipy_dop853(rtol: float) -> None:
    """With scipy's controller the engine takes scipy's steps (same accepted/rejected counts)."""
    sysm = nonlinear_system()
    y0 = np.array([0.3, -0.2, 0.1, 0.4])
    opts = SolverOptions(method="dop853", rtol=rtol, atol=rtol * 1e-2, controller=SCIPY_LIKE)
    r = integrate_rk(sysm, y0, 20.0, options=opts)
    s = solve_ivp(sysm.rhs_np, (0.0, 20.0), y0, method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    assert r.success and r.n_accepted == s.t.size - 1
    assert r.n_fev == s.nfev  # 12 per step + 2 for the initial step, like scipy
    np.testing.assert_allclose(r.y_final, s.y[:, -1], rtol=1e-12, atol=1e-13)


def test_exact_linear_solution_and_dense_output() -> None:
    sysm = linear_system(seed=4, n=3)
    y0 = np.array([0.2, -0.1, 0.05, 0.0, 0.1, -0.2])
    t = np.linspace(0.0, 15.0, 301)
    r = integrate_dop853(sysm, y0, 15.0, t, rtol=1e-11, atol=1e-13)
    exact = expm_solution(sysm, y0, t)
    assert r.success and r.n_valid == t.size
    assert np.max(np.abs(r.y_save - exact)) < 2e-10  # dense output included
    loose = integrate_dop853(sysm, y0, 15.0, t, rtol=1e-6, atol=1e-8)
    err = np.max(np.abs(loose.y_save - exact))
    assert 1e-10 < err < 1e-4  # dense output (7th order) within the tolerance of the steps


def test_order_of_convergence_is_eight() -> None:
    sysm = linear_system(seed=2, n=2)
    y0 = np.array([0.3, 0.0, 0.0, 0.2])
    t_end = 4.0
    exact = expm_solution(sysm, y0, np.array([t_end]))[0]
    hs = np.array([1.6, 0.8, 0.4])  # above round-off
    errs = [np.max(np.abs(integrate_dop853(sysm, y0, t_end, fixed_step=h).y_final - exact)) for h in hs]
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 7.5 < slope < 8.8, (errs, slope)


def test_fewer_evaluations_than_dopri5_at_default_tolerance() -> None:
    sysm = nonlinear_system()
    y0 = np.array([0.3, -0.2, 0.1, 0.4])
    ref = solve_ivp(sysm.rhs_np, (0, 50), y0, method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
    a = integrate_rk(sysm, y0, 50.0, method="dopri5")
    b = integrate_rk(sysm, y0, 50.0, method="dop853")
    assert b.n_fev < 0.6 * a.n_fev
    assert np.max(np.abs(b.y_final - ref)) < 10 * np.max(np.abs(a.y_final - ref)) + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "status"),
    [({"max_steps": 3}, Status.MAX_STEPS), ({"bound": 0.31}, Status.DIVERGED)],
)
def test_statuses(kwargs, status) -> None:
    sysm = nonlinear_system()
    y0 = np.array([0.3, -0.2, 0.1, 0.4])
    r = integrate_dop853(sysm, y0, 50.0, **kwargs)
    assert r.status is status and not r.success


def test_nonfinite_status() -> None:
    C = np.zeros((2, 2, 2, 2))
    C[0, 0, 0, 0] = -1.0  # softening cubic: blows up in finite time
    sysm = PolySystem(Minv=np.eye(2), K=np.diag([1.0, 0.0]), C=C, b=np.array([0.0, 1.0]),
                      kq=np.zeros(2), kv=np.zeros(2), qref=np.zeros(2), cm=np.zeros(2), kc=0.0, tau0=0.0)
    r = integrate_dop853(sysm, np.array([3.0, 0, 0, 0]), 50.0, bound=np.inf)
    assert r.status in (Status.NONFINITE, Status.STEP_UNDERFLOW)


def test_batched_dop853_lanes_equal_scalar() -> None:
    rng = np.random.default_rng(9)
    systems = [nonlinear_system(seed=s) for s in range(6)]
    batch = PolySystem.stack(systems)
    y0 = rng.normal(scale=0.2, size=(6, 4))
    te = rng.uniform(5, 20, 6)
    grid = np.linspace(0.0, 4.0, 7)
    summ = integrate_batch(batch, y0, te, method="dop853", t_coarse=grid, chunk=4)
    for k, s in enumerate(systems):
        r = integrate_dop853(s, y0[k], te[k], grid)
        np.testing.assert_array_equal(summ.y_final[k], r.y_final)
        np.testing.assert_array_equal(summ.y_coarse[k], r.y_save)
        assert summ.n_fev[k] == r.n_fev and summ.n_accepted[k] == r.n_accepted
        assert summ.tau_peak[k] == r.peaks[2]


def test_expm_reference_is_consistent() -> None:
    sysm = linear_system(seed=1, n=2)
    y0 = np.array([0.1, 0.0, 0.0, 0.0])
    e = expm_solution(sysm, y0, np.array([0.0, 1.0]))
    assert np.allclose(e[0], y0) and np.all(np.isfinite(scipy.linalg.expm(np.eye(2))))
