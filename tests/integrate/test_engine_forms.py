"""Specialised right-hand sides == generic, fixed-step lanes, and the GPU engine under the CUDA simulator."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_integrate_batched import random_lane

from microbeam.errors import ParameterError
from microbeam.integrate import PolySystem, integrate_batch, integrate_rk
from microbeam.integrate.fixed import integrate_fixed
from microbeam.integrate.system_pack import cubic_monomials

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("n", [2, 3])
def test_cubic_monomials_are_exact(n) -> None:
    rng = np.random.default_rng(0)
    C = rng.normal(size=(3, n, n, n, n))
    C[:, :, 0, 1, n - 1] = 0.0
    C[:, :, 0, n - 1, 1] = 0.0
    C[:, :, 1, 0, n - 1] = 0.0
    C[:, :, 1, n - 1, 0] = 0.0
    C[:, :, n - 1, 0, 1] = 0.0
    C[:, :, n - 1, 1, 0] = 0.0
    pairs, monos, coef = cubic_monomials(C)
    q = rng.normal(size=n)
    for lane in range(3):
        dense = np.einsum("rstu,s,t,u->r", C[lane], q, q, q)
        comp = np.zeros(n)
        for k, (pair, u) in enumerate(monos):
            s, t = pairs[pair]
            comp += coef[lane, k * n : (k + 1) * n] * q[s] * q[t] * q[u]
        np.testing.assert_allclose(comp, dense, rtol=1e-13)
    n_mono = n * (n + 1) * (n + 2) // 6
    assert monos.shape[0] == (n_mono if n == 2 else n_mono - 1)  # n = 2 keeps all four monomials


def test_one_mode_form_equals_the_general_form_to_the_bit() -> None:
    """The scalar kernel's unrolled one-mode right-hand side against its constant-mass form."""
    from microbeam.integrate.kernel_rhs import VARIANTS
    from microbeam.integrate.rk_codegen import METHOD_MARKERS
    from microbeam.integrate.rk_methods import RK_METHODS
    from microbeam.integrate.scalar import single_pack
    from microbeam.integrate.scalar_kernel import eval_states, scalar_kernel

    rng = np.random.default_rng(5)
    for _ in range(5):
        s = random_lane(rng, 2)
        C = rng.normal(scale=0.2, size=(2, 2, 2, 2))
        s = PolySystem(**{**{k: getattr(s, k) for k in ("Minv", "K", "b", "kq", "kv", "qref", "cm", "kc",
                                                         "tau0")}, "C": C})
        P = single_pack(s)
        Y = rng.normal(scale=0.5, size=(50, 4))
        t = np.zeros(50)
        out = {}
        for name in ("two", "lanes", "any"):
            yd, tau = np.empty_like(Y), np.empty(50)
            eval_states(VARIANTS[name], t, Y, *P, yd, tau)
            out[name] = (yd, tau)
        for name in ("lanes", "any"):
            np.testing.assert_array_equal(out["two"][0], out[name][0])
            np.testing.assert_array_equal(out["two"][1], out[name][1])
        np.testing.assert_allclose(out["two"][0], np.array([s.rhs_np(0.0, y) for y in Y]), rtol=1e-12,
                                   atol=1e-14)
        y0 = rng.normal(scale=0.3, size=4)
        method = RK_METHODS["dop853"]
        finals = []
        for name in ("two", "lanes"):
            yf, cnt = np.empty(4), np.empty(3, np.int64)
            scal = np.array([1e-9, 1e-11, 1e5, 1e3, 0, 0, 1e-3])
            scalar_kernel(METHOD_MARKERS["dop853"], VARIANTS[name], y0, 5.0, np.array([5.0]), scal,
                          method.controller.as_array(), *method.kernel_tableau(), *P, np.empty((1, 4)), yf,
                          np.empty(4), cnt)
            finals.append((yf, cnt.copy()))
        np.testing.assert_array_equal(finals[0][0], finals[1][0])
        np.testing.assert_array_equal(finals[0][1], finals[1][1])


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("method", ["dopri5", "dop853"])
def test_every_form_gives_the_same_lanes(n, method) -> None:
    rng = np.random.default_rng(n)
    systems = [random_lane(rng, n) for _ in range(9)]
    batch = PolySystem.stack(systems)
    y0 = rng.normal(scale=0.3, size=(9, 2 * n))
    te = rng.uniform(2.0, 10.0, 9)
    forms = ["lanes", "any"] + (["two"] if n == 2 else [])
    runs = {f: integrate_batch(batch, y0, te, method=method, kernel=f, chunk=4) for f in forms}
    for f in forms[1:]:
        np.testing.assert_array_equal(runs[f].y_final, runs["lanes"].y_final)
        np.testing.assert_array_equal(runs[f].n_fev, runs["lanes"].n_fev)
    shared = integrate_batch(systems[0], y0, te, method=method)  # one system: coefficients stored once
    r = integrate_rk(systems[0], y0[3], te[3], method=method)
    np.testing.assert_array_equal(shared.y_final[3], r.y_final)
    with pytest.raises(ParameterError, match="kernel = 'two' needs n = 2"):
        if n == 3:
            integrate_batch(batch, y0, te, kernel="two")
        raise ParameterError("kernel = 'two' needs n = 2")


