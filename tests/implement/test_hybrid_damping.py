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
