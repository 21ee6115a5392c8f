"""The engines' equations of motion are Lagrange's equations of the validated kinetic energy.

:func:`microbeam.model.kinetics.kinetic_energy_at` is checked against a symbolic derivation of the
kinematics (``test_kinetics.py``). Here the right-hand side the engines integrate
(:func:`microbeam.integrate.rhs.rhs_full_np`, fed by :func:`microbeam.closed_loop.nondim_inertia`)
is checked against Lagrange's equations of that energy,

    d/dt (dT/dqdot) - dT/dq + dV/dq = b tau,

with every derivative of ``T`` taken by central differences of ``kinetic_energy_at`` and
``mass_matrix_at`` in SI units: an independent route from the energy to the accelerations.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from microbeam.closed_loop import nondim_system
from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
from microbeam.integrate import HubProfile
from microbeam.integrate.rhs import rhs_full_np
from microbeam.model.assembly import HubBeamModel
from microbeam.model.kinetics import kinetic_energy_at, mass_matrix_at
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.scaling import Scales


def _plant(kinetics: str, n_modes: int, nonlinearity: str = "stretching") -> Plant:
    device = dataclasses.replace(TABLE1, hub_radius=20e-6, tip_mass=1e-12)
    return Plant.from_device(device, ModelSpec(n_modes, kinetics=kinetics, nonlinearity=nonlinearity))


def _lagrange_residual(plant: Plant, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """``d/dt(dT/dqdot) - dT/dq + dV/dq`` in SI, derivatives of T by central differences."""
    model = plant.model
    terms = model.inertia
    n = model.n_dof
    scale = np.asarray(Scales.from_model(model).coordinates)
    dM = np.zeros((n, n, n))  # dM/dq_k
    dT = np.zeros(n)
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1e-4 * scale[k]
        dM[k] = (mass_matrix_at(terms, q + e) - mass_matrix_at(terms, q - e)) / (2 * e[k])
        dT[k] = (kinetic_energy_at(terms, q + e, qd) - kinetic_energy_at(terms, q - e, qd)) / (2 * e[k])
    mdot = np.einsum("kij,k->ij", dM, qd)
    return mass_matrix_at(terms, q) @ qdd + mdot @ qd - dT + model.elastic_force(q)


@pytest.mark.parametrize("kinetics", ["conventional", "full"])
@pytest.mark.parametrize("n_modes", [1, 3])
def test_rhs_is_lagrange_of_the_kinetic_energy(kinetics: str, n_modes: int) -> None:
    plant = _plant(kinetics, n_modes, "inextensible" if kinetics == "full" else "stretching")
    model = plant.model
    design = HubBeamModel.from_device(model.device, ModelSpec(1))  # the law is designed with eq. 2
    law = design_controlled_lagrangian(design, DEFAULT_GAINS).feedback_law(n_modes)
    loop = nondim_system(plant, law)
    sc = loop.scales
    rng = np.random.default_rng(3)
    n = model.n_dof
    for _ in range(3):
        # deflections up to the thickness, hub rates up to ~0.5 omega_1 (80 units of a omega_1)
        y = np.r_[rng.uniform(-1, 1, n - 1), rng.uniform(-2, 2), rng.uniform(-1, 1, n - 1),
                  rng.choice([-1, 1]) * rng.uniform(40, 80)]
        ydot, tau = rhs_full_np(0.0, y, loop.system)
        x = sc.to_si(y)
        q, qd = x[:n], x[n:]
        qdd = sc.to_si(np.r_[np.zeros(n), ydot[n:]])[n:] / sc.time
        residual = _lagrange_residual(plant, q, qd, qdd)
        force = np.zeros(n)
        force[-1] = tau * sc.torque
        # each row against the size of the terms it balances
        size = (np.abs(mass_matrix_at(model.inertia, q)) @ np.abs(qdd) + np.abs(model.elastic_force(q))
                + np.abs(force))
        # finite differences leave ~1e-11; a 1 % error in any kinetic tensor gives >= 1e-9
        np.testing.assert_array_less(np.abs(residual - force), 1e-10 * size)


def test_prescribed_motion_torque_is_lagrange() -> None:
    """Under a prescribed hub motion the reported torque balances the hub row of Lagrange's equations."""
    plant = _plant("full", 2, "inextensible")
    design = HubBeamModel.from_device(plant.model.device, ModelSpec(1))
    law = design_controlled_lagrangian(design, DEFAULT_GAINS).feedback_law(2)
    loop = nondim_system(plant, law)
    sysm = dataclasses.replace(loop.system, profile=HubProfile.spin_up(40.0, 5.0))
    sc = loop.scales
    n = plant.model.n_dof
    y = np.array([0.3, -0.1, 0.0, 0.4, 0.2, 0.0])
    t = 2.0
    ydot, tau = rhs_full_np(t, y, sysm)
    th, thd, thdd = sysm.profile.motion(t)
    np.testing.assert_allclose(ydot[n - 1], thd)
    np.testing.assert_allclose(ydot[-1], thdd)
    y = y.copy()
    y[n - 1], y[-1] = th, thd
    x = sc.to_si(y)
    qdd = sc.to_si(np.r_[np.zeros(n), ydot[n:]])[n:] / sc.time
    residual = _lagrange_residual(plant, x[:n], x[n:], qdd)
    size = (np.abs(mass_matrix_at(plant.model.inertia, x[:n])) @ np.abs(qdd)
            + np.abs(plant.model.elastic_force(x[:n])))
    np.testing.assert_array_less(np.abs(residual[:-1]), 1e-10 * size[:-1])  # the flexible rows are free
    np.testing.assert_allclose(residual[-1], tau * sc.torque, rtol=1e-9)
