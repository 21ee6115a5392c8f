"""Noise: per-sample variances, the discrete Lyapunov RMS, its Monte Carlo check and the noise spec."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from microbeam.errors import ParameterError
from microbeam.implement import (
    DEFAULT_NOISE,
    Implementation,
    NoiseSpec,
    digital_loop,
    monte_carlo_rms,
    stationary_rms,
)


def test_default_noise_rms_of_the_kalman_loop(model, ctrl, kalman_2mhz):
    """The numbers of docs/implement.md: 0.515 nm tip, 0.099 pN m torque at 2 MHz, one sample of delay."""
    res = stationary_rms(digital_loop(model, ctrl, kalman_2mhz))
    assert res.tip_rms_m == pytest.approx(5.148e-10, rel=1e-3, abs=0)
    assert res.torque_rms_N_m == pytest.approx(9.857e-14, rel=1e-3, abs=0)
    assert res.hub_angle_rms_rad == pytest.approx(5.311e-6, rel=1e-3, abs=0)
    total = sum(c["tip_rms_m"] ** 2 for c in res.contributions.values())
    assert total == pytest.approx(res.tip_rms_m**2, rel=1e-9, abs=0)  # the sources add in variance
    assert max(res.contributions, key=lambda k: res.contributions[k]["tip_rms_m"]) == "hub"
    assert res.applied_torque_rms_N_m**2 == pytest.approx(
        res.torque_rms_N_m**2 + DEFAULT_NOISE.torque**2 * 1e6 + (2e-10 / 2**16) ** 2 / 12, rel=1e-9, abs=0
    )
    d = res.to_dict()
    assert {
        "rms_tip_deflection_m",
        "rms_torque_N_m",
        "sample_rate_hz",
        "delay_s",
        "sensors",
        "noise",
        "seed",
    } <= set(d)


def test_lyapunov_rms_of_an_independently_assembled_loop(model, ctrl, kalman_2mhz):
    """The Kalman loop written out by hand, with its own state order, against stationary_rms.

    State ``(x[k], u_applied[k-1], xh[k], u_sent[k-1])`` (one sample of delay), torques in the plant's
    unit: ``x+ = Phi x + Gamma u_a``, ``u_a+ = K xh + q_u + n_u``, ``xh+ = Phi xh + Gamma u_s + L (C x + v
    - C xh)``, ``u_s+ = K xh + q_u``. Only Phi, Gamma, K, L and C are taken from the package.
    """
    loop = digital_loop(model, ctrl, kalman_2mhz)
    phi, gam = loop.plant_sampled.phi, loop.plant_sampled.gamma0
    k, gain, c, tu = loop.plant.k, loop.observer.gain, loop.c_plant, loop.plant.torque_unit
    f = np.zeros((10, 10))
    g = np.zeros((10, 4))  # noise: v_hub, v_tip [SI], q_u, n_u [N m]
    f[:4, :4], f[:4, 4] = phi, gam
    f[4, 5:9], g[4, 2:] = k, 1.0 / tu
    f[5:9, :4], f[5:9, 5:9], f[5:9, 9], g[5:9, :2] = gain @ c, phi - gain @ c, gam, gain
    f[9, 5:9], g[9, 2] = k, 1.0 / tu
    n = DEFAULT_NOISE
    var = np.array(
        [
            *n.sensor_variances(["hub", "tip"], 2e6),
            (2e-10 / 2**16) ** 2 / 12,  # 16-bit DAC over the default +-100 pN m
            n.torque**2 * 2e6 / 2,
        ]
    )
    tip = np.zeros(10)
    tip[0] = model.tip[0] * loop.plant.state_unit[0]
    torque = np.zeros(10)
    torque[5:9] = k * tu
    res = stationary_rms(loop)
    p = sla.solve_discrete_lyapunov(f, (g * var) @ g.T)
    assert np.sqrt(tip @ p @ tip) == pytest.approx(res.tip_rms_m, rel=1e-8, abs=0)
    assert np.sqrt(torque @ p @ torque) == pytest.approx(res.torque_rms_N_m, rel=1e-8, abs=0)
    for j, source in enumerate(["hub", "tip", "dac", "torque"]):  # each source on its own
        pj = sla.solve_discrete_lyapunov(f, var[j] * np.outer(g[:, j], g[:, j]))
        share = res.contributions[source]
        assert np.sqrt(tip @ pj @ tip) == pytest.approx(share["tip_rms_m"], rel=1e-7, abs=0)
        assert np.sqrt(torque @ pj @ torque) == pytest.approx(
            share["torque_rms_N_m"], rel=1e-7, abs=0
        )


def test_lyapunov_rms_lies_inside_the_monte_carlo_interval(model, ctrl, kalman_2mhz):
    """Independent seeded hybrid chains (nonlinear plant, RK4, FIFO, observer) against F, G and P."""
    mc = monte_carlo_rms(model, ctrl, kalman_2mhz, n_chains=40, level=0.999)
    assert mc.tip_inside and mc.torque_inside
    mean, lo, hi = mc.tip_ms
    assert (hi - lo) / mean < 0.2  # a sharp enough interval to mean something
    one = monte_carlo_rms(model, ctrl, kalman_2mhz, n_chains=3, n_record=200)
    assert monte_carlo_rms(model, ctrl, kalman_2mhz, n_chains=3, n_record=200).tip_ms == one.tip_ms  # seeded
    d = mc.to_dict()
    assert d["lyapunov_inside"] == {"tip": True, "torque": True} and d["seed"] == 0


def test_actuator_noise_on_the_exact_state_loop(model, ctrl):
    impl = Implementation(1e6, noise=NoiseSpec(torque=1e-15))
    mc = monte_carlo_rms(model, ctrl, impl, n_chains=30, level=0.999)
    assert mc.tip_inside and mc.torque_inside
    res = mc.lyapunov
    assert list(res.contributions) == ["torque"]
    assert stationary_rms(
        digital_loop(model, ctrl, Implementation(1e6, noise=NoiseSpec(torque=2e-15)))
    ).tip_rms_m == pytest.approx(2 * res.tip_rms_m, rel=1e-9, abs=0)  # linear in the density


def test_per_sample_variances():
    spec = NoiseSpec(hub=1e-7, tip=1e-13, adc_bits=10, tip_range=1e-6)
    var = spec.sensor_variances(["hub", "tip"], 2e6)
    step = 2 * 1e-6 / 2**10
    assert var[0] == pytest.approx(1e-14 * 1e6 + (2 * 1e-2 / 2**10) ** 2 / 12, rel=1e-12, abs=0)
    assert var[1] == pytest.approx(1e-26 * 1e6 + step**2 / 12, rel=1e-12, abs=0)
    assert spec.dac_step(None) == 0.0 and NoiseSpec(dac_bits=8).dac_step(1e-10) == pytest.approx(
        2e-10 / 256, rel=1e-12, abs=0
    )


def test_noise_spec_parse():
    assert NoiseSpec.parse("default") == DEFAULT_NOISE
    s = NoiseSpec.parse("default,torque=0,adc=0,tip-range=2e-6")
    assert s.torque == 0.0 and s.adc_bits is None and s.tip_range == 2e-6 and s.hub == DEFAULT_NOISE.hub
    assert NoiseSpec.parse("hub=1e-7").silent is False and NoiseSpec.parse("none").silent
    assert DEFAULT_NOISE.filled(["hub"]) == DEFAULT_NOISE


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("", "noise spec '' is empty"),
        ("hub", "noise spec item 'hub' is not KEY=VALUE"),
        ("gain=3", "noise spec item 'gain=3' is not KEY=VALUE"),
        ("tip=abc", "noise spec item 'tip=abc': 'abc' is not a number"),
        ("adc=12.5", "noise spec item 'adc=12.5': bits must be a whole number"),
        ("tip=-1", r"NoiseSpec.tip = -1.0 must be a finite number >= 0"),
        ("tip-range=0", r"NoiseSpec.tip_range = 0.0 must be a finite number > 0"),
        ("dac=40", r"NoiseSpec.dac_bits = 40 must be a whole number of bits in \[1, 32\]"),
    ],
)
def test_noise_spec_errors(spec, message):
    with pytest.raises(ParameterError, match=message):
        NoiseSpec.parse(spec)


def test_stationary_rms_of_an_unstable_loop_is_refused(model, ctrl):
    loop = digital_loop(model, ctrl, Implementation(2e5, noise=NoiseSpec(torque=1e-16)))
    with pytest.raises(ParameterError, match=r"The sampled loop is unstable \(spectral radius 1.00"):
        stationary_rms(loop)


def test_monte_carlo_refuses_bad_input(model, ctrl, kalman_2mhz):
    with pytest.raises(ParameterError, match="n_chains = 1 must be an integer >= 2"):
        monte_carlo_rms(model, ctrl, kalman_2mhz, n_chains=1)
    with pytest.raises(ParameterError, match=r"level = 1.5 must lie in \(0, 1\)"):
        monte_carlo_rms(model, ctrl, kalman_2mhz, level=1.5)
    with pytest.raises(ParameterError, match="impl has no noise"):
        monte_carlo_rms(model, ctrl, Implementation(2e6))
    with pytest.raises(ParameterError, match="n_record = 0 must be an integer >= 1"):
        monte_carlo_rms(model, ctrl, kalman_2mhz, n_record=0)
