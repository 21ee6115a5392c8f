"""Structural (modal) damping through the engines: free decay, engine agreement, undamped identity.

A damped beam on a hub of huge inertia is the clamped-free beam of the hub-locked limit: each mode
decays as ``exp(-zeta omega_i t)``, so the logarithmic decrement of the tip, ``delta = ln(x_k /
x_{k+1})``, gives back ``zeta = delta / sqrt(4 pi^2 + delta^2)`` (an exact relation of a damped
oscillator, independent of the code that builds the damping matrix).
"""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.closed_loop import nondim_system
from microbeam.feedback import FeedbackLaw
from microbeam.integrate import PolySystem, SolverOptions, integrate_batch, run_method, state_derivatives
from microbeam.integrate.kernel_rhs import VARIANTS
from microbeam.integrate.rhs import rhs_full_np, rhs_np
from microbeam.integrate.scalar import variant
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec

ZETA = 0.01
BASE = ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm", "kc", "tau0")


def _free_loop(n_modes: int, zeta: float = ZETA, hub: float = 1e8, **spec):
    device = TABLE1.replace(damping_ratio=zeta, hub_inertia=TABLE1.hub_inertia * hub)
    plant = Plant.from_device(device, ModelSpec(n_modes, **spec))
    n = plant.model.n_dof
    zero = np.zeros(n)
    return plant, nondim_system(plant, FeedbackLaw(kq=zero, kv=zero, q_ref=zero, cm=zero))


def _decrement_zeta(t: np.ndarray, x: np.ndarray) -> float:
    """zeta from the logarithmic decrement of the maxima of ``x`` (parabolic refinement)."""
    i = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])) + 1
    a, b, c = x[i - 1], x[i], x[i + 1]
    peaks = b - 0.25 * (a - c) ** 2 / (a - 2 * b + c)
    delta = -np.polyfit(np.arange(peaks.size), np.log(peaks), 1)[0]
    return float(delta / np.sqrt(4 * np.pi**2 + delta**2))


@pytest.mark.parametrize("n_modes", [1, 3])
def test_free_decay_log_decrement_is_the_damping_ratio(n_modes: int) -> None:
    plant, loop = _free_loop(n_modes, nonlinearity="linear")
    n = plant.model.n_dof
    x0 = np.zeros(2 * n)
    x0[0] = 0.1 * TABLE1.thickness  # the first mode only: the others stay at rest (orthogonal modes)
    periods = 20
    s_end = periods * 2 * np.pi
    s_save = np.linspace(0.0, s_end, periods * 400 + 1)
    opts = SolverOptions(method="dop853", rtol=1e-11, atol=1e-13)
    run = run_method(loop.system, loop.scales.to_nondim(x0), s_end, s_save, opts)
    assert run.status.outcome == "success"
    x = loop.scales.to_si(run.y_save[: run.n_valid])
    tip = plant.model.tip_deflection(x[:, :n])
    zeta = _decrement_zeta(run.t_save[: run.n_valid], tip)
    assert zeta == pytest.approx(ZETA, rel=1e-4), zeta
    assert abs(tip[-1]) < np.exp(-ZETA * 2 * np.pi * (periods - 1)) * abs(tip[0])  # it did decay


@pytest.mark.parametrize(("n_modes", "spec"), [(1, {}), (3, {}), (2, {"kinetics": "full",
                                                                       "nonlinearity": "inextensible"})])
def test_lane_engine_equals_scalar_engine_on_damped_plants(n_modes: int, spec: dict) -> None:
    loops = [_free_loop(n_modes, zeta, hub=1.0, **spec)[1] for zeta in (1e-3, 2e-2)]
    systems = PolySystem.stack([lp.system for lp in loops])
    n = systems.n
    y0 = np.zeros(2 * n)
    y0[0] = 0.5
    y0[n - 1] = 0.3
    y0[-1] = 0.2
    s_end = 30.0
    opts = SolverOptions(method="dop853", rtol=1e-10, atol=1e-12)
    summary = integrate_batch(systems, y0, s_end, options=opts)
    for i, lp in enumerate(loops):
        run = run_method(lp.system, y0, s_end, np.array([0.0, s_end]), opts)
        np.testing.assert_allclose(summary.y_final[i], run.y_save[1], rtol=0, atol=1e-8)
    assert not np.allclose(summary.y_final[0], summary.y_final[1], atol=1e-3)  # the damping matters


@pytest.mark.parametrize(("n_modes", "spec"), [(1, {}), (3, {}), (2, {"kinetics": "full",
                                                                       "nonlinearity": "inextensible"})])
