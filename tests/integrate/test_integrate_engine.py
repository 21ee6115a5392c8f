"""Tests of the scalar compiled DOPRI5 engine and of the polynomial system."""

from __future__ import annotations

import re

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import RK45, solve_ivp
from scipy.integrate._ivp.common import select_initial_step

from microbeam.errors import IntegrationError, ParameterError
from microbeam.integrate import DEFAULT_OPTIONS, EngineResult, PolySystem, Status, integrate_dopri5
from microbeam.integrate import tableau as tab
from microbeam.integrate.rhs import torque_np
from microbeam.integrate.scalar import state_derivatives


def random_spd_inverse(rng: np.random.Generator, n: int) -> np.ndarray:
    """Inverse of a random symmetric positive definite mass matrix."""
    a = rng.normal(size=(n, n))
    return np.linalg.inv(a @ a.T + n * np.eye(n))


def nonlinear_system(seed: int = 0) -> PolySystem:
    """The n = 2 nonlinear test system of the integrator specification."""
    rng = np.random.default_rng(seed)
    C = np.zeros((2, 2, 2, 2))
    C[0, 0, 0, 0] = 0.3
    return PolySystem(
        Minv=random_spd_inverse(rng, 2),
        K=np.diag([1.0, 0.0]),
        C=C,
        b=np.array([0.2, 1.0]),
        kq=np.array([-0.5, -1.0]),
        kv=np.array([-0.1, -0.4]),
        qref=np.array([0.0, 0.5]),
        cm=np.array([1.0, 0.0]),
        kc=0.05,
        tau0=0.0,
    )


def linear_system(seed: int = 1, n: int = 3) -> PolySystem:
    """A damped linear system (C = 0, kc = 0) with a reference and a torque offset."""
    rng = np.random.default_rng(seed)
    K = np.diag(np.append(rng.uniform(1.0, 4.0, n - 1), 0.0))
    return PolySystem(
        Minv=random_spd_inverse(rng, n),
        K=K,
        C=np.zeros((n, n, n, n)),
        b=np.append(rng.normal(scale=0.2, size=n - 1), 1.0),
        kq=np.append(np.zeros(n - 1), -1.5),
        kv=-np.abs(rng.uniform(0.2, 0.6, n)),
        qref=np.append(np.zeros(n - 1), 0.4),
        cm=np.zeros(n),
        kc=0.0,
        tau0=0.05,
    )


def affine_matrix(sys: PolySystem) -> np.ndarray:
    """Augmented (2n+1) matrix M with [y, 1]' = M [y, 1] for a linear system."""
    n = sys.n
    Minv, K, _, b, kq, kv, qref, _, _, tau0 = sys.params()
    M = np.zeros((2 * n + 1, 2 * n + 1))
    M[:n, n : 2 * n] = np.eye(n)
    M[n : 2 * n, :n] = Minv @ (np.outer(b, kq) - K)
    M[n : 2 * n, n : 2 * n] = Minv @ np.outer(b, kv)
    M[n : 2 * n, -1] = Minv @ b * (tau0 - kq @ qref)
    return M


def expm_solution(sys: PolySystem, y0: np.ndarray, t: np.ndarray) -> np.ndarray:
    M = affine_matrix(sys)
    z0 = np.append(y0, 1.0)
    return np.array([(scipy.linalg.expm(M * ti) @ z0)[:-1] for ti in t])


def scaled_error(y: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(y - ref) / (1.0 + np.abs(ref))))


# ---------------------------------------------------------------------------------------
# tableau and right-hand side
# ---------------------------------------------------------------------------------------


def test_tableau_is_scipys_rk45() -> None:
    for name in ("A", "B", "C", "E", "P"):
        np.testing.assert_array_equal(getattr(tab, name), getattr(RK45, name))
    np.testing.assert_allclose(tab.A.sum(axis=1), tab.C, atol=1e-15)
    assert tab.B.sum() == pytest.approx(1.0, abs=1e-15)
    assert tab.B_HAT.sum() == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(tab.B_HAT - np.append(tab.B, 0.0), tab.E, atol=1e-17)
    # the continuous extension ends on the 5th-order solution
    np.testing.assert_allclose(tab.P.sum(axis=1), np.append(tab.B, 0.0), atol=1e-14)
    assert not tab.P.flags.writeable


