"""Locks of sweep-store creation: a new store is locked from its first byte; leftovers of dead creators.

A store is created in ``.NAME.<random>.creating`` beside its final path and renamed when complete;
the creator makes and ``flock``-s it under a lock of the parent directory
(:func:`make_locked_creation_dir`), so a later or concurrent run removes exactly the leftovers of
dead creators (:func:`remove_creation_leftovers`), never a directory being created.

The store itself is created in a temporary directory beside the final path, fsynced and
renamed onto it once its metadata and inputs are complete, so a half-created store never
appears under the final name; the leftovers of killed creations are removed by the next run
(:func:`~microbeam.sweep.store_locks.remove_creation_leftovers`). While a sweep writes, it
holds an exclusive ``flock`` on the store directory (released by the kernel if the process
dies), so two sweeps cannot write to the same store at once. The creator takes that lock on
the temporary directory the moment it exists (under a short lock of the parent directory) and
keeps it through the rename, so sweeps started together on a new path never see an unlocked
store: one creates and runs it, the others are refused in one line (or find it complete).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from microbeam.errors import ConfigError
from microbeam.io import fsync_path
from microbeam.sweep.store_integrity import Repair

__all__ = ["make_locked_creation_dir", "parent_lock", "remove_creation_leftovers", "writer_lock"]


@contextlib.contextmanager
def parent_lock(dest: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` on the directory that holds (or will hold) the store ``dest``.

    It serialises the two short steps that race between sweeps started together on a new
    path: making a ``.NAME.*.creating`` directory and locking it, and removing the unlocked
    ones (:func:`remove_creation_leftovers`). Without it one process could remove another's
    creation directory between its ``mkdtemp`` and its ``flock``.

    Parameters
    ----------
    dest : Path
        The store's final path (its parent must exist).

    Yields
    ------
    None
        While the lock is held (milliseconds: no store data is written under it).
    """
    fd = os.open(dest.parent if str(dest.parent) else ".", os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def make_locked_creation_dir(dest: Path) -> tuple[Path, int]:
    """Make the ``.NAME.<random>.creating`` directory of a new store, locked from its first byte.

    The directory is made and ``flock``-ed under :func:`parent_lock`, so no other run can
    take it for a leftover. The lock belongs to the returned descriptor; the directory keeps
    it when it is renamed onto ``dest`` (a lock is held on the inode), so the creator is
    also the store's first writer, with no moment at which another process could lock it.

    Parameters
    ----------
    dest : Path
        The store's final path (its parent must exist).

    Returns
    -------
    tuple of (Path, int)
        The directory and the open descriptor holding its lock (close it to release).
    """
    with parent_lock(dest):
        tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".creating", dir=dest.parent))
        fd = os.open(tmp, os.O_RDONLY)
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a new directory: nobody else holds it
    return tmp, fd


def remove_creation_leftovers(dest: Path) -> list[Repair]:
    """Remove the ``.NAME.*.creating`` directories of dead creators of the store ``dest``.

    Parameters
    ----------
    dest : Path
        The store's final path.

    Returns
    -------
    list of Repair
        One per directory removed (a directory whose creator is alive is left alone).
    """
    out = []
    parent = dest.parent if str(dest.parent) else Path(".")
    if not parent.is_dir():
        return out
    with parent_lock(dest):
        out = _remove_unlocked(sorted(parent.glob(f".{dest.name}.*.creating")))
    if out:
        fsync_path(parent)
    return out


def _remove_unlocked(dirs: list[Path]) -> list[Repair]:
    """Remove those of ``dirs`` whose creator is dead (no ``flock`` held on them)."""
    out = []
    for d in dirs:
        try:
            fd = os.open(d, os.O_RDONLY)
        except OSError:
            continue
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                continue  # being created right now
            shutil.rmtree(d, ignore_errors=True)
        finally:
            os.close(fd)
        out.append(Repair(None, "remove-leftover", f"{str(d)!r} was left by a killed store creation"))
    return out


def writer_lock(path: str | os.PathLike) -> int:
    """Take the exclusive ``flock`` of a store directory without waiting; return its descriptor.

    Parameters
    ----------
    path : str or PathLike
        The store directory.

    Returns
    -------
    int
        The open descriptor holding the lock (closing it releases the lock).

    Raises
    ------
    ConfigError
        If another process holds it.
    """
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ConfigError(
            f"store {str(path)!r} is being written by another sweep process; wait for it "
            f"to finish (or stop it) before resuming, or choose a new --store path."
        ) from None
    return fd
