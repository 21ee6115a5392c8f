"""Sweep evaluation: the batched assembly equals the library's scalar path row by row, and the
batched results equal :func:`microbeam.simulate.simulate` sample by sample."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.closed_loop import nondim_system
from microbeam.control import Gains, check_gains, design_controlled_lagrangian
from microbeam.feedback import embed_coordinates
from microbeam.integrate import Status
from microbeam.integrate.options import SolverOptions
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.simulate import initial_state, simulate
from microbeam.sweep import evaluate as ev
from microbeam.sweep.spec.reader import GAIN_NAMES, spec_from_toml

DEVICE_DIMS = """
[device]
length = { min = -0.1, max = 0.1, target = "both" }
thickness = { min = -0.1, max = 0.1 }
youngs_modulus = { min = -0.1, max = 0.1, target = "both" }
hub_inertia = { min = -0.5, max = 0.5 }
"""


def random_spec(n_modes: int, theory: str, nominal: str = "", samples: int = 16, extra: str = ""):
    return spec_from_toml(
        f"""
[sweep]
design = "random"
samples = {samples}
seed = 7
[plant]
modes = {n_modes}
theory = "{theory}"
[nominal]
{nominal}
[horizon]
periods = 3
[gains]
abar1 = {{ min = 0.5, max = 2.0 }}
abar2 = {{ min = 0.5, max = 2.6 }}
epsbar = {{ min = -0.3, max = 2.0 }}
omegabar = {{ min = 0.0, max = 0.5 }}
{DEVICE_DIMS}
[initial]
q_f0 = {{ min = "-2e-7 m", max = "2e-7 m" }}
q_theta0 = {{ min = -1e-4, max = 1e-4 }}
{extra}
"""
    )


def library_sample(spec, inp: dict[str, np.ndarray], i: int):
    """Plant, design model and gains of sample i built with the library's scalar API."""
    gains = Gains(
        abar=(inp["abar1"][i], inp["abar2"][i], inp["abar3"][i]),
        epsbar=inp["epsbar"][i],
        omegabar=inp["omegabar"][i],
    )
    plant = Plant.from_device(spec.nominal, ModelSpec(spec.n_modes, spec.theory))
    design_dev = spec.nominal
    for d in spec.device_dimensions:
        plant = plant.perturbed(d.parameter, float(inp[d.name][i]))
        if d.target == "both":
            design_dev = design_dev.replace(
                **{d.parameter: getattr(design_dev, d.parameter) * (1.0 + inp[d.name][i])}
            )
    return plant, HubBeamModel.from_device(design_dev, ModelSpec(1, spec.theory)), gains


CASES = [
    (1, "paper", ""),
    (2, "paper", 'length_scale = "0.5 um"'),
    (3, "strain-gradient", 'l0 = "0.3 um"\nl1 = "0.2 um"\nl2 = "0.4 um"'),
    (2, "couple-stress", 'length_scale = "1 um"'),
]


@pytest.mark.parametrize(("n_modes", "theory", "nominal"), CASES, ids=[f"{t}-N{n}" for n, t, _ in CASES])
def test_assembly_equals_the_scalar_library_path_row_by_row(n_modes, theory, nominal) -> None:
    """One physics path: the sweep's batched assembly is, lane by lane, the scalar single-run assembly.

    For every row the validity is check_gains on the scalar design model, and for every valid
    row the closed loop is nondim_system(plant, design_controlled_lagrangian(...).feedback_law(N))
    built with scalar objects (the plant by chained Plant.perturbed, the design device by
    Device.replace): the same PolySystem arrays, the same scales and the same shaped energy.
    """
    spec = random_spec(n_modes, theory, nominal)
    inp = spec.inputs()
    sw = ev.assemble(spec, inp)
    assert 0 < sw.valid.sum() < spec.n_samples  # the random gains hit both cases
    np.testing.assert_array_equal(sw.rows, np.flatnonzero(sw.valid))
    assert sw.loop.system.batch_shape == (sw.rows.size,)
    assert sw.controller.batch_shape == (sw.rows.size,)
    p_emb = embed_coordinates(1, n_modes)
    n = n_modes + 1
    rng = np.random.default_rng(0)
    for i in range(spec.n_samples):
        plant, dm, gains = library_sample(spec, inp, i)
        assert bool(sw.valid[i]) == check_gains(dm, gains).valid
        assert sw.omega1[i] == pytest.approx(plant.model.omega1, rel=1e-13)
        if not sw.valid[i]:
            continue
        v = int(np.searchsorted(sw.rows, i))  # the lane of row i among the valid rows
        ctrl = design_controlled_lagrangian(dm, gains)
        ref = nondim_system(plant, ctrl.feedback_law(n_modes))
        lane = sw.loop.system.lane(v)
        for name in ("Minv", "K", "C", "b", "kq", "kv", "qref", "cm", "kc", "tau0", "tip"):
            want, got = np.asarray(getattr(ref.system, name)), np.asarray(getattr(lane, name))
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13 * np.abs(want).max(), err_msg=name)
        assert ref.system.tau0 == 0.0
        np.testing.assert_allclose(sw.lane_values(sw.loop.scales.state, np.array([v]))[0], ref.scales.state,
                                   rtol=1e-13)
        np.testing.assert_allclose(lane.tip[:-1], plant.model.tip, rtol=1e-15)
        # the lane's controller is the scalar design: the same shaped energy (eq. 17) on random states
        x = rng.normal(size=(6, 2 * n)) * ref.scales.state
        q, qd = x[:, :n] @ p_emb.T, x[:, n:] @ p_emb.T
        np.testing.assert_allclose(sw.controller.take(np.full(6, v)).energy(q, qd), ctrl.energy(q, qd),
                                   rtol=1e-12)


