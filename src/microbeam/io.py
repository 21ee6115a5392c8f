"""File output: one output-path policy and atomic, durable writes.

**Atomic and durable.** :func:`atomic_path` writes to a temporary file beside the
destination and renames it onto the final name only when the write succeeded, so nothing
half-written ever appears under the final name. Before the rename the file's data are
flushed to disk (``fsync``), after it the directory (so the new name survives a power
loss), and every parent directory created for it is made durable the same way. The sweep
store commits chunks with the same primitives (:func:`fsync_path`).

**One output-path policy** (docs/cli.md), checked by :func:`check_output_file` and
:func:`check_output_dir` before any work starts, for every command:

* a file output must not name an existing directory, and its suffix must be one the
  writer knows (``.nc``; ``.png``, ``.pdf``, ``.svg``; ...); an existing file is replaced
  (atomically, only once the new one is complete);
* a directory output (``reproduce --out``, ``sweep --store``) must not name an existing
  file;
* missing parent directories are created, like ``mkdir -p``; the nearest existing one must
  be a directory in which files can be created (tested by creating one, so read-only file
  systems and root are judged correctly).

A violation raises :class:`~microbeam.errors.OutputPathError` (the CLI: exit status 2, one
line) naming the flag, the path, the rule and the fix.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import glob
import json
import math
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from microbeam.docstrings import filldoc
from microbeam.errors import OutputPathError

#: The CF version every file the package writes declares in its ``Conventions`` attribute (the
#: NetCDF files of the commands and the sweep store). 1.8 is the newest version the reference
#: checker (``cfchecks`` 4.1) validates; the tests run it on every kind of file.
CF_CONVENTIONS = "CF-1.8"

__all__ = [
    "CF_CONVENTIONS",
    "atomic_path",
    "check_output_dir",
    "check_output_file",
    "fsync_path",
    "make_dirs_durable",
    "remove_stale_temporaries",
    "to_jsonable",
    "write_json_atomic",
    "write_netcdf_atomic",
]


def fsync_path(path: str | os.PathLike) -> None:
    """Flush a file's data, or a directory's entries, to disk (``os.fsync``).

    Parameters
    ----------
    path : str or PathLike
        A file or a directory.
    """
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def make_dirs_durable(directory: str | os.PathLike) -> None:
    """Create ``directory`` and its missing parents, each one durable (its parent fsynced).

    Parameters
    ----------
    directory : str or PathLike
        The directory.
    """
    d = Path(directory)
    missing = []
    while not d.exists():
        missing.append(d)
        d = d.parent
    for m in reversed(missing):
        with contextlib.suppress(FileExistsError):
            m.mkdir()
        fsync_path(m.parent)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success, durably.

    Parameters
    ----------
    path : str or PathLike
        Final destination. Missing parent directories are created.

    Yields
    ------
    str
        Temporary file path in the same directory (same file system, so the final
        ``os.replace`` is atomic).

    Notes
    -----
    On success the temporary file is fsynced, renamed and its directory fsynced, so after
    a power loss the destination holds either the old content or the complete new one.
    """
    dest = Path(path)
    make_dirs_durable(dest.parent)
    remove_stale_temporaries(dest.parent, dest.name)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=_TMP_SUFFIX, dir=dest.parent)
    # a POSIX record lock (not flock: HDF5 flocks the files it writes): released by the kernel
    # when this process dies, so a later run knows the file is stale (remove_stale_temporaries)
    fcntl.lockf(fd, fcntl.LOCK_EX)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the mode open() would
        fsync_path(tmp)
        os.replace(tmp, dest)
        fsync_path(dest.parent)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        os.close(fd)


_TMP_SUFFIX = ".tmp"
#: ``.NAME.<8 characters of mkstemp>.tmp``: the temporaries of :func:`atomic_path`.
_TMP_NAME = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]{8}\.tmp$")
#: A temporary younger than this [s] is never removed (its writer may not hold its lock yet).
STALE_AFTER_S = 60.0


def remove_stale_temporaries(directory: str | os.PathLike, name: str | None = None) -> list[Path]:
    """Remove the temporaries that killed writers of :func:`atomic_path` left in ``directory``.

    A temporary is stale when no process holds a POSIX record lock on it (a writer takes one
    the moment the file exists; the kernel releases it when the writer dies, or when the
    writer closes another descriptor of the file, which happens only at the end of a write)
    and it is older than :data:`STALE_AFTER_S`, so a write in progress is never touched.

    Parameters
    ----------
    directory : str or PathLike
        The directory to clean (nothing happens if it does not exist).
    name : str, optional
        Only the temporaries of this destination file name (default: all of them).

    Returns
    -------
    list of Path
        The files removed.
    """
    d = Path(directory)
    if not d.is_dir():
        return []
    removed = []
    now = time.time()
    pattern = f".{glob.escape(name)}.*{_TMP_SUFFIX}" if name is not None else f".*{_TMP_SUFFIX}"
    for p in sorted(d.glob(pattern)):
        m = _TMP_NAME.match(p.name)
        if m is None or (name is not None and m.group("name") != name):
            continue
        try:
            if now - p.lstat().st_mtime < STALE_AFTER_S or not p.is_file():
                continue
            fd = os.open(p, os.O_RDWR)
        except OSError:
            continue
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            p.unlink()
            removed.append(p)
        except OSError:  # its writer is alive (EAGAIN / EACCES)
            continue
        finally:
            os.close(fd)
    if removed:
        fsync_path(d)
    return removed


