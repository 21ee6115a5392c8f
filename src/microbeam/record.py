"""Results as records: one serialisation and one display, read from dataclass field metadata.

A result class inherits :class:`Record` and declares each field with :func:`quantity`: its
unit and meaning live in the field's metadata, not in a key name. Then

* :meth:`Record.to_dict` (the one serialiser, :func:`to_record`) writes every field under its
  key (the field name unless the metadata says ``key``), a :class:`~microbeam.integrate.Status`
  as its label, arrays and tuples as lists, nested results through their own ``to_dict``;
  fields declared with ``serialise=False`` (datasets, large arrays) are left out;
* :meth:`Record.field_info` gives ``{key: (unit, meaning)}``, which the one HTML renderer
  (:func:`microbeam.display.to_html`, Jupyter's ``_repr_html_``) shows beside each value;
* ``repr()`` is one short line (:func:`short_repr`): arrays and datasets by their shapes, so a
  result holding matrices or a simulation prints in a line, not in kilobytes.

A result whose JSON shape is a view computed from its fields (keys merged from nested results,
derived counts) keeps its own ``to_dict`` and still gets the short ``repr`` and the table.
Labels of files are made only here, at the boundary (``status.outcome``).
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any

import numpy as np

from microbeam.display import HtmlRepr
from microbeam.integrate.status import Status

__all__ = ["Record", "field_info", "jsonable", "quantity", "short_repr", "to_record"]

_SHORT = 6  # sequences longer than this print as their length
_NESTED = 200  # a nested record whose line is longer prints as Name(...)


def quantity(unit: str = "", meaning: str = "", *, key: str | None = None, serialise: bool = True,
             **field_options: Any) -> Any:
    """A dataclass field carrying its unit and meaning (``dataclasses.field`` with metadata).

    Parameters
    ----------
    unit : str
        SI unit of the value (``"1"`` dimensionless, ``"count"``, ``""`` none).
    meaning : str
        What the value is, with the paper's equation where there is one.
    key : str, optional
        Key of the value in :meth:`Record.to_dict` (default: the field name); a file format
        that predates the record keeps its key this way.
    serialise : bool
        False leaves the field out of :meth:`Record.to_dict` (datasets, raw arrays).
    **field_options
        Passed to :func:`dataclasses.field` (``default``, ``repr``, ...).

    Returns
    -------
    dataclasses.Field
        The field.
    """
    meta = {"unit": unit, "meaning": meaning, "key": key, "serialise": serialise}
    return dataclasses.field(metadata=meta, **field_options)


def jsonable(value: Any) -> Any:
    """``value`` as JSON-friendly Python: labels, lists, floats; nested results by their ``to_dict``.

    Parameters
    ----------
    value : object
        A field value.

    Returns
    -------
    object
        ``None``, bool, int, float, complex, str, list or dict.
    """
    if isinstance(value, Status):
        return value.outcome
    if isinstance(value, enum.Enum):
        return value.value
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    return value


def _key(f: dataclasses.Field) -> str:
    return f.metadata.get("key") or f.name


def to_record(obj: Any) -> dict:
    """The JSON-friendly dict of a dataclass result, from its fields' metadata (module docstring).

    Parameters
    ----------
    obj : dataclass instance
        The result.

    Returns
    -------
    dict
        ``{key: value}`` of every serialised field, in field order.
    """
    return {_key(f): jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)
            if f.metadata.get("serialise", True)}


def field_info(obj: Any) -> dict[str, tuple[str, str]]:
    """``{key: (unit, meaning)}`` of the fields declared with :func:`quantity`.

    Parameters
    ----------
    obj : dataclass instance or class
        The result (or its class).

    Returns
    -------
    dict
        Unit and meaning of each declared field, by its key.
    """
    return {_key(f): (f.metadata["unit"], f.metadata["meaning"]) for f in dataclasses.fields(obj)
            if "unit" in f.metadata}


def _summary(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"array(shape={value.shape}, dtype={value.dtype})"
    if hasattr(value, "data_vars") and hasattr(value, "sizes"):  # an xarray.Dataset
        return f"Dataset({', '.join(f'{k}: {v}' for k, v in value.sizes.items())})"
    if isinstance(value, Status):
        return f"Status.{value.name}"
    if isinstance(value, float | np.floating):
        return f"{float(value):.6g}"
    if isinstance(value, list | tuple) and len(value) > _SHORT:
        return f"<{len(value)} items>"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        inner = short_repr(value) if isinstance(value, Record) else ""
        return inner if 0 < len(inner) <= _NESTED else f"{type(value).__name__}(...)"
    return repr(value)


def short_repr(obj: Any) -> str:
    """One line naming the class and its fields; arrays and datasets by their shapes.

    Parameters
    ----------
    obj : dataclass instance
        The result.

    Returns
    -------
    str
        ``Name(field=value, ...)`` over the fields shown by ``repr`` (``repr=False`` ones skipped).
    """
    parts = ", ".join(f"{f.name}={_summary(getattr(obj, f.name))}" for f in dataclasses.fields(obj) if f.repr)
    return f"{type(obj).__name__}({parts})"


class Record(HtmlRepr):
    """Mixin of a dataclass result: :func:`to_record`, :func:`field_info`, a short ``repr``.

    Declare the dataclass with ``repr=False`` so that the short ``repr`` is kept (the
    decorator would otherwise write the long one).
    """

    def to_dict(self) -> dict:
        """JSON-friendly dict from the fields' metadata (:func:`to_record`)."""
        return to_record(self)

    def field_info(self) -> dict[str, tuple[str, str]]:
        """``{key: (unit, meaning)}`` of the declared fields (:func:`field_info`)."""
        return field_info(self)

    def __repr__(self) -> str:
        return short_repr(self)
