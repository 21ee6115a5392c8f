"""One dimension of a sweep spec (:mod:`microbeam.sweep.spec.reader`): its model and its parsing.

A :class:`Dimension` is one swept or fixed quantity (a gain, a relative device
change ``d_<parameter>`` or an initial condition): its grid values, its mapping
of uniform draws in random mode and its canonical form. :func:`parse_dimension`
reads one dimension from the TOML (a fixed value or a table with ``value``,
``values`` or ``min``/``max``), checking every value with a check such as
:func:`gain_check` or :func:`delta_check`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from microbeam.ranges import Range
from microbeam.sweep.spec.values import check_table, fail, read_integer, read_quantity

__all__ = [
    "TARGETS",
    "Dimension",
    "check_target",
    "delta_check",
    "gain_check",
    "no_check",
    "parse_dimension",
]

#: Targets of a relative device change: the plant only, or plant and design model.
TARGETS: tuple[str, ...] = ("plant", "both")
#: A value check ``check(key, value)``: returns None or refuses the value (:func:`fail`).
ValueCheck = Callable[[str, float], None]


@dataclass(frozen=True)
class Dimension:
    """One swept (or fixed) quantity of a sweep.

    Attributes
    ----------
    name : str
        Store variable name: a gain (``"abar2"``), a relative device change
        (``"d_length"``) or an initial condition (``"q_f0"``).
    kind : str
        ``"fixed"`` (one value), ``"values"`` (a list) or ``"range"`` (``min``, ``max``).
    values : tuple of float
        The value (fixed), the list (values) or ``(min, max)`` (range), SI units.
    num : int or None
        Points of a range in grid mode (None in random mode).
    scale : str
        ``"linear"`` or ``"log"`` spacing / sampling of a range.
    target : str or None
        For device changes: ``"plant"`` or ``"both"`` (plant and design model).
    unit : str
        Unit of the values (``"1"`` for dimensionless).
    """

    name: str
    kind: str
    values: tuple[float, ...]
    num: int | None = None
    scale: str = "linear"
    target: str | None = None
    unit: str = "1"

    @property
    def parameter(self) -> str:
        """The device parameter name of a ``d_<name>`` dimension (else the name itself)."""
        return self.name[2:] if self.name.startswith("d_") else self.name

    @property
    def range(self) -> Range | None:
        """The :class:`~microbeam.ranges.Range` of a ``"range"`` dimension (else None)."""
        if self.kind != "range":
            return None
        lo, hi = self.values
        return Range(lo, hi, self.num, self.scale)

    def grid_values(self) -> np.ndarray:
        """The values this dimension takes in grid mode."""
        r = self.range
        return r.grid() if r is not None else np.array(self.values, dtype=float)

    @property
    def varied(self) -> bool:
        """Whether the dimension takes more than one value (grid) or is sampled (random)."""
        return self.kind == "range" or len(self.values) > 1

    def from_uniform(self, u: np.ndarray) -> np.ndarray:
        """Map uniform draws to samples of this dimension (random mode).

        Parameters
        ----------
        u : numpy.ndarray
            Uniform draws in [0, 1).

        Returns
        -------
        numpy.ndarray
            Samples (SI units): uniform or log-uniform in a range, uniform among ``values``.
        """
        r = self.range
        if r is not None:
            return r.sample(u)
        vals = np.array(self.values, dtype=float)
        idx = np.minimum((u * vals.size).astype(np.int64), vals.size - 1)
        return vals[idx]

    def to_dict(self) -> dict[str, Any]:
        """Canonical JSON-friendly form (part of the spec hash)."""
        out: dict[str, Any] = {"kind": self.kind, "values": list(self.values), "unit": self.unit}
        if self.kind == "range":
            out["scale"] = self.scale
            if self.num is not None:
                out["num"] = self.num
        if self.target is not None:
            out["target"] = self.target
        return out


def check_target(key: str, target: Any) -> None:
    """Check the ``target`` of a device change (``[device]`` or one device dimension).

    Parameters
    ----------
    key : str
        ``"device"`` or ``"device.<parameter>"``; the message names ``<key>.target``.
    target : Any
        The value as read from the TOML.

    Raises
    ------
    SpecError
        If ``target`` is not ``"plant"`` or ``"both"``.
    """
    if target not in TARGETS:
        fail(
            f'{key}.target = {target!r} is not a valid target; use "plant" (change the '
            f'simulated plant only) or "both" (plant and design model).'
        )


def gain_check(name: str) -> ValueCheck:
    """The value check of a gain (``omegabar`` must be >= 0; the others take any value).

    Parameters
    ----------
    name : str
        The gain, one of :data:`~microbeam.sweep.spec.reader.GAIN_NAMES`.

    Returns
    -------
    callable
        ``check(key, value)``, raising :class:`~microbeam.sweep.spec.values.SpecError`.
    """

    def check(key: str, v: float) -> None:
        if name == "omegabar" and v < 0:
            fail(
                f"{key} = {v!r} must be >= 0: eq. (14) needs omega >= 0 (0 switches damping "
                f"injection off); give a non-negative omegabar."
            )

    return check


def delta_check(key: str, v: float) -> None:
    """Check a relative device change ``delta`` of ``p = p0 (1 + delta)``: it must be > -1.

    Parameters
    ----------
    key : str
        Dotted key, used in messages.
    v : float
        The value.

    Raises
    ------
    SpecError
        If ``v <= -1`` (the parameter would not stay positive).
    """
    if v <= -1.0:
        fail(
            f"{key} = {v!r} is a relative change p = p0 (1 + delta) and must be > -1 so the "
            f"parameter stays positive; give a value > -1 (e.g. -0.1 for 10 % less)."
        )


def no_check(key: str, v: float) -> None:
    """Accept any (finite) value.

    Parameters
    ----------
    key : str
        Dotted key (unused).
    v : float
        The value (unused).
    """
    return None


def parse_dimension(
    key: str,
    raw: Any,
    *,
    unit: str | None = None,
    design: str,
    device: bool = False,
    default_target: str = "plant",
    check: ValueCheck = no_check,
) -> Dimension:
    """Parse one dimension (fixed value or table), validating every value with ``check``.

    Parameters
    ----------
    key : str
        Dotted key such as ``"gains.abar2"``; its last part names the dimension.
    raw : Any
        The value as read from the TOML: a number, a quantity string or a table.
    unit : str or None, optional
        SI unit of quantity strings; None (the default) accepts numbers only.
    design : str
        ``"grid"`` (a range needs ``num``) or ``"random"`` (a range has no ``num``).
    device : bool, optional
        Whether this is a relative device change (store name ``d_<name>``, a ``target``).
    default_target : str, optional
        Target of a device change without its own ``target``.
    check : callable, optional
        ``check(key, value)`` applied to every value (default: :func:`no_check`).

    Returns
    -------
    Dimension
        The parsed dimension (a one-entry ``values`` list gives a fixed dimension).

    Raises
    ------
    SpecError
        Unknown key, invalid form or invalid value (the message names key, value, rule and fix).
    """
    name = key.split(".")[-1]
    store_name = f"d_{name}" if device else name
    store_unit = unit or "1"
    target = default_target if device else None
    if not isinstance(raw, dict):
        v = read_quantity(key, raw, unit)
        check(key, v)
        return Dimension(store_name, "fixed", (v,), target=target, unit=store_unit)
    allowed = ("value", "values", "min", "max", "num", "scale") + (("target",) if device else ())
    check_table(key, raw, allowed)
    if device and "target" in raw:
        target = raw["target"]
        check_target(key, target)
    forms = [f for f in ("value", "values", "min") if f in raw]
    if "max" in raw and "min" not in raw:
        forms.append("max")
    if len(forms) != 1:
        fail(
            f"{key} = {raw!r} must have exactly one of 'value', 'values' or 'min'/'max'; "
            f"found {forms or 'none'}."
        )
    form = forms[0]
    extra = [k for k in ("num", "scale") if k in raw]
    if form in ("value", "values") and extra:
        fail(f"{key}.{extra[0]} = {raw[extra[0]]!r} only applies to a 'min'/'max' range; remove it.")
    if form == "value":
        v = read_quantity(f"{key}.value", raw["value"], unit)
        check(f"{key}.value", v)
        return Dimension(store_name, "fixed", (v,), target=target, unit=store_unit)
    if form == "values":
        vals = raw["values"]
        if not isinstance(vals, list) or not vals:
            fail(f"{key}.values = {vals!r} must be a non-empty list of values, e.g. [1.0, 2.0].")
        parsed = []
        for i, item in enumerate(vals):
            v = read_quantity(f"{key}.values[{i}]", item, unit)
            check(f"{key}.values[{i}]", v)
            parsed.append(v)
        if len(parsed) == 1:
            return Dimension(store_name, "fixed", (parsed[0],), target=target, unit=store_unit)
        return Dimension(store_name, "values", tuple(parsed), target=target, unit=store_unit)
    if "max" not in raw or "min" not in raw:
        fail(f"{key} = {raw!r} gives a range without {'max' if 'min' in raw else 'min'}; give both.")
    lo = read_quantity(f"{key}.min", raw["min"], unit)
    hi = read_quantity(f"{key}.max", raw["max"], unit)
    check(f"{key}.min", lo)
    check(f"{key}.max", hi)
    if not lo < hi:
        fail(
            f"{key}.min = {lo!r} must be < {key}.max = {hi!r}; for one value write "
            f"{name} = {lo!r} instead of a range."
        )
    scale = raw.get("scale", "linear")
    if scale not in ("linear", "log"):
        fail(f'{key}.scale = {scale!r} is not a valid scale; use "linear" or "log".')
    if scale == "log" and lo <= 0:
        fail(f'{key}.min = {lo!r} must be > 0 for scale = "log"; use a positive min or scale = "linear".')
    num = raw.get("num")
    if design == "grid":
        if num is None:
            fail(f"{key} = {raw!r} is a range in a grid sweep but has no 'num'; add num = <points >= 2>.")
        num = read_integer(f"{key}.num", num, 2, 10**7, "give the number of grid points (>= 2)")
    elif num is not None:
        fail(
            f"{key}.num = {num!r} is not used by a random sweep (ranges are sampled uniformly); "
            f'remove it, or set sweep.design = "grid".'
        )
    return Dimension(store_name, "range", (lo, hi), num=num, scale=scale, target=target, unit=store_unit)
