"""Figure of a rigorous certificate: the uncertainty box coloured by verdict (docs/theory/proof.md).

Compute first, plot second: :func:`plot_verdicts` takes a :class:`microbeam.certify.Certificate`
(read by duck typing: ``uncertainty``, ``boxes``, ``counterexample``, ``verdict``) and optional axes.
"""

from __future__ import annotations

__all__ = ["VERDICT_COLOURS", "plot_verdicts"]

#: Colour of each leaf verdict.
VERDICT_COLOURS = {"proved": "tab:green", "undecided": "tab:orange", "unstable": "tab:red"}
#: What each colour means in the legend: a red leaf *holds* an unstable point (not every point of it is
#: unstable), and the search stops at the first counterexample, so leaves it did not reach are undecided.
_LEGEND = {"proved": "proved stable", "undecided": "undecided (or not examined)",
           "unstable": "holds an unstable point"}


def plot_verdicts(certificate, ax=None):
    """Draw the leaves of a certificate: proved green, undecided orange, the counterexample's red.

    One parameter: the leaves as intervals on the delta axis. Two or more: the leaves projected
    on the plane of the first two parameters (the others' ranges are in the title).

    Parameters
    ----------
    certificate : Certificate
        Result of :func:`microbeam.certify.certify`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

    if ax is None:
        ax = Figure(figsize=(7.0, 4.2 if certificate.uncertainty.dimension > 1 else 2.4),
                    layout="constrained").add_subplot()
    u = certificate.uncertainty
    two = u.dimension > 1
    for b in certificate.boxes:
        y0, h = (b.lo[1], b.hi[1] - b.lo[1]) if two else (0.0, 1.0)
        ax.add_patch(Rectangle((b.lo[0], y0), b.hi[0] - b.lo[0], h, facecolor=VERDICT_COLOURS[b.verdict],
                               edgecolor="black", linewidth=0.3))
    ce = certificate.counterexample
    if ce is not None:
        ax.plot([ce[u.names[0]]], [ce[u.names[1]] if two else 0.5], "kx", markersize=9,
                label="counterexample")
    ax.set_xlim(u.lo[0], u.hi[0])
    ax.set_ylim(*((u.lo[1], u.hi[1]) if two else (0.0, 1.0)))
    ax.set_xlabel(f"relative change of {u.names[0]} [-]")
    if two:
        ax.set_ylabel(f"relative change of {u.names[1]} [-]")
    else:
        ax.set_yticks([])
    handles = [Patch(facecolor=c, edgecolor="black", label=_LEGEND[v]) for v, c in VERDICT_COLOURS.items()]
    if ce is not None:
        handles.append(ax.lines[-1])
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    ax.set_title(f"{certificate.verdict}: {len(certificate.boxes)} sub-boxes"
                 + (f" (projected; {u})" if u.dimension > 2 else ""))
    return ax.figure
