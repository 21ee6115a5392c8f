"""The sampled loop of the tuning (microbeam.control.tune.sampled) against independent computations."""

from __future__ import annotations

import math
from dataclasses import replace as dataclass_replace

import numpy as np
import pytest
from scipy.signal import cont2discrete

from microbeam.closed_loop import linearize
from microbeam.control.tune.objective import TuneObjective
from microbeam.control.tune.sampled import (
    sampled_certificate,
    sampled_decay,
    sampled_points,
    sampled_torque_peak,
)
from microbeam.control.tune.scores import nominal_peak_torque
from microbeam.control.tune.uncertainty import parse_uncertainty
from microbeam.implement.continuous import linear_loop
from microbeam.implement.implementation import Implementation
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec


@pytest.fixture(scope="module")
def plant2() -> Plant:
    return Plant.from_device(spec=ModelSpec(2))


def _rho_by_hand(plant, ctrl, rate: float, d: int) -> float:
    """ZOH by scipy.signal.cont2discrete and d whole samples of delay as a shift register, by hand."""
    loop = linear_loop(plant, ctrl)
    n = loop.n_states
    phi, gam, *_ = cont2discrete((loop.a, loop.b[:, None], np.eye(n), np.zeros((n, 1))),
                                 1.0 / (rate * loop.time_unit), method="zoh")
    m = n + d
    f = np.zeros((m, m))
    f[:n, :n] = phi
    if d == 0:
        f[:n, :n] += gam @ loop.k[None, :]
    else:
        f[:n, n + d - 1] = gam[:, 0]          # the oldest command acts now
        for j in range(d - 1, 0, -1):
            f[n + j, n + j - 1] = 1.0         # the register shifts
        f[n, :n] = loop.k                     # the new command enters it
    return float(np.max(np.abs(np.linalg.eigvals(f))))


@pytest.mark.parametrize(("rate", "d"), [(2e6, 0), (2e6, 1), (5e5, 2)])
def test_sampled_decay_equals_a_hand_built_zoh_loop(plant2, ctrl, rate, d) -> None:
    plants = plant2.with_changes({"length": np.array([-0.1, 0.0, 0.1])})
    sp = sampled_points(plants, ctrl, rate, d)
    a = np.asarray(linearize(plants, ctrl).state_matrix_nondim)
    got = sampled_decay(sp, a[None])[0]
    want = [-rate * math.log(_rho_by_hand(plants.take(i), ctrl, rate, d)) for i in range(3)]
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-6)


def test_sampled_decay_tends_to_the_continuous_one(plant2, ctrl) -> None:
    cont = -np.max(linearize(plant2, ctrl).eigenvalues.real)
    a = np.asarray(linearize(plant2, ctrl).state_matrix_nondim)
    errs = []
    for rate in (1e7, 1e8, 1e9):
        got = sampled_decay(sampled_points(plant2, ctrl, rate, 0), a.reshape(1, 1, *a.shape))[0, 0]
        errs.append(abs(got - cont))
    assert errs[2] < errs[1] < errs[0] and errs[2] < 1e-3 * cont


def test_sampled_peak_torque_tends_to_the_nonlinear_continuous_one(plant2, ctrl) -> None:
    a = np.asarray(linearize(plant2, ctrl).state_matrix_nondim)
    want = nominal_peak_torque(plant2, ctrl, 1e-7, 3.0)
    got = sampled_torque_peak(sampled_points(plant2, ctrl, 1e8, 0), a[None])[0]
    assert got == pytest.approx(want, rel=1e-3)


def test_the_sampled_certificate_finds_the_unstable_edge_of_the_default_gains(plant2, ctrl) -> None:
    """Default gains, 2 modes, 2 MHz, one sample: unstable at length -10 % (a known edge, docs/study.md)."""
    unc = parse_uncertainty("length=-0.1:0.1")
    hw = Implementation(rate_hz=2e6, delay_samples=1)
    cert = sampled_certificate(plant2, ctrl, unc, hw, n_grid=11)
    assert not cert["stable_on_set"] and cert["worst_case_point"]["length"] == pytest.approx(-0.1)
    rho = _rho_by_hand(plant2.with_changes({"length": -0.1}), ctrl, 2e6, 1)
    assert cert["worst_case_decay_rate_1_s"] == pytest.approx(-2e6 * math.log(rho), rel=1e-9)
    assert cert["nominal_decay_rate_1_s"] > 0


def test_a_tuning_on_the_sampled_loop_reports_what_it_holds_for(model) -> None:
    from microbeam.control.tune.search import tune

    obj = TuneObjective(max_peak_torque=1e-10, sample_rate_hz=2e6, delay_samples=1)
    r = tune("length=-0.1:0.1", objective=obj, plant=ModelSpec(2), maxiter=4, restarts=1, proof=False,
             confirm=False, compare_defaults=False)
    d = r.to_dict()
    assert d["certified_on"]["sample_rate_hz"] == 2e6 and d["certified_on"]["delay_s"] == pytest.approx(5e-7)
    assert d["worst_case_decay_rate_1_s"] == d["sampled_certificate"]["worst_case_decay_rate_1_s"]
    hw = Implementation(rate_hz=2e6, delay_samples=1)
    again = sampled_certificate(r.plant, r.controller, r.certified_set, hw)
    assert again["worst_case_decay_rate_1_s"] == pytest.approx(d["worst_case_decay_rate_1_s"], rel=1e-9)
    assert "continuous_worst_case_decay_rate_1_s" in d


def test_the_sampled_peak_is_the_laws_own_command_and_matches_the_hybrid_run(plant2, model) -> None:
    """The first command is the law's torque at the initial state, its cubic term of eq. (15) included,
    and the peak over the horizon is within 3 % of that of the hybrid simulation of the nonlinear plant
    (1.5 % here: what the linearised plant misses; the study keeps 5 % of tau_max in reserve for it)."""
    from microbeam.closed_loop import nondim_system
    from microbeam.control.gains import Gains
    from microbeam.control.lagrangian import design_controlled_lagrangian
    from microbeam.implement.hybrid import simulate_hybrid
    from microbeam.simulate import initial_state

    c = design_controlled_lagrangian(model, Gains(abar=(2.9, 8.7, 6.6), epsbar=2.3, omegabar=17.9))
    law = c.feedback_law(2)
    assert law.kc != 0
    sysm = nondim_system(plant2, law).system
    a = np.asarray(linearize(plant2, c).state_matrix_nondim)
    sp = sampled_points(plant2, c, 2e6, 1)
    x0 = initial_state(plant2, 1e-7)
    first = float(law.torque(x0[:3], x0[3:]))
    one = dataclass_replace(sp, steps=0)
    got0 = sampled_torque_peak(one, a[None], (np.asarray(sysm.cm), np.asarray(sysm.kc)))[0]
    assert got0 == pytest.approx(abs(first), rel=1e-12)
    peak = sampled_torque_peak(sp, a[None], (np.asarray(sysm.cm), np.asarray(sysm.kc)))[0]
    t_end = sp.steps / 2e6
    run = simulate_hybrid(plant2, c, Implementation(rate_hz=2e6, delay_samples=1), x0, t_end)
    assert peak == pytest.approx(float(np.nanmax(np.abs(run.dataset.tau_command.values))), rel=3e-2)
