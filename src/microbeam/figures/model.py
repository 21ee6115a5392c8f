"""Figure of the Rayleigh-Ritz model: its basis functions and its frequencies against the hub rate.

Compute first, plot second: :func:`plot_model` evaluates the model's own functions (the basis of
:func:`microbeam.model.basis.basis` the model was assembled on, eq. 3, and
:meth:`~microbeam.model.assembly.HubBeamModel.frequencies_rotating`) and draws them on a plain
:class:`matplotlib.figure.Figure` (no pyplot state, no backend change).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from microbeam.errors import ParameterError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from microbeam.model.assembly import HubBeamModel

__all__ = ["hub_rate_grid", "mode_shape_curves", "plot_model"]

#: Hub rates of the frequency panel.
_N_RATES = 41
#: Up to this many modes the curves are named in a legend (more would hide the panel).
_MAX_LEGEND = 10


def mode_shape_curves(model: HubBeamModel) -> tuple[np.ndarray, np.ndarray]:
    """The model's basis functions phi_r(x) of eq. (3) along the beam, each scaled to max |phi_r| = 1.

    Parameters
    ----------
    model : HubBeamModel
        One model (no batch).

    Returns
    -------
    tuple of numpy.ndarray
        ``x`` ``(n,)`` positions from the clamp [m] (0, the quadrature nodes, L) and ``phi``
        ``(N, n)`` the normalised functions, signed so that the tip value is >= 0.
    """
    from microbeam.model.theories import basis_of

    if model.batch_shape:
        raise ParameterError(f"plot_model draws one model; got a batch of shape {model.batch_shape} "
                             "(index it first, e.g. model.rebuild(device=...) of one device).")
    b = basis_of(model.device, model.n_modes, model.theory, model.clamp)
    xi = np.concatenate([[0.0], b.nodes, [1.0]])
    phi = np.concatenate([np.zeros((b.n_modes, 1)), b.shapes[0], b.tip[:, None]], axis=1)
    scale = np.max(np.abs(phi), axis=1, keepdims=True)
    sign = np.where(phi[:, -1:] < 0, -1.0, 1.0)
    return xi * float(model.device.length), sign * phi / scale


def hub_rate_grid(model: HubBeamModel, hub_rate: float | None = None) -> np.ndarray:
    """Hub rates of the frequency panel: 0 .. ``hub_rate``, or 0 .. omega_1 when none is given [rad/s].

    Parameters
    ----------
    model : HubBeamModel
        The model (its omega_1 sets the default range).
    hub_rate : float, optional
        Largest hub rate Omega [rad/s]; nonzero and finite.

    Returns
    -------
    numpy.ndarray
        ``(41,)`` hub rates [rad/s], from 0.
    """
    top = float(model.omega1) if hub_rate is None else float(hub_rate)
    if not math.isfinite(top) or top == 0.0:
        raise ParameterError(f"hub_rate = {hub_rate!r} must be a finite, nonzero hub rate [rad/s], e.g. 3e4.")
    return np.linspace(0.0, top, _N_RATES)


def plot_model(model: HubBeamModel, hub_rate: float | None = None, fig: Figure | None = None) -> Figure:
    """Basis functions along the beam (eq. 3) and in-plane bending frequencies against the hub rate.

    Left: the N basis functions phi_r(x) the model was assembled on, each scaled to max |phi_r| = 1.
    Right: :meth:`~microbeam.model.assembly.HubBeamModel.frequencies_rotating` at 41 hub rates from 0
    (the locked-hub frequencies) to ``hub_rate`` (default omega_1), hub driven; an unstable direction
    shows as a negative frequency. With the ``paper`` kinetics (eq. 2) they do not depend on the rate.

    Parameters
    ----------
    model : HubBeamModel
        One model (no batch).
    hub_rate : float, optional
        Largest hub rate Omega [rad/s] of the right panel (default omega_1 of the model).
    fig : matplotlib.figure.Figure, optional
        Figure to draw on (two panels are added); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.figure import Figure

    x, phi = mode_shape_curves(model)
    rates = hub_rate_grid(model, hub_rate)
    freqs = np.array([model.frequencies_rotating(r) for r in rates])  # (rates, N) [rad/s]
    fig = fig if fig is not None else Figure(figsize=(10.0, 4.2), layout="constrained")
    ax_shape, ax_freq = fig.subplots(1, 2)
    for r in range(model.n_modes):
        ax_shape.plot(x * 1e6, phi[r], lw=1.4, label=f"$\\phi_{{{r + 1}}}$")
    ax_shape.axhline(0.0, color="0.4", lw=0.6)
    ax_shape.set_xlabel(r"position from the clamp x [$\mu$m]")
    ax_shape.set_ylabel(r"basis function $\phi_r(x)$ / max $|\phi_r|$ [-]")
    ax_shape.set_title(f"Basis of eq. (3): N = {model.n_modes}, clamp '{model.clamp}'", fontsize=10)
    ax_shape.set_xlim(x[0] * 1e6, x[-1] * 1e6)
    ax_shape.grid(True, alpha=0.3)
    if model.n_modes <= _MAX_LEGEND:
        ax_shape.legend(fontsize="small", ncol=2 if model.n_modes > 5 else 1)
    for r in range(model.n_modes):
        ax_freq.plot(rates, freqs[:, r] / (2e3 * math.pi), lw=1.4, label=f"mode {r + 1}")
    if np.any(freqs < 0):
        ax_freq.axhline(0.0, color="0.4", lw=0.6)
    ax_freq.set_yscale("symlog" if np.any(freqs < 0) else "log")
    ax_freq.set_xlabel(r"hub rate $\Omega$ [rad/s]")
    ax_freq.set_ylabel(r"frequency $\omega/2\pi$ [kHz]")
    note = (" (independent of the rate)" if model.kinetics == "paper"
            else r" (below 0: an unstable direction, $-\sqrt{|\lambda|}$)" if np.any(freqs < 0) else "")
    ax_freq.set_title(f"In-plane bending about steady rotation, hub driven;\nkinetics '{model.kinetics}'"
                      f"{note}", fontsize=10)
    ax_freq.set_xlim(rates[0], rates[-1])
    ax_freq.grid(True, alpha=0.3, which="both")
    if model.n_modes <= _MAX_LEGEND:
        ax_freq.legend(fontsize="small", ncol=2 if model.n_modes > 5 else 1)
    fig.suptitle(f"Rayleigh-Ritz model, theory '{model.theory}', nonlinearity '{model.nonlinearity}'",
                 fontsize=11)
    return fig
