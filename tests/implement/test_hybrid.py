"""The hybrid simulation: continuous nonlinear plant (RK4 between samples) under the sampled law."""

from __future__ import annotations

import json

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.implement import DEFAULT_NOISE, Implementation, NoiseSpec, digital_loop, simulate_hybrid
from microbeam.integrate import Status
from microbeam.integrate.options import SolverOptions
from microbeam.model.spec import ModelSpec
from microbeam.simulate import initial_state, simulate


def test_tends_to_the_continuous_simulation_first_order_in_the_period(model, ctrl):
    """No delay, no noise: the hold acts like a delay T/2, so the error halves when f_s doubles."""
    x0 = initial_state(model, q_f=1e-7)
    t_end = 1e-3
    ref = simulate(model, ctrl, x0, t_end, n_save=201, options=SolverOptions(rtol=1e-11, atol=1e-13))
    errors, tau_errors = [], []
    tau_ref = ref.tau.values[:-1]
    for fs in (1e7, 2e7):
        ds = simulate_hybrid(model, ctrl, Implementation(fs), x0, t_end).dataset
        stride = round(t_end * fs) // 200
        assert np.allclose(ds.time.values[::stride], ref.time.values, rtol=0, atol=1e-15)
        err = np.abs(ds.q_f.values[::stride, 0] - ref.q_f.values[:, 0]).max() / np.abs(ref.q_f.values).max()
        errors.append(err)
        tau = ds.tau_command.values[::stride][:-1]  # the law at the same instants (last: NaN)
        tau_errors.append(np.abs(tau - tau_ref).max() / np.abs(tau_ref).max())
    assert errors[1] < 8e-3 and tau_errors[1] < 1e-2
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.05, abs=0)
    assert tau_errors[0] / tau_errors[1] == pytest.approx(2.0, rel=0.05, abs=0)


def test_first_sample_with_one_sample_of_delay_is_free_motion(model, ctrl):
    """u[0] acts from T on: over the first period the plant moves without torque (exact ZOH of u = 0)."""
    impl = Implementation(1e6, delay_samples=1)
    x0 = initial_state(model, q_f=1e-7)
    ds = simulate_hybrid(model, ctrl, impl, x0, 2e-6, linear=True, substeps=32).dataset
    loop = digital_loop(model, ctrl, impl)
    free = loop.plant_sampled.phi @ (x0 / loop.plant.state_unit) * loop.plant.state_unit
    assert ds.q_f.values[1, 0] == pytest.approx(free[0], rel=1e-10, abs=0)
    assert ds.q_theta.values[1] == pytest.approx(free[1], rel=1e-9, abs=0)


def test_saturation_and_dac_quantisation(model, ctrl):
    impl = Implementation(2e6, delay_samples=1, tau_max=1e-10, noise=NoiseSpec(dac_bits=8))
    res = simulate_hybrid(model, ctrl, impl, initial_state(model, q_f=5e-7), 2e-4)
    ds = res.dataset
    sent, cmd = ds.tau_sent.values[:-1], ds.tau_command.values[:-1]
    assert np.max(np.abs(sent)) <= 1e-10 * (1 + 1e-12) and np.max(np.abs(cmd)) > 1.2e-10
    step = 2e-10 / 2**8
    assert np.allclose(sent / step, np.round(sent / step), atol=1e-6)
    assert res.to_dict()["saturated_fraction"] > 0


def test_noise_is_seeded_and_recorded(model, ctrl, kalman_2mhz):
    x0 = initial_state(model, q_f=1e-7)
    a = simulate_hybrid(model, ctrl, kalman_2mhz, x0, 1e-4).dataset
    b = simulate_hybrid(model, ctrl, kalman_2mhz, x0, 1e-4).dataset
    c = simulate_hybrid(
        model, ctrl, kalman_2mhz.__class__(**{**kalman_2mhz.__dict__, "seed": 1}), x0, 1e-4
    ).dataset
    assert np.array_equal(a.q_f.values, b.q_f.values) and not np.array_equal(a.q_f.values, c.q_f.values)
    for name, var in {**a.data_vars, **a.coords}.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    impl = json.loads(a.attrs["implementation"])
    assert impl["sample_rate_hz"] == 2e6 and impl["delay_s"] == 5e-7 and impl["sensors"] == ["hub", "tip"]
    assert impl["noise"] == DEFAULT_NOISE.to_dict() and a.attrs["seed"] == 0
    hub = a.measurement.sel(sensor="hub").values[:-1]
    assert np.std(hub - a.q_theta.values[:-1]) == pytest.approx(1e-7 * np.sqrt(1e6), rel=0.2, abs=0)


def test_an_unstable_rate_grows_to_a_limit_cycle_or_the_bound(model, ctrl):
    """At 100 kHz rho = 1.07: the deflection grows until the cubic stiffening bounds it near 1.5 h."""
    x0 = initial_state(model, q_f=1e-7)
    res = simulate_hybrid(model, ctrl, Implementation(1e5), x0, 5e-3, bound=1.0)
    assert res.status is Status.DIVERGED and res.to_dict()["status"] == "diverged"
    assert "unstable" in res.dataset.attrs["message"]
    assert res.dataset.time.values[-1] < 5e-3
    free = simulate_hybrid(model, ctrl, Implementation(1e5), x0, 1e-2).dataset
    # the limit cycle reaches t_end, but it is not a success: the energy grew (issue 20)
    assert free.attrs["status"] == "not_converged" and "energy grew" in free.attrs["message"]
    assert 1.0 < np.abs(free.q_f.values).max() / 3e-6 < 2.0


