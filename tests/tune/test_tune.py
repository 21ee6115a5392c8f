"""Gain synthesis with a robustness certificate (docs/tuning.md): sets, objectives, search, certificate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from microbeam.control import (
    DEFAULT_GAINS,
    Gains,
    GainSpace,
    TuneObjective,
    certify,
    default_space,
    design_controlled_lagrangian,
    pareto_front,
    parse_uncertainty,
)
from microbeam.control.tune import tune
from microbeam.control.tune.confirmation import envelope_rate
from microbeam.control.tune.set_certificate import set_decay
from microbeam.errors import ParameterError
from microbeam.model.assembly import HubBeamModel
from microbeam.model.params import TABLE1
from microbeam.model.plant import Plant
from microbeam.model.spec import ModelSpec

QUICK = {"maxiter": 25, "restarts": 1}


@pytest.fixture(scope="module")
def length10():
    """Table 1, length +-10 %, the decay objective (a short search)."""
    return tune("length=-0.1:0.1", seed=1, **QUICK)


# ------------------------------------------------------------------------------------------------
# uncertainty sets
# ------------------------------------------------------------------------------------------------
def test_parse_uncertainty_and_points():
    u = parse_uncertainty("length=-0.1:0.1, youngs_modulus=0.05")
    assert u.names == ("length", "youngs_modulus") and u.lo == (-0.1, -0.05) and u.hi == (0.1, 0.05)
    assert len(u.vertices()) == 4 and {tuple(v) for v in u.vertices()} >= {(-0.1, -0.05), (0.1, 0.05)}
    g = u.grid(5)
    assert g.shape == (25, 2) and np.any(np.all(g == 0, axis=1))
    np.testing.assert_allclose(u.gauge([[0.05, 0.0], [-0.1, 0.025], [0.0, 0.0]]), [0.5, 1.0, 0.0])
    pts, shell = u.shells(4, 3)
    np.testing.assert_allclose(u.gauge(pts), shell / 4)
    assert str(u.scaled(0.5)) == "length=-0.05:0.05,youngs_modulus=-0.025:0.025"
    asym = parse_uncertainty("density=-0.2:0")
    assert asym.grid(3).tolist() == [[-0.2], [-0.1], [0.0]]


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("", "is empty; give NAME=LO:HI items"),
        ("length", "must be NAME=LO:HI"),
        ("length=a:b", "must be NAME=LO:HI"),
        ("length=-0.1:0.1:0.2", "must be NAME=LO:HI"),
        ("lenght=-0.1:0.1", "Unknown uncertain parameter 'lenght'"),
        ("length=-0.1:0.1,length=0.2", "Parameter 'length' is given twice"),
        ("length=0.1:0.2", "must satisfy -1 < LO <= 0 <= HI"),
        ("length=-1.5:0.1", "must satisfy -1 < LO <= 0 <= HI"),
    ],
)
def test_bad_uncertainty_specs(spec, message):
    with pytest.raises(ParameterError, match=message):
        parse_uncertainty(spec)


def test_scaled_set_needs_a_positive_scale():
    with pytest.raises(ParameterError, match="scale = 0 must be a finite number > 0"):
        parse_uncertainty("length=0.1").scaled(0)


def test_grid_needs_two_points():
    with pytest.raises(ParameterError, match="n_per_axis = 1 must be an integer >= 2"):
        parse_uncertainty("length=0.1").grid(1)


# ------------------------------------------------------------------------------------------------
# objectives and gain spaces
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kind": "fast"}, "--objective 'fast' is unknown"),
        ({"kind": "size"}, "--objective size needs --min-decay"),
        ({"min_decay": 10.0}, "--min-decay 10.0 is the requirement of --objective size"),
        ({"max_peak_torque": -1.0}, "max_peak_torque = -1.0 must be a finite number > 0"),
        ({"min_damping_ratio": 1.5}, "min_damping_ratio = 1.5 must lie in"),
        ({"initial_deflection": 0.0}, "initial_deflection = 0.0 m must be finite and nonzero"),
        ({"max_feedback_gain": float("inf")}, "max_feedback_gain = inf must be a finite number"),
    ],
)
def test_bad_objectives(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        TuneObjective(**kwargs)


def test_gain_space_maps_search_vectors_to_gains():
    sp = default_space("paper")
    x = np.array([[0.0, 1.9136, 0.0, 0.0, math.log10(0.2)], [1.0, -2.0, -1.0, 1.0, 0.0]])
    g = sp.to_gains(x)
    np.testing.assert_allclose(g.abar[0], [1.0, 10.0])
    np.testing.assert_allclose(g.abar[1], [1.9136, -2.0])
    np.testing.assert_allclose(g.omegabar, [0.2, 1.0])
    assert sp.at_bounds(x[1]) == ["abar1", "abar3", "omegabar"] or "abar1" in sp.at_bounds(x[1])
    nm = default_space("nmode").to_gains(np.array([1.0, 0.0, 0.0, 2.0]))
    assert (nm.kappabar, nm.sigmabar, nm.betabar, nm.epsbar, nm.omegabar) == (1.0, 1.0, 1.0, 1.0, 100.0)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: default_space("fancy"), "Gain family 'fancy' is unknown"),
        (
            lambda: GainSpace("paper", ("kappabar",), (0.1,), (1.0,), (True,)),
            "Gain 'kappabar' is not searched",
        ),
        (lambda: default_space("paper").with_bounds({"epsbar": (0.0, 1.0)}), "LO > 0 \\(a log axis\\)"),
        (lambda: default_space("paper").with_bounds({"sigmabar": (0.0, 1.0)}), "--bounds names 'sigmabar'"),
        (lambda: default_space("paper").with_bounds({"abar2": (3.0, 1.0)}), "must be finite with LO < HI"),
    ],
)
def test_bad_gain_spaces(build, message):
    with pytest.raises(ParameterError, match=message):
        build()


# ------------------------------------------------------------------------------------------------
# the search and its certificate
# ------------------------------------------------------------------------------------------------
def test_tuned_gains_are_stable_over_length_10_percent_and_the_defaults_are_not(length10):
    r = length10
    assert r.check.valid and r.feasible and r.certificate.stable
    assert r.worst_case_decay_rate > 5 * r.defaults["nominal_decay_rate_1_s"]  # defaults: 2364 1/s nominal
    assert r.defaults["nominal_decay_rate_1_s"] == pytest.approx(2363.88, abs=0.05)
    assert not r.defaults["stable_on_set"] and r.defaults["worst_case_decay_rate_1_s"] < 0
    assert r.certificate.nonlinear.verdict == "confirmed"
    nl = r.certificate.nonlinear
    assert nl.envelope_rate_1_s == pytest.approx(-r.worst_case_decay_rate, rel=0.01)
    assert nl.stable and 0 < nl.envelope_ratio < 1 and nl.to_dict()["envelope_ratio"] == nl.envelope_ratio


def test_the_certificate_is_honest_on_a_finer_independent_grid(length10):
    r = length10
    fine = np.linspace(-0.1, 0.1, 2001)[:, None]
    decay, _ = set_decay(r.controller, r.plant, r.certified_set, fine)
    assert decay.min() >= r.worst_case_decay_rate - r.certificate.tolerance
    assert r.search["points_per_axis"] < 401 < 2001  # search grid < certificate grid < this grid


def test_the_certificate_is_honest_in_two_dimensions():
    model = HubBeamModel.from_device()
    ctrl = design_controlled_lagrangian(model, Gains(abar=(1.0, 1.5, 1.0), epsbar=1.0, omegabar=0.3))
    u = parse_uncertainty("length=-0.08:0.08,youngs_modulus=-0.2:0.2")
    cert = certify(ctrl, Plant.from_model(model), u, n_grid=15, confirm=False)
    rng = np.random.default_rng(0)
    pts = rng.uniform(u.lo, u.hi, size=(3000, 2))
    decay, _ = set_decay(ctrl, Plant.from_model(model), u, pts)
    assert decay.min() >= cert.worst_case_decay_rate - cert.tolerance
    assert cert.worst_case_decay_rate <= min(cert.vertices.worst_decay, cert.grid.worst_decay)
    assert cert.local.worst_decay <= cert.grid.worst_decay


def test_seeded_runs_are_identical():
    kw = {"seed": 7, "maxiter": 4, "restarts": 2, "popsize": 4, "compare_defaults": False, "confirm": False}
    a, b = tune("length=-0.05:0.05", **kw).to_dict(), tune("length=-0.05:0.05", **kw).to_dict()
    for d in (a, b):  # timings differ between runs
        d.pop("seconds"), d["proof"].pop("seconds"), [lp.pop("seconds") for lp in d["proof"]["loops"]]
    assert a == b
    c = tune("length=-0.05:0.05", **{**kw, "seed": 8}).to_dict()
    assert c["gains"] != a["gains"]


def test_size_objective_finds_the_largest_set_keeping_the_rate():
    r = tune(
        "length=-0.9:0.9",
        objective=TuneObjective(kind="size", min_decay=20000.0),
        seed=0,
        maxiter=15,
        restarts=1,
        confirm=False,
        compare_defaults=False,
    )
    assert 0.05 < r.set_scale < 1.0
    assert r.certified_set.hi[0] == pytest.approx(0.9 * r.set_scale)
    assert r.worst_case_decay_rate >= 20000.0 - r.certificate.tolerance
    assert r.to_dict()["set_scale"] == r.set_scale


def test_constraints_are_kept():
    obj = TuneObjective(max_peak_torque=3.06e-11, min_damping_ratio=0.01, min_condition_margin=0.02)
    r = tune("length=-0.05:0.05", objective=obj, seed=0, maxiter=6, restarts=1, popsize=5, polish=False)
    assert r.feasible  # the default gains (in the first population) are feasible, so the result is
    assert r.nominal_peak_torque <= 3.06e-11 * 1.001
    assert r.certificate.worst_case_damping_ratio >= 0.01 * 0.99
    assert min(c.margin for c in r.check.conditions) >= 0.02
    assert r.worst_case_decay_rate >= r.defaults["worst_case_decay_rate_1_s"] - r.certificate.tolerance
    assert set(r.constraints) == {"max_peak_torque", "min_damping_ratio", "min_condition_margin"}
    assert all(c["holds"] for c in r.constraints.values())


def test_tune_refuses_bad_input():
    with pytest.raises(ParameterError, match="maxiter = 0 must be an integer >= 1"):
        tune("length=0.1", maxiter=0)
    with pytest.raises(ParameterError, match="--modes 1 is smaller than --design-modes 2"):
        tune("length=0.1", n_modes=1, design_modes=2)
    with pytest.raises(ParameterError, match="Parameter 'l0' does not enter the 'paper' theory"):
        tune("l0=0.1")
    with pytest.raises(ParameterError, match="device must be a microbeam Device"):
        tune("length=0.1", device="Table 1")
    with pytest.raises(ParameterError, match="The paper's gain family is designed on one mode"):
        tune("length=0.1", n_modes=2, design_modes=2, space=default_space("paper"))


def test_certify_refuses_bad_input():
    model = HubBeamModel.from_device()
    ctrl = design_controlled_lagrangian(model, DEFAULT_GAINS)
    with pytest.raises(ParameterError, match=r"plant must be a microbeam\.Plant"):
        certify(ctrl, model, parse_uncertainty("length=0.1"))
    with pytest.raises(ParameterError, match="n_starts = 0 must be an integer >= 1"):
        certify(ctrl, Plant.from_model(model), parse_uncertainty("length=0.1"), n_starts=0)


def test_envelope_rate_of_an_exponential():
    t = np.linspace(0.0, 1.0, 500)
    assert envelope_rate(t, 3.0 * np.exp(-2.5 * t)) == pytest.approx(-2.5, rel=1e-10)
    assert math.isnan(envelope_rate(t[:2], np.ones(2)))


# ------------------------------------------------------------------------------------------------
# the Pareto front and the figures
# ------------------------------------------------------------------------------------------------
def test_pareto_front_is_monotone_and_marks_the_defaults(tmp_path):
    f = pareto_front("length=-0.1:0.1", scales=(0.5, 1.0), maxiter=6, popsize=6)
    assert f.decay[0] >= f.decay[1] > 0
    assert f.default_decay[0] == pytest.approx(2363.88, abs=0.05) and f.default_decay[-1] < 0
    assert f.to_dict()["defaults"]["peak_torque_N_m"] == pytest.approx(3.056e-11, rel=1e-3)
    fig = f.plot()
    assert len(fig.axes) == 3  # two panels and a colour bar
    with pytest.raises(ParameterError, match="pass an objective of kind 'decay'"):
        pareto_front("length=0.1", objective=TuneObjective(kind="size", min_decay=1.0))
    with pytest.raises(ParameterError, match="must be nonempty, > 0"):
        pareto_front("length=0.1", scales=(0.0,))


def test_certificate_plots(length10):
    ax = length10.plot()
    assert ax.get_xlabel() == "relative change of length [-]" and len(ax.lines) >= 4
    model = HubBeamModel.from_device()
    cert = certify(
        design_controlled_lagrangian(model, DEFAULT_GAINS),
        Plant.from_model(model),
        parse_uncertainty("length=0.05,density=0.05"),
        n_grid=5,
        confirm=False,
    )
    assert cert.plot().get_ylabel() == "relative change of density [-]"


def test_tune_on_a_device_where_the_default_gains_are_invalid():
    """The paper's gains violate eq. (26) on a metre-scale link: the search still runs and says so."""
    import dataclasses

    from microbeam.control.tune.search import default_design, tune
    from microbeam.model.assembly import HubBeamModel

    link = dataclasses.replace(TABLE1, length=1.0, width=0.02, thickness=0.003, youngs_modulus=70e9,
                               density=2700.0, hub_inertia=0.01, hub_radius=0.05, tip_mass=0.05)
    assert default_design(HubBeamModel.from_device(link, ModelSpec(1))) is None
    res = tune("length=-0.05:0.05", device=link, maxiter=5, restarts=1, polish=False, confirm=False)
    assert res.defaults["valid"] is False
    assert "(26) a1 a3 - a2^2 > 0" in res.defaults["violated"]
    assert res.certificate.stable


def test_tune_on_the_full_kinetics_plant_certifies_that_plant():
    """``tune(plant=ModelSpec(kinetics="full", ...))``: the search, the certificate and its nonlinear
    confirmation run on the full-kinematics plant (the design model keeps eq. 2)."""
    spec = ModelSpec(1, kinetics="full", nonlinearity="inextensible")
    device = TABLE1.replace(hub_radius=20e-6)
    kw = {"seed": 1, "maxiter": 3, "restarts": 1, "popsize": 4, "compare_defaults": False,
          "certificate_grid": 21}
    r = tune("length=-0.05:0.05", device=device, plant=spec, **kw)
    assert r.plant.spec == spec and r.controller.model.kinetics == "paper"
    again = certify(r.controller, Plant.from_device(device, spec), r.certified_set, n_grid=21, confirm=True)
    assert again.worst_case_decay_rate == pytest.approx(r.worst_case_decay_rate, rel=1e-12)
    assert again.nonlinear.envelope_rate_1_s == pytest.approx(r.certificate.nonlinear.envelope_rate_1_s,
                                                              rel=1e-12)
    assert (r.plant.model.inertia.alpha, r.plant.model.inertia.beta) == (1.0, 1.0)  # M(q), centrifugal terms