def _cannot_create_in(directory: Path) -> str | None:
    """Why no file can be created in ``directory`` (``None`` if one can): a real attempt."""
    try:
        fd, name = tempfile.mkstemp(prefix=".microbeam-probe.", dir=directory)
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    os.unlink(name)
    return None


def _require_writable(directory: Path, label: str) -> None:
    why = _cannot_create_in(directory)
    if why is not None:
        raise OutputPathError(
            f"{label}: cannot create files in directory {str(directory)!r} ({why}); choose a writable "
            f"location."
        )


def _check_parent(p: Path, label: str) -> None:
    anc = p.parent
    while not os.path.lexists(anc):
        anc = anc.parent
    if not anc.is_dir():
        raise OutputPathError(
            f"{label}: {str(anc)!r} is a file, not a directory, so {str(p)!r} cannot be created; "
            f"choose another location."
        )
    _require_writable(anc, label)


@filldoc
def check_output_file(path: str | os.PathLike, *, flag: str,
                      suffixes: Sequence[str] | None = None) -> Path:
    """Check an output file path against the policy of the module docstring (before any work).

    Parameters
    ----------
    path : str or PathLike
        The file to write.
    {output_flag}
    suffixes : sequence of str, optional
        The suffixes the writer knows (lower case, with the dot); ``None`` accepts any.

    {section_output_checked}
    """
    p = Path(path)
    label = f"{flag} {str(p)!r}"
    if p.is_dir():
        example = p / f"out{suffixes[0] if suffixes else ''}"
        raise OutputPathError(f"{label} is an existing directory; give a file name, e.g. {str(example)!r}.")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        has = f"has suffix {p.suffix!r}" if p.suffix else "has no suffix"
        raise OutputPathError(
            f"{label} {has}; use one of {', '.join(suffixes)} (e.g. {p.stem or 'out'}{suffixes[0]})."
        )
    if os.path.lexists(p) and not p.is_file():
        raise OutputPathError(f"{label} exists and is not a regular file; choose another name.")
    _check_parent(p, label)
    return p


@filldoc
def check_output_dir(path: str | os.PathLike, *, flag: str, what: str = "a directory") -> Path:
    """Check an output directory path against the policy of the module docstring (before any work).

    Parameters
    ----------
    path : str or PathLike
        The directory to write into (created if missing).
    {output_flag}
    what : str
        What the command writes there, for the message (e.g. ``"a Zarr store (a directory)"``).

    {section_output_checked}
    """
    p = Path(path)
    label = f"{flag} {str(p)!r}"
    if os.path.lexists(p) and not p.is_dir():
        raise OutputPathError(
            f"{label} is an existing file, but the command writes {what} there; choose a directory "
            f"path (it is created if missing)."
        )
    if p.is_dir():
        _require_writable(p, label)
    else:
        _check_parent(p, label)
    return p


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
    """Write an :class:`xarray.Dataset` to NetCDF atomically, declaring :data:`CF_CONVENTIONS`.

    Parameters
    ----------
    ds : xarray.Dataset
        The dataset.
    path : str or PathLike
        Destination.

    Raises
    ------
    OSError
        ``ENOSPC`` if the dataset cannot fit on the disk (checked first) or the disk filled
        up while writing (netCDF's "HDF error"), ``EIO`` for another failure of the library;
        the temporary file is removed.
    """
    dest = Path(path)
    parent = dest.parent if str(dest.parent) else Path(".")
    make_dirs_durable(parent)
    if "Conventions" not in ds.attrs:
        ds = ds.assign_attrs(Conventions=CF_CONVENTIONS)
    ds = ds.copy(deep=False)
    for var in (*ds.coords.values(), *ds.data_vars.values()):
        if var.dtype.kind in "US" and "dtype" not in var.encoding:
            var.encoding["dtype"] = "S1"  # CF text: a char array, not netCDF-4's variable-length string
    need, free = int(ds.nbytes), shutil.disk_usage(parent).free
    if need > free:
        raise OSError(errno.ENOSPC, f"no space left on the device for {str(dest)!r} (about {need} bytes "
                                    f"needed, {free} free)")
    with atomic_path(dest) as tmp:
        try:
            ds.to_netcdf(tmp)
        except RuntimeError as exc:  # netCDF/HDF5 report a full disk as "NetCDF: HDF error"
            full = shutil.disk_usage(parent).free < max(need, 1 << 20)
            raise OSError(errno.ENOSPC if full else errno.EIO,
                          f"{'no space left on the device' if full else 'the netCDF library failed'} "
                          f"while writing {str(dest)!r} ({exc})") from None
