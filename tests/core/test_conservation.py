"""Balance laws of the torque-free plant, integrated by the compiled engines over 100 periods.

With no torque and no damping the total energy (kinetic + elastic) is conserved; with the hub
free the total angular momentum about the hub axis (:func:`microbeam.model.kinetics.angular_momentum`)
is conserved too. Both hold for every kinetics, and they are the integrator's, not the model's,
error: the drift must shrink with the tolerance.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from microbeam.closed_loop import nondim_system
from microbeam.feedback import FeedbackLaw
from microbeam.integrate import SolverOptions, run_method
from microbeam.model.kinetics import angular_momentum, kinetic_energy_at
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec

DEVICE = dataclasses.replace(TABLE1, hub_radius=25e-6, tip_mass=2e-12)


def _free_run(kinetics: str, nonlinearity: str, n_modes: int, rtol: float, method: str = "dopri5"):
    plant = Plant.from_device(DEVICE, ModelSpec(n_modes, kinetics=kinetics, nonlinearity=nonlinearity))
    model = plant.model
    n = model.n_dof
    zero = np.zeros(n)
    loop = nondim_system(plant, FeedbackLaw(kq=zero, kv=zero, q_ref=zero, cm=zero))
    sc = loop.scales
    x0 = np.zeros(2 * n)
    x0[0] = 1.5 * DEVICE.thickness  # a large first-mode deflection: the nonlinear terms matter
    x0[n - 2 if n_modes > 1 else 0] += 0.2 * DEVICE.thickness
    x0[-1] = 0.4 * model.frequencies_locked[0]  # the hub spins at 0.4 omega_1
    s_end = 100 * 2 * np.pi  # 100 periods of the first locked mode
    # the hub angle grows without bound in a torque-free spin: no divergence bound here
    opts = SolverOptions(method=method, rtol=rtol, atol=rtol * 1e-2, bound=1e12, max_steps=10**7)
    run = run_method(loop.system, sc.to_nondim(x0), s_end, np.linspace(0.0, s_end, 4001), opts)
    assert run.status.outcome == "success"
    x = sc.to_si(run.y_save[: run.n_valid])
    q, qd = x[:, :n], x[:, n:]
    terms = model.inertia
    kinetic = kinetic_energy_at(terms, q, qd) if terms is not None else model.kinetic_energy(qd)
    energy = kinetic + model.potential_energy(q)
    if terms is not None:
        momentum = angular_momentum(terms, q, qd)
    else:  # eq. (2): H = dT/dtheta_t, the hub row of the constant mass matrix
        momentum = qd @ model.mass_matrix[-1]
    elastic = model.potential_energy(q)
    return energy, momentum, elastic, qd[:, -1]


@pytest.mark.parametrize(("kinetics", "nonlinearity", "n_modes"),
                         [("paper", "stretching", 2), ("conventional", "stretching", 2),
                          ("full", "inextensible", 2), ("full", "stretching", 3)])
def test_energy_and_angular_momentum_conserved(kinetics: str, nonlinearity: str, n_modes: int) -> None:
    energy, momentum, elastic, rate = _free_run(kinetics, nonlinearity, n_modes, 1e-10)
    # the rotation exchanges energy and momentum with the beam: the test is not trivially met
    assert np.ptp(rate) > 1e-4 * abs(rate[0])
    # energy drift against the energy that moves between hub and beam (elastic swing)
    drift_e = np.ptp(energy) / np.ptp(elastic)
    drift_h = np.ptp(momentum) / abs(momentum[0])
    assert drift_e < 1e-6, drift_e
    assert drift_h < 1e-9, drift_h


def test_drift_is_the_integrators() -> None:
    """A tighter tolerance conserves better: the drift is truncation error, not a model error."""
    loose = _free_run("full", "inextensible", 2, 1e-7)
    tight = _free_run("full", "inextensible", 2, 1e-11)
    for a, b in zip(loose[:2], tight[:2], strict=True):
        assert np.ptp(b) < 0.1 * np.ptp(a)
