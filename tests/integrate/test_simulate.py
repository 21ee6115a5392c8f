"""Tests of simulate() (issue 4): engines, energy behaviour, the result dataset and refused inputs."""

from __future__ import annotations

import inspect
import json
import math

import numpy as np
import pytest
import scipy.linalg
import xarray as xr

import microbeam
from microbeam.closed_loop import linearize
from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian, design_lqr, design_pd
from microbeam.errors import ParameterError
from microbeam.integrate.options import DEFAULT_METHOD, DEFAULT_OPTIONS, SolverOptions
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.scaling import Scales
from microbeam.simulate import METHODS, initial_state, simulate


def state(ds: xr.Dataset) -> np.ndarray:
    """(time, 2n) SI state of a result."""
    return np.concatenate(
        [ds.q_f.values, ds.q_theta.values[:, None], ds.qdot_f.values, ds.qdot_theta.values[:, None]], axis=1
    )


@pytest.fixture(scope="module")
def damped_run(plant, ctrl) -> xr.Dataset:
    x0 = initial_state(plant, q_f=1e-7, q_theta=2e-3)
    return simulate(plant, ctrl, x0, 2e-3, options=SolverOptions(rtol=1e-10, atol=1e-12), n_save=2001)


# ----------------------------------------------------------------------------------------
# Engines
# ----------------------------------------------------------------------------------------


def test_method_registry():
    assert set(METHODS) == {"dopri5", "dop853", "scipy-DOP853", "scipy-RK45", "scipy-Radau", "scipy-LSODA"}
    assert all(callable(f) for f in METHODS.values())


def test_compiled_engine_matches_scipy_dop853_on_nonlinear_loop(plant, scales, ctrl):
    # q_f0 = 5e-7 m: K2 q^2 / K1 ~ 0.4, well into the nonlinear (hardening) regime
    x0 = initial_state(plant, q_f=5e-7, q_theta=1e-3)
    tight = SolverOptions(rtol=1e-11, atol=1e-13)
    kw = {"n_save": 201}
    a = simulate(plant, ctrl, x0, 1e-3, options=tight.replace(method="dopri5"), **kw)
    b = simulate(plant, ctrl, x0, 1e-3, options=tight.replace(method="scipy-DOP853"), **kw)
    assert a.attrs["status"] == b.attrs["status"] == "success"
    np.testing.assert_array_equal(a.time.values, b.time.values)
    err = np.abs(state(a) - state(b)) / scales.state
    assert err.max() < 1e-8
    assert a.attrs["solver"] == "dopri5" and b.attrs["solver"] == "scipy-DOP853"
    # the run is really nonlinear: a tiny-amplitude run scaled up differs at this level
    lin = simulate(plant, ctrl, x0 * 1e-4, 1e-3, options=tight.replace(method="dopri5"), **kw)
    assert np.abs(state(lin) * 1e4 - state(a)).max() / scales.state[0] > 1e-3


def test_multi_mode_plant_engines_agree(ctrl):
    plant = Plant.from_device(spec=ModelSpec(3)).perturbed("length", -0.05)
    x0 = initial_state(plant, q_f=2e-7)
    tight = SolverOptions(rtol=1e-11, atol=1e-13)
    a = simulate(plant, ctrl, x0, 2e-4, options=tight, n_save=51)
    b = simulate(plant, ctrl, x0, 2e-4, options=tight.replace(method="scipy-DOP853"), n_save=51)
    sc = Scales.from_model(plant.model)
    assert np.abs(state(a) - state(b)).max(axis=0) @ (1 / sc.state) < 1e-7
    assert a.q_f.dims == ("time", "mode")
    np.testing.assert_array_equal(a.mode.values, [1, 2, 3])


def test_tiny_amplitude_matches_matrix_exponential(plant, scales, ctrl):
    """q_f0 = 1e-11 m: the cubic terms are ~1e-10 of the linear ones, so x(t) = expm(A t) x0."""
    x0 = initial_state(plant, q_f=1e-11, q_theta=-2e-9)
    x0[2] = 0.3 * 1e-11 / scales.time
    ds = simulate(plant, ctrl, x0, 2e-4, options=SolverOptions(rtol=1e-12, atol=1e-20), n_save=11)
    a = linearize(plant, ctrl).state_matrix_nondim
    y0 = x0 / scales.state
    y = state(ds) / scales.state
    for k, t in enumerate(ds.time.values):
        want = scipy.linalg.expm(a * t / scales.time) @ y0
        assert np.abs(y[k] - want).max() <= 1e-8 * np.abs(y0).max()


