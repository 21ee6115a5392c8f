"""Checks of a sweep store's inputs, coordinates and root metadata on resume (issue 24).

The inputs (``abar1`` ... ``q_theta0``), the ``sample`` coordinate, ``chunk_start`` and
``coarse_fraction`` are written once, at creation, from the spec. A resume holds the spec,
so every one of their chunks is compared with what the spec gives -- a stronger check than
a stored checksum, since it also repairs: a chunk that differs (a flipped bit, a truncated or
deleted file) is rewritten from the spec, and the outputs of that sweep chunk are recomputed
(they may have been computed from the damaged inputs).

A store whose root ``zarr.json`` (group attributes and consolidated metadata) was deleted is
rebuilt from the spec given to the resume -- but only if every input and coordinate of the
store equals the spec's, so a store is never taken over by another sweep.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import zarr

from microbeam.errors import ConfigError
from microbeam.sweep.outputs import output_variables
from microbeam.sweep.spec.reader import SweepSpec
from microbeam.sweep.store_integrity import Repair, sync_files
from microbeam.sweep.store_layout import consolidate, root_attributes

__all__ = ["check_inputs", "rebuild_root"]

_BLOCK = 200_000  # samples compared at once


def _expected(spec: SweepSpec, lo: int, hi: int) -> dict[str, np.ndarray]:
    out = dict(spec.inputs(lo, hi))
    out["sample"] = np.arange(lo, hi, dtype=np.int64)
    return out


def _read(arr: Any, lo: int, hi: int) -> np.ndarray | None:
    try:
        return np.asarray(arr[lo:hi])
    except Exception:  # a damaged chunk file: zarr/numcodecs raise many kinds
        return None


def _same(a: np.ndarray | None, b: np.ndarray) -> bool:
    return a is not None and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def _damaged_chunks(group: Any, spec: SweepSpec) -> dict[int, list[str]]:
    """Sweep chunk -> names of the per-sample inputs whose values there differ from the spec."""
    cs, n = spec.chunk_size, spec.n_samples
    bad: dict[int, list[str]] = {}
    block = max(cs, (_BLOCK // cs) * cs)
    for lo in range(0, n, block):
        hi = min(lo + block, n)
        want = _expected(spec, lo, hi)
        for name, values in want.items():
            got = _read(group[name], lo, hi) if name in group else None
            if _same(got, values):
                continue
            for a in range(lo, hi, cs):
                b = min(a + cs, hi)
                piece = _read(group[name], a, b) if name in group else None
                if not _same(piece, values[a - lo:b - lo]):
                    bad.setdefault(a // cs, []).append(name)
    return bad


def check_inputs(group: Any, spec: SweepSpec, path: Path) -> tuple[list[Repair], list[int]]:
    """Compare every input and coordinate chunk with the spec; rewrite those that differ.

    Parameters
    ----------
    group : zarr.Group
        The store's group (writable).
    spec : SweepSpec
        The spec the store was created for (its hash was checked).
    path : Path
        The store directory.

    Returns
    -------
    repairs : list of Repair
        ``rewrite-input`` per damaged sweep chunk (its outputs are recomputed), or per
        damaged ``chunk_start`` / ``coarse_fraction`` / ``state`` array.
    recompute : list of int
        The sweep chunks whose outputs must be recomputed.
    """
    repairs: list[Repair] = []
    bad = _damaged_chunks(group, spec)
    for i, names in sorted(bad.items()):
        a, b = spec.chunk_bounds(i)
        values = _expected(spec, a, b)
        for name in names:
            group[name][a:b] = values[name]
        sync_files([path / name / group[name].metadata.encode_chunk_key((i,)) for name in names], path)
        repairs.append(Repair(i, "rewrite-input", f"input(s) {', '.join(names)} differ from the spec "
                                                  f"(a damaged chunk file)"))
    fixed = {"chunk_start": np.arange(spec.n_chunks, dtype=np.int64) * spec.chunk_size}
    if spec.coarse_points:
        fixed["coarse_fraction"] = np.linspace(0.0, 1.0, spec.coarse_points)
    if "state" in group:  # stores of microbeam 0.3 and later
        fixed["state"] = np.arange(2 * (spec.n_modes + 1), dtype=np.int64)
    for name, values in fixed.items():
        if not _same(_read(group[name], 0, len(values)), values):
            group[name][:] = values
            sync_files([path / name / group[name].metadata.encode_chunk_key((0,))], path)
            repairs.append(Repair(None, "rewrite-input", f"coordinate {name!r} differed from the spec"))
    return repairs, sorted(bad)


def rebuild_root(path: Path, spec: SweepSpec) -> Repair:
    """Rebuild the missing root ``zarr.json`` of a store from the spec given to the resume.

    Parameters
    ----------
    path : Path
        The store directory (:func:`looks_like_store`).
    spec : SweepSpec
        The spec of the resume.

    Returns
    -------
    Repair
        ``rebuild-root`` for the store as a whole.

    Raises
    ------
    ConfigError
        If the store's arrays are not those of ``spec`` (other sizes, variables, or inputs).
    """
    refuse = ConfigError(
        f"store {str(path)!r} has lost its root metadata (zarr.json) and its arrays are not those of "
        f"the given spec; resume with the spec the store was created with to rebuild it."
    )
    wanted = {"sample", "chunk_start", "chunk_seconds", "chunk_commits", *output_variables(spec),
              *(d.name for d in spec.dimensions)}
    present = {p.name for p in path.iterdir() if (p / "zarr.json").is_file()}
    if not wanted <= present:
        raise refuse
    tmp = path / "zarr.json.rebuilding"
    zarr.open_group(str(tmp), mode="w-", zarr_format=3, attributes=root_attributes(spec))
    (tmp / "zarr.json").replace(path / "zarr.json")
    tmp.rmdir()
    group = zarr.open_group(str(path), mode="r+", use_consolidated=False)
    for name in ("sample", "chunk_commits", *output_variables(spec)):
        if group[name].shape[0] != (spec.n_chunks if name == "chunk_commits" else spec.n_samples):
            (path / "zarr.json").unlink()
            raise refuse
    lo, hi = 0, min(spec.n_samples, _BLOCK)
    if any(not _same(_read(group[k], lo, hi), v) for k, v in _expected(spec, lo, hi).items()):
        (path / "zarr.json").unlink()
        raise refuse
    group.attrs.update({"rebuilt": "root metadata rebuilt from the spec of a resume"})
    consolidate(path)
    sync_files([path / "zarr.json"], path)
    return Repair(None, "rebuild-root", "the store's root metadata (zarr.json) was missing")
