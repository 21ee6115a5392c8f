"""Summary figure of a sweep store (:mod:`microbeam.sweep`): status counts and one output.

Compute first, plot second: :func:`plot_sweep_store` reads a store written by
:func:`microbeam.sweep.runner.run_sweep` (only the arrays it draws) and returns a plain
:class:`matplotlib.figure.Figure` (no pyplot state, no backend change). Samples of chunks not yet
committed count as ``not-computed`` and are not drawn.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from microbeam.errors import ParameterError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from microbeam.sweep.spec.reader import SweepSpec

__all__ = ["DEFAULT_SWEEP_OUTPUT", "check_sweep_output", "plot_sweep_store", "plottable_outputs"]

#: The output drawn when none is named.
DEFAULT_SWEEP_OUTPUT = "tip_peak"
#: At most this many values of the second dimension are drawn as separate lines (else colours).
_MAX_LINES = 8


def plottable_outputs(spec: SweepSpec) -> tuple[str, ...]:
    """The outputs of a sweep that :func:`plot_sweep_store` can draw: one number per sample.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.

    Returns
    -------
    tuple of str
        Names of the scalar numeric outputs (``tip_peak``, ``settling_time``, ...).
    """
    from microbeam.sweep.outputs import output_variables

    skip = ("status", "evaluated_index")
    return tuple(k for k, v in output_variables(spec).items()
                 if not v["dims"] and np.dtype(v["dtype"]).kind in "fi" and k not in skip)


def check_sweep_output(spec: SweepSpec, output: str, flag: str = "output") -> str:
    """``output`` checked against :func:`plottable_outputs`.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    output : str
        The output to draw.
    flag : str
        How the user named it, for the message.

    Returns
    -------
    str
        ``output``.

    Raises
    ------
    ParameterError
        If it is not a scalar numeric output of the sweep (the message names them).
    """
    names = plottable_outputs(spec)
    if output not in names:
        raise ParameterError(f"{flag} {output!r} is not a scalar output of this sweep; choose one of "
                             f"{', '.join(names)}.")
    return output


def _label(name: str, attrs: dict) -> str:
    unit = attrs.get("units", "")
    return f"{name} [{'-' if unit in ('', '1') else unit}]"


def plot_sweep_store(path: str | os.PathLike, output: str = DEFAULT_SWEEP_OUTPUT,
                     fig: Figure | None = None) -> Figure:
    """Status counts of a sweep store and one output over its first one or two varied dimensions.

    Left: the number of samples of each status (green: success, orange: skipped, red: failed, grey:
    ``not_computed``, the samples of chunks not committed).
    Right: ``output`` of the computed samples against the first varied dimension of the spec;
    a second varied dimension is drawn as one line per value (grid sweeps with at most 8
    values) or as the colour of the points.

    Parameters
    ----------
    path : str or PathLike
        A sweep store (``microbeam sweep SPEC --store PATH``).
    output : str
        A scalar output of the store, e.g. ``"tip_peak"`` [m] or ``"settling_time"`` [s]
        (:func:`plottable_outputs`).
    fig : matplotlib.figure.Figure, optional
        Figure to draw on (two panels are added); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.figure import Figure

    from microbeam.integrate.status import Status
    from microbeam.sweep.store import SweepStore

    st = SweepStore.open(path)
    spec = st.spec
    check_sweep_output(spec, output)
    status = np.asarray(st.variable("status")[:]).astype(np.int64)
    codes, counts = np.unique(status, return_counts=True)
    labels = Status.labels()
    fig = fig if fig is not None else Figure(figsize=(11.0, 4.4), layout="constrained")
    ax_c, ax_o = fig.subplots(1, 2, width_ratios=(0.8, 1.4))
    names = [labels.get(int(c), str(int(c))) for c in codes]
    colours = ["tab:green" if c == int(Status.SUCCESS) else "0.6" if c == int(Status.NOT_COMPUTED)
               else "tab:orange" if name.startswith("skipped") else "tab:red" for c, name in zip(codes, names,
                                                                                                   strict=True)]
    bars = ax_c.barh(names, counts, color=colours)
    ax_c.bar_label(bars, padding=2, fontsize=8)
    ax_c.set_xlim(0, 1.15 * counts.max())  # room for the labels
    ax_c.invert_yaxis()
    ax_c.set_xlabel("samples")
    ax_c.set_title(f"status of {spec.n_samples} samples" + ("" if st.complete else
                   f" (incomplete: {len(st.pending_chunks())} chunk(s) pending)"), fontsize=9)
    arr = st.variable(output)
    y = np.asarray(arr[:], dtype=float)
    done = status != int(Status.NOT_COMPUTED)
    dims = spec.varied[:2]
    xs = [np.asarray(st.variable(d.name)[:], dtype=float) for d in dims]
    x = xs[0] if xs else np.arange(spec.n_samples, dtype=float)
    keep = done & np.isfinite(y) & np.isfinite(x)
    if len(dims) == 2 and spec.design == "grid" and dims[1].grid_values().size <= _MAX_LINES:
        for v in dims[1].grid_values():
            m = keep & (xs[1] == v)
            order = np.argsort(x[m])
            ax_o.plot(x[m][order], y[m][order], marker="o", ms=3, lw=1.0, label=f"{dims[1].name} = {v:.4g}")
        ax_o.legend(fontsize="small", title=_label(dims[1].name, dict(st.variable(dims[1].name).attrs)),
                    title_fontsize="small")
    elif len(dims) == 2:
        pts = ax_o.scatter(x[keep], y[keep], c=xs[1][keep], s=10, cmap="viridis")
        fig.colorbar(pts, ax=ax_o, label=_label(dims[1].name, dict(st.variable(dims[1].name).attrs)))
    else:
        order = np.argsort(x[keep])
        ax_o.plot(x[keep][order], y[keep][order], marker="o", ms=3, lw=1.0 if spec.design == "grid" else 0)
    if dims and dims[0].scale == "log":
        ax_o.set_xscale("log")
    if keep.any() and np.all(y[keep] > 0) and y[keep].max() > 100 * y[keep].min():
        ax_o.set_yscale("log")
    ax_o.set_xlabel(_label(dims[0].name, dict(st.variable(dims[0].name).attrs)) if dims else "sample")
    ax_o.set_ylabel(_label(output, dict(arr.attrs)))
    others = [d.name for d in spec.varied[2:]]
    ax_o.set_title(f"{output} of {int(keep.sum())} computed samples"
                   + (f" (also varied: {', '.join(others)})" if others else ""), fontsize=9)
    ax_o.grid(True, alpha=0.3, which="both")
    fig.suptitle(f"Sweep {os.fspath(path)}: {spec.design}, spec {st.attrs.get('spec_hash', '')[:12]}",
                 fontsize=10)
    return fig
