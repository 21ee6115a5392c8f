"""Integrity of a sweep store: durable commits, chunk digests, and the checks and repairs of a resume.

**Durability.** Zarr's local store writes each file under a temporary name and renames it,
which survives a killed process but not a power loss (the data may still be in the page
cache when the rename reaches the disk). A chunk is therefore committed in this order
(:meth:`~microbeam.sweep.store.SweepStore.write_chunk`):

1. its output files, ``chunk_seconds[i]`` and ``chunk_digests[i]`` are written;
2. every one of those files is fsynced, then every directory on their paths (the renames);
3. the commit record ``chunk_commits[i] = 1`` is written, fsynced, and its directory fsynced.

After a power loss at any moment a durable commit record implies durable, complete data
(``tests/sweep/test_sweep_durability.py`` replays the order of the fsync calls of a real run
against a model of what survives a power loss).

**Digests.** ``chunk_digests[i, k]`` is the CRC-32 of the values of output ``k`` in chunk ``i``
(as stored: C order, the array's dtype), written with the chunk. :func:`check_chunks` reads
every committed chunk back and compares: a chunk file that is empty, truncated, deleted
(zarr would silently return fill values) or altered is detected and that chunk alone is
recomputed. A chunk whose commit record is missing but whose outputs match their digests
(the record was lost after a complete write) is re-committed without recomputing.

**Leftovers.** A store is created in ``.NAME.<random>.creating`` beside its final path and
renamed when complete (:mod:`microbeam.sweep.store_locks`).
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from microbeam.io import fsync_path

__all__ = [
    "DIGESTS",
    "Repair",
    "check_chunks",
    "chunk_files",
    "digest",
    "fsync_tree",
    "restore_array_metadata",
    "sync_files",
]

#: Name of the digest array of a store (absent in stores of format 1).
DIGESTS = "chunk_digests"
_BLOCK = 200_000  # samples read at once when checking a store


@dataclass(frozen=True)
class Repair:
    """One thing a resume found and did.

    Attributes
    ----------
    chunk : int or None
        The chunk concerned (``None``: the store as a whole).
    action : str
        ``"recompute"``, ``"recommit"``, ``"restore-metadata"``, ``"remove-leftover"``,
        ``"rewrite-input"`` or ``"rebuild-root"``.
    reason : str
        What was wrong.
    """

    chunk: int | None
    action: str
    reason: str

    def line(self) -> str:
        """One sentence for the report."""
        what = {"recompute": "recomputed it", "recommit": "re-committed it without recomputing",
                "restore-metadata": "restored it from the consolidated metadata",
                "remove-leftover": "removed it", "rewrite-input": "rewrote it from the spec",
                "rebuild-root": "rebuilt it from the spec of the resume"}[self.action]
        return (f"chunk {self.chunk}: {self.reason}; {what}" if self.chunk is not None
                else f"{self.reason}; {what}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return {"chunk": self.chunk, "action": self.action, "reason": self.reason}


def digest(values: Any, dtype: Any) -> int:
    """CRC-32 of ``values`` as stored (C order, cast to ``dtype``).

    Parameters
    ----------
    values : array_like
        The values of one output in one chunk.
    dtype : numpy dtype
        The stored dtype.

    Returns
    -------
    int
        The checksum (0 to 2^32 - 1).
    """
    return zlib.crc32(np.ascontiguousarray(np.asarray(values, dtype=dtype)).tobytes())


def chunk_files(group: Any, path: Path, names: Iterable[str], chunk: int) -> list[Path]:
    """Files of sweep chunk ``chunk`` in the arrays ``names`` (chunked along their first axis).

    Parameters
    ----------
    group : zarr.Group
        The store's group.
    path : Path
        The store directory.
    names : iterable of str
        Array names.
    chunk : int
        The chunk index along the first axis.

    Returns
    -------
    list of Path
        One file per array.
    """
    out = []
    for name in names:
        arr = group[name]
        coords = (chunk, *([0] * (len(arr.shape) - 1)))
        out.append(path / name / arr.metadata.encode_chunk_key(coords))
    return out


def sync_files(files: Iterable[Path], root: Path) -> None:
    """Fsync ``files``, then every directory between them and ``root`` (deepest first).

    A file that does not exist is a chunk zarr did not store because it holds only the fill
    value; its nearest existing directory is fsynced instead (a removal is durable too).

    Parameters
    ----------
    files : iterable of Path
        Files just written (renamed into place).
    root : Path
        The store directory (fsynced last).
    """
    dirs: set[Path] = set()
    for f in files:
        if f.exists():
            fsync_path(f)
        # else: zarr stores no file for a chunk that holds only the fill value (or removed it)
        d = f.parent
        while not d.exists():
            d = d.parent
        while True:
            dirs.add(d)
            if d == root or root not in d.parents:
                break
            d = d.parent
    for d in sorted(dirs, key=lambda p: len(p.parts), reverse=True):
        fsync_path(d)


def fsync_tree(root: Path) -> None:
    """Fsync every file and directory under ``root`` (files first, directories bottom-up).

    Parameters
    ----------
    root : Path
        A directory (a store just created).
    """
    for d, _, files in os.walk(root, topdown=False):
        for f in files:
            fsync_path(Path(d) / f)
        fsync_path(d)


def restore_array_metadata(path: Path, group: Any) -> list[Repair]:
    """Rewrite a missing ``NAME/zarr.json`` from the store's consolidated metadata.

    Parameters
    ----------
    path : Path
        The store directory.
    group : zarr.Group
        The store's group (opened with its consolidated metadata).

    Returns
    -------
    list of Repair
        One per array whose metadata was restored.
    """
    from zarr.core.buffer import default_buffer_prototype

    cm = group.metadata.consolidated_metadata
    out = []
    for name, md in (cm.metadata.items() if cm is not None else ()):
        meta = path / name / "zarr.json"
        if meta.is_file():
            continue
        meta.parent.mkdir(parents=True, exist_ok=True)
        buf = md.to_buffer_dict(default_buffer_prototype())["zarr.json"]
        tmp = meta.with_suffix(".json.restoring")
        tmp.write_bytes(buf.to_bytes())
        fsync_path(tmp)
        os.replace(tmp, meta)
        sync_files([meta], path)
        out.append(Repair(None, "restore-metadata", f"the metadata of array {name!r} was missing"))
    return out


def _read(arr: Any, lo: int, hi: int) -> tuple[np.ndarray | None, str]:
    try:
        return np.asarray(arr[lo:hi]), ""
    except Exception as exc:  # a damaged chunk file: zarr/numcodecs raise many kinds
        return None, f"{type(exc).__name__}: {exc}"


def check_chunks(group: Any, names: list[str],
                 bounds: list[tuple[int, int]]) -> tuple[list[Repair], list[int]]:
    """Read every chunk back and compare it with its commit record and digests.

    Parameters
    ----------
    group : zarr.Group
        The store's group.
    names : list of str
        The output arrays, in the order of the digest columns.
    bounds : list of (int, int)
        Sample range of each chunk.

    Returns
    -------
    repairs : list of Repair
        ``recompute`` for committed chunks that are damaged (or whose commit record cannot be
        read), ``recommit`` for uncommitted chunks that are complete and match their digests.
    committed : list of int
        The chunks that are committed and intact after the repairs.
    """
    nc = len(bounds)
    commits, why = _read(group["chunk_commits"], 0, nc)
    digests = None
    if DIGESTS in group:
        digests, _ = _read(group[DIGESTS], 0, nc)
    bad: dict[int, str] = {}
    if commits is None:  # one commit file is damaged: read them one by one
        commits = np.zeros(nc, dtype=np.int8)
        for i in range(nc):
            c, why = _read(group["chunk_commits"], i, i + 1)
            if c is None:
                bad[i] = f"its commit record cannot be read ({why})"
            else:
                commits[i] = c[0]
    if DIGESTS in group and digests is None:
        digests = np.full((nc, len(names)), -1, dtype=np.int64)
        for i in range(nc):
            d, why = _read(group[DIGESTS], i, i + 1)
            if d is None:
                bad.setdefault(i, f"its digest record cannot be read ({why})")
            else:
                digests[i] = d[0]
    invalid = {i: int(commits[i]) for i in range(nc) if i not in bad and commits[i] not in (0, 1)}
    for i in invalid:  # a garbage byte is no commit: the chunk counts as committed only if rechecked
        commits[i] = 0
    candidates = [i for i in range(nc) if i not in bad and (commits[i] > 0 or (
        digests is not None and np.all(digests[i] >= 0)))]
    mismatch = _compare(group, names, bounds, candidates, digests)
    repairs, committed = [], []
    for i in range(nc):
        if i in bad:
            repairs.append(Repair(i, "recompute", bad[i]))
        elif commits[i] > 0 and i in mismatch:
            repairs.append(Repair(i, "recompute", mismatch[i]))
        elif commits[i] > 0:
            committed.append(i)
        elif i in candidates and i not in mismatch:
            lost = (f"its commit record held the invalid value {invalid[i]} (not 0 or 1)" if i in invalid
                    else "its commit record was missing")
            repairs.append(Repair(i, "recommit", f"{lost} but its outputs are complete and match their "
                                                 f"digests"))
        elif i in invalid:
            repairs.append(Repair(i, "recompute", f"its commit record held the invalid value {invalid[i]} "
                                                  f"(not 0 or 1)"))
    return repairs, committed


def _compare(group: Any, names: list[str], bounds: list[tuple[int, int]], chunks: list[int],
             digests: np.ndarray | None) -> dict[int, str]:
    """Chunk -> what is wrong with it, for the ``chunks`` whose outputs do not read back intact."""
    wrong: dict[int, str] = {}
    if not chunks:
        return wrong
    for k, name in enumerate(names):
        arr = group[name]
        todo = [i for i in chunks if i not in wrong]
        for block in _blocks(todo, bounds):
            lo, hi = bounds[block[0]][0], bounds[block[-1]][1]
            vals, _ = _read(arr, lo, hi)
            for i in block:
                a, b = bounds[i]
                if vals is None:
                    v, why_i = _read(arr, a, b)
                else:
                    v, why_i = vals[a - lo:b - lo], ""
                if v is None:
                    wrong[i] = f"{name}: its chunk file cannot be read ({why_i})"
                elif digests is not None and digests[i, k] != digest(v, arr.dtype):
                    wrong[i] = f"{name}: its values do not match the digest written with the chunk"
    return wrong


def _blocks(chunks: list[int], bounds: list[tuple[int, int]]) -> Iterator[list[int]]:
    """Runs of consecutive chunks covering at most about ``_BLOCK`` samples."""
    run: list[int] = []
    for i in chunks:
        if run and (i != run[-1] + 1 or bounds[i][1] - bounds[run[0]][0] > _BLOCK):
            yield run
            run = []
        run.append(i)
    if run:
        yield run