def test_result_summary_and_figure(model, ctrl, state_2mhz):
    res = simulate_hybrid(model, ctrl, state_2mhz, initial_state(model, q_f=1e-7), 3e-3)
    d = res.to_dict()
    assert d["status"] == "success" and d["n_samples"] == 6000
    # 30.5 pN m continuous, more with the delay
    assert d["tau_peak_N_m"] == pytest.approx(3.27e-11, rel=2e-3, abs=0)
    fig = res.plot()
    assert len(fig.axes) == 4


def test_bad_input_is_refused(model, ctrl, state_2mhz):
    x0 = initial_state(model, q_f=1e-7)
    with pytest.raises(ParameterError, match=r"x0 has shape \(3,\) but the plant's state has 4 entries"):
        simulate_hybrid(model, ctrl, state_2mhz, x0[:3], 1e-3)
    with pytest.raises(ParameterError, match="initial state x0 must be finite"):
        simulate_hybrid(model, ctrl, state_2mhz, x0 * np.nan, 1e-3)
    with pytest.raises(ParameterError, match=r"t_end = -1.0 s must be finite and > 0"):
        simulate_hybrid(model, ctrl, state_2mhz, x0, -1.0)
    with pytest.raises(ParameterError, match=r"t_end = True s must be finite and > 0"):
        simulate_hybrid(model, ctrl, state_2mhz, x0, True)
    with pytest.raises(ParameterError, match="is shorter than one sample"):
        simulate_hybrid(model, ctrl, state_2mhz, x0, 1e-8)
    with pytest.raises(ParameterError, match="samples exceeds"):
        simulate_hybrid(model, ctrl, state_2mhz, x0, 100.0)
    with pytest.raises(ParameterError, match="substeps = 0 must be an integer >= 1"):
        simulate_hybrid(model, ctrl, state_2mhz, x0, 1e-3, substeps=0)
    with pytest.raises(ParameterError, match=r"bound = 0.0 must be > 0"):
        simulate_hybrid(model, ctrl, state_2mhz, x0, 1e-3, bound=0.0)
    with pytest.raises(ParameterError, match="estimate0 is given but observer = 'none'"):
        simulate_hybrid(model, ctrl, state_2mhz, x0, 1e-3, estimate0=np.zeros(4))
    kal = Implementation(2e6, observer="kalman", noise=DEFAULT_NOISE)
    with pytest.raises(ParameterError, match=r"estimate0 = \[0.0, 0.0\] must be 4 finite numbers"):
        simulate_hybrid(model, ctrl, kal, x0, 1e-3, estimate0=np.zeros(2))


@pytest.mark.slow
def test_full_kinetics_tends_to_the_continuous_simulation_on_the_same_plant(ctrl):
    """The configuration-dependent mass matrix (kinetics 'full'): the hybrid run tends to simulate().

    The hub slews by 0.3 rad, so the centrifugal and foreshortening terms act: the error is
    first order in T, and the hybrid runs of the two kinetics differ as the continuous runs do
    (the sampling error is nearly the same in both and cancels in the difference).
    """
    from microbeam.model.plant import Plant

    t_end = 1e-3
    refs, runs = {}, {}
    for kin in ("paper", "full"):
        plant = Plant.from_device(spec=ModelSpec(1, kinetics=kin, nonlinearity="inextensible"))
        x0 = initial_state(plant, q_f=1e-6, q_theta=0.3)
        refs[kin] = simulate(plant, ctrl, x0, t_end, n_save=201,
                             options=SolverOptions(rtol=1e-11, atol=1e-13))
        for fs in (1e7, 2e7) if kin == "full" else (2e7,):
            ds = simulate_hybrid(plant, ctrl, Implementation(fs), x0, t_end).dataset
            assert Status.of(ds) is Status.SUCCESS
            stride = round(t_end * fs) // 200
            runs[kin, fs] = ds.q_f.values[::stride, 0], ds.q_theta.values[::stride]
    ref = refs["full"]
    scale = np.abs(ref.q_f.values).max()
    err = {fs: np.abs(runs["full", fs][0] - ref.q_f.values[:, 0]).max() / scale for fs in (1e7, 2e7)}
    assert err[2e7] < 2e-2 and err[1e7] / err[2e7] == pytest.approx(2.0, rel=0.05, abs=0)
    assert np.abs(runs["full", 2e7][1] - ref.q_theta.values).max() < 2e-3 * 0.3
    kinetics_gap = refs["paper"].q_f.values[:, 0] - ref.q_f.values[:, 0]
    hybrid_gap = runs["paper", 2e7][0] - runs["full", 2e7][0]
    assert np.abs(kinetics_gap).max() > 5e-5 * scale  # the kinetics matter in this run
    assert np.abs(hybrid_gap - kinetics_gap).max() < 0.05 * np.abs(kinetics_gap).max()
