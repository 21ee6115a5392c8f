"""All drawing of the package: the paper's figures and the robustness plots (compute first, plot second).

Every function takes a result (a simulation dataset, a :class:`~microbeam.robustness.RobustnessResult`,
a stability-map dataset) and optional axes, and returns the figure or axes; files are written
atomically by :func:`save_figure` / :func:`save_figure_as`.

The figures are plain :class:`matplotlib.figure.Figure` objects, not pyplot's: importing this
package never selects or changes a backend (a notebook's inline backend, ``MPLBACKEND=TkAgg``), a
figure that is the last value of a notebook cell is shown there, and ``fig.savefig`` works anywhere.
For a pyplot window (``plt.show()``), create the figure or axes with pyplot and pass them in (the
functions take ``fig``/``ax``).
"""

from microbeam.figures.digital import (
    plot_hybrid,
    plot_min_rate,
    plot_noise_budget,
    plot_rate_map,
    plot_sampled_robustness,
    plot_saturation_region,
)
from microbeam.figures.margins import plot_robustness, plot_stability_map
from microbeam.figures.responses import plant_label, plot_figure4, plot_response, response_units
from microbeam.figures.save import FIGURE_SUFFIXES, save_figure, save_figure_as
from microbeam.figures.tradeoff import plot_certificate, plot_pareto
from microbeam.figures.verdicts import plot_verdicts

__all__ = [
    "FIGURE_SUFFIXES",
    "plant_label",
    "plot_certificate",
    "plot_figure4",
    "plot_hybrid",
    "plot_min_rate",
    "plot_noise_budget",
    "plot_pareto",
    "plot_rate_map",
    "plot_response",
    "plot_robustness",
    "plot_sampled_robustness",
    "plot_saturation_region",
    "plot_stability_map",
    "plot_verdicts",
    "response_units",
    "save_figure",
    "save_figure_as",
]
