"""Saving figures: every figure file is written atomically, in the formats its suffix names."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from microbeam.io import atomic_path

__all__ = ["FIGURE_SUFFIXES", "save_figure", "save_figure_as"]

#: File suffixes a figure can be saved with.
FIGURE_SUFFIXES: tuple[str, ...] = (".png", ".pdf", ".svg")


def save_figure(fig, stem, formats: Sequence[str] = ("png", "pdf")) -> list[str]:
    """Save a figure atomically as ``stem.png`` and ``stem.pdf`` (temporary file, then rename).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    stem : str or Path
        Output path without extension.
    formats : sequence of str
        File formats.

    Returns
    -------
    list of str
        The paths written.
    """
    out = []
    for fmt in formats:
        path = f"{stem}.{fmt}"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=fmt, dpi=150)
        out.append(path)
    _forget(fig)
    return out


def save_figure_as(fig, path, dpi: int = 150) -> str:
    """Save a figure atomically to ``path``, in the format its suffix names (``.png``, ``.pdf``, ``.svg``).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or Path
        Destination; its suffix (case-insensitive) picks the format.
    dpi : int
        Resolution of raster formats.

    Returns
    -------
    str
        The path written.
    """
    fmt = str(path).rsplit(".", 1)[-1].lower()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi)
    _forget(fig)
    return str(path)


def _forget(fig) -> None:
    """Release a figure pyplot manages (one the user made with pyplot); the package's own figures
    are plain :class:`matplotlib.figure.Figure` objects that pyplot never sees."""
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None and getattr(fig.canvas, "manager", None) is not None:
        pyplot.close(fig)