def test_compiled_rhs_and_torque_match_numpy() -> None:
    rng = np.random.default_rng(5)
    n = 3
    sys = PolySystem(
        Minv=random_spd_inverse(rng, n),
        K=rng.normal(size=(n, n)),
        C=rng.normal(size=(n, n, n, n)),
        b=rng.normal(size=n),
        kq=rng.normal(size=n),
        kv=rng.normal(size=n),
        qref=rng.normal(size=n),
        cm=rng.normal(size=n),
        kc=0.7,
        tau0=-0.2,
    )
    Y = rng.normal(size=(20, 2 * n))
    taus = torque_np(Y, sys)
    assert taus.shape == (20,)
    ydot, tau = state_derivatives(sys, np.zeros(20), Y)  # the right-hand side every kernel compiles
    for k, (y, tau_ref) in enumerate(zip(Y, taus, strict=True)):
        np.testing.assert_allclose(ydot[k], sys.rhs_np(0.0, y), rtol=1e-13, atol=1e-13)
        assert tau[k] == pytest.approx(tau_ref, rel=1e-13, abs=1e-13)
    assert torque_np(Y[0], sys.params()) == pytest.approx(taus[0], rel=1e-14)
    with pytest.raises(ParameterError, match=r"states of length 2n = 6"):
        torque_np(np.zeros((4, 5)), sys)


def test_polysystem_is_validated_and_frozen() -> None:
    good = nonlinear_system()
    names = ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm")
    kwargs = dict(zip(names, good.params()[:8], strict=True))
    kwargs.update(kc=good.kc, tau0=good.tau0)
    with pytest.raises(ParameterError, match=r"K has shape \(3, 3\) but shape \(2, 2\)"):
        PolySystem(**{**kwargs, "K": np.eye(3)})
    with pytest.raises(ParameterError, match=r"C has shape .* \(2, 2, 2, 2\)"):
        PolySystem(**{**kwargs, "C": np.zeros((2, 2, 2))})
    with pytest.raises(ParameterError, match=r"Minv has shape \(2, 3\).*square"):
        PolySystem(**{**kwargs, "Minv": np.zeros((2, 3))})
    with pytest.raises(ParameterError, match=r"kv contains a non-finite entry.*finite value"):
        PolySystem(**{**kwargs, "kv": np.array([np.nan, 0.0])})
    with pytest.raises(ParameterError, match=r"kc = inf must be finite"):
        PolySystem(**{**kwargs, "kc": np.inf})
    assert good.n == 2 and good.n_states == 4
    assert not good.Minv.flags.writeable
    with pytest.raises(AttributeError):
        good.kc = 1.0  # type: ignore[misc]


# ---------------------------------------------------------------------------------------
# accuracy
# ---------------------------------------------------------------------------------------


def test_nonlinear_matches_scipy_dop853() -> None:
    sys = nonlinear_system()
    y0 = np.array([0.3, -0.2, 0.1, 0.4])
    t_save = np.linspace(0.0, 50.0, 101)
    res = integrate_dopri5(sys, y0, 50.0, t_save, rtol=1e-10, atol=1e-12)
    assert res.status == Status.SUCCESS and res.success
    assert res.n_valid == t_save.size and res.t_final == 50.0
    ref = solve_ivp(sys.rhs_np, (0.0, 50.0), y0, method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t_save)
    assert ref.success
    assert scaled_error(res.y_save, ref.y.T) < 1e-8
    np.testing.assert_array_equal(res.y_save[0], y0)
    np.testing.assert_array_equal(res.y_save[-1], res.y_final)
    assert res.n_fev == 6 * (res.n_accepted + res.n_rejected) + 2
    # same method as RK45: the step count is of the same size as scipy's
    r45 = solve_ivp(sys.rhs_np, (0.0, 50.0), y0, method="RK45", rtol=1e-10, atol=1e-12)
    assert 0.7 * r45.t.size < res.n_accepted < 1.6 * r45.t.size


def test_automatic_initial_step_is_hairers() -> None:
    sys = nonlinear_system()
    y0 = np.array([0.3, -0.2, 0.1, 0.4])
    rtol, atol = 1e-7, 1e-9
    f0 = sys.rhs_np(0.0, y0)
    h_scipy = select_initial_step(sys.rhs_np, 0.0, y0, 20.0, np.inf, f0, 1, 4, rtol, atol)
    auto = integrate_dopri5(sys, y0, 20.0, rtol=rtol, atol=atol)
    given = integrate_dopri5(sys, y0, 20.0, rtol=rtol, atol=atol, h0=h_scipy)
    assert auto.n_accepted == given.n_accepted and auto.n_rejected == given.n_rejected
    np.testing.assert_allclose(auto.y_final, given.y_final, rtol=1e-12, atol=1e-14)
    other = integrate_dopri5(sys, y0, 20.0, rtol=rtol, atol=atol, h0=3 * h_scipy)
    assert other.n_accepted != auto.n_accepted or not np.array_equal(other.y_final, auto.y_final)


