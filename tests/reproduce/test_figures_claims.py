"""Issue 10, "the figures and the claims": Fig. 2(d)'s claim, shared units, Fig. 4's title, file names,
short-horizon and diverged plots, and the justifications in the project's own docs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from microbeam.figures import plot_response
from microbeam.paper.reproduce import FIG4_LENGTH_ERRORS, reproduction_figures
from microbeam.simulate import initial_state, simulate

ROOT = Path(__file__).resolve().parents[2]


def _claim(summary: dict, text: str) -> dict:
    (c,) = [c for c in summary["claims"] if text in c["claim"]]
    return c


# ------------------------------------------------------------------------------------------------
# Fig. 2(d): an invariant set of constant E-hat, two frequencies, not a closed orbit
# ------------------------------------------------------------------------------------------------
def test_figure2_phase_plane_is_the_invariant_set_of_two_frequency_motion(reproduction):
    _, summary = reproduction
    assert not [c for c in summary["claims"] if "closed orbit (Fig. 2d)" in c["claim"]]  # the old claim
    c = _claim(summary, "band of nested ellipses")
    assert c["basis"] == "independent" and c["holds"] is True
    v = c["value"]
    assert v["energy_drift"] < 1e-6  # on the level set E-hat = E-hat(0)
    lin, fit = np.array(v["linearised_rad_s"]), np.array(v["fitted_rad_s"])
    np.testing.assert_allclose(fit, lin, rtol=1e-2)  # the centre's two frequencies (hardening: +0.5 %)
    assert 0.01 < v["amplitude_ratio"] < 1  # both are present: the orbit does not close
    assert v["residual_two_frequencies"] < 1e-2 < v["residual_one_frequency"]


def test_two_frequency_fit_is_exact_on_a_synthetic_signal():
    import xarray as xr

    from microbeam.paper.measures import two_frequency_fit

    t = np.linspace(0, 1e-3, 4001)
    q = 9e-8 * np.cos(1.14e5 * t + 0.2) + 7e-9 * np.sin(3.08e4 * t)
    ds = xr.Dataset({"q_f": (("time", "mode"), q[:, None])}, coords={"time": t, "mode": [1]})
    fit = two_frequency_fit(ds, [3.0e4, 1.13e5])
    np.testing.assert_allclose(fit.frequencies_rad_s, [3.08e4, 1.14e5], rtol=1e-9)
    np.testing.assert_allclose(fit.amplitudes_m, [7e-9, 9e-8], rtol=1e-7)
    assert fit.residual < 1e-8 and fit.residual_one_frequency > 0.05


# ------------------------------------------------------------------------------------------------
# Units, titles, file names
# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def figures(reproduction_result):
    import matplotlib.pyplot as plt

    _, _, result = reproduction_result
    figs = reproduction_figures(result)
    yield result, figs
    for f in figs.values():
        plt.close(f)


def _labels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes]


def test_figures_2_and_3_share_their_units(figures):
    _, figs = figures
    l2, l3 = _labels(figs["figure2"]), _labels(figs["figure3"])
    assert l2 == l3, (l2, l3)  # deflection, hub angle, energy (fJ in both), velocity
    assert "[fJ]" in l2[2]
    x2, x3 = ([ax.get_xlabel() for ax in figs[k].axes] for k in ("figure2", "figure3"))
    assert x2 == x3


def test_figure4_rows_share_their_units_and_the_title_names_the_gains(figures):
    result, figs = figures
    fig = figs["figure4"]
    labels = _labels(fig)
    assert len(set(labels[0::2])) == 1 and len(set(labels[1::2])) == 1, labels
    assert str(result.gains) in fig.get_suptitle()


def test_dataset_files_keep_the_sign_of_the_length_error(reproduction):
    out, summary = reproduction
    for dl in FIG4_LENGTH_ERRORS:
        assert (out / f"figure4_{dl:+.2f}.nc").is_file()
        assert not (out / f"figure4_{abs(dl):.2f}.nc").exists()
        assert str(out / f"figure4_{dl:+.2f}.nc") in summary["files"]


# ------------------------------------------------------------------------------------------------
# Plots of short and diverged runs
# ------------------------------------------------------------------------------------------------
def _overlaps(labels) -> list[tuple[str, str]]:
    boxes = [(t.get_text(), t.get_window_extent()) for t in labels if t.get_visible() and t.get_text()]
    return [(a, b) for i, (a, ba) in enumerate(boxes) for b, bb in boxes[i + 1:] if ba.overlaps(bb)]


@pytest.mark.parametrize("t_end", [2e-6, 3e-5, 4e-4])
def test_short_horizon_plots_have_no_overlapping_tick_labels(plant, ctrl, t_end):
    import matplotlib.pyplot as plt

    ds = simulate(plant, ctrl, initial_state(plant), t_end)
    fig = plot_response(ds, title="short")
    fig.canvas.draw()
    try:
        for ax in fig.axes:
            assert not _overlaps(ax.get_xticklabels()), (t_end, ax.get_title())
            assert not _overlaps(ax.get_yticklabels()), (t_end, ax.get_title())
            assert len([t for t in ax.get_xticklabels() if t.get_text()]) <= 8
    finally:
        plt.close(fig)


def test_a_diverged_run_says_so_on_its_plot(plant, ctrl):
    import matplotlib.pyplot as plt

    ds = simulate(plant, ctrl, initial_state(plant, q_f=6e-5), 3e-4)
    assert ds.attrs["status"] == "diverged"
    fig = plot_response(ds, title="large initial state")
    try:
        assert "diverged at t =" in fig.get_suptitle()
        assert any("diverged" in t.get_text() for t in fig.axes[0].texts)
        assert any(line.get_linestyle() == "--" for line in fig.axes[0].get_lines())  # where it stopped
    finally:
        plt.close(fig)


# ------------------------------------------------------------------------------------------------
# The justifications a user needs are in the project's own docs
# ------------------------------------------------------------------------------------------------
def _doc(name: str) -> str:
    return " ".join((ROOT / "docs" / name).read_text(encoding="utf-8").split())


def test_the_reading_of_q_f0_is_justified_in_docs_model(reproduction):
    _, summary = reproduction
    assert "docs/model.md" in summary["initial_condition"]["note"]
    text = _doc("model.md")
    for fragment in ("1e-7 um", "1e-7 m", "0.2 um", "mildly nonlinear"):
        assert fragment in text, fragment


def test_the_free_hub_equation_is_in_docs_model():
    assert "J x^3 (1 + cos x cosh x) + sin x cosh x - cos x sinh x = 0" in _doc("model.md")


def test_the_gain_normalisation_is_in_docs_gains():
    text = _doc("gains.md")
    for fragment in ("a1 = abar1 (M^-1)_11", "a2 = abar2 (M^-1)_12", "a3 = abar3 (M^-1)_22",
                     "eps = epsbar m22 omega_1^2", "omega = omegabar m22 omega_1"):
        assert fragment in text, fragment


def test_no_file_outside_the_repository_is_cited(reproduction):
    out, _ = reproduction
    assert "DESIGN.md" not in (out / "summary.json").read_text()