def test_compiled_damped_field_equals_the_numpy_reference(n_modes: int, spec: dict) -> None:
    _, loop = _free_loop(n_modes, 0.05, hub=1.0, **spec)
    sysm = loop.system
    rng = np.random.default_rng(3)
    Y = rng.normal(size=(5, sysm.n_states))
    ydot, _ = state_derivatives(sysm, np.zeros(5), Y)
    ref = np.array([rhs_full_np(0.0, y, sysm)[0] for y in Y])
    np.testing.assert_allclose(ydot, ref, rtol=1e-12, atol=1e-12)
    if sysm.constant_mass:
        np.testing.assert_allclose(ref, [rhs_np(y, sysm.params(), sysm.D) for y in Y], rtol=1e-13, atol=1e-13)
        undamped = np.array([rhs_np(y, sysm.params()) for y in Y])
        assert np.max(np.abs(undamped - ref)) > 1e-3  # the damping enters


def test_undamped_plant_has_no_damping_field_and_zero_damping_is_bit_identical() -> None:
    for n_modes in (1, 2):
        _, loop = _free_loop(n_modes, 0.0, hub=1.0)
        sysm = loop.system
        assert sysm.D is None
        assert sysm.packed[2].shape[1] == sysm.n**2
        assert variant(sysm) == (VARIANTS["two"] if n_modes == 1 else VARIANTS["lanes"])
        fields_ = {k: getattr(sysm, k) for k in BASE}
        zero_d = PolySystem(**fields_, D=np.zeros((sysm.n, sysm.n)))
        y0 = np.zeros(sysm.n_states)
        y0[0], y0[-2] = 0.7, -0.4
        s_save = np.linspace(0.0, 20.0, 11)
        a = run_method(PolySystem(**fields_), y0, 20.0, s_save, SolverOptions())
        b = run_method(zero_d, y0, 20.0, s_save, SolverOptions())
        assert np.array_equal(a.y_save, b.y_save)
        sa = integrate_batch(PolySystem.stack([PolySystem(**fields_)] * 2), y0, 20.0)
        sb = integrate_batch(PolySystem.stack([zero_d] * 2), y0, 20.0)
        assert np.array_equal(sa.y_final, sb.y_final)


def test_the_one_mode_unrolled_form_refuses_a_damped_system() -> None:
    from microbeam.errors import ParameterError

    _, loop = _free_loop(1, hub=1.0)
    with pytest.raises(ParameterError, match="kernel = 'two' is the undamped one-mode form"):
        integrate_batch(PolySystem.stack([loop.system] * 2), np.zeros(4), 1.0, kernel="two")


def test_damping_field_is_validated() -> None:
    from microbeam.errors import ParameterError

    _, loop = _free_loop(1, hub=1.0)
    fields_ = {k: getattr(loop.system, k) for k in BASE}
    with pytest.raises(ParameterError, match=r"D has shape \(3,\)"):
        PolySystem(**fields_, D=np.zeros(3))
    with pytest.raises(ParameterError, match="D contains a non-finite entry"):
        PolySystem(**fields_, D=np.full((2, 2), np.nan))


def test_gpu_engine_runs_a_damped_batch_under_the_simulator() -> None:
    """The CUDA kernel (numba's simulator, in a subprocess) gives the lane engine's result on damped lanes."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = """
import numpy as np
from microbeam.closed_loop import nondim_system
from microbeam.feedback import FeedbackLaw
from microbeam.integrate import PolySystem, integrate_batch
from microbeam.integrate.gpu import integrate_gpu
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
lanes = []
for z in (1e-3, 3e-2):
    plant = Plant.from_device(TABLE1.replace(damping_ratio=z), 2)
    zero = np.zeros(3)
    lanes.append(nondim_system(plant, FeedbackLaw(kq=zero, kv=zero, q_ref=zero, cm=zero)).system)
batch = PolySystem.stack(lanes)
y0 = np.array([0.5, 0.2, 0.0, 0.0, 0.0, 0.1])
kw = dict(method="dop853", rtol=1e-8, atol=1e-10)
g, c = integrate_gpu(batch, y0, 20.0, **kw), integrate_batch(batch, y0, 20.0, **kw)
assert np.all(g.status == 0), g.status
np.testing.assert_allclose(g.y_final, c.y_final, rtol=0, atol=1e-12)
assert not np.allclose(g.y_final[0], g.y_final[1], atol=1e-3)
print("ok")
"""
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=900,
                         cwd=root)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-3000:]


def test_stacking_damped_with_undamped_systems_is_refused() -> None:
    from microbeam.errors import ParameterError

    damped = _free_loop(1, hub=1.0)[1].system
    undamped = _free_loop(1, 0.0, hub=1.0)[1].system
    with pytest.raises(ParameterError, match="differ in their mass model, damping or hub profile"):
        PolySystem.stack([damped, undamped])
    assert PolySystem.stack([damped, damped]).take([1]).D.shape == (1, 2, 2)