def test_batched_results_equal_simulate_for_a_few_samples() -> None:
    spec = spec_from_toml(
        """
[sweep]
design = "random"
samples = 24
seed = 11
[plant]
modes = 2
[horizon]
t_end = "0.3 ms"
[solver]
coarse_points = 6
settling_band = "5e-5 rad"
[gains]
abar2 = { min = 1.2, max = 2.2 }
omegabar = { min = 0.1, max = 0.4 }
[device]
length = { min = -0.05, max = 0.05 }
youngs_modulus = { min = -0.05, max = 0.05, target = "both" }
[initial]
q_f0 = { min = "0.5e-7 m", max = "2e-7 m" }
q_theta0 = { min = -1e-4, max = 1e-4 }
"""
    )
    res = ev.evaluate_chunk(spec, 0)
    out, inp = res.outputs, spec.inputs()
    np.testing.assert_array_equal(out["evaluated_index"], np.arange(24))
    ok = np.flatnonzero(out["status"] == 0)
    assert ok.size >= 4
    settled = 0
    for i in ok[:4]:
        plant, dm, gains = library_sample(spec, inp, i)
        ctrl = design_controlled_lagrangian(dm, gains)
        x0 = initial_state(plant, q_f=inp["q_f0"][i], q_theta=inp["q_theta0"][i])
        opts = SolverOptions(method=spec.method, rtol=spec.rtol, atol=spec.atol)
        ds = simulate(plant, ctrl, x0, spec.t_end, options=opts, n_save=6)
        x = np.concatenate(
            [ds.q_f.values, ds.q_theta.values[:, None], ds.qdot_f.values, ds.qdot_theta.values[:, None]],
            axis=1,
        )
        scale = np.abs(x).max(axis=0)
        np.testing.assert_allclose(out["x_final"][i] / scale, x[-1] / scale, atol=1e-8)
        np.testing.assert_allclose(out["x_coarse"][i] / scale, x / scale, atol=1e-8)
        assert out["t_final"][i] == pytest.approx(spec.t_end, rel=1e-12)
        assert out["t_end"][i] == pytest.approx(spec.t_end, rel=1e-12)
        assert out["energy_initial"][i] == pytest.approx(ds.energy.values[0], rel=1e-10)
        assert out["energy_final"][i] == pytest.approx(ds.energy.values[-1], rel=1e-6)
        assert out["energy_ratio"][i] == pytest.approx(ds.energy.values[-1] / ds.energy.values[0], rel=1e-6)
        assert out["n_accepted"][i] == ds.attrs["n_accepted"]
        assert out["n_fev"][i] == ds.attrs["n_fev"]
        assert out["q_f_final"][i] == pytest.approx(abs(ds.q_f.values[-1, 0]), rel=1e-6)
        assert out["tip_final"][i] == pytest.approx(abs(ds.tip_deflection.values[-1]), rel=1e-6)
        # peaks over the accepted steps bound the peaks of a dense resampling from below
        dense = simulate(plant, ctrl, x0, spec.t_end, options=opts, n_save=4001)
        assert out["q_f_peak"][i] == pytest.approx(np.abs(dense.q_f.values[:, 0]).max(), rel=2e-3)
        assert out["tau_peak"][i] == pytest.approx(np.abs(dense.tau.values).max(), rel=2e-3)
        assert out["tip_peak"][i] == pytest.approx(np.abs(dense.tip_deflection.values).max(), rel=2e-3)
        assert out["omega1"][i] == pytest.approx(plant.model.omega1, rel=1e-12)
        # settling time (measured at the accepted steps): the dense trajectory leaves the band
        # for the last time within a few steps of it and stays nearly inside afterwards (between
        # two accepted steps it may overshoot the band a little)
        t, qt = dense.time.values, np.abs(dense.q_theta.values)
        ts = out["settling_time"][i]
        step = spec.t_end / out["n_accepted"][i]
        ts_dense = t[np.flatnonzero(qt > spec.settling_band)[-1]]
        assert abs(ts_dense - ts) < 5 * step
        assert np.all(qt[t > ts] <= spec.settling_band * 1.05)
        settled += bool(ts < 0.9 * spec.t_end)
    assert settled >= 2


