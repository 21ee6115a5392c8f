"""Torque saturation: the region that converges, and the Lyapunov level-set estimate inside it."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.implement import Implementation, lyapunov_level, saturation_region


def test_level_set_of_the_default_design(ctrl):
    level = lyapunov_level(ctrl, 1e-10)
    assert 0 < level.energy_J <= level.quadratic_energy_J  # the quartic energy only lowers the minimum
    assert level.quadratic_energy_J == pytest.approx(level.energy_J, rel=0.1, abs=0)
    assert level.q_f0_m == pytest.approx(1.905e-7, rel=2e-3, abs=0)
    assert lyapunov_level(ctrl, 2e-10).quadratic_energy_J == pytest.approx(
        4 * level.quadratic_energy_J, rel=1e-9, abs=0
    )
    x = np.zeros(2)
    x[0] = level.q_f0_m
    assert float(ctrl.energy(x, np.zeros(2))) == pytest.approx(level.energy_J, rel=1e-9, abs=0)


def test_the_lyapunov_estimate_lies_inside_the_simulated_region(model, ctrl):
    impl = Implementation(2e6, delay_samples=1, tau_max=1e-10)
    res = saturation_region(model, ctrl, impl, np.linspace(0.0, 8e-7, 9), [-2e-3, 0.0, 2e-3], t_end=3e-3)
    ds = res.dataset
    assert ds.inside_level_set.values.any()
    assert res.estimate_inside  # every initial state in E-hat < c* converges
    assert res.simulated_q_f0_m >= res.level_set.q_f0_m
    assert not ds.converged.sel(
        q_f0=8e-7, q_theta0=0.0
    )  # far out the saturated loop settles on a limit cycle
    assert ds.converged.sel(q_f0=3e-7, q_theta0=0.0)  # though the law asks for 1.0 tau_max there
    for name, var in {**ds.data_vars, **ds.coords}.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    d = res.to_dict()
    assert d["estimate_inside_simulated_region"] and d["tau_max_N_m"] == 1e-10
    assert len(res.plot().lines) >= 2  # converged points and the level-set line


def test_saturation_region_refuses_bad_input(model, ctrl, state_2mhz):
    with pytest.raises(ParameterError, match=r"impl\.tau_max is None"):
        saturation_region(model, ctrl, state_2mhz, [1e-7])
    impl = Implementation(2e6, tau_max=1e-10)
    with pytest.raises(ParameterError, match=r"tol = 2.0 must lie in \(0, 1\)"):
        saturation_region(model, ctrl, impl, [1e-7], tol=2.0)
    with pytest.raises(ParameterError, match=r"q_f0 = \[\] must be a non-empty list"):
        saturation_region(model, ctrl, impl, [])
    with pytest.raises(ParameterError, match=r"tau_max = -1\.0 must be a finite torque > 0"):
        lyapunov_level(ctrl, -1.0)


def test_convergence_rule_on_exact_records():
    from microbeam.implement.trajectory import convergence

    ok, reason, m = convergence(np.array([2.0, 1.0, 0.5]), np.array([1.0, -1.0, np.nan]), 2.0)
    assert ok and reason == "" and m == {"energy_ratio": 0.25, "saturated_fraction": 0.0}
    ok, reason, m = convergence(np.array([1.0, 3.0]), np.array([0.1, 0.1]), None)
    assert not ok and "energy grew x3" in reason and m["saturated_fraction"] == 0.0
    ok, reason, m = convergence(np.array([1.0, 0.1]), np.array([5.0, 5.0, 0.1, np.nan]), 1.0)
    assert not ok and "saturated at 66.7 %" in reason and m["energy_ratio"] == pytest.approx(0.1)
    ok, _, m = convergence(np.array([0.0, 1.0]), np.array([0.0]), None)
    assert ok and m["energy_ratio"] is None
