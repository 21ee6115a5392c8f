"""Shared parameter descriptions of the package's numpydoc docstrings, written once.

Many functions take the same arguments (a design model, a controller, a perturbed parameter,
design coordinates) or return the same kind of object (the axes drawn on). Their
descriptions live in :data:`PARAMETERS`, and a docstring names
one by a line that holds only ``{key}``; :func:`filldoc` replaces that line by the
description, indented like the line, when the function is defined. A ``section_*`` key stands
for a whole section (its header and entries) that several functions share. ``help()``,
``inspect.getdoc`` and the API reference see the complete docstring.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TypeVar

__all__ = ["PARAMETERS", "filldoc"]

T = TypeVar("T", bound=Callable)

#: Parameter descriptions by key: the first line is ``name : type``, the others its description
#: (a ``returns_*`` key describes a returned value: its type, then its description; a
#: ``section_*`` key is a whole docstring section, its header included).
PARAMETERS: dict[str, str] = {
    "model_design": "model : HubBeamModel\n    One-mode design model(s) (a batch broadcasts).",
    "model_nominal": "model : HubBeamModel\n    Nominal design model.",
    "controller_fixed": "controller : Controller\n    Controller designed on ``model`` (kept fixed).",
    "gains": "gains : Gains\n    Normalised gains.",
    "gains_si": "si : GainsSI\n    The SI gains on that model (:meth:`Gains.to_si`).",
    "q_design": "q : array_like\n    ``(..., 2)`` design coordinates (q_f [m], q_theta [rad]).",
    "qdot_design": "qdot : array_like\n    ``(..., 2)`` velocities [m/s, rad/s].",
    "q_model": "q : array_like\n    ``(..., N+1)`` generalised coordinates [m, rad].",
    "qdot_model": "qdot : array_like\n    ``(..., N+1)`` generalised velocities [m/s, rad/s].",
    "n_modes": "n_modes : int\n    Number of assumed modes N.",
    "n_modes_plant": "n_modes : int, optional\n    Modes of the plant (spillover); default the model's.",
    "param_name": "name : str\n    Perturbed parameter (:data:`microbeam.model.params.PARAMETER_NAMES`).",
    "delta_range": "delta_range : tuple of float\n    ``(lo, hi)`` of the relative change, -1 < lo < 0 < hi.",
    "n_grid": "n_grid : int\n    Grid points in delta used to bracket the crossings (>= 5).",
    "xtol": "xtol : float\n    Absolute tolerance of the critical delta(s) [-].",
    "progress": "progress : bool\n    Show a rich progress bar on stderr.",
    "settings": "settings : ReproduceSettings, optional\n    Horizons and tolerances.",
    "reproduce_gains": "gains : Gains\n    Gains of Figures 3 and 4 (Figure 2 uses them with omegabar = 0).",
    "model_figure": "model : HubBeamModel\n    The design model (and nominal plant).",
    "plant_figure": "plant : Plant\n    The nominal plant.",
    "x0_figure": "x0 : numpy.ndarray\n    The initial state (SI).",
    "settings_figure": "s : ReproduceSettings\n    Horizons and tolerances.",
    "rng": "rng : numpy.random.Generator\n    Generator to draw from.",
    "n_draws": "n : int\n    Number of draws.",
    "lane": "i : int\n    Lane index.",
    "plant_digital": "plant : Plant or HubBeamModel\n    One plant (its own device, modes and theory).",
    "controller_any": "controller : Controller\n    Any controller of :mod:`microbeam.control`.",
    "impl_full": "impl : Implementation\n    Rate, delay, sensors, observer, noise, saturation, seed.",
    "ax": "ax : matplotlib.axes.Axes, optional\n    Axes to draw on; default a new figure.",
    "fig_hybrid": "fig : matplotlib.figure.Figure, optional\n    Figure to draw on (four panels are added); "
                  "default a new figure.",
    "returns_ax": "matplotlib.axes.Axes\n    The axes.",
    "returns_fig": "matplotlib.figure.Figure\n    The figure.",
    "model_nmode": "model : HubBeamModel\n    Design model, any N (a batch broadcasts).",
    "si_nmode": "si : NModeGainsSI\n    SI gains of the N-mode design on that model.",
    "gains_family": "gains : Gains or NModeGains\n    Gains of the space's family (possibly a batch).",
    "controller_one": "controller : Controller\n    One controller, designed on the nominal model.",
    "plant_nominal": "plant : Plant\n    The nominal plant (its modes N; the controller may see fewer).",
    "inertia_terms": "terms : InertiaTerms\n    The kinetic tensors.",
    "x_batch": "x : array_like\n    A value or an array over a batch.",
    "model_one_mode": "model : HubBeamModel\n    Nominal one-mode design model.",
    "controller_cl": "controller : ControlledLagrangian\n    Controller designed on ``model``.",
    "study_spec": "spec : StudySpec\n    The study.",
    "plant_truth": "plant : Plant\n    The nominal truth plant.",
    "model_study": "model : HubBeamModel\n    The one-mode design model.",
    "output_flag": "flag : str\n    The option that named it (``\"--out\"``), for the message.",
}


def _section(*keys: str, returns: str | None = None) -> str:
    """A ``Parameters`` section of the entries ``keys`` (then a ``Returns`` section of ``returns``)."""
    text = "Parameters\n----------\n" + "\n".join(PARAMETERS[k] for k in keys)
    return text if returns is None else f"{text}\n\nReturns\n-------\n{PARAMETERS[returns]}"


PARAMETERS.update({
    "section_q_model": _section("q_model"),
    "section_qdot_model": _section("qdot_model"),
    "section_state_model": _section("q_model", "qdot_model"),
    "section_x_batch": _section("x_batch"),
    "section_cl_param": _section("model_one_mode", "controller_cl", "param_name"),
    "section_q_design": _section("q_design"),
    "section_state_terms": _section("inertia_terms", "q_model", "qdot_model"),
    "section_model_si_nmode": _section("model_nmode", "si_nmode"),
    "section_model_gains_family": _section("model_nmode", "gains_family"),
    "section_plot_fig": _section("fig_hybrid", returns="returns_fig"),
    "section_plot_ax": _section("ax", returns="returns_ax"),
    "section_returns_gradient": "Returns\n-------\ntuple of numpy.ndarray\n    ``(dV/dq, dV/dqdot)``.",
    "section_simulate": (
        'Parameters\n'
        '----------\n'
        'plant : Plant or HubBeamModel\n'
        '    The plant (its own device, N and theory); the controller may have been\n'
        '    designed on a different model (robustness, spillover).\n'
        'controller : Controller\n'
        '    Controlled Lagrangian, PD or LQR (:mod:`microbeam.control`).\n'
        'x0 : array_like\n'
        '    ``(2(N+1),)`` initial state in plant coordinates [m, rad, m/s, rad/s].\n'
        't_end : float\n'
        '    Horizon [s].\n'
        'options : SolverOptions, optional\n'
        '    Method, tolerances (nondimensional units of :class:`~microbeam.scaling.Scales`),\n'
        '    step budget and divergence bound (status ``"diverged"``); default\n'
        '    :data:`~microbeam.integrate.DEFAULT_OPTIONS`. Change one option with\n'
        '    ``options=SolverOptions(rtol=1e-10)`` or ``DEFAULT_OPTIONS.replace(method="dopri5")``.\n'
        'n_save : int\n'
        '    Number of equally spaced output times in [0, t_end].'
    ),
    "section_output_checked": ("Returns\n-------\nPath\n    ``path``.\n\n"
                               "Raises\n------\nOutputPathError\n    If the path breaks the policy."),
})

_PLACEHOLDER = re.compile(r"^([ \t]*)\{(\w+)\}[ \t]*$", re.MULTILINE)


def filldoc(obj: T) -> T:
    """Fill the ``{key}`` lines of ``obj.__doc__`` from :data:`PARAMETERS` (a decorator).

    Parameters
    ----------
    obj : function or class
        The object whose docstring holds placeholders.

    Returns
    -------
    function or class
        ``obj``, with its docstring completed.

    Raises
    ------
    KeyError
        If a placeholder names no entry of :data:`PARAMETERS` (a developer's slip).
    """

    def fill(match: re.Match) -> str:
        indent, key = match.group(1), match.group(2)
        return "\n".join(indent + line if line else "" for line in PARAMETERS[key].splitlines())

    if obj.__doc__:
        obj.__doc__ = _PLACEHOLDER.sub(fill, obj.__doc__)
    return obj