def test_invalid_gains_are_flagged_and_not_integrated(monkeypatch) -> None:
    spec = spec_from_toml(
        """
[horizon]
periods = 2
[gains]
abar2 = { values = [1.9136, 9.0] }
epsbar = { values = [1.0, -1.0] }
"""
    )
    calls = []
    real = ev.integrate_batch

    def spy(systems, y0, t_end, **kw):
        calls.append(systems.batch_size)
        return real(systems, y0, t_end, **kw)

    monkeypatch.setattr(ev, "integrate_batch", spy)
    out = ev.evaluate_chunk(spec, 0).outputs
    # samples: (1.9136, 1), (1.9136, -1), (9, 1), (9, -1): only the first is valid
    np.testing.assert_array_equal(out["valid_gains"], [True, False, False, False])
    np.testing.assert_array_equal(out["status"], [Status.SUCCESS] + [Status.SKIPPED] * 3)
    assert calls == [1]
    assert np.all(np.isnan(out["q_f_peak"][1:])) and np.all(np.isnan(out["x_final"][1:]))
    assert np.all(out["n_accepted"][1:] == -1) and out["n_accepted"][0] > 0
    assert not out["stable"][1:].any() and not out["diverged"].any()
    assert np.all(np.isfinite(out["t_end"]))


def test_only_initial_conditions_vary_shares_one_system(monkeypatch) -> None:
    spec = spec_from_toml(
        """
[horizon]
periods = 2
[initial]
q_f0 = { min = "1e-7 m", max = "3e-7 m", num = 5 }
q_theta0 = { values = [0.0, 1e-4] }
"""
    )
    rows, strides = [], []
    real_assemble, real_batch = ev.assemble, ev.integrate_batch

    def spy_assemble(s, params):
        rows.append(params[GAIN_NAMES[0]].size)
        return real_assemble(s, params)

    def spy_batch(systems, y0, t_end, **kw):
        strides.append((systems.Minv.strides[0], systems.C.strides[0], systems.kq.strides[0]))
        return real_batch(systems, y0, t_end, **kw)

    monkeypatch.setattr(ev, "assemble", spy_assemble)
    monkeypatch.setattr(ev, "integrate_batch", spy_batch)
    out = ev.evaluate_chunk(spec, 0).outputs
    assert rows == [1]  # one system assembled for the 10 samples
    assert strides == [(0, 0, 0)]  # shared by every lane as a zero-stride view
    assert np.all(out["status"] == 0)
    np.testing.assert_allclose(out["q_f_peak"][::2], np.linspace(1e-7, 3e-7, 5), rtol=1e-12)
    # one mode: the tip deflection is phi_1(1) q_1 = 2 q_1
    np.testing.assert_allclose(out["tip_peak"], 2.0 * out["q_f_peak"], rtol=1e-12)