# ----------------------------------------------------------------------------------------
# Energy
# ----------------------------------------------------------------------------------------


def test_undamped_shaped_energy_is_conserved_over_100_periods(model, plant):
    undamped = design_controlled_lagrangian(model, DEFAULT_GAINS.replace(omegabar=0.0))
    x0 = initial_state(plant, q_f=1e-7)
    ds = simulate(plant, undamped, x0, 100 * 2 * math.pi / model.omega1,
                  options=SolverOptions(rtol=1e-12, atol=1e-14), n_save=2001)
    assert ds.attrs["status"] == "success"
    e = ds.energy.values
    assert e[0] > 0
    assert np.max(np.abs(e - e[0])) / e[0] < 1e-9
    # the motion itself is not trivial: q_f oscillates with its initial amplitude
    q = ds.q_f.isel(mode=0).values
    assert q.min() < -0.5e-7 and q.max() > 0.5e-7
    assert "energy_rate_predicted" in ds
    np.testing.assert_array_equal(ds.energy_rate_predicted.values, 0.0)


def test_damped_shaped_energy_never_increases(damped_run, scales):
    ds = damped_run
    e = ds.energy.values
    assert ds.attrs["status"] == "success"
    assert np.max(np.diff(e)) <= 1e-9 * e[0]
    assert e[-1] < 1e-2 * e[0]  # and it really decays
    assert np.all(ds.energy_rate.values <= 1e-9 * e[0] / scales.time)


def test_energy_decrease_is_the_integral_of_eq16(damped_run):
    ds = damped_run
    t = ds.time.values
    pred = ds.energy_rate_predicted.values
    # on the nominal plant the chain-rule rate along the computed states equals eq. (16)
    np.testing.assert_allclose(ds.energy_rate.values, pred, rtol=0, atol=1e-6 * np.abs(pred).max())
    e = ds.energy.values
    integral = np.sum(0.5 * (pred[1:] + pred[:-1]) * np.diff(t))
    assert e[-1] - e[0] == pytest.approx(integral, rel=1e-3)


def test_energy_rate_differs_from_eq16_on_a_mismatched_plant(plant, ctrl):
    plant = plant.perturbed("length", -0.05)
    ds = simulate(plant, ctrl, initial_state(plant), 5e-4, n_save=201)
    diff = np.abs(ds.energy_rate.values - ds.energy_rate_predicted.values)
    assert diff.max() > 1e-3 * np.abs(ds.energy_rate_predicted.values).max()


