"""Resumable Zarr store of a sweep, written chunk by chunk, each chunk committed atomically.

Layout (Zarr format 3, one group; ``xarray.open_zarr(path)`` opens it)::

    results.zarr/
      zarr.json              group attributes (spec, spec hash, ...) + consolidated metadata
      sample/                coordinate 0 .. n_samples - 1
      abar1/ ... q_theta0/   inputs of every sample (dimension ``sample``), written at creation;
                             xarray shows them as coordinates of the outputs
      status/ ... x_final/   outputs (dimension ``sample``, plus ``state`` / ``coarse``)
      chunk_start/           first sample of each chunk (dimension ``chunk``)
      chunk_seconds/         compute time of each committed chunk [s]
      chunk_commits/         completion record: 0 = pending, 1 = committed
      chunk_digests/         CRC-32 of each output's values per chunk (chunk, output), format 2

Every array is chunked along ``sample`` with the sweep's ``chunk_size``, so a sweep chunk owns exactly
one Zarr chunk (one file) of every output array, and ``chunk_commits`` has one file per sweep chunk.
Zarr's local store writes each file to a temporary name and renames it (``os.replace``), so every file
is either absent or complete. Committing chunk ``i`` is:

1. write chunk ``i`` of every output array (any order; a crash here leaves chunk ``i``
   pending and its partial outputs are overwritten when it is recomputed);
2. write ``chunk_seconds[i]`` and ``chunk_digests[i]``;
3. fsync all of them and their directories;
4. write ``chunk_commits[i] = 1`` -- the commit point: one atomic rename -- and fsync it
   and its directory (:mod:`microbeam.sweep.store_integrity`).

Hence a sweep killed at any moment, or cut by a power loss, loses at most the chunks in flight;
``--resume`` first checks every chunk against its commit record and digests (:meth:`SweepStore.repair`:
a damaged chunk is recomputed, a complete chunk whose commit record was lost is re-committed, missing
array metadata is restored, and each repair is reported), then recomputes exactly the chunks that are
not committed and never rewrites an intact committed one (its files keep their modification times); a
finished store holds every sample exactly once (``evaluated_index == sample``).

A store is created atomically and written under an exclusive lock, so concurrent sweeps on one path
never share it (:mod:`microbeam.sweep.store_locks`). Guarantees assume a local POSIX file system.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from microbeam.errors import ConfigError, StoreMismatchError
from microbeam.io import fsync_path, make_dirs_durable
from microbeam.sweep.outputs import ChunkResult, output_variables
from microbeam.sweep.spec.reader import SweepSpec, spec_from_canonical
from microbeam.sweep.store_inputs import check_inputs, rebuild_root
from microbeam.sweep.store_integrity import (
    DIGESTS,
    Repair,
    check_chunks,
    chunk_files,
    digest,
    fsync_tree,
    restore_array_metadata,
    sync_files,
)
from microbeam.sweep.store_layout import (
    STORE_FORMAT,
    consolidate,
    initialise_store,
    looks_like_store,
    read_store_attrs,
    spec_diff,
    with_stored_chunk_size,
)
from microbeam.sweep.store_locks import make_locked_creation_dir, writer_lock

__all__ = ["STORE_FORMAT", "SweepStore", "open_store"]


class SweepStore:
    """A sweep's Zarr store (see the module docstring).

    Use :meth:`create`, :meth:`open` or :func:`open_store`; do not call the constructor.

    Attributes
    ----------
    path : Path
        The store directory.
    spec : SweepSpec
        The spec the store was created for.
    """

    def __init__(self, path: Path, spec: SweepSpec) -> None:
        self.path = Path(path)
        self.spec = spec
        self._group = zarr.open_group(str(self.path), mode="r+")
        self._lock_fd: int | None = None
        self._rebuilt: list[Repair] = []  # root metadata rebuilt by open_store (reported by repair)

    # ---------------------------------------------------------------------------------------
    @classmethod
    def create(cls, path: str | os.PathLike, spec: SweepSpec, *, hold_lock: bool = False) -> SweepStore:
        """Create a new store for ``spec`` at ``path`` (which must not exist).

        Parameters
        ----------
        path : str or PathLike
            Store directory to create.
        spec : SweepSpec
            The sweep.
        hold_lock : bool, optional
            Keep the writer lock taken when the store's first byte was written, for the next
            :meth:`lock` of the returned store (what a sweep does, so no other process can
            lock the new store first). By default it is released on return.

        Returns
        -------
        SweepStore
            The new store, with every input written and every chunk pending.

        Raises
        ------
        ConfigError
            If ``path`` exists.
        """
        dest = Path(path)
        if dest.exists():
            raise ConfigError(
                f"store {str(dest)!r} already exists; pass --resume to continue the sweep stored there, "
                f"or choose a new --store path."
            )
        make_dirs_durable(dest.parent)
        tmp, fd = make_locked_creation_dir(dest)  # locked from its first byte
        try:
            initialise_store(tmp, spec)
            fsync_tree(tmp)
            try:
                os.rename(tmp, dest)  # atomic; fails if dest appeared meanwhile
            except OSError:
                raise ConfigError(
                    f"store {str(dest)!r} was created by another sweep process while this one was "
                    f"creating it; run again with --resume once that process is done, or choose a new "
                    f"--store path."
                ) from None
            fsync_path(dest.parent if str(dest.parent) else ".")
        except BaseException:
            os.close(fd)
            raise
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
        store = cls(dest, spec)
        if hold_lock:
            store._lock_fd = fd  # the creation lock is the store's writer lock (same inode)
        else:
            os.close(fd)
        return store

    @classmethod
    def open(cls, path: str | os.PathLike, spec: SweepSpec | None = None) -> SweepStore:
        """Open an existing store, checking that it was written for ``spec``.

        Parameters
        ----------
        path : str or PathLike
            Store directory.
        spec : SweepSpec, optional
            The spec to resume; it must have the stored spec hash (a spec file that states no
            chunk size takes the store's). ``None`` uses the stored spec.

        Returns
        -------
        SweepStore
            The store.

        Raises
        ------
        ConfigError
            If ``path`` is not a microbeam sweep store.
        StoreMismatchError
            If ``spec`` differs from the stored spec.
        """
        p = Path(path)
        attrs = read_store_attrs(p)
        stored = json.loads(attrs["spec_json"])
        spec = (spec_from_canonical(stored, source=str(p), text=attrs.get("spec_text", "")) if spec is None
                else with_stored_chunk_size(spec, stored))  # the chunk size of a store is its own
        if spec.hash != attrs["spec_hash"]:
            diff = spec_diff(stored, spec.to_dict())
            raise StoreMismatchError(
                f"store {str(p)!r} holds the sweep with spec hash {attrs['spec_hash'][:12]} but the "
                f"given spec has hash {spec.hash[:12]} (they differ in {', '.join(diff) or 'formatting'}); "
                f"resume with the spec the store was created with, or choose a new --store path."
            )
        return cls(p, spec)

    # ---------------------------------------------------------------------------------------
    @property
    def attrs(self) -> dict[str, Any]:
        """The group attributes."""
        return dict(self._group.attrs)

    def variable(self, name: str) -> Any:
        """The stored zarr array ``name`` (a slice of it reads only the chunks it needs).

        Parameters
        ----------
        name : str
            A variable of the store, e.g. ``"status"``."""
        return self._group[name]

    def chunk_commits(self) -> np.ndarray:
        """``(n_chunks,)`` commit record: 0 for a pending chunk, 1 for a committed one."""
        return np.asarray(self._group["chunk_commits"][:])

    def done_chunks(self) -> np.ndarray:
        """``(n_chunks,)`` boolean mask of the committed chunks."""
        return self.chunk_commits() == 1  # any other value is not a commit (repair rechecks it)

    def pending_chunks(self) -> list[int]:
        """Indices of the chunks not committed yet, ascending."""
        return [int(i) for i in np.flatnonzero(~self.done_chunks())]

    @property
    def complete(self) -> bool:
        """Whether every chunk is committed."""
        return bool(np.all(self.done_chunks()))

    def write_chunk(self, result: ChunkResult) -> None:
        """Write one chunk's outputs and commit it (the commit is one atomic rename).

        Parameters
        ----------
        result : ChunkResult
            Outputs of :func:`~microbeam.sweep.evaluate.evaluate_chunk`.

        Raises
        ------
        StoreMismatchError
            If the result does not fit the store (wrong chunk bounds or variables).
        """
        i = result.chunk
        start, stop = self.spec.chunk_bounds(i)
        expected = set(output_variables(self.spec))
        if (result.start, result.stop) != (start, stop) or set(result.outputs) != expected:
            raise StoreMismatchError(
                f"chunk result {i} covers samples [{result.start}, {result.stop}) with variables "
                f"{sorted(result.outputs)}, but the store expects [{start}, {stop}) with "
                f"{sorted(expected)}; evaluate it with the store's spec."
            )
        if int(self._group["chunk_commits"][i]) > 0:
            raise StoreMismatchError(
                f"chunk {i} of store {str(self.path)!r} is already committed; a committed chunk is "
                f"never rewritten (resume computes only pending chunks)."
            )
        names = list(output_variables(self.spec))
        for name in names:
            self._group[name][start:stop] = result.outputs[name]
        self._group["chunk_seconds"][i] = result.seconds
        written = [*names, "chunk_seconds"]
        if DIGESTS in self._group:
            self._group[DIGESTS][i] = [digest(result.outputs[n], self._group[n].dtype) for n in names]
            written.append(DIGESTS)
        sync_files(chunk_files(self._group, self.path, written, i), self.path)  # data durable first
        self._group["chunk_commits"][i] = 1  # commit point
        sync_files(chunk_files(self._group, self.path, ["chunk_commits"], i), self.path)

    def repair(self) -> list[Repair]:
        """Check the store before a resume and repair what can be repaired (module docstring).

        Missing array metadata is restored from the consolidated metadata; every input and
        coordinate chunk is compared with the spec (:func:`~microbeam.sweep.store_inputs.check_inputs`:
        a damaged one is rewritten and its sweep chunk recomputed); every chunk is read back
        and compared with its commit record (exactly 1; any other byte is no commit) and digests:
        a damaged committed chunk is marked pending (so exactly that chunk is recomputed), a
        complete uncommitted chunk is re-committed. Call it while holding :meth:`lock`.

        Returns
        -------
        list of Repair
            What was found and done, one entry per chunk (or array) concerned.
        """
        repairs = self._rebuilt + restore_array_metadata(self.path, self._group)
        if repairs:
            self._group = zarr.open_group(str(self.path), mode="r+")
        inputs, recompute = check_inputs(self._group, self.spec, self.path)
        names = list(output_variables(self.spec))
        bounds = [self.spec.chunk_bounds(i) for i in range(self.spec.n_chunks)]
        found, _ = check_chunks(self._group, names, bounds)
        found = [r for r in found if r.chunk not in recompute] + [
            Repair(i, "recompute", "its inputs were damaged, so its outputs may be too") for i in recompute]
        for r in found:
            self._group["chunk_commits"][r.chunk] = 0 if r.action == "recompute" else 1
            sync_files(chunk_files(self._group, self.path, ["chunk_commits"], r.chunk), self.path)
        found = inputs + found
        if any(r.action == "recompute" for r in found) and self._group.attrs.get("complete", False):
            self._group.attrs.update({"complete": 0})
            self._sync_metadata()
        return repairs + found

    def _sync_metadata(self) -> None:
        consolidate(self.path)
        sync_files([self.path / "zarr.json"], self.path)
        self._group = zarr.open_group(str(self.path), mode="r+")

    def finalize(self) -> None:
        """Mark a complete store as complete in its attributes (and re-consolidate metadata)."""
        if not self.complete:
            return
        if not self._group.attrs.get("complete", False):
            self._group.attrs.update({"complete": 1, "completed_at": time.time()})
            self._sync_metadata()

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold an exclusive ``flock`` on the store directory (one writer at a time).

        Temporary files left by a killed writer are deleted once the lock is held.

        Raises
        ------
        ConfigError
            If another process holds it.
        """
        fd, self._lock_fd = self._lock_fd, None  # held since creation or a root rebuild (open_store)
        if fd is None:
            fd = writer_lock(self.path)
        try:
            self._remove_partials()
            yield
        finally:
            os.close(fd)

    def _remove_partials(self) -> None:
        """Delete temporary files a killed writer left (Zarr writes ``<key>.<uuid>.partial``)."""
        for f in self.path.rglob("*.partial"):
            with contextlib.suppress(OSError):
                f.unlink()

    def dataset(self) -> Any:
        """The store as an :class:`xarray.Dataset` (``xarray.open_zarr``)."""
        import xarray as xr

        return xr.open_zarr(str(self.path))


def open_store(path: str | os.PathLike, spec: SweepSpec, *, resume: bool,
               hold_lock: bool = False) -> tuple[SweepStore, bool]:
    """Create the store, or open it to resume.

    Parameters
    ----------
    path : str or PathLike
        Store directory.
    spec : SweepSpec
        The sweep.
    resume : bool
        Continue an existing store (required when ``path`` exists; without a store at
        ``path`` a new one is created).
    hold_lock : bool, optional
        A new store keeps its creation lock for its next :meth:`SweepStore.lock`
        (:meth:`SweepStore.create`), as does a resumed store whose root it rebuilt (under that lock).

    Returns
    -------
    tuple of (SweepStore, bool)
        The store and whether it was created now.

    Raises
    ------
    ConfigError
        If ``path`` exists and ``resume`` is false, or is not a sweep store.
    StoreMismatchError
        If the existing store was written for another spec.
    """
    p = Path(path)
    if p.exists():
        if not resume:
            read_store_attrs(p)  # a non-store path gets its own message
            raise ConfigError(
                f"store {str(p)!r} already exists; pass --resume to continue the sweep stored there, "
                f"or choose a new --store path."
            )
        rebuilt, fd = [], None
        if p.is_dir() and not (p / "zarr.json").exists() and looks_like_store(p):
            fd = writer_lock(p)  # the rebuild writes the store: never beside another writer
        try:
            rebuilt = [] if fd is None else [rebuild_root(p, spec)]
            st = SweepStore.open(p, spec)
        except BaseException:
            if fd is not None:
                os.close(fd)
            raise
        st._rebuilt, st._lock_fd = rebuilt, (fd if hold_lock else None)  # kept for SweepStore.lock
        if fd is not None and not hold_lock:
            os.close(fd)
        return st, False
    return SweepStore.create(p, spec, hold_lock=hold_lock), True
