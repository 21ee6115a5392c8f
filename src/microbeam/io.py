"""Atomic file output: nothing half-written is ever left on disk under the final name."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

__all__ = ["atomic_path", "to_jsonable", "write_json_atomic", "write_netcdf_atomic"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    Parameters
    ----------
    path : str or PathLike
        Final destination. Its directory is created if needed.

    Yields
    ------
    str
        Temporary file path in the same directory (same file system, so the
        final ``os.replace`` is atomic).
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(fd)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the mode open() would
        os.replace(tmp, dest)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def to_jsonable(obj):
    """Convert numpy arrays/scalars, complex numbers and non-finite floats to JSON values.

    Parameters
    ----------
    obj : object
        Nested dicts, lists, tuples, numpy arrays and scalars, complex numbers.

    Returns
    -------
    object
        The same structure made of JSON types only.

    Notes
    -----
    Complex numbers become ``{"real": x, "imag": y}`` everywhere; infinities become
    the strings ``"inf"``/``"-inf"`` and NaN becomes ``null``.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, complex | np.complexfloating):
        return {"real": to_jsonable(float(obj.real)), "imag": to_jsonable(float(obj.imag))}
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        x = float(obj)
        if math.isnan(x):
            return None
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    return obj


def write_json_atomic(obj, path: str | os.PathLike) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically.

    Parameters
    ----------
    obj : object
        Object made JSON-safe by :func:`to_jsonable` (strict JSON: no NaN or Infinity).
    path : str or PathLike
        Destination.
    """
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        json.dump(to_jsonable(obj), fh, indent=2, allow_nan=False)
        fh.write("\n")


def write_netcdf_atomic(ds, path: str | os.PathLike) -> None:
    """Write an :class:`xarray.Dataset` to NetCDF atomically.

    Parameters
    ----------
    ds : xarray.Dataset
        The dataset.
    path : str or PathLike
        Destination.
    """
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp)