def test_grid_with_repeated_parameters_assembles_unique_rows(monkeypatch) -> None:
    spec = spec_from_toml(
        """
[horizon]
periods = 1
[gains]
abar2 = { values = [1.5, 1.9136] }
[device]
length = { values = [-0.02, 0.02] }
[initial]
q_f0 = { values = ["1e-7 m", "2e-7 m", "3e-7 m"] }
"""
    )
    rows = []
    real = ev.assemble

    def spy(s, params):
        rows.append(params[GAIN_NAMES[0]].size)
        return real(s, params)

    monkeypatch.setattr(ev, "assemble", spy)
    out = ev.evaluate_chunk(spec, 0).outputs
    assert rows == [4]  # 2 x 2 parameter rows for 12 samples
    assert np.all(out["status"] == 0)
    inp = spec.inputs()
    # the same parameters with a larger initial deflection give a larger peak
    same = (inp["abar2"] == 1.5) & (inp["d_length"] == 0.02)
    assert np.all(np.diff(out["q_f_peak"][same]) > 0)


def test_unstable_plants_are_flagged() -> None:
    spec = spec_from_toml(
        """
[horizon]
periods = 40
[solver]
bound = 0.5
[device]
length = { values = [-0.2, -0.1, 0.0, 0.1] }
"""
    )
    out = ev.evaluate_chunk(spec, 0).outputs
    # the critical beam-length error of DEFAULT_GAINS is -0.075 (docs/gains.md)
    np.testing.assert_array_equal(out["stable"], [False, False, True, True])
    np.testing.assert_array_equal(out["diverged"], [True, False, False, False])
    assert out["status"][0] == 1 and out["t_final"][0] < out["t_end"][0]
    assert out["energy_ratio"][1] > 1 > out["energy_ratio"][2]


def test_sweep_on_the_full_kinetics_plant_equals_the_single_run_path() -> None:
    """``[plant] kinetics = "full"`` sweeps the plant of :class:`ModelSpec` (issue 19, item 1): each
    sample equals :func:`simulate` on ``Plant.from_device(nominal, ModelSpec(2, kinetics="full", ...))``
    and differs from the paper's kinetics (the hub swings through 0.5 rad, so the centrifugal and
    foreshortening terms matter)."""
    text = """
[sweep]
design = "random"
samples = 3
seed = 5
[plant]
modes = 2
kinetics = "full"
nonlinearity = "inextensible"
[nominal]
hub_radius = "20 um"
[horizon]
t_end = "0.2 ms"
[gains]
omegabar = { min = 0.1, max = 0.4 }
[initial]
q_f0 = { min = "0.5e-7 m", max = "2e-7 m" }
q_theta0 = 0.5
"""
    spec = spec_from_toml(text)
    assert spec.plant_spec == ModelSpec(2, kinetics="full", nonlinearity="inextensible")
    assert spec.to_dict()["plant"] == {"n_modes": 2, "theory": "paper", "kinetics": "full",
                                       "nonlinearity": "inextensible"}
    out, inp = ev.evaluate_chunk(spec, 0).outputs, spec.inputs()
    paper_text = text.replace('kinetics = "full"\nnonlinearity = "inextensible"\n', "")
    paper = ev.evaluate_chunk(spec_from_toml(paper_text), 0).outputs
    assert np.all(out["status"] == Status.SUCCESS) and np.all(paper["status"] == Status.SUCCESS)
    plant = Plant.from_device(spec.nominal, ModelSpec(2, kinetics="full", nonlinearity="inextensible"))
    design = HubBeamModel.from_device(spec.nominal, ModelSpec(1))
    for i in range(3):
        gains = Gains(abar=(inp["abar1"][i], inp["abar2"][i], inp["abar3"][i]), epsbar=inp["epsbar"][i],
                      omegabar=inp["omegabar"][i])
        ctrl = design_controlled_lagrangian(design, gains)
        x0 = initial_state(plant, q_f=inp["q_f0"][i], q_theta=inp["q_theta0"][i])
        ds = simulate(plant, ctrl, x0, spec.t_end, n_save=2,
                      options=SolverOptions(method=spec.method, rtol=spec.rtol, atol=spec.atol))
        x = np.concatenate([ds.q_f.values, ds.q_theta.values[:, None], ds.qdot_f.values,
                            ds.qdot_theta.values[:, None]], axis=1)
        scale = np.abs(x).max(axis=0)
        np.testing.assert_allclose(out["x_final"][i] / scale, x[-1] / scale, atol=1e-8)
        assert out["n_accepted"][i] == ds.attrs["n_accepted"]
        assert np.max(np.abs(paper["x_final"][i] - x[-1]) / scale) > 1e-3
