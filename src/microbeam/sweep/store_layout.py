"""The layout of a sweep's Zarr store: metadata, coordinates, inputs and output arrays at creation.

See :mod:`microbeam.sweep.store` for the layout and the commit protocol; this module writes
a new, empty store (every input written, every chunk pending).
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from microbeam import __version__
from microbeam.integrate.status import Status
from microbeam.sweep.outputs import output_variables, state_labels
from microbeam.sweep.spec.reader import SweepSpec

__all__ = ["READABLE_FORMATS", "STORE_FORMAT", "consolidate", "initialise_store", "input_attrs",
           "root_attributes"]

#: Version tag of the store layout (2: with ``chunk_digests``).
STORE_FORMAT = "microbeam-sweep-store/2"
#: Layouts this version reads and resumes (format 1 stores are checked without digests).
READABLE_FORMATS = ("microbeam-sweep-store/1", STORE_FORMAT)
_INPUT_BLOCK = 100_000  # samples per block when writing the inputs at creation


def consolidate(path: Path) -> None:
    """Write consolidated metadata (the Zarr-3 extension xarray reads without listing).

    Parameters
    ----------
    path : Path
        Store directory.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
        zarr.consolidate_metadata(str(path))


def input_attrs(spec: SweepSpec, name: str) -> dict[str, Any]:
    """Attributes (units, long name, role) of the input variable ``name`` of a sweep.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.
    name : str
        A dimension name.

    Returns
    -------
    dict
        ``units``, ``long_name`` and ``role = "input"``.
    """
    d = spec.dimension(name)
    if name.startswith("d_"):
        long = f"relative change of {d.parameter} (p = p0 (1 + delta)), target {d.target}"
    elif name == "q_f0":
        long = "initial first modal coordinate q_1"
    elif name == "q_theta0":
        long = "initial hub angle q_theta"
    else:
        long = f"normalised gain {name} (docs/gains.md)"
    return {"units": d.unit, "long_name": long, "role": "input"}


def root_attributes(spec: SweepSpec) -> dict[str, Any]:
    """The group attributes of a new store for ``spec`` (the root ``zarr.json``).

    Parameters
    ----------
    spec : SweepSpec
        The sweep.

    Returns
    -------
    dict
        Format, spec (hash, canonical JSON, text, source), sizes, labels, ``complete = False``.
    """
    return {
        "format": STORE_FORMAT,
        "title": "microbeam sweep",
        "microbeam_version": __version__,
        "spec_hash": spec.hash,
        "spec_json": spec.canonical_json(),
        "spec_text": spec.text,
        "spec_source": spec.source,
        "n_samples": spec.n_samples,
        "chunk_size": spec.chunk_size,
        "n_chunks": spec.n_chunks,
        "state_labels": state_labels(spec.n_modes),
        "status_codes": {str(code): label for code, label in Status.labels().items()},
        "tolerance_units": "nondimensional (time 1/omega_1, deflection h, angle h/L)",
        "created_at": time.time(),
        "complete": False,
    }


def initialise_store(path: Path, spec: SweepSpec) -> None:
    """Write metadata, coordinates and inputs of a new store into ``path``.

    Parameters
    ----------
    path : Path
        Empty directory of the new store (written in place, never re-made, so a lock held on
        it stays valid; the caller renames it).
    spec : SweepSpec
        The sweep.
    """
    n, cs, nc = spec.n_samples, spec.chunk_size, spec.n_chunks
    attrs = root_attributes(spec)
    # "w-", not "w": mode "w" deletes and re-makes the directory, a new inode that would lose the
    # creator's flock (microbeam.sweep.store_integrity.make_locked_creation_dir)
    root = zarr.open_group(str(path), mode="w-", zarr_format=3, attributes=attrs)

    def arr(
        name: str,
        dtype: str,
        fill: Any,
        dims: tuple[str, ...],
        shape: tuple[int, ...],
        chunks: tuple[int, ...],
        attributes: dict[str, Any],
        compress: bool = True,
    ) -> zarr.Array:
        kw = {} if compress else {"compressors": None}
        return root.create_array(
            name,
            shape=shape,
            chunks=chunks,
            dtype=dtype,
            fill_value=fill,
            dimension_names=list(dims),
            attributes=attributes,
            **kw,
        )

    sample = arr("sample", "int64", -1, ("sample",), (n,), (cs,), {"units": "1", "long_name": "sample index"})
    inputs = {
        d.name: arr(d.name, "float64", np.nan, ("sample",), (n,), (cs,), input_attrs(spec, d.name))
        for d in spec.dimensions
    }
    # CF "coordinates": xarray shows every input as a coordinate of every output
    coords = " ".join(d.name for d in spec.dimensions)
    for name, v in output_variables(spec).items():
        arr(
            name,
            v["dtype"],
            v["fill"],
            ("sample", *v["dims"]),
            (n, *v["shape"]),
            (cs, *v["shape"]),
            {"units": v["units"], "long_name": v["long_name"], "role": "output", "coordinates": coords},
        )
    if spec.coarse_points:
        cf = arr(
            "coarse_fraction",
            "float64",
            np.nan,
            ("coarse",),
            (spec.coarse_points,),
            (spec.coarse_points,),
            {"units": "1", "long_name": "time / t_end of the coarse states"},
        )
        cf[:] = np.linspace(0.0, 1.0, spec.coarse_points)
    starts = arr(
        "chunk_start",
        "int64",
        -1,
        ("chunk",),
        (nc,),
        (max(nc, 1),),
        {"units": "1", "long_name": "first sample of the chunk"},
    )
    starts[:] = np.arange(nc, dtype=np.int64) * cs
    arr(
        "chunk_seconds",
        "float64",
        np.nan,
        ("chunk",),
        (nc,),
        (1,),
        {"units": "s", "long_name": "compute time of the committed chunk"},
        compress=False,
    )
    arr(
        "chunk_commits",
        "int8",
        0,
        ("chunk",),
        (nc,),
        (1,),
        {"units": "1", "long_name": "completion record: 1 = chunk committed (written last, atomically)"},
        compress=False,
    )
    names = list(output_variables(spec))
    arr(
        "chunk_digests",
        "int64",
        -1,
        ("chunk", "output"),
        (nc, len(names)),
        (1, len(names)),
        {"units": "1", "long_name": "CRC-32 of each output's values in the chunk (written before the commit)",
         "variables": names},
        compress=False,
    )
    block = max(cs, (_INPUT_BLOCK // cs) * cs)
    for lo in range(0, n, block):
        hi = min(lo + block, n)
        sample[lo:hi] = np.arange(lo, hi, dtype=np.int64)
        for name, values in spec.inputs(lo, hi).items():
            inputs[name][lo:hi] = values
    consolidate(path)