def reference_dopri5(
    sys: PolySystem, y0: np.ndarray, t_end: float, rtol: float, atol: float, h0: float
) -> tuple[np.ndarray, int, int]:
    """Plain-Python DOPRI5 with the engine's documented controller (independent code)."""
    A, B, Cc, E = RK45.A, RK45.B, RK45.C, RK45.E
    fun = sys.rhs_np
    y = np.array(y0, dtype=float)
    f = fun(0.0, y)
    h = h0 or select_initial_step(fun, 0.0, y, t_end, np.inf, f, 1, 4, rtol, atol)
    t, err_prev, rejected, n_acc, n_rej = 0.0, 1e-4, False, 0, 0
    while True:
        assert h >= 1e-14 * max(1.0, abs(t))
        last = t + 1.01 * h >= t_end
        hs = t_end - t if last else h
        K = np.empty((7, y.size))
        K[0] = f
        for s in range(1, 6):
            K[s] = fun(t + Cc[s] * hs, y + hs * (K[:s].T @ A[s, :s]))
        y_new = y + hs * (K[:6].T @ B)
        K[6] = fun(t + hs, y_new)
        scale = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
        err = np.sqrt(np.mean((hs * (K.T @ E) / scale) ** 2))
        if err <= 1.0:
            t, y, f = (t_end if last else t + hs), y_new, K[6]
            n_acc += 1
            if last:
                return y, n_acc, n_rej
            fac = 10.0 if err == 0 else min(10.0, max(0.2, 0.9 * err**-0.17 * err_prev**0.04))
            h *= min(1.0, fac) if rejected else fac
            err_prev, rejected = max(err, 1e-4), False
        else:
            h *= max(0.2, 0.9 * err**-0.2)
            rejected, n_rej = True, n_rej + 1


@pytest.mark.parametrize(
    ("rtol", "atol", "t_end", "h0"),
    [(1e-4, 1e-7, 20.0, 0.0), (1e-4, 1e-7, 20.0, 2.0), (1e-8, 1e-10, 10.0, 0.0)],
)
def test_step_sequence_matches_reference_controller(
    rtol: float, atol: float, t_end: float, h0: float
) -> None:
    sys = nonlinear_system(seed=7)
    y0 = np.array([8.0, -0.8, 0.0, 0.5])
    y_ref, n_acc, n_rej = reference_dopri5(sys, y0, t_end, rtol, atol, h0)
    res = integrate_dopri5(sys, y0, t_end, rtol=rtol, atol=atol, h0=h0)
    assert (res.n_accepted, res.n_rejected) == (n_acc, n_rej)
    np.testing.assert_allclose(res.y_final, y_ref, rtol=1e-9, atol=1e-12)
    if rtol > 1e-6:
        assert n_rej > 0  # the rejection branch and the no-increase rule are exercised


def test_pi_controller_factors() -> None:
    from microbeam.integrate.stepsize import PIController, accept_factor, reject_factor

    ctrl = PIController()
    assert np.isclose(ctrl.alpha, 0.2 - 0.75 * ctrl.beta) and np.isclose(ctrl.beta, 0.04)
    c = ctrl.as_array()
    assert accept_factor(0.5, 0.3, False, c) == pytest.approx(0.9 * 0.5**-0.17 * 0.3**0.04)
    assert accept_factor(1e-12, 1e-4, False, c) == 10.0  # clipped above
    assert accept_factor(0.0, 1e-4, False, c) == 10.0
    assert accept_factor(1e-8, 1e-4, False, c) > 1.0
    assert accept_factor(1e-8, 1e-4, True, c) == 1.0  # no increase right after a rejection
    assert accept_factor(0.99, 1e-4, True, c) == pytest.approx(0.9 * 0.99**-0.17 * 1e-4**0.04)
    assert reject_factor(2.0, c) == pytest.approx(0.9 * 2.0**-0.2)
    assert reject_factor(1e9, c) == 0.2  # clipped below
    # the constants are data: another controller changes the factors without recompiling
    other = PIController(safety=0.8, beta=0.0).as_array()
    assert accept_factor(0.5, 0.3, False, other) == pytest.approx(0.8 * 0.5**-0.17)


