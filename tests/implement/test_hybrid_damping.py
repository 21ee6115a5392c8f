"""The hybrid (sampled) loop on a damped plant tends to the continuous simulation of the same plant."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.implement import Implementation, simulate_hybrid
from microbeam.integrate import Status
from microbeam.integrate.options import SolverOptions
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.simulate import initial_state, simulate


def test_hybrid_on_a_damped_plant_tends_to_the_continuous_run(ctrl):
    """First order in T, and the hybrid runs see the damping as the continuous runs do."""
    t_end = 1e-3
    refs, runs = {}, {}
    for zeta in (0.0, 0.02):
        plant = Plant.from_device(TABLE1.replace(damping_ratio=zeta), ModelSpec(2))
        x0 = initial_state(plant, q_f=1e-7)
        tight = SolverOptions(rtol=1e-11, atol=1e-13)
        refs[zeta] = simulate(plant, ctrl, x0, t_end, n_save=201, options=tight)
        for fs in (1e7, 2e7) if zeta else (2e7,):
            ds = simulate_hybrid(plant, ctrl, Implementation(fs), x0, t_end).dataset
            assert Status.of(ds) is Status.SUCCESS
            stride = round(t_end * fs) // 200
            runs[zeta, fs] = ds.q_f.values[::stride, 0]
    ref = refs[0.02].q_f.values[:, 0]
    scale = np.abs(ref).max()
    err = {fs: np.abs(runs[0.02, fs] - ref).max() / scale for fs in (1e7, 2e7)}
    assert err[2e7] < 8e-3 and err[1e7] / err[2e7] == pytest.approx(2.0, rel=0.05, abs=0)
    damping_gap = refs[0.0].q_f.values[:, 0] - ref
    hybrid_gap = runs[0.0, 2e7] - runs[0.02, 2e7]
    assert np.abs(damping_gap).max() > 0.05 * scale  # the damping matters in this run
    assert np.abs(hybrid_gap - damping_gap).max() < 0.05 * np.abs(damping_gap).max()


def test_damping_stabilises_the_sampled_four_mode_loop(ctrl):
    """2 MHz, one sample of delay, the 4-mode full x inextensible plant: marginal undamped, stable at Q = 1e3.

    The spectral radius is recomputed independently: the SI open loop (the package's linearisation
    with no feedback), its zero-order hold by ``scipy.linalg.expm`` of the augmented matrix, and the
    one-sample delay as an extra state ``u[k-1]``.
    """
    from scipy.linalg import expm

    from microbeam.closed_loop import linearize
    from microbeam.implement import digital_loop

    class _Free:
        name = "free"
        model = ctrl.model

        def feedback_law(self, n):
            from microbeam.feedback import FeedbackLaw
            z = np.zeros(n + 1)
            return FeedbackLaw(kq=z, kv=z, q_ref=z, cm=z)

    T = 1 / 2e6
    rho = {}
    for q in (None, 1e3):
        device = TABLE1 if q is None else TABLE1.replace(damping_ratio=1 / (2 * q))
        plant = Plant.from_device(device, ModelSpec(4, kinetics="full", nonlinearity="inextensible"))
        n = plant.model.n_dof
        a = linearize(plant, _Free()).state_matrix
        b = np.concatenate([np.zeros(n), np.linalg.solve(plant.model.mass_matrix, np.eye(n)[-1])])
        law = ctrl.feedback_law(4)
        k = np.concatenate([law.kq, law.kv])
        aug = np.zeros((2 * n + 1, 2 * n + 1))
        aug[: 2 * n, : 2 * n], aug[: 2 * n, -1] = a * T, b * T
        e = expm(aug)
        f = np.zeros((2 * n + 1, 2 * n + 1))
        f[: 2 * n, : 2 * n], f[: 2 * n, -1], f[-1, : 2 * n] = e[: 2 * n, : 2 * n], e[: 2 * n, -1], k
        rho[q] = float(np.max(np.abs(np.linalg.eigvals(f))))
        pkg = digital_loop(plant, ctrl, Implementation(2e6, delay_samples=1)).spectral_radius
        assert pkg == pytest.approx(rho[q], rel=0, abs=1e-9)
    assert 1 + 1e-6 < rho[None] < 1 + 5e-6  # undamped: marginal higher modes, unstable
    assert rho[1e3] < 1 - 1e-4