def test_dataset_fields_are_consistent_with_the_model(damped_run, plant, ctrl):
    ds = damped_run
    x = state(ds)
    q, qd = x[:, :2], x[:, 2:]
    tau = ds.tau.values
    np.testing.assert_allclose(tau, ctrl.tau(q, qd), rtol=1e-12, atol=1e-12 * np.abs(tau).max())
    np.testing.assert_allclose(ds.energy.values, ctrl.energy(q, qd), rtol=1e-12)
    # mode shapes normalised to int phi^2 = L: tip value 2 for mode 1 (docs/model.md)
    np.testing.assert_allclose(ds.tip_deflection.values, 2.0 * ds.q_f.isel(mode=0).values, rtol=1e-6)
    np.testing.assert_allclose(ds.time.values, np.linspace(0, 2e-3, 2001), rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(x[0], initial_state(plant, q_f=1e-7, q_theta=2e-3), rtol=1e-15)


# ----------------------------------------------------------------------------------------
# The dataset
# ----------------------------------------------------------------------------------------

UNITS = {
    "q_f": "m",
    "q_theta": "rad",
    "qdot_f": "m/s",
    "qdot_theta": "rad/s",
    "tau": "N m",
    "energy": "J",
    "energy_rate": "W",
    "tip_deflection": "m",
    "energy_rate_predicted": "W",
}


def test_dataset_variables_units_and_attrs(damped_run, model):
    ds = damped_run
    assert set(ds.data_vars) == set(UNITS)
    for name, unit in UNITS.items():
        assert ds[name].attrs["units"] == unit, name
        assert ds[name].attrs["long_name"]
        assert np.all(np.isfinite(ds[name].values))
    assert ds.time.attrs["units"] == "s"
    a = ds.attrs
    assert a["microbeam_version"] == microbeam.__version__
    assert a["solver"] == DEFAULT_METHOD
    assert a["rtol"] == 1e-10 and a["atol"] == 1e-12
    assert "nondimensional" in a["tolerance_units"]
    assert a["status"] == "success"
    assert a["message"]
    assert a["controller"] == "controlled-lagrangian"
    assert json.loads(a["gains"]) == DEFAULT_GAINS.to_dict()
    si = json.loads(a["gains_si"])
    for k, v in DEFAULT_GAINS.to_si(model).to_dict().items():
        assert si[k] == pytest.approx(v, rel=1e-12)
    plant = json.loads(a["plant"])
    assert plant["device"] == model.device.to_dict()
    assert plant["n_modes"] == 1 and plant["theory"] == "paper" and plant["perturbation"] == {}
    assert json.loads(a["design_model"])["device"] == model.device.to_dict()
    assert a["time_scale_s"] == pytest.approx(1 / model.omega1)
    assert a["t_end_s"] == 2e-3
    assert a["t_final_s"] == pytest.approx(2e-3, rel=1e-12)
    assert a["n_accepted"] > 0 and a["n_fev"] > a["n_accepted"]


def test_dataset_is_indexed_by_time_and_mode(damped_run):
    """simulate builds its Dataset with xarray's public constructor: both dimensions are indexes."""
    ds = damped_run
    assert list(ds.indexes) == ["time", "mode"]
    assert ds.sel(time=ds.time.values[3]).q_theta.item() == ds.q_theta.values[3]
    assert ds.sel(mode=1).q_f.shape == ds.time.shape


def test_dataset_netcdf_round_trip(damped_run, tmp_path):
    path = tmp_path / "run.nc"
    damped_run.to_netcdf(path)
    with xr.open_dataset(path) as back:
        back.load()
        xr.testing.assert_identical(back, damped_run)


def test_perturbed_plant_recorded_in_attrs(model, plant, ctrl):
    plant = plant.perturbed("length", -0.07)
    ds = simulate(plant, ctrl, initial_state(plant), 1e-4, n_save=11)
    p = json.loads(ds.attrs["plant"])
    assert p["perturbation"] == {"length": -0.07}
    assert p["device"]["length"] == pytest.approx(0.93 * model.device.length)
    assert json.loads(ds.attrs["design_model"])["device"]["length"] == model.device.length


@pytest.mark.parametrize("kind", ["pd", "lqr"])
def test_baseline_controllers_simulate(kind, model):
    ctrl = design_pd(model) if kind == "pd" else design_lqr(model)
    plant = Plant.from_device(spec=ModelSpec(2))
    ds = simulate(plant, ctrl, initial_state(plant, q_f=1e-8), 1e-3, n_save=501)
    assert ds.attrs["status"] == "success"
    assert ds.attrs["controller"] == kind
    assert "energy_rate_predicted" not in ds
    assert ds.q_f.shape == (501, 2)
    assert abs(float(ds.q_f.isel(mode=0, time=-1))) < 1e-8


def test_pd_energy_never_increases_on_its_design_plant(model, plant):
    pd = design_pd(model, 1.0, 0.2)
    ds = simulate(plant, pd, initial_state(plant, q_f=3e-7), 1e-3,
                  options=SolverOptions(rtol=1e-10, atol=1e-12), n_save=1001)
    e = ds.energy.values
    assert np.max(np.diff(e)) <= 1e-9 * e[0]
    assert e[-1] < e[0]


# ----------------------------------------------------------------------------------------
# Divergence
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["dopri5", "scipy-DOP853"])
def test_diverging_run_keeps_finite_data(method, plant, scales, ctrl):
    plant = plant.perturbed("length", -0.3)
    assert linearize(plant, ctrl).max_real > 0
    ds = simulate(plant, ctrl, initial_state(plant), 1e-2, options=SolverOptions(method=method, bound=10.0),
                  n_save=501)
    assert ds.attrs["status"] == "diverged"
    assert "diverged" in ds.attrs["message"]
    assert 0 < ds.sizes["time"] < 501
    assert ds.attrs["t_final_s"] < ds.attrs["t_end_s"]
    for name in ds.data_vars:
        assert np.all(np.isfinite(ds[name].values)), name
    assert np.abs(state(ds) / scales.state).max() > 1.0  # it grew well beyond q_f0 = 0.03 h


