"""Tests of stability maps, Monte Carlo and spillover (robustness_maps, montecarlo, spillover)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.figure import Figure

from microbeam.closed_loop import linearize
from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
from microbeam.errors import ParameterError
from microbeam.figures import plot_robustness, plot_stability_map
from microbeam.integrate import Status
from microbeam.model.params import PARAMETER_NAMES
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec
from microbeam.robustness import (
    Normal,
    TruncatedNormal,
    Uniform,
    clopper_pearson_interval,
    critical_perturbations,
    monte_carlo,
    parse_distribution,
    parse_param_spec,
    stability_map,
    wilson_interval,
)
from microbeam.robustness.spillover import spillover
from microbeam.verdict import envelope_ratio

CRIT = -0.0750013  # critical relative length change of DEFAULT_GAINS (tests/test_robustness.py)


# ------------------------------------------------------------------------------------------------
# Stability maps
# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_map(model):
    # abar2 = 2.2 with abar3 <= 1 violates a1 a3 > a2^2 of eq. (26)
    return stability_map(model, DEFAULT_GAINS, "length", ("abar2", "abar3"),
                         (np.array([1.7, 1.9136, 2.2]), np.array([0.9, 1.0, 1.2])), n_grid=41)


def test_map_structure_and_invalid_gains(small_map):
    ds = small_map
    assert ds["critical_lower"].dims == ("abar2", "abar3")
    for v in ("critical_lower", "critical_upper", "crossing_lower", "crossing_upper", "valid_gains",
              "frequency_lower_rad_s", "nominal_stable", "nominal_max_real"):
        assert v in ds
    valid = ds["valid_gains"].values
    assert not valid[2, 0] and not valid[2, 1] and valid[2, 2] and valid[:2].all()
    assert np.isnan(ds["critical_lower"].values[2, 0]) and ds["crossing_lower"].values[2, 0] == ""
    assert np.isnan(ds["nominal_max_real"].values[2, 0])
    assert ds.attrs["param"] == "length"


def test_map_matches_critical_perturbations(model, small_map):
    for i, j in ((0, 0), (1, 1), (2, 2)):
        a2 = float(small_map["abar2"][i])
        a3 = float(small_map["abar3"][j])
        c = design_controlled_lagrangian(model, DEFAULT_GAINS.replace(abar=(1.0, a2, a3)))
        r = critical_perturbations(model, c, "length", n_grid=41)
        assert small_map["critical_lower"].values[i, j] == pytest.approx(r.lower.delta, abs=1e-9)
        assert small_map["crossing_lower"].values[i, j] == r.lower.crossing
        assert np.isnan(small_map["critical_upper"].values[i, j]) == (r.upper is None)
    assert small_map["critical_lower"].values[1, 1] == pytest.approx(CRIT, abs=1e-5)


def test_map_over_eps_and_omega_is_flat(model):
    ds = stability_map(model, DEFAULT_GAINS, "length", ("epsbar", "omegabar"),
                       (np.array([0.1, 10.0]), np.array([0.02, 2.0])), delta_range=(-0.2, 0.2),
                       n_grid=21, xtol=1e-9, progress=True)
    v = ds["critical_lower"].values
    assert np.all(np.isfinite(v)) and np.ptp(v) < 1e-7


def test_map_rejects_bad_axes(model):
    with pytest.raises(ParameterError, match="Unknown gain axis 'abar4'; valid axes are abar1"):
        stability_map(model, DEFAULT_GAINS, axes=("abar2", "abar4"), values=([1.0], [1.0]))
    with pytest.raises(ParameterError, match="repeat one gain"):
        stability_map(model, DEFAULT_GAINS, axes=("abar2", "abar2"), values=([1.0], [1.0]))
    with pytest.raises(ParameterError, match="non-empty array of finite numbers"):
        stability_map(model, DEFAULT_GAINS, values=([], [1.0]))
    with pytest.raises(ParameterError, match="Unknown parameter 'foo'"):
        stability_map(model, DEFAULT_GAINS, "foo", values=([1.9], [1.0]))


def test_plot_stability_map_labels_and_file(small_map, tmp_path):
    ax = plot_stability_map(small_map)
    assert "bar a_2" in ax.get_xlabel() and "[-]" in ax.get_xlabel()
    assert "bar a_3" in ax.get_ylabel()
    cbar_ax = next(a for a in ax.figure.axes if a is not ax)
    assert "[-]" in cbar_ax.get_ylabel() and "length" in cbar_ax.get_ylabel()
    assert any("eq. (26)" in t.get_text() for t in ax.get_legend().get_texts())
    out = tmp_path / "map.png"
    ax.figure.savefig(out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_robustness_marks_the_critical_point(model, ctrl, tmp_path):
    r = critical_perturbations(model, ctrl, "length", n_grid=41)
    fig = Figure()
    ax = plot_robustness(r, fig.add_subplot(), omega1=model.omega1)
    assert "[-]" in ax.get_xlabel() and "omega_1" in ax.get_ylabel()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("eq. (34) holds" in t for t in labels)
    assert any("-0.0750" in t and "hopf" in t for t in labels)
    fig.savefig(tmp_path / "r.pdf")
    assert (tmp_path / "r.pdf").read_bytes()[:4] == b"%PDF"


# ------------------------------------------------------------------------------------------------
# Distributions and confidence intervals
# ------------------------------------------------------------------------------------------------
def test_parse_distributions():
    assert parse_distribution("uniform:-0.1:0.1") == Uniform(-0.1, 0.1)
    assert parse_distribution("normal:0.02") == Normal(sd=0.02)
    assert parse_distribution("normal:0.01:0.02") == Normal(sd=0.02, mean=0.01)
    assert parse_distribution("truncnormal:0.05:-0.1:0.1") == TruncatedNormal(0.05, -0.1, 0.1)
    assert parse_distribution("truncnormal:0.01:0.05:-0.1:0.1") == TruncatedNormal(0.05, -0.1, 0.1, 0.01)
    for d in (Uniform(-0.1, 0.2), Normal(0.03, 0.01), TruncatedNormal(0.05, -0.1, 0.1, 0.02)):
        assert parse_distribution(str(d)) == d
    spec = parse_param_spec(["length=uniform:-0.1:0.1", "density=normal:0.02"])
    assert spec == {"length": Uniform(-0.1, 0.1), "density": Normal(0.02)}


@pytest.mark.parametrize(("text", "message"), [
    ("uniform:0.1", "is not understood; the syntax is uniform:LO:HI"),
    ("gauss:0.1", "is not understood"),
    ("uniform:a:b", "non-numeric argument"),
    ("uniform:0.1:-0.1", "must satisfy -1 < lo < hi"),
    ("uniform:-1.5:0.1", "must satisfy -1 < lo < hi"),
    ("normal:0", "must be > 0"),
    ("normal:0.5", "on delta <= -1.*truncnormal"),
    ("truncnormal:0.05:0.1:-0.1", r"truncnormal bounds \(lo, hi\) = \(0.1, -0.1\) must satisfy -1 < lo < hi"),
])
def test_bad_distributions(text, message):
    with pytest.raises(ParameterError, match=message):
        parse_distribution(text)


def test_bad_param_items():
    with pytest.raises(ParameterError, match="must be NAME=DIST"):
        parse_param_spec(["length"])
    with pytest.raises(ParameterError, match=r"Unknown parameter 'foo'.*valid names are length, width"):
        parse_param_spec(["foo=uniform:-0.1:0.1"])
    with pytest.raises(ParameterError, match="given twice"):
        parse_param_spec(["length=normal:0.01", "length=normal:0.02"])


def test_samples_respect_their_distributions():
    rng = np.random.default_rng(5)
    u = Uniform(-0.1, 0.3).sample(rng, 20000)
    assert u.min() >= -0.1 and u.max() < 0.3 and u.mean() == pytest.approx(0.1, abs=0.005)
    n = Normal(0.02, 0.01).sample(rng, 20000)
    assert n.mean() == pytest.approx(0.01, abs=0.001) and n.std() == pytest.approx(0.02, rel=0.03)
    t = TruncatedNormal(0.2, -0.05, 0.1).sample(rng, 20000)
    assert t.min() >= -0.05 and t.max() <= 0.1
    assert abs(t.mean() - 0.025) < 0.005  # nearly uniform: sd >> width


def test_wilson_and_clopper_pearson_known_values():
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert wilson_interval(5, 10) == pytest.approx((0.23659, 0.76341), abs=1e-5)
    assert wilson_interval(10, 10) == pytest.approx((0.72247, 1.0), abs=1e-5)
    assert clopper_pearson_interval(0, 10) == pytest.approx((0.0, 0.30850), abs=1e-5)
    assert clopper_pearson_interval(5, 10) == pytest.approx((0.18709, 0.81291), abs=1e-5)
    with pytest.raises(ParameterError, match="k = 11 must be an integer in"):
        wilson_interval(11, 10)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 5000), frac=st.floats(0, 1))
def test_intervals_contain_the_estimate(n, frac):
    k = round(frac * n)
    for f in (wilson_interval, clopper_pearson_interval):
        lo, hi = f(k, n)
        assert 0.0 <= lo <= k / n <= hi <= 1.0


@pytest.mark.parametrize(("p", "n"), [(0.3, 50), (0.9, 200), (0.5, 17), (0.97, 400)])
def test_interval_coverage_is_95_percent(p, n):
    """Exact coverage sum_k P(k) [p in CI(k)]: Clopper-Pearson >= 0.95, Wilson close to 0.95."""
    from scipy.stats import binom

    pmf = binom.pmf(np.arange(n + 1), n, p)
    cover = {f.__name__: sum(pk for k, pk in enumerate(pmf) if f(k, n)[0] <= p <= f(k, n)[1])
             for f in (wilson_interval, clopper_pearson_interval)}
    assert cover["clopper_pearson_interval"] >= 0.95
    assert 0.92 < cover["wilson_interval"] < 0.98


# ------------------------------------------------------------------------------------------------
# Plants and batched eigenvalues
# ------------------------------------------------------------------------------------------------
def test_plant_with_changes_equals_chained_perturbed(model):
    changes = {"length": -0.05, "density": 0.03, "hub_inertia": 0.2}
    p = Plant.from_model(model, 2).with_changes(changes)
    chain = Plant.from_device(model.device, ModelSpec(2))
    for name, d in changes.items():
        chain = chain.perturbed(name, d)
    assert p.device == chain.device and p.perturbation == chain.perturbation
    np.testing.assert_array_equal(p.model.mass_matrix, chain.model.mass_matrix)
    np.testing.assert_array_equal(p.model.stiffness, chain.model.stiffness)


@pytest.mark.parametrize("n_modes", [1, 3])
def test_a_batch_of_plants_linearises_like_each_plant(model, ctrl, n_modes):
    """One physics path: the batched linearisation is the scalar one, lane by lane."""
    rng = np.random.default_rng(2)
    deltas = rng.uniform(-0.2, 0.2, size=(12, 2))
    nominal = Plant.from_model(model, n_modes)
    batch = nominal.with_changes({"length": deltas[:, 0], "youngs_modulus": deltas[:, 1]})
    assert batch.batch_shape == (12,)
    ev = linearize(batch, ctrl).eigenvalues
    ref = np.array([linearize(nominal.with_changes({"length": a, "youngs_modulus": b}), ctrl).eigenvalues
                    for a, b in deltas])
    assert np.abs(ev - ref).max() <= 1e-12 * np.abs(ref).max()


# ------------------------------------------------------------------------------------------------
# Monte Carlo
# ------------------------------------------------------------------------------------------------
def test_monte_carlo_matches_the_critical_length(model, ctrl):
    r = monte_carlo(model, ctrl, {"length": Uniform(-0.1, 0.0)}, 2000, seed=7)
    d = r.samples[:, 0]
    far = np.abs(d - CRIT) > 1e-5
    np.testing.assert_array_equal(r.stable[far], d[far] > CRIT)  # one parameter: stable iff delta > crit
    exact = (0.0 - CRIT) / 0.1  # = 0.75
    assert r.ci[0] < exact < r.ci[1]
    assert r.probability == pytest.approx(r.n_stable / 2000)
    assert r.nominal_max_real < 0 and r.n_modes == 1
    assert r.worst["length"] < CRIT and r.worst["max_real_rad_s"] > 0


def test_monte_carlo_certain_outcomes(model, ctrl):
    assert monte_carlo(model, ctrl, {"length": Uniform(-0.05, 0.05)}, 200, seed=1).probability == 1.0
    r = monte_carlo(model, ctrl, {"length": Uniform(-0.3, -0.1)}, 200, seed=1, interval="clopper-pearson")
    assert r.probability == 0.0 and r.ci[0] == 0.0 and r.ci[1] == pytest.approx(1 - 0.025 ** (1 / 200))


def test_monte_carlo_is_reproducible_and_order_independent(model, ctrl):
    spec = {"length": Uniform(-0.1, 0.1), "density": Normal(0.05)}
    a = monte_carlo(model, ctrl, spec, 300, seed=11)
    b = monte_carlo(model, ctrl, dict(reversed(list(spec.items()))), 300, seed=11)
    np.testing.assert_array_equal(a.samples, b.samples)
    np.testing.assert_array_equal(a.max_real, b.max_real)
    # another chunking changes only the round-off of the batched eigenvalue solver
    e = monte_carlo(model, ctrl, spec, 300, seed=11, chunk=64)
    np.testing.assert_array_equal(a.samples, e.samples)
    np.testing.assert_allclose(a.max_real, e.max_real, rtol=1e-9)
    np.testing.assert_array_equal(a.stable, e.stable)
    assert a.names == ("length", "density")
    c = monte_carlo(model, ctrl, spec, 300, seed=12)
    assert not np.array_equal(a.samples, c.samples)
    # adding a parameter does not change the samples of the others
    d = monte_carlo(model, ctrl, {**spec, "hub_inertia": TruncatedNormal(0.1, -0.2, 0.2)}, 300, seed=11)
    np.testing.assert_array_equal(d.samples[:, :2], a.samples)
    assert d.names == ("length", "density", "hub_inertia")


def test_monte_carlo_per_sample_values_are_the_linearisation(model, ctrl):
    r = monte_carlo(model, ctrl, {"length": Uniform(-0.1, 0.1), "width": Normal(0.05)}, 20, seed=3)
    for i in (0, 7, 19):
        p = Plant.from_device(model.device).perturbed("length", r.samples[i, 0]).perturbed(
            "width", r.samples[i, 1])
        assert r.max_real[i] == pytest.approx(linearize(p, ctrl).max_real, abs=1e-6)
    out = r.to_dict(include_samples=True)
    assert out["spec"] == {"length": "uniform:-0.1:0.1", "width": "normal:0:0.05"}
    assert len(out["samples"]["width"]) == 20 and out["interval"] == "wilson"
    ds = r.to_dataset()
    assert ds.sizes["sample"] == 20 and ds["max_real"].attrs["units"] == "1/s"


def test_monte_carlo_on_a_multi_mode_plant(model, ctrl):
    r = monte_carlo(model, ctrl, {"length": Uniform(-0.05, 0.05)}, 50, seed=0, n_modes=3)
    assert r.n_modes == 3 and r.probability == 1.0


def test_monte_carlo_input_errors(model, ctrl):
    with pytest.raises(ParameterError, match="non-empty dict"):
        monte_carlo(model, ctrl, {}, 10)
    with pytest.raises(ParameterError, match="Unknown parameter 'foo'; valid names"):
        monte_carlo(model, ctrl, {"foo": Uniform(-0.1, 0.1)}, 10)
    with pytest.raises(ParameterError, match="'length_scale' is 0 on the nominal"):
        monte_carlo(model, ctrl, {"length_scale": Uniform(-0.1, 0.1)}, 10)
    with pytest.raises(ParameterError, match="is not a distribution"):
        monte_carlo(model, ctrl, {"length": (-0.1, 0.1)}, 10)
    with pytest.raises(ParameterError, match="n_samples = 0 must be a positive integer"):
        monte_carlo(model, ctrl, {"length": Uniform(-0.1, 0.1)}, 0)
    with pytest.raises(ParameterError, match="seed = -1 must be a non-negative integer"):
        monte_carlo(model, ctrl, {"length": Uniform(-0.1, 0.1)}, 10, seed=-1)
    with pytest.raises(ParameterError, match="interval = 'exact' is unknown"):
        monte_carlo(model, ctrl, {"length": Uniform(-0.1, 0.1)}, 10, interval="exact")
    assert "l2" in PARAMETER_NAMES


# ------------------------------------------------------------------------------------------------
# Spillover
# ------------------------------------------------------------------------------------------------
def test_spillover_one_to_eight_modes(model, ctrl):
    r = spillover(model, ctrl, max_modes=8, delta_range=(-0.2, 0.2), n_grid=41, simulate_worst=False)
    assert [c.n_modes for c in r.cases] == list(range(1, 9))
    assert all(c.nominal_stable for c in r.cases)
    margins = np.array([c.margin_rad_s for c in r.cases])
    assert np.all(margins > 0) and np.all(np.diff(margins) < 0)  # each added mode is less damped
    assert r.worst_n_modes == 8 and r.response is None
    assert r.case(1).lower.delta == pytest.approx(CRIT, abs=1e-5)
    for n in range(2, 9):
        assert r.case(n).lower.delta == pytest.approx(-0.07490, abs=2e-5)
        assert r.case(n).upper is None
    ev = linearize(Plant.from_device(model.device, ModelSpec(5)), ctrl).eigenvalues
    assert r.case(5).margin_rad_s == pytest.approx(np.min(-ev.real))
    d = r.to_dict()
    assert d["cases"][0]["critical_lower"] == pytest.approx(CRIT, abs=1e-5)
    assert d["worst_response"] is None and d["param"] == "length"


def test_spillover_worst_case_simulation(model, ctrl):
    r = spillover(model, ctrl, max_modes=2, name="density", delta_range=(-0.3, 0.3), n_grid=21,
                  t_end=1e-3, n_save=501)
    assert r.worst_n_modes == 2
    resp = r.response
    assert resp.status is Status.SUCCESS and resp.status.success and resp.n_modes == 2
    assert resp.dataset.sizes["mode"] == 2
    assert resp.decay_ratio < 0.5 and resp.energy_ratio < 1.0
    assert resp.stable and resp.decay_ratio == envelope_ratio(np.abs(resp.dataset.tip_deflection.values))
    assert resp.peak_q_f_m[0] == pytest.approx(1e-7) and len(resp.q_f_envelope_last_m) == 2
    assert r.case(1).lower.delta == pytest.approx(-0.18018, abs=1e-4)
    assert r.to_dict()["worst_response"]["status"] == "success"


def test_spillover_input_errors(model, ctrl):
    with pytest.raises(ParameterError, match="min_modes <= max_modes"):
        spillover(model, ctrl, max_modes=0)
    with pytest.raises(ParameterError, match="Unknown parameter 'foo'"):
        spillover(model, ctrl, name="foo")
    with pytest.raises(ParameterError, match=r"t_end = 0\.0 s must be finite and > 0"):
        spillover(model, ctrl, max_modes=1, t_end=0.0)
