"""Atomic file output: nothing half-written is ever left on disk under the final name."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "write_json_atomic", "write_netcdf_atomic"]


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


def write_json_atomic(obj, path: str | os.PathLike) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically.

    Parameters
    ----------
    obj : object
        JSON-serialisable object.
    path : str or PathLike
        Destination.
    """
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=2)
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
