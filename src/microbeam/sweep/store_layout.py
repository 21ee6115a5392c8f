"""The layout of a sweep's Zarr store: metadata, coordinates, inputs and output arrays at creation.

See :mod:`microbeam.sweep.store` for the layout and the commit protocol; this module writes
a new, empty store (every input written, every chunk pending).
"""

from __future__ import annotations

import dataclasses
import json
import time
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from microbeam import __version__
from microbeam.errors import ConfigError
from microbeam.integrate.status import Status
from microbeam.io import CF_CONVENTIONS
from microbeam.sweep.outputs import output_variables, state_labels
from microbeam.sweep.spec.reader import SweepSpec

__all__ = ["READABLE_FORMATS", "STORE_FORMAT", "consolidate", "initialise_store", "input_attrs",
           "looks_like_store", "read_store_attrs", "root_attributes", "spec_diff"]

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
        "Conventions": CF_CONVENTIONS,
        "state_labels": state_labels(spec.n_modes),
        # a JSON string, not a dict: netCDF attributes are strings, numbers or arrays (to_netcdf)
        "status_codes": json.dumps({str(code): label for code, label in Status.labels().items()}),
        "tolerance_units": "nondimensional (time 1/omega_1, deflection h, angle h/L)",
        "created_at": time.time(),
        "complete": 0,  # 0/1, not a boolean: netCDF has no boolean attributes (to_netcdf)
    }


def state_units(n_modes: int) -> list[str]:
    """SI unit of each plant state, in the order of :func:`~microbeam.sweep.outputs.state_labels`.

    Parameters
    ----------
    n_modes : int
        Modes of the plant.

    Returns
    -------
    list of str
        ``m`` per modal coordinate, ``rad`` for the hub angle, then their rates.
    """
    q = ["m"] * n_modes + ["rad"]
    return q + [f"{u}/s" for u in q]


def cf_attributes(name: str, v: dict[str, Any], coords: str, n_modes: int) -> dict[str, Any]:
    """CF attributes of an output variable (units, long_name, coordinates, flags of ``status``).

    ``x_final`` and ``x_coarse`` mix units along their ``state`` axis, which CF cannot give one
    ``units`` for: their unit per state is the ``state_units`` attribute (also on the ``state``
    coordinate) and ``units`` is left out. ``status`` carries ``flag_values`` / ``flag_meanings``.

    Parameters
    ----------
    name : str
        The variable.
    v : dict
        Its entry of :func:`~microbeam.sweep.outputs.output_variables`.
    coords : str
        The CF ``coordinates`` attribute (the inputs).
    n_modes : int
        Modes of the plant.

    Returns
    -------
    dict
        The attributes.
    """
    out: dict[str, Any] = {"long_name": v["long_name"], "role": "output", "coordinates": coords}
    if "state" in v["dims"]:
        out["state_units"] = " ".join(state_units(n_modes))
    else:
        out["units"] = v["units"]
    if name == "status":
        codes = Status.labels()
        out["flag_values"] = [int(c) for c in codes]
        out["flag_meanings"] = " ".join(codes.values())
        del out["units"]
    return out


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
            cf_attributes(name, v, coords, spec.n_modes),
        )
    labels = state_labels(spec.n_modes)
    state = arr("state", "int64", -1, ("state",), (len(labels),), (len(labels),), {
        "long_name": "index of the plant state (the last axis of x_final and x_coarse)", "units": "1",
        "flag_values": list(range(len(labels))), "flag_meanings": " ".join(labels),
        "state_units": " ".join(state_units(spec.n_modes))})
    state[:] = np.arange(len(labels), dtype=np.int64)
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


def looks_like_store(path: Path) -> bool:
    """Whether ``path`` holds the arrays of a sweep store (with or without its root ``zarr.json``).

    Parameters
    ----------
    path : Path
        A directory.

    Returns
    -------
    bool
        ``chunk_commits``, ``chunk_start`` and ``sample`` array metadata exist.
    """
    return all((path / n / "zarr.json").is_file() for n in ("chunk_commits", "chunk_start", "sample"))


def read_store_attrs(p: Path) -> dict[str, Any]:
    """The root attributes of the sweep store ``p``, or a one-line :class:`ConfigError`.

    Parameters
    ----------
    p : Path
        The store directory.

    Returns
    -------
    dict
        The attributes (format, spec, ...).
    """
    meta = p / "zarr.json"
    not_store = (
        f"{str(p)!r} exists but is not a microbeam sweep store; choose a new --store path "
        f"(or remove it if it is a leftover)."
    )
    if p.is_dir() and not meta.exists() and looks_like_store(p):
        raise ConfigError(
            f"store {str(p)!r} has lost its root metadata (zarr.json); its results are intact: run the "
            f"sweep again with --resume and the spec the store was created with to rebuild it."
        )
    if not p.is_dir() or not meta.is_file():
        raise ConfigError(not_store)
    try:
        attrs = json.loads(meta.read_text(encoding="utf-8")).get("attributes", {})
    except (OSError, ValueError):
        raise ConfigError(not_store) from None
    if attrs.get("format") not in READABLE_FORMATS or "spec_hash" not in attrs or "spec_json" not in attrs:
        raise ConfigError(not_store)
    return attrs


def spec_diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys at which two canonical specs differ.

    Parameters
    ----------
    a, b : object
        Canonical specs (nested dicts).
    prefix : str, optional
        Key prefix of this level.

    Returns
    -------
    list of str
        The differing keys.
    """
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for k in sorted(set(a) | set(b)):
            out += spec_diff(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".")]


def with_stored_chunk_size(spec: SweepSpec, stored: dict[str, Any]) -> SweepSpec:
    """``spec`` with the chunk size of the store it resumes when its TOML text states none.

    The chunk size of an existing store is its own: a spec file that leaves ``[sweep] chunk_size``
    to the default resumes a store written under another default. A spec that states a chunk size,
    or has no TOML text (built in Python), is returned as it is (a differing size is a mismatch).

    Parameters
    ----------
    spec : SweepSpec
        The spec given to resume the store.
    stored : dict
        The store's canonical spec (``spec_json`` of its attributes).

    Returns
    -------
    SweepSpec
        ``spec``, or a copy with ``chunk_size`` set to the stored one.
    """
    size = stored.get("chunk_size")
    if not spec.text or not isinstance(size, int) or size == spec.chunk_size:
        return spec
    try:
        sweep = tomllib.loads(spec.text).get("sweep", {})
    except tomllib.TOMLDecodeError:
        return spec
    return spec if "chunk_size" in sweep else dataclasses.replace(spec, chunk_size=size)
