"""The beam under a prescribed hub motion: Kane, Ryan & Banerjee's spin-up and the balance laws.

Reference values (docs/theory/kinematics.md, "Spin-up benchmark"): the beam of Kane, Ryan &
Banerjee (1987), L = 10 m, rho A = 1.2 kg/m, EI = 1.4e4 N m^2, spun up to Omega_s over
T = 15 s. The conventional model loses stiffness at theta_t = omega_1 = 3.798 rad/s and
diverges for Omega_s = 4 and 10 rad/s; the full model stays bounded, and its consistent
linearisation (a linear model with the time-varying rate) is integrated independently here.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from microbeam.errors import ParameterError
from microbeam.model.kinetics import angular_momentum
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.prescribed import HubMotion, simulate_prescribed

H_KRB = float(np.sqrt(12 * 2e-7 / 4e-4))  # A = 4e-4 m^2, I = 2e-7 m^4 -> rectangular b x h
KRB = dataclasses.replace(TABLE1, length=10.0, width=4e-4 / H_KRB, thickness=H_KRB, youngs_modulus=7e10,
                          density=3000.0, hub_inertia=1.0)


def _krb(kinetics: str, n_modes: int = 5, nonlinearity: str = "inextensible") -> Plant:
    return Plant.from_device(KRB, ModelSpec(n_modes, kinetics=kinetics, nonlinearity=nonlinearity))


def test_krb_beam_data() -> None:
    d = KRB
    area, inertia = d.width * d.thickness, d.width * d.thickness**3 / 12
    np.testing.assert_allclose([d.density * area, d.youngs_modulus * inertia], [1.2, 1.4e4], rtol=1e-12)
    w1 = _krb("paper", 1).model.frequencies_locked[0]
    np.testing.assert_allclose(w1, 1.8751040687**2 * np.sqrt(1.4e4 / (1.2 * 10**4)), rtol=1e-9)  # 3.798 rad/s


def test_full_spin_up_is_bounded_and_converges_with_modes() -> None:
    runs = {n: simulate_prescribed(_krb("full", n), HubMotion("spin-up", 4.0, 15.0), 20.0) for n in (3, 5)}
    for ds in runs.values():
        assert ds.attrs["status"] == "success"
    tip5 = runs[5].attrs["tip_deflection_min_m"]
    np.testing.assert_allclose(tip5, -0.4001, atol=2e-4)  # N = 8 gives -0.40010 m at t = 6.95 s
    assert abs(runs[3].attrs["tip_deflection_min_m"] - tip5) < 2e-3
    after = runs[5].tip_deflection.sel(time=slice(15.0, None))
    assert float(np.abs(after).max()) < 5e-3  # small oscillation about zero once the rate is constant


def test_full_spin_up_close_to_its_consistent_linearisation() -> None:
    """The nonlinear engine against an independent linear integration (scipy, time-varying rate).

    The consistent linearisation of the full model about the rotating, undeformed beam is
    ``M0 q'' + (K + theta_t^2 (Kc - M0)) q = -mb theta_tt`` (docs/theory/kinematics.md); the
    nonlinear terms change the peak lag by about 0.1 % (-0.5738 m against -0.5744 m at N = 8).
    """
    from scipy.integrate import solve_ivp

    from microbeam.integrate import HubProfile

    plant = _krb("full", 5)
    terms, k = plant.model.inertia, plant.model.stiffness
    motion = HubMotion("spin-up", 6.0, 15.0)
    ds = simulate_prescribed(plant, motion, 10.0, n_save=1001)
    profile = HubProfile.spin_up(6.0, 15.0)  # SI units when the time and angle units are 1

    def rhs(t, y):
        _, rate, acc = profile.motion(t)
        q, v = y[:5], y[5:]
        stiff = k + rate**2 * (terms.Kc - terms.M0)
        return np.r_[v, np.linalg.solve(terms.M0, -stiff @ q - terms.mb * acc)]

    lin = solve_ivp(rhs, (0.0, 10.0), np.zeros(10), method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=ds.time.values)
    tip_lin = lin.y[:5].T @ plant.model.tip
    np.testing.assert_allclose(tip_lin.min(), -0.5744, atol=1e-3)
    full_min = ds.attrs["tip_deflection_min_m"]
    assert abs(full_min - tip_lin.min()) < 3e-3 * abs(full_min)
    assert full_min > tip_lin.min()  # the nonlinear (inextensible) stiffening reduces the lag


@pytest.mark.parametrize("rate", [4.0, 10.0])
def test_conventional_spin_up_diverges_past_the_critical_speed(rate: float) -> None:
    ds = simulate_prescribed(_krb("conventional", 3, "linear"), HubMotion("spin-up", rate, 15.0), 20.0)
    assert ds.attrs["status"] == "diverged"
    assert "exceeded the beam length" in ds.attrs["message"]
    # it diverges only after the hub rate passed omega_1 = 3.798 rad/s
    w1 = _krb("paper", 1).model.frequencies_locked[0]
    t_cross = float(ds.time[np.argmax(ds.qdot_theta.values > w1)])
    assert ds.attrs["t_final_s"] > t_cross
    full = simulate_prescribed(_krb("full", 3), HubMotion("spin-up", rate, 15.0), 20.0)
    assert full.attrs["status"] == "success"


def test_paper_kinetics_feels_only_the_acceleration() -> None:
    """Eq. (2) has no theta_t^2 term: a constant rate leaves the undeformed beam undeformed."""
    ds = simulate_prescribed(_krb("paper", 3), HubMotion("constant-rate", 10.0, 1.0), 5.0)
    assert float(np.abs(ds.tip_deflection).max()) == 0.0
    full = simulate_prescribed(_krb("full", 3), HubMotion("constant-rate", 10.0, 1.0), 5.0)
    assert float(np.abs(full.tip_deflection).max()) == 0.0  # an equilibrium of the full model too


def test_constant_rate_oscillates_at_the_rotating_frequency() -> None:
    """Small vibration about the spinning equilibrium at the Southwell-stiffened frequency."""
    plant = _krb("full", 4)
    rate = 3.0
    w_rot = plant.model.frequencies_rotating(rate)[0]
    assert w_rot > plant.model.frequencies_locked[0]  # centrifugal stiffening
    q0 = np.array([1e-6, 0.0, 0.0, 0.0])
    ds = simulate_prescribed(plant, HubMotion("constant-rate", rate, 1.0), 20 * 2 * np.pi / w_rot,
                             q_f0=q0, n_save=20001)
    q = ds.q_f.sel(mode=1).values
    t = ds.time.values
    up = np.flatnonzero((q[:-1] < 0) & (q[1:] >= 0))
    crossings = t[up] - q[up] * (t[up + 1] - t[up]) / (q[up + 1] - q[up])
    period = np.mean(np.diff(crossings))
    np.testing.assert_allclose(2 * np.pi / period, w_rot, rtol=2e-3)


def test_spin_up_power_balance() -> None:
    """Kinetic + elastic energy changes by the work of the hub torque, E(t) - E(0) = int theta_t tau dt."""
    ds = simulate_prescribed(_krb("full", 3), HubMotion("spin-up", 4.0, 15.0), 15.0, n_save=6001)
    power = ds.power.values
    work = np.concatenate([[0.0], np.cumsum(np.diff(ds.time) * 0.5 * (power[1:] + power[:-1]))])
    energy = ds.mechanical_energy.values
    np.testing.assert_allclose(energy - energy[0], work, atol=1e-6 * energy.max())


def test_slew_angular_momentum_balance() -> None:
    """The torque integrates to the change of angular momentum, int tau dt = H(t) - H(0)."""
    plant = Plant.from_device(dataclasses.replace(TABLE1, hub_radius=20e-6),
                              ModelSpec(2, kinetics="full", nonlinearity="inextensible"))
    w1 = plant.model.frequencies_locked[0]
    period = 2 * np.pi / w1
    ds = simulate_prescribed(plant, HubMotion("slew", 1.0, 10 * period), 15 * period, n_save=8001)
    assert ds.attrs["status"] == "success"
    np.testing.assert_allclose(ds.q_theta[-1], 1.0, rtol=1e-12)
    q = np.stack([*ds.q_f.values.T, ds.q_theta.values], axis=-1)
    qd = np.stack([*ds.qdot_f.values.T, ds.qdot_theta.values], axis=-1)
    h = angular_momentum(plant.model.inertia, q, qd)
    tau = ds.tau.values
    impulse = np.concatenate([[0.0], np.cumsum(np.diff(ds.time) * 0.5 * (tau[1:] + tau[:-1]))])
    np.testing.assert_allclose(h - h[0], impulse, atol=1e-5 * np.abs(h).max())


def test_unknown_motion_kind() -> None:
    with pytest.raises(ParameterError, match="Unknown hub motion 'spin'; valid motions are spin-up"):
        HubMotion("spin", 1.0, 1.0)


def test_motion_value_not_finite() -> None:
    with pytest.raises(ParameterError, match="HubMotion value = nan must be a finite number"):
        HubMotion("spin-up", float("nan"), 1.0)


def test_motion_duration_not_positive() -> None:
    with pytest.raises(ParameterError, match=r"HubMotion duration = 0.0 s must be > 0"):
        HubMotion("slew", 1.0, 0.0)


def test_prescribed_horizon_not_positive() -> None:
    with pytest.raises(ParameterError, match=r"t_end = -1.0 s must be a finite number > 0"):
        simulate_prescribed(_krb("full", 1), HubMotion(), -1.0)


def test_prescribed_initial_deflection_shape() -> None:
    with pytest.raises(ParameterError, match=r"q_f0 has shape \(2,\); give 1 finite modal deflections"):
        simulate_prescribed(_krb("full", 1), HubMotion(), 1.0, q_f0=[0.0, 0.0])


def test_prescribed_takes_one_plant() -> None:
    batch = _krb("full", 1).with_changes({"length": np.array([0.0, 0.01])})
    with pytest.raises(ParameterError, match="simulate_prescribed takes one plant"):
        simulate_prescribed(batch, HubMotion(), 1.0)


def test_prescribed_n_save() -> None:
    with pytest.raises(ParameterError, match="n_save = 1 must be an integer >= 2"):
        simulate_prescribed(_krb("full", 1), HubMotion(), 1.0, n_save=1)
