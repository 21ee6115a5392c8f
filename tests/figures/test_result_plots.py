"""``.plot()`` of the model, Monte Carlo and spillover results: plain figures drawing the result's data.

Every curve is checked against the library's own numbers (the basis of :mod:`microbeam.model.modes`,
``frequencies_rotating``, the samples and verdicts, the per-N margins), not against the figure code.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure

from microbeam.errors import ParameterError
from microbeam.integrate.status import Status
from microbeam.model.assembly import HubBeamModel
from microbeam.model.modes import mode_shapes
from microbeam.model.params import TABLE1
from microbeam.robustness import monte_carlo, parse_param_spec, spillover
from microbeam.robustness.spillover import WorstCaseResponse


def _is_plain(fig) -> bool:
    return isinstance(fig, Figure) and getattr(fig.canvas, "manager", None) is None


def _labelled(ax) -> dict:
    return {ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")}


# --------------------------------------------------------------------------------------------------
# model
# --------------------------------------------------------------------------------------------------
def test_model_plot_draws_the_clamped_free_modes_and_the_rotating_frequencies():
    model = HubBeamModel.from_device(TABLE1, HubBeamModel.from_device().spec.replace(n_modes=3,
                                                                                      kinetics="full"))
    omega = 3e5
    fig = model.plot(hub_rate=omega)
    assert _is_plain(fig) and len(fig.axes) == 2
    shapes, freqs = fig.axes
    lines = _labelled(shapes)
    assert sorted(lines) == ["$\\phi_{1}$", "$\\phi_{2}$", "$\\phi_{3}$"]
    length_um = TABLE1.length * 1e6
    for r in range(3):
        x = lines[f"$\\phi_{{{r + 1}}}$"].get_xdata() / length_um
        y = lines[f"$\\phi_{{{r + 1}}}$"].get_ydata()
        assert x[0] == 0.0 and x[-1] == pytest.approx(1.0)
        expected = mode_shapes(3, np.asarray(x), 0)[0, r]
        expected = expected / np.max(np.abs(expected)) * np.sign(expected[-1])  # clamped-free: max at the tip
        np.testing.assert_allclose(y, expected, atol=1e-12)
        assert y[-1] == pytest.approx(1.0)
    f = _labelled(freqs)
    assert sorted(f) == ["mode 1", "mode 2", "mode 3"]
    rates = f["mode 1"].get_xdata()
    assert rates[0] == 0.0 and rates[-1] == pytest.approx(omega)
    for r in range(3):
        y = f[f"mode {r + 1}"].get_ydata()
        assert y[0] == pytest.approx(model.frequencies_locked[r] / (2e3 * math.pi), rel=1e-10)
        assert y[-1] == pytest.approx(model.frequencies_rotating(omega)[r] / (2e3 * math.pi), rel=1e-10)
    assert f["mode 1"].get_ydata()[-1] > f["mode 1"].get_ydata()[0]  # centrifugal stiffening (full)
    assert freqs.get_xlabel() == r"hub rate $\Omega$ [rad/s]"


def test_model_plot_of_the_paper_kinetics_is_flat_and_defaults_to_omega1(model):
    fig = model.plot()
    (line,) = _labelled(fig.axes[1]).values()
    assert line.get_xdata()[-1] == pytest.approx(model.omega1)
    np.testing.assert_allclose(line.get_ydata(), model.omega1 / (2e3 * math.pi), rtol=1e-12)
    assert "independent of the rate" in fig.axes[1].get_title()


def test_model_plot_of_the_kong_clamp_draws_that_basis_not_the_clamped_free_modes():
    from microbeam.model.basis import basis
    from microbeam.model.spec import ModelSpec
    from microbeam.model.theories import basis_rho, with_length_scale

    d = with_length_scale(TABLE1, "strain-gradient", TABLE1.thickness)
    m = HubBeamModel.from_device(d, ModelSpec(3, "strain-gradient", clamp="kong"))
    rho = basis_rho(d, "strain-gradient", "kong")
    assert isinstance(rho, float) and rho > 1.0
    assert basis_rho(d, "strain-gradient") is None  # the natural basis has no parameter
    b = basis(3, "kong", rho)
    lines = list(_labelled(m.plot().axes[0]).values())
    for r, ln in enumerate(lines):
        y = ln.get_ydata()[1:-1]  # the quadrature nodes, between the clamp and the tip
        want = b.shapes[0, r] * np.sign(b.tip[r]) / np.max(np.abs(np.r_[b.shapes[0, r], b.tip[r]]))
        np.testing.assert_allclose(y, want, atol=1e-12)
        natural = mode_shapes(3, b.nodes, 0)[0, r]
        assert np.max(np.abs(y - natural / np.max(np.abs(natural)) * np.sign(natural[-1]))) > 1e-5


def test_model_plot_refuses_a_batch_and_a_zero_rate(model):
    batch = HubBeamModel.from_device(TABLE1.with_changes({"length": np.array([4e-4, 5e-4])}))
    with pytest.raises(ParameterError, match="one model"):
        batch.plot()
    with pytest.raises(ParameterError, match="nonzero"):
        model.plot(hub_rate=0.0)


# --------------------------------------------------------------------------------------------------
# Monte Carlo
# --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def mc2(model, ctrl):
    spec = parse_param_spec(["length=uniform:-0.3:0.3", "density=normal:0.1"])
    return monte_carlo(model, ctrl, spec, 60, 4)


def test_monte_carlo_plot_colours_the_samples_by_verdict_and_shows_the_interval(mc2):
    assert 0 < mc2.n_stable < mc2.n_samples  # both verdicts are drawn
    fig = mc2.plot()
    assert _is_plain(fig) and len(fig.axes) == 3
    scatter, hist, prob = fig.axes
    pts = {c.get_label(): c.get_offsets() for c in scatter.collections}
    ok = mc2.stable
    np.testing.assert_allclose(pts[f"stable ({ok.sum()})"], 100 * mc2.samples[ok])
    np.testing.assert_allclose(pts[f"unstable ({(~ok).sum()})"], 100 * mc2.samples[~ok])
    assert scatter.get_xlabel() == "relative change of length [%]"
    assert scatter.get_ylabel() == "relative change of density [%]"
    heights = sum(p.get_height() for p in hist.patches)
    assert heights == mc2.n_samples
    (bar,) = prob.containers
    assert bar.lines[0].get_ydata()[0] == pytest.approx(mc2.probability)
    lo, hi = mc2.ci
    (segment,) = bar.lines[2][0].get_segments()
    np.testing.assert_allclose(sorted(segment[:, 1]), [lo, hi])
    assert f"[{lo:.4f}, {hi:.4f}]" in prob.get_title()


def test_monte_carlo_plot_of_one_parameter_is_a_stacked_histogram(model, ctrl):
    res = monte_carlo(model, ctrl, parse_param_spec(["length=uniform:-0.5:0.5"]), 40, 1)
    fig = res.plot()
    ax = fig.axes[0]
    assert ax.get_ylabel() == "samples" and not ax.collections
    assert sum(p.get_height() for p in ax.patches) == res.n_samples


# --------------------------------------------------------------------------------------------------
# spillover
# --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def spill(model, ctrl):
    return spillover(model, ctrl, max_modes=3, simulate_worst=False)


def test_spillover_plot_draws_the_margin_and_the_critical_changes_per_mode_count(spill):
    fig = spill.plot()
    assert _is_plain(fig) and len(fig.axes) == 2
    margin_ax, crit_ax = fig.axes
    drawn = np.concatenate([c.get_offsets() for c in margin_ax.collections])
    want = np.array([[c.n_modes, c.margin_rad_s] for c in spill.cases])
    np.testing.assert_allclose(drawn[np.argsort(drawn[:, 0])], want)
    assert margin_ax.get_yscale() == ("log" if all(c.margin_rad_s > 0 for c in spill.cases) else "linear")
    lines = _labelled(crit_ax)
    for side in ("lower", "upper"):
        found = [(c.n_modes, getattr(c, side).delta) for c in spill.cases if getattr(c, side) is not None]
        if found:
            np.testing.assert_allclose(lines[f"critical {side}"].get_ydata(), [d for _, d in found])
    none_upper = [c.n_modes for c in spill.cases if c.upper is None]
    if none_upper:
        (pts,) = [c for c in crit_ax.collections if c.get_label().startswith("none above")]
        np.testing.assert_allclose(pts.get_offsets()[:, 1], spill.delta_range[1])


def test_spillover_plot_adds_the_worst_case_response(spill):
    t = np.linspace(0.0, 1e-3, 11)
    tip = 1e-7 * np.exp(-t / 3e-4)
    ds = xr.Dataset({"tip_deflection": ("time", tip)}, coords={"time": t})
    resp = WorstCaseResponse(n_modes=3, status=Status.SUCCESS, t_end_s=1e-3, t_final_s=1e-3,
                             peak_q_f_m=(1e-7,), q_f_envelope_last_m=(1e-9,), tip_envelope_first_m=1e-7,
                             tip_envelope_last_m=4e-9, decay_ratio=0.04, peak_tau_N_m=1e-11,
                             energy_ratio=1e-3, dataset=ds)
    fig = dataclasses.replace(spill, response=resp).plot()
    assert len(fig.axes) == 3
    (line,) = fig.axes[2].get_lines()
    np.testing.assert_allclose(line.get_xdata(), t * 1e3)
    np.testing.assert_allclose(line.get_ydata(), tip * 1e9)
    assert "success" in fig.axes[2].get_title()