# ----------------------------------------------------------------------------------------
# Refused inputs
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"x0": [np.nan, 0.0, 0.0, 0.0]}, "components of the initial state x0 must be finite"),
        ({"x0": [np.inf, 0.0, 0.0, 0.0]}, "components of the initial state x0 must be finite"),
        ({"x0": [1e-7, 0.0, 0.0]}, r"x0 has shape \(3,\) but the plant's state has 4 entries"),
        ({"x0": np.zeros((2, 2))}, r"x0 has shape \(2, 2\)"),
        ({"t_end": 0.0}, r"t_end = 0.0 s must be finite and > 0"),
        ({"t_end": -1e-3}, r"t_end = -0.001 s must be finite and > 0"),
        ({"t_end": math.nan}, r"t_end = nan s must be finite and > 0"),
        ({"rtol": 1.0}, r"rtol = 1.0 is outside \[1e-14, 1e-1\]; pass a relative tolerance in that range"),
        ({"rtol": 1e-16}, r"rtol = 1e-16 is outside \[1e-14, 1e-1\]"),
        ({"atol": 0.0}, r"atol = 0.0 must be finite and > 0"),
        ({"atol": -1e-12}, r"atol = -1e-12 must be finite and > 0"),
        ({"n_save": 1}, r"n_save = 1 must be an integer >= 2"),
        ({"n_save": 10.5}, r"n_save = 10.5 must be an integer >= 2"),
    ],
)
def test_simulate_refuses_bad_inputs(kwargs, match, plant, ctrl):
    args = {"x0": initial_state(plant), "t_end": 1e-4}
    args.update(kwargs)
    x0, t_end = args.pop("x0"), args.pop("t_end")
    solver = {k: args.pop(k) for k in ("rtol", "atol") if k in args}
    with pytest.raises(ParameterError, match=match):
        simulate(plant, ctrl, x0, t_end, options=SolverOptions(**solver) if solver else None, **args)


def test_bound_is_validated_for_the_compiled_engine(plant, ctrl):
    with pytest.raises(ParameterError, match=r"bound = -1\.0 must be > 0"):
        simulate(plant, ctrl, initial_state(plant), 1e-4, options=DEFAULT_OPTIONS.replace(bound=-1.0))


def test_bound_is_validated_for_scipy_methods(plant, ctrl):
    with pytest.raises(ParameterError, match="bound"):
        simulate(plant, ctrl, initial_state(plant), 1e-4,
                 options=SolverOptions(method="scipy-DOP853", bound=-1.0))


def test_scipy_reports_divergence_like_dopri5_when_state_exceeds_bound(plant, ctrl):
    x0 = initial_state(plant, q_f=1e-7)  # 0.033 in units of h
    loose = SolverOptions(bound=1e-3)
    a = simulate(plant, ctrl, x0, 1e-4, options=loose, n_save=11)
    b = simulate(plant, ctrl, x0, 1e-4, options=loose.replace(method="scipy-DOP853"), n_save=11)
    assert a.attrs["status"] == "diverged"
    assert b.attrs["status"] == "diverged"


def test_unknown_method_lists_valid_ones(plant, ctrl):
    with pytest.raises(ParameterError, match="Unknown method 'euler'") as info:
        simulate(plant, ctrl, initial_state(plant), 1e-4, options=SolverOptions(method="euler"))
    for name in METHODS:
        assert name in str(info.value)


def test_initial_state(model):
    plant = Plant.from_device(spec=ModelSpec(3))
    x0 = initial_state(plant, q_f=2e-7, q_theta=0.1)
    np.testing.assert_array_equal(x0, [2e-7, 0, 0, 0.1, 0, 0, 0, 0])
    np.testing.assert_array_equal(initial_state(model), [1e-7, 0, 0, 0])


def test_simulate_takes_the_options_object_only(plant, ctrl):
    """No loose solver keywords beside ``options`` (issue 19): one way to say how to integrate."""
    assert not {"method", "rtol", "atol", "bound", "max_steps"} & set(inspect.signature(simulate).parameters)
    with pytest.raises(TypeError, match="rtol"):
        simulate(plant, ctrl, initial_state(plant), 1e-4, rtol=1e-6)
    with pytest.raises(ParameterError, match="options must be a SolverOptions"):
        simulate(plant, ctrl, initial_state(plant), 1e-4, options={"rtol": 1e-6})
