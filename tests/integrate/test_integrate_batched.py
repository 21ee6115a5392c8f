"""Tests of the lane-batched compiled DOPRI5 engine against the scalar engine."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.integrate import (
    DEFAULT_OPTIONS,
    BatchSummary,
    PolySystem,
    Status,
    integrate_dopri5,
)
from microbeam.integrate import integrate_batch as _integrate_batch
from microbeam.integrate.rhs import torque_np

#: The lanes of this file run DOPRI5 (the default method is DOP853): they are checked against
#: integrate_dopri5.
integrate_batch = functools.partial(_integrate_batch, method="dopri5")

RTOL, ATOL = 1e-10, 1e-12
N_LANES = 200


def random_lane(rng: np.random.Generator, n: int) -> PolySystem:
    """A random, mostly stable, nonlinear closed loop with n coordinates."""
    a = rng.normal(size=(n, n))
    C = np.zeros((n, n, n, n))
    C[0, 0, 0, 0] = rng.uniform(0.1, 0.5)
    C[0, 0, 0, n - 1] = rng.uniform(-0.05, 0.05)
    return PolySystem(
        Minv=np.linalg.inv(a @ a.T + n * np.eye(n)),
        K=np.diag(np.append(rng.uniform(0.5, 3.0, n - 1), 0.0)),
        C=C,
        b=np.append(rng.uniform(-0.3, 0.3, n - 1), 1.0),
        kq=np.append(rng.uniform(-0.2, 0.2, n - 1), -rng.uniform(0.3, 1.5)),
        kv=-rng.uniform(0.05, 0.5, n),
        qref=np.append(np.zeros(n - 1), rng.uniform(-0.5, 0.5)),
        cm=np.append(1.0, np.zeros(n - 1)),
        kc=rng.uniform(-0.1, 0.1),
        tau0=rng.uniform(-0.01, 0.01),
    )


@pytest.fixture(scope="module")
def lanes() -> tuple[list[PolySystem], np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(11)
    systems = [random_lane(rng, 2) for _ in range(N_LANES)]
    y0 = rng.normal(scale=0.3, size=(N_LANES, 4))
    t_end = rng.uniform(5.0, 40.0, N_LANES)
    tip = rng.normal(size=(N_LANES, 2))
    return systems, y0, t_end, tip


@pytest.fixture(scope="module")
def summary(lanes) -> BatchSummary:
    systems, y0, t_end, tip = lanes
    batch = PolySystem.stack(systems, tip=tip)
    return integrate_batch(batch, y0, t_end, rtol=RTOL, atol=ATOL, band=0.02, chunk=37)


def test_batched_lanes_equal_scalar_engine(lanes, summary: BatchSummary) -> None:
    systems, y0, t_end, _ = lanes
    assert N_LANES % 37 != 0
    assert np.all(summary.status == Status.SUCCESS)
    np.testing.assert_array_equal(summary.t_final, t_end)
    for k, sys in enumerate(systems):
        res = integrate_dopri5(sys, y0[k], t_end[k], rtol=RTOL, atol=ATOL)
        assert res.status == Status.SUCCESS
        scaled = np.abs(summary.y_final[k] - res.y_final) / (ATOL + RTOL * np.abs(res.y_final))
        assert np.max(scaled) < 1e-2  # far below the local tolerance (in fact bitwise equal)
        np.testing.assert_allclose(summary.y_final[k], res.y_final, rtol=1e-9, atol=1e-12)
        assert summary.n_accepted[k] == res.n_accepted
        assert summary.n_rejected[k] == res.n_rejected
        assert summary.n_fev[k] == res.n_fev


@pytest.mark.parametrize("k", [0, 17, 123])
def test_summaries_match_scalar_dense_history(lanes, summary: BatchSummary, k: int) -> None:
    systems, y0, t_end, tip = lanes
    sys = systems[k]
    t = np.linspace(0.0, t_end[k], 20001)
    res = integrate_dopri5(sys, y0[k], t_end[k], t, rtol=RTOL, atol=ATOL)
    n = sys.n
    tau = torque_np(res.y_save, sys)
    tip_defl = res.y_save[:, :n] @ tip[k]
    # the summaries sample the accepted steps, the history a fine grid: close, not equal
    assert summary.tau_peak[k] == pytest.approx(np.max(np.abs(tau)), rel=2e-3)
    assert summary.q0_peak[k] == pytest.approx(np.max(np.abs(res.y_save[:, 0])), rel=2e-3)
    assert summary.tip_peak[k] == pytest.approx(np.max(np.abs(tip_defl)), rel=2e-3)
    assert summary.q0_final[k] == pytest.approx(abs(res.y_final[0]), rel=1e-9)
    assert summary.tip_final[k] == pytest.approx(abs(res.y_final[:n] @ tip[k]), rel=1e-9)
    outside = np.abs(res.y_save[:, n - 1] - sys.qref[n - 1]) > 0.02
    t_out = t[outside][-1] if outside.any() else 0.0
    # last outside time on the accepted steps: at or before the fine-grid value, within
    # the largest step of the run (at most t_end / 10 here)
    assert t_out - t_end[k] / 10 <= summary.settling_time[k] <= t_out + 1e-12
    if outside.any():
        assert summary.settling_time[k] > 0.0


def accepted_steps(
    sys: PolySystem, y0: np.ndarray, t_end: float, rtol: float, atol: float
) -> tuple[np.ndarray, np.ndarray]:
    """Times and states of the scalar engine's accepted steps (y0 first).

    Rerunning with max_steps = 1, 2, ... stops after each step attempt; the distinct final
    times are the accepted steps.
    """
    full = integrate_dopri5(sys, y0, t_end, rtol=rtol, atol=atol)
    times, states = [0.0], [np.asarray(y0, dtype=float)]
    for k in range(1, full.n_accepted + full.n_rejected + 1):
        r = integrate_dopri5(sys, y0, t_end, rtol=rtol, atol=atol, max_steps=k)
        if r.t_final != times[-1]:
            times.append(r.t_final)
            states.append(r.y_final)
    assert len(times) == full.n_accepted + 1 and times[-1] == t_end
    return np.array(times), np.array(states)


def settling_lane(rng: np.random.Generator) -> PolySystem:
    """A damped hub (settles to qref within s ~ 15) and an undamped cubic flexible mode."""
    C = np.zeros((2, 2, 2, 2))
    C[0, 0, 0, 0] = rng.uniform(0.1, 0.3)
    return PolySystem(
        Minv=np.diag([1.0, 1 / 1.5]),
        K=np.diag([rng.uniform(1.0, 3.0), 0.0]),
        C=C,
        b=np.array([0.0, 1.0]),
        kq=np.array([0.0, -rng.uniform(0.6, 1.5)]),
        kv=np.array([0.0, -rng.uniform(1.2, 2.0)]),
        qref=np.array([0.0, rng.uniform(-0.5, 0.5)]),
        cm=np.array([1.0, 0.0]),
        kc=rng.uniform(-0.01, 0.01),
        tau0=0.0,
    )


def test_summaries_equal_values_at_the_scalar_accepted_steps() -> None:
    rng = np.random.default_rng(21)
    systems = [settling_lane(rng) for _ in range(4)]
    ks = range(4)
    y0 = rng.normal(scale=0.3, size=(4, 4))
    y0[:, 1] += 0.5
    t_end = rng.uniform(30.0, 40.0, 4)
    tip = rng.normal(size=(4, 2))
    rtol, atol, band = 1e-6, 1e-9, 0.02
    batch = PolySystem.stack(systems, tip=tip)
    out = integrate_batch(batch, y0, t_end, rtol=rtol, atol=atol, band=band, chunk=3)
    for i, k in enumerate(ks):
        sys = systems[k]
        n = sys.n
        t, Y = accepted_steps(sys, y0[k], t_end[k], rtol, atol)
        outside = np.abs(Y[:, n - 1] - sys.qref[n - 1]) > band
        assert outside[0] and not outside[-1]  # the hub angle settles during the run
        assert out.settling_time[i] == t[outside][-1]
        assert out.tau_peak[i] == pytest.approx(np.max(np.abs(torque_np(Y, sys))), rel=1e-12)
        assert out.q0_peak[i] == pytest.approx(np.max(np.abs(Y[:, 0])), rel=1e-12)
        assert out.tip_peak[i] == pytest.approx(np.max(np.abs(Y[:, :n] @ tip[k])), rel=1e-12)
        np.testing.assert_array_equal(out.y_final[i], Y[-1])


def test_peak_tau_is_attained_at_an_accepted_step() -> None:
    # tau(0) dominates for a lane released from a large offset: the peak is exact
    rng = np.random.default_rng(3)
    sys = random_lane(rng, 3)
    y0 = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    batch = PolySystem.stack([sys], tip=np.ones(3))
    out = integrate_batch(batch, y0, 30.0, rtol=RTOL, atol=ATOL, band=1e-3)
    tau0 = torque_np(y0, sys)
    res = integrate_dopri5(sys, y0, 30.0, np.linspace(0, 30, 3001), rtol=RTOL, atol=ATOL)
    assert out.tau_peak[0] >= abs(tau0)
    assert out.tau_peak[0] == pytest.approx(np.max(np.abs(torque_np(res.y_save, sys))), 1e-3)


def test_coarse_grid_equals_scalar_dense_output(lanes) -> None:
    systems, y0, t_end, tip = lanes
    sub = slice(0, 40)
    batch = PolySystem.stack(systems[sub], tip=tip[sub])
    t_coarse = np.linspace(0.0, t_end[sub].max(), 81)
    out = integrate_batch(batch, y0[sub], t_end[sub], rtol=RTOL, atol=ATOL, t_coarse=t_coarse, chunk=16)
    assert out.y_coarse is not None and out.y_coarse.shape == (40, 81, 4)
    np.testing.assert_array_equal(out.t_coarse, t_coarse)
    for k in range(40):
        inside = t_coarse <= t_end[k]
        res = integrate_dopri5(systems[k], y0[k], t_end[k], t_coarse[inside], rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(out.y_coarse[k, inside], res.y_save, rtol=1e-9, atol=1e-12)
        assert np.all(np.isnan(out.y_coarse[k, ~inside]))


def test_diverged_lane_does_not_affect_the_others(lanes) -> None:
    systems, y0, t_end, tip = lanes
    sub = list(systems[:30])
    good = integrate_batch(
        PolySystem.stack(sub, tip=tip[:30]), y0[:30], t_end[:30], rtol=RTOL, atol=ATOL
    )
    bad = sub[7]
    sub[7] = PolySystem(
        *bad.params()[:4], np.array([0.0, 2.0]), *bad.params()[5:]
    )  # positive hub stiffness feedback: a positive real eigenvalue
    t_long = t_end[:30].copy()
    t_long[7] = 200.0
    mixed = integrate_batch(
        PolySystem.stack(sub, tip=tip[:30]),
        y0[:30],
        t_long,
        rtol=RTOL,
        atol=ATOL,
        chunk=8,
        t_coarse=np.linspace(0.0, 200.0, 41),
    )
    assert mixed.status[7] == Status.DIVERGED
    assert mixed.t_final[7] < 200.0 and np.max(np.abs(mixed.y_final[7])) > DEFAULT_OPTIONS.bound
    assert np.all(np.isfinite(mixed.y_final[7]))
    assert mixed.counts()[Status.DIVERGED] == 1 and mixed.counts()[Status.SUCCESS] == 29
    others = np.arange(30) != 7
    np.testing.assert_array_equal(mixed.y_final[others], good.y_final[others])
    np.testing.assert_array_equal(mixed.n_accepted[others], good.n_accepted[others])
    coarse7 = mixed.y_coarse[7]
    valid = ~np.isnan(coarse7[:, 0])
    assert 0 < valid.sum() < 41 and np.all(np.isfinite(coarse7[valid]))
    assert np.all(np.isnan(coarse7[~valid]))


def test_lane_failures_max_steps_and_nonfinite() -> None:
    rng = np.random.default_rng(8)
    systems = [random_lane(rng, 2) for _ in range(3)]
    C = np.zeros((2, 2, 2, 2))
    C[0, 0, 0, 0] = -1.0  # q'' = +q**3 overflows at q = 1e103
    p = systems[2].params()
    systems[2] = PolySystem(p[0], p[1], C, *p[3:])
    batch = PolySystem.stack(systems, tip=np.array([1.0, 0.0]))
    y0 = np.array([[0.1, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0], [1e103, 0.0, 0.0, 0.0]])
    out = integrate_batch(batch, y0, [5.0, 500.0, 5.0], max_steps=300, bound=np.inf)
    assert list(out.status) == [Status.SUCCESS, Status.MAX_STEPS, Status.NONFINITE]
    assert out.message(0).startswith("Integration reached t_end = 5")
    assert "maximum number of steps (300)" in out.message(1)
    assert "non-finite" in out.message(2)
    assert out.n_accepted[1] + out.n_rejected[1] == 300
    assert np.all(np.isfinite(out.y_final))
    single = integrate_dopri5(systems[1], y0[1], 500.0, max_steps=300, bound=np.inf)
    np.testing.assert_array_equal(out.y_final[1], single.y_final)
    assert out.t_final[1] == single.t_final


def test_shared_fields_broadcast_without_copies(lanes) -> None:
    systems, y0, _, _ = lanes
    base = systems[0]
    B = 20
    kq = np.stack([s.kq for s in systems[:B]])
    shared = PolySystem(
        base.Minv, base.K, base.C, base.b, kq, base.kv, base.qref, base.cm, base.kc,
        base.tau0, np.array([1.0, 0.5]),
    )  # fmt: skip
    assert shared.batch_size == B and shared.C.shape == (B, 2, 2, 2, 2)
    assert shared.C.strides[0] == 0
    stacked = PolySystem.stack(
        [PolySystem(*base.params()[:4], kq[k], *base.params()[5:]) for k in range(B)],
        tip=np.array([1.0, 0.5]),
    )
    a = integrate_batch(shared, y0[:B], 10.0, rtol=1e-8, atol=1e-10, chunk=7)
    b = integrate_batch(stacked, y0[:B], 10.0, rtol=1e-8, atol=1e-10, chunk=64)
    np.testing.assert_array_equal(a.y_final, b.y_final)
    np.testing.assert_array_equal(a.tau_peak, b.tau_peak)
    lane3 = shared.lane(3)
    np.testing.assert_array_equal(lane3.kq, kq[3])
    assert lane3.kc == base.kc
    # one shared initial state
    c = integrate_batch(shared, y0[0], 10.0, rtol=1e-8, atol=1e-10)
    np.testing.assert_array_equal(c.y_final[0], a.y_final[0])  # lane 0 starts from y0[0] in both runs
    assert c.y_final.shape == (B, 4)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"y0": np.zeros((3, 5))}, r"y0 has shape \(3, 5\) but \(4, 4\) is required"),
        ({"y0": np.full((4, 4), np.nan)}, r"y0 contains a non-finite entry in lane 0"),
        ({"t_end": [1.0, 2.0]}, r"t_end has shape \(2,\) but a scalar or shape \(4,\)"),
        ({"t_end": [1.0, -2.0, 1.0, 1.0]}, r"t_end\[1\] = -2.0 must be finite and > 0"),
        ({"band": 0.0}, r"band\[0\] = 0.0 must be finite and > 0"),
        ({"rtol": 1.0}, r"rtol = 1.0 is outside \[1e-14, 1e-1\]"),
        ({"atol": -1.0}, r"atol = -1.0 must be finite and > 0"),
        ({"chunk": 0}, r"chunk = 0 must be an integer >= 1"),
        ({"max_steps": 0}, r"max_steps = 0 must be an integer >= 1"),
        ({"t_coarse": [0.0, 3.0, 2.0]}, r"t_coarse must be sorted"),
        ({"t_coarse": [0.0, 9.0]}, r"t_coarse must lie within \[0, max\(t_end\) = 5\]"),
        ({"systems": None}, r"systems must be a PolySystem, got NoneType"),
    ],
)
def test_batch_validation_messages(kwargs: dict, match: str) -> None:
    rng = np.random.default_rng(0)
    systems = [random_lane(rng, 2) for _ in range(4)]
    args = {
        "systems": PolySystem.stack(systems, tip=np.array([1.0, 0.0])),
        "y0": np.zeros((4, 4)),
        "t_end": [1.0, 2.0, 5.0, 1.0],
    }
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        integrate_batch(**args)


def test_batched_system_validation() -> None:
    rng = np.random.default_rng(0)
    s = random_lane(rng, 2)
    p = s.params()
    with pytest.raises(ParameterError, match=r"different batch lengths"):
        PolySystem(np.stack([p[0]] * 3), p[1], p[2], p[3], np.stack([p[4]] * 2), *p[5:], np.ones(2))
    with pytest.raises(ParameterError, match=r"tip has shape \(3,\) but shape \(2,\) \(or \(B, \*\(2,\)\)"):
        PolySystem(*p, np.ones(3))
    with pytest.raises(ParameterError, match=r"kc contains a non-finite entry in lane 1"):
        PolySystem(*p[:8], np.array([0.0, np.inf]), p[9], np.ones(2))
    with pytest.raises(ParameterError, match=r"different sizes n = \[2, 3\]"):
        PolySystem.stack([s, random_lane(rng, 3)], tip=np.ones(2))
    one = PolySystem(*p, np.ones(2))
    assert one.batch_size == 1 and len(one) == 1 and one.n_states == 4 and one.batch_shape == ()
    assert not one.Minv.flags.writeable


def test_one_shared_system_runs_as_many_lanes_as_y0_has() -> None:

    rng = np.random.default_rng(5)
    single = _shared_test_system()
    shared = PolySystem(*single.params(), tip=np.array([1.0, 0.0]))
    assert shared.batch_size == 1
    y0 = rng.normal(scale=0.2, size=(7, 4))
    out = integrate_batch(shared, y0, 5.0, rtol=1e-9, atol=1e-11, chunk=3)
    assert out.y_final.shape == (7, 4)
    for i in range(7):
        ref = integrate_dopri5(single, y0[i], 5.0, rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(out.y_final[i], ref.y_final, rtol=1e-12, atol=1e-14)
    out_t = integrate_batch(shared, y0[0], np.array([1.0, 2.0, 3.0]), rtol=1e-9, atol=1e-11)
    assert out_t.t_final.tolist() == [1.0, 2.0, 3.0]


def _shared_test_system():
    from microbeam.integrate import PolySystem

    C = np.zeros((2, 2, 2, 2))
    C[0, 0, 0, 0] = 0.3
    return PolySystem(
        Minv=np.array([[1.2, -0.4], [-0.4, 0.9]]), K=np.diag([1.0, 0.0]), C=C, b=np.array([0.0, 1.0]),
        kq=np.array([-0.5, -1.0]), kv=np.array([-0.1, -0.4]), qref=np.zeros(2),
        cm=np.array([1.0, 0.0]), kc=0.05, tau0=0.0,
    )
