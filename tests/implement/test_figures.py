"""Every result of microbeam.implement draws itself (compute first, plot second) and saves atomically."""

from __future__ import annotations

import pytest

from microbeam.errors import ParameterError
from microbeam.figures import save_figure_as
from microbeam.figures.digital import plot_rate_map
from microbeam.implement import (
    Implementation,
    analyse,
    critical_errors,
    digital_loop,
    min_sample_rate,
    rate_map,
    stationary_rms,
)


def test_results_plot(model, ctrl, kalman_2mhz, tmp_path):
    axes = [
        stationary_rms(digital_loop(model, ctrl, kalman_2mhz)).plot(),
        min_sample_rate(model, ctrl, Implementation(1e6)).plot(),
        critical_errors(model, ctrl, Implementation(2e6, observer="luenberger"), n_grid=5).plot(),
        plot_rate_map(
            rate_map(
                model,
                ctrl,
                Implementation(1e6),
                [2e5, 1e6],
                [0.0, 1.0],
                delay_unit="samples",
                with_min_rate=False,
            )
        ),
    ]
    for i, ax in enumerate(axes):
        path = save_figure_as(ax.figure, tmp_path / f"f{i}.png")
        assert (tmp_path / f"f{i}.png").stat().st_size > 0 and path.endswith(".png")


def test_analyse_report(model, ctrl):
    rep = analyse(model, ctrl, Implementation(2e6, delay_samples=1, tau_max=1e-10), t_end=5e-4)
    d = rep.to_dict()
    assert d["stable"] and d["status"] == "success" and d["tau_max_over_peak"] > 3
    assert len(rep.plot().axes) == 4
    bare = analyse(model, ctrl, Implementation(2e6), t_end=None, find_min_rate=False)
    assert bare.to_dict()["min_sample_rate_hz"] is None and "status" not in bare.to_dict()
    with pytest.raises(ParameterError, match="this report has no hybrid run to draw"):
        bare.plot()
    with pytest.raises(ParameterError, match="monte_carlo = 1 must be 0"):
        analyse(model, ctrl, Implementation(2e6), monte_carlo=1)
    with pytest.raises(ParameterError, match="a Monte Carlo check needs noise"):
        analyse(model, ctrl, Implementation(2e6), monte_carlo=5)


def test_remaining_errors(model, ctrl):
    from microbeam.implement import NoiseSpec, linear_loop
    from microbeam.model.plant import Plant

    with pytest.raises(ParameterError, match=r"plant is a batch of \(2,\) plants"):
        linear_loop(Plant.from_model(model).perturbed("length", [0.0, 0.1]), ctrl)
    with pytest.raises(ParameterError, match="n_grid = 3 must be >= 5"):
        critical_errors(model, ctrl, Implementation(2e6), n_grid=3)
    with pytest.raises(ParameterError, match="a Monte Carlo check needs a stable sampled loop"):
        analyse(
            model,
            ctrl,
            Implementation(2e5, noise=NoiseSpec(torque=1e-16)),
            monte_carlo=5,
            t_end=None,
            find_min_rate=False,
        )
