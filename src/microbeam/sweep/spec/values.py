"""Checks of single values in a sweep spec (:mod:`microbeam.sweep.spec.reader`).

The parse-time error :class:`SpecError` and the readers of one number,
quantity, integer or table that the spec parser and the dimension parser share.
A :class:`SpecError` carries the message without the source; the public entry
points (:func:`~microbeam.sweep.spec.reader.spec_from_dict`) re-raise it as a
:class:`~microbeam.errors.ConfigError` with the source prefixed.
"""

from __future__ import annotations

import math
from typing import Any

from microbeam.errors import ConfigError, MicrobeamError

__all__ = ["SpecError", "check_table", "fail", "read_integer", "read_quantity"]


class SpecError(ConfigError):
    """A ConfigError raised while parsing (re-raised with the source prefixed)."""


def fail(msg: str) -> None:
    """Refuse the spec.

    Parameters
    ----------
    msg : str
        The message: key, value, rule and fix (without the source).

    Raises
    ------
    SpecError
        Always.
    """
    raise SpecError(msg)


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def read_quantity(key: str, raw: Any, unit: str | None) -> float:
    """A finite float from a number, or (when ``unit``) a quantity string such as '1e-7 m'.

    Parameters
    ----------
    key : str
        Dotted key, used in messages.
    raw : Any
        The value as read from the TOML.
    unit : str or None
        SI unit a quantity string is converted to; None accepts numbers only.

    Returns
    -------
    float
        The value in SI units.

    Raises
    ------
    SpecError
        Not a number (or quantity string), wrong dimension or not finite.
    """
    if _is_number(raw):
        value = float(raw)
    elif isinstance(raw, str) and unit is not None:
        from microbeam.model.scenario import parse_quantity

        try:
            value = parse_quantity(raw, unit, key=key)
        except MicrobeamError as exc:
            raise SpecError(str(exc)) from None
    else:
        what = f"a number or a quantity string such as '1 {unit}'" if unit else "a number"
        fail(f"{key} = {raw!r} is a {type(raw).__name__}; give {what}.")
    if not math.isfinite(value):
        fail(f"{key} = {raw!r} is not finite; give a finite value.")
    return value


def read_integer(key: str, raw: Any, lo: int, hi: int, hint: str) -> int:
    """An integer in ``[lo, hi]`` (booleans are refused).

    Parameters
    ----------
    key : str
        Dotted key named in the message.
    raw : Any
        The TOML value (an integer is expected).
    lo, hi : int
        Inclusive bounds.
    hint : str
        The fix, appended to the message.

    Returns
    -------
    int
        The value.

    Raises
    ------
    SpecError
        Not an integer, or outside ``[lo, hi]``.
    """
    if isinstance(raw, bool) or not isinstance(raw, int):
        fail(f"{key} = {raw!r} must be an integer in [{lo}, {hi}]; {hint}.")
    if not lo <= raw <= hi:
        fail(f"{key} = {raw!r} is outside [{lo}, {hi}]; {hint}.")
    return int(raw)


def check_table(key: str, table: Any, allowed: tuple[str, ...]) -> dict[str, Any]:
    """Check that ``table`` is a table whose keys are all in ``allowed``.

    Parameters
    ----------
    key : str
        Section or dotted key of the table, used in messages.
    table : Any
        The value as read from the TOML.
    allowed : tuple of str
        The valid keys.

    Returns
    -------
    dict of str to Any
        ``table`` itself.

    Raises
    ------
    SpecError
        Not a table, or an unknown key.
    """
    if not isinstance(table, dict):
        fail(f"[{key}] must be a table, got {table!r}; write it as a [{key}] section.")
    unknown = [k for k in table if k not in allowed]
    if unknown:
        fail(
            f"unknown key {key}.{unknown[0]} = {table[unknown[0]]!r}; valid keys of [{key}] are "
            f"{', '.join(allowed)}."
        )
    return table