def test_step_ending_near_t_end_is_stretched() -> None:
    sys = linear_system(seed=3, n=2)
    y0 = np.array([0.01, 0.0, 0.0, 0.0])
    near = integrate_dopri5(sys, y0, 1.0, rtol=1e-1, atol=1e-1, h0=0.995)
    assert near.n_accepted == 1 and near.n_rejected == 0 and near.t_final == 1.0
    far = integrate_dopri5(sys, y0, 1.0, rtol=1e-1, atol=1e-1, h0=0.98)
    assert far.n_accepted == 2 and far.t_final == 1.0


def test_linear_matches_matrix_exponential() -> None:
    sys = linear_system()
    y0 = np.array([0.2, -0.1, 0.0, 0.0, 0.3, -0.5])
    t_save = np.concatenate([[0.0], np.sort(np.random.default_rng(2).uniform(0, 30, 40)), [30]])
    res = integrate_dopri5(sys, y0, 30.0, t_save, rtol=1e-10, atol=1e-12)
    assert res.status == Status.SUCCESS
    ref = expm_solution(sys, y0, t_save)
    # dense output (4th-order interpolant) and grid points alike
    assert scaled_error(res.y_save, ref) < 1e-8
    assert scaled_error(res.y_final, ref[-1]) < 1e-9


def test_fixed_step_order_is_five() -> None:
    sys = linear_system(seed=3, n=2)
    y0 = np.array([0.4, 0.0, 0.0, 0.2])
    t_end = 8.0
    ref = expm_solution(sys, y0, np.array([t_end]))[0]
    steps = t_end / np.array([16, 32, 64, 128, 256])
    errors = []
    for h in steps:
        res = integrate_dopri5(sys, y0, t_end, rtol=1e-6, atol=1e-9, fixed_step=h)
        assert res.status == Status.SUCCESS and res.t_final == t_end
        assert res.n_accepted == round(t_end / h) and res.n_rejected == 0
        errors.append(np.max(np.abs(res.y_final - ref)))
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert abs(slope - 5.0) < 0.5, (slope, errors)


def test_fixed_step_last_step_lands_on_t_end() -> None:
    sys = linear_system(seed=3, n=2)
    res = integrate_dopri5(sys, np.zeros(4) + 0.1, 1.0, [0.5, 1.0], fixed_step=0.3)
    assert res.status == Status.SUCCESS and res.t_final == 1.0 and res.n_accepted == 4
    assert np.all(np.isfinite(res.y_save))


# ---------------------------------------------------------------------------------------
# failures
# ---------------------------------------------------------------------------------------


def unstable_system() -> PolySystem:
    """Positive feedback on the hub angle: a positive real eigenvalue."""
    rng = np.random.default_rng(4)
    return PolySystem(
        Minv=random_spd_inverse(rng, 2),
        K=np.diag([1.0, 0.0]),
        C=np.zeros((2, 2, 2, 2)),
        b=np.array([0.0, 1.0]),
        kq=np.array([0.0, 1.0]),
        kv=np.array([0.0, 0.0]),
        qref=np.zeros(2),
        cm=np.zeros(2),
        kc=0.0,
        tau0=0.0,
    )


def test_positive_eigenvalue_diverges_with_finite_data() -> None:
    sys = unstable_system()
    t_save = np.linspace(0.0, 200.0, 2001)
    res = integrate_dopri5(sys, [0.0, 0.1, 0.0, 0.0], 200.0, t_save, rtol=1e-8, atol=1e-10)
    assert res.status == Status.DIVERGED and not res.success
    assert 0 < res.n_valid < t_save.size
    assert 0.0 < res.t_final < 200.0
    valid = res.y_save[: res.n_valid]
    assert np.all(np.isfinite(valid))
    assert np.all(np.isnan(res.y_save[res.n_valid :]))
    assert t_save[res.n_valid - 1] <= res.t_final < t_save[res.n_valid]
    assert np.all(np.isfinite(res.y_final)) and np.max(np.abs(res.y_final)) > DEFAULT_OPTIONS.bound
    assert np.max(np.abs(valid)) < 1e7
    assert "diverged" in res.message and f"bound = {DEFAULT_OPTIONS.bound:g}" in res.message
    with pytest.raises(IntegrationError, match="unstable"):
        res.raise_for_status()


def test_max_steps_status_and_message() -> None:
    res = integrate_dopri5(nonlinear_system(), [0.3, 0, 0, 0], 50.0, max_steps=10)
    assert res.status == Status.MAX_STEPS
    assert res.n_accepted + res.n_rejected == 10 and res.t_final < 50.0
    assert res.message.startswith("The maximum number of steps (10) was reached before t_end")
    assert "increase max_steps or loosen rtol" in res.message
    assert res.n_valid == 0 and np.isnan(res.y_save).all()


