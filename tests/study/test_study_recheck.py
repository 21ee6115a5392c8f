"""A study's answer re-checked without the package's sampled-data code ("re-checked independently").

The tuned gains of a small damped study (two modes, ``full`` x ``inextensible``, 2 MHz, one sample of
delay) are re-checked on a grid of the whole set by other algorithms: the plant is linearised by
central differences of the nonlinear right-hand side (``rhs_full_np``, not the analytic
``state_matrix``), discretised by ``scipy.signal.cont2discrete`` (not ``microbeam.implement.sampling``),
the delay register is built by hand, and the spectral radius is taken by ``numpy.linalg.eigvals``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.signal import cont2discrete

from microbeam.closed_loop import nondim_system
from microbeam.feedback import FeedbackLaw
from microbeam.integrate.rhs import rhs_full_np
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.study.designs import build_design
from microbeam.study.run import run_study
from microbeam.study.spec import study_from_dict

pytestmark = pytest.mark.slow

STUDY = {
    "device": {"damping_ratio": 5e-4},
    "model": {"modes": 2, "kinetics": "full", "nonlinearity": "inextensible"},
    "uncertainty": {"length": [-0.1, 0.1]},
    "hardware": {"tau_max": "100 pN*m", "sample_rate": "2 MHz", "delay_samples": 1},
    "design": {"designs": ["tuned", "lqr"], "restarts": 2, "maxiter": 15, "proof_boxes": 128,
               "horizon_periods": 10, "grid": 11},
}


def _jacobian(system, n2: int) -> np.ndarray:
    y0 = np.zeros(n2)
    cols = []
    for i in range(n2):
        h = np.zeros(n2)
        h[i] = 1e-6
        cols.append((rhs_full_np(0.0, y0 + h, system)[0] - rhs_full_np(0.0, y0 - h, system)[0]) / 2e-6)
    return np.stack(cols, axis=1)


def _rho(plant: Plant, ctrl, rate: float, d: int) -> float:
    law = ctrl.feedback_law(plant.n_modes)
    closed = nondim_system(plant, law)
    n = law.n_dof
    zero = FeedbackLaw(kq=np.zeros(n), kv=np.zeros(n), q_ref=np.zeros(n), cm=np.zeros(n))
    open_sys = nondim_system(plant, zero).system
    a = _jacobian(open_sys, 2 * n)
    eps = 1e-6
    push = replace(open_sys, tau0=eps)
    b = (rhs_full_np(0.0, np.zeros(2 * n), push)[0] - rhs_full_np(0.0, np.zeros(2 * n), open_sys)[0]) / eps
    k = np.concatenate([np.asarray(closed.system.kq), np.asarray(closed.system.kv)])  # tau~ = k . x~
    period = 1.0 / (rate * float(closed.scales.time))
    phi, gam, *_ = cont2discrete((a, b[:, None], np.eye(2 * n), np.zeros((2 * n, 1))), period, method="zoh")
    m = 2 * n + d
    f = np.zeros((m, m))
    f[: 2 * n, : 2 * n] = phi
    f[: 2 * n, 2 * n + d - 1] = gam[:, 0]
    for j in range(d - 1, 0, -1):
        f[2 * n + j, 2 * n + j - 1] = 1.0
    f[2 * n, : 2 * n] = k
    return float(np.max(np.abs(np.linalg.eigvals(f))))


def test_the_tuned_gains_are_stable_on_the_whole_set_by_an_independent_check(tmp_path) -> None:
    spec = study_from_dict(STUDY, source="recheck")
    study = run_study(spec, tmp_path)
    assert study["stable_on_set"], study["verdict"]
    model = HubBeamModel.from_device(spec.device, ModelSpec(1, spec.plant.theory))
    ctrl = build_design("tuned", {"gains": study["gains"]}, model)
    plant = Plant.from_device(spec.device, spec.plant)
    rate = spec.hardware.rate_hz
    decays = [-rate * math.log(_rho(plant.with_changes({"length": dl}), ctrl, rate, 1))
              for dl in np.linspace(-0.1, 0.1, 41)]
    assert min(decays) > 0  # stable at every point of the grid
    # the study's worst case (grid + local search) is no better than the grid's worst, and close to it
    assert study["worst_case_decay_rate_1_s"] <= min(decays) * (1 + 1e-4) + 1e-6
    assert study["worst_case_decay_rate_1_s"] == pytest.approx(min(decays), rel=2e-2)
    assert study["peak_torque_N_m"] <= spec.tau_max
    assert study["certified_on"]["damping_ratio"] == 5e-4 and study["certified_on"]["n_modes"] == 2