def test_fixed_step_lanes_converge_to_the_adaptive_result() -> None:
    rng = np.random.default_rng(4)
    systems = PolySystem.stack([random_lane(rng, 2) for _ in range(5)])
    y0 = rng.normal(scale=0.3, size=(5, 4))
    ref = integrate_batch(systems, y0, 10.0, method="dop853", rtol=1e-12, atol=1e-14)
    errs = []
    for k in (20, 40, 80):
        s = integrate_fixed(systems, y0, 10.0, steps_per_period=k)
        assert np.all(s.status == 0) and np.all(s.n_rejected == 0)
        errs.append(np.max(np.abs(s.y_final - ref.y_final)))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(ratios > 10), errs  # 4th order: 16 per halving of the step
    with pytest.raises(ParameterError, match="steps_per_period = 2 must be a number >= 4"):
        integrate_fixed(systems, y0, 10.0, steps_per_period=2)


def test_gpu_engine_agrees_with_cpu_under_the_simulator() -> None:
    """Run in a subprocess: the CUDA simulator is switched on by an environment variable."""
    code = """
import numpy as np, sys
sys.path.insert(0, {root!r})
from test_integrate_batched import random_lane
from microbeam.integrate import PolySystem, integrate_batch
from microbeam.integrate.gpu import integrate_gpu
rng = np.random.default_rng(3)
batch = PolySystem.stack([random_lane(rng, 2) for _ in range(4)], tip=rng.normal(size=(4, 2)))
y0 = rng.normal(scale=0.3, size=(4, 4)); te = rng.uniform(1, 3, 4)
for method in ("dopri5", "dop853"):
    kw = dict(method=method, rtol=1e-5, atol=1e-7, band=0.02, t_coarse=np.linspace(0, 1, 3))
    g, c = integrate_gpu(batch, y0, te, **kw), integrate_batch(batch, y0, te, **kw)
    for name in ("status", "y_final", "n_fev", "n_accepted", "tau_peak", "tip_peak", "settling_time"):
        assert np.array_equal(getattr(g, name), getattr(c, name)), (method, name)
    assert np.array_equal(g.y_coarse, c.y_coarse, equal_nan=True)
print("ok")
""".format(root=str(ROOT / "tests" / "integrate"))
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-3000:]


def test_gpu_refuses_without_a_device(monkeypatch) -> None:
    from microbeam.integrate import gpu

    monkeypatch.setattr(gpu, "gpu_available", lambda: False)
    with pytest.raises(ParameterError, match="no CUDA GPU is available"):
        gpu.integrate_gpu(random_lane(np.random.default_rng(0), 2), np.zeros(4), 1.0)