def blowup_system() -> PolySystem:
    """q'' = q**3: finite-time blow-up."""
    C = np.zeros((1, 1, 1, 1))
    C[0, 0, 0, 0] = -1.0
    z = np.zeros(1)
    return PolySystem(np.eye(1), np.zeros((1, 1)), C, z, z, z, z, z, 0.0, 0.0)


def test_finite_time_blowup_underflows_the_step() -> None:
    # v = q**2 / sqrt(2): q(s) = sqrt(2) / (sqrt(2) - s), singular at s = sqrt(2)
    res = integrate_dopri5(blowup_system(), [1.0, 1 / np.sqrt(2)], 3.0, [0.0, 1.0, 2.0], bound=np.inf)
    assert res.status == Status.STEP_UNDERFLOW
    assert res.t_final == pytest.approx(np.sqrt(2), abs=1e-6)
    assert res.n_valid == 2 and np.all(np.isfinite(res.y_final))
    assert "step size fell below 1e-14" in res.message


def test_overflow_is_nonfinite_and_keeps_last_state() -> None:
    res = integrate_dopri5(blowup_system(), [1e5, 0.0], 3.0, [0.0, 3.0], fixed_step=1.0, bound=np.inf)
    assert res.status == Status.NONFINITE
    assert res.t_final == 0.0 and res.n_accepted == 0 and res.n_valid == 1
    np.testing.assert_array_equal(res.y_final, [1e5, 0.0])
    assert "non-finite" in res.message


def test_initial_state_beyond_bound_is_diverged() -> None:
    res = integrate_dopri5(nonlinear_system(), [2.0, 0, 0, 0], 1.0, [0.0, 1.0], bound=1.0)
    assert res.status == Status.DIVERGED and res.n_accepted == 0 and res.n_valid == 1


def test_result_is_frozen_and_t_save_defaults_to_t_end() -> None:
    res = integrate_dopri5(nonlinear_system(), [0.1, 0, 0, 0], 2.0)
    assert isinstance(res, EngineResult)
    np.testing.assert_array_equal(res.t_save, [2.0])
    np.testing.assert_array_equal(res.y_save[0], res.y_final)
    assert res.raise_for_status() is res
    with pytest.raises(AttributeError):
        res.status = Status.DIVERGED  # type: ignore[misc]


# ---------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"y0": [0.0, 0.0, 0.0]}, r"y0 has shape \(3,\) but the system has 2n = 4 states"),
        ({"y0": [0.0, np.nan, 0.0, 0.0]}, r"y0 = .* contains non-finite entries"),
        ({"t_end": -1.0}, r"t_end = -1.0 must be finite and > 0"),
        ({"t_end": np.inf}, r"t_end = inf must be finite and > 0"),
        ({"rtol": 1e-16}, r"rtol = 1e-16 is outside \[1e-14, 1e-1\]"),
        ({"rtol": 0.5}, r"rtol = 0.5 is outside \[1e-14, 1e-1\]"),
        ({"atol": 0.0}, r"atol = 0.0 must be finite and > 0"),
        ({"t_save": [0.0, 2.0, 1.0]}, r"t_save must be sorted .*t_save\[2\] = 1 < t_save\[1\]"),
        ({"t_save": [0.0, 11.0]}, r"t_save must lie within \[0, t_end = 10\]"),
        ({"t_save": [-1.0, 1.0]}, r"t_save must lie within \[0, t_end = 10\]"),
        ({"t_save": [[1.0, 2.0]]}, r"t_save has shape \(1, 2\) but a 1-D array"),
        ({"max_steps": 0}, r"max_steps = 0 must be an integer >= 1"),
        ({"max_steps": 2.5}, r"max_steps = 2.5 must be an integer"),
        ({"bound": -1.0}, r"bound = -1.0 must be > 0"),
        ({"h0": -0.1}, r"h0 = -0.1 must be finite and >= 0"),
        ({"fixed_step": np.nan}, r"fixed_step = nan must be finite and >= 0"),
        ({"system": "beam"}, r"system must be a PolySystem, got str"),
    ],
)
def test_validation_messages(kwargs: dict, match: str) -> None:
    args = {"system": nonlinear_system(), "y0": [0.1, 0.0, 0.0, 0.0], "t_end": 10.0}
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        integrate_dopri5(**args)


def test_messages_say_what_to_do() -> None:
    with pytest.raises(ParameterError) as info:
        integrate_dopri5(nonlinear_system(), [0.1, 0, 0, 0], 1.0, rtol=1.0)
    assert re.search(r"pass a relative tolerance in that range", str(info.value))
