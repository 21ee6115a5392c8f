"""One range type: an interval ``[lo, hi]``, optionally with a point count and a spacing.

The package spells a range four ways at its edges -- ``name=LO:HI`` (tuning's uncertainty box),
``--range LO HI`` (robustness), ``{min, max, num}`` (a sweep dimension), ``LO HI N`` -- and every
one of them becomes a :class:`Range`: a frozen value that knows its grid (:meth:`Range.grid`),
how to map uniform draws onto itself (:meth:`Range.sample`) and unpacks as ``lo, hi``. The rules
a caller puts on its ends (relative changes above -1, a range around zero) stay with the caller,
which checks them with its own message first.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from microbeam.errors import ParameterError

__all__ = ["SCALES", "Range"]

#: Spacings of a range's grid and of its samples.
SCALES: tuple[str, ...] = ("linear", "log")


@dataclass(frozen=True)
class Range:
    """An interval ``lo <= x <= hi`` (validated at construction).

    Parameters
    ----------
    lo, hi : float
        Finite ends, ``lo <= hi`` (equal ends: a single value).
    num : int, optional
        Points of the grid (``>= 1``); None: an interval to search or sample.
    scale : str
        ``"linear"`` or ``"log"`` (log needs ``lo > 0``).
    """

    lo: float
    hi: float
    num: int | None = None
    scale: str = "linear"

    def __post_init__(self) -> None:
        try:
            lo, hi = float(self.lo), float(self.hi)
        except (TypeError, ValueError):
            raise ParameterError(
                f"A range needs two numbers (lo, hi); got ({self.lo!r}, {self.hi!r}), e.g. Range(-0.1, 0.1)."
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ParameterError(f"The range ({lo:g}, {hi:g}) must have finite ends with lo <= hi.")
        n = self.num
        if n is not None and (isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1):
            raise ParameterError(f"The range's num = {n!r} must be an integer >= 1 (or None).")
        if self.scale not in SCALES:
            raise ParameterError(f"Unknown range scale {self.scale!r}; use one of {', '.join(SCALES)}.")
        if self.scale == "log" and lo <= 0:
            raise ParameterError(f"A log range needs lo > 0; got ({lo:g}, {hi:g}).")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "num", None if n is None else int(n))

    def __iter__(self) -> Iterator[float]:
        """``lo, hi = r`` (a range unpacks as its ends)."""
        return iter((self.lo, self.hi))

    @classmethod
    def parse(cls, text: str, *, scale: str = "linear") -> Range:
        """A range from its text spelling: ``"LO:HI"`` or ``"LO:HI:N"`` (also ``"LO HI [N]"``).

        Parameters
        ----------
        text : str
            The spelling.
        scale : str
            Spacing of the range.

        Returns
        -------
        Range
            The range.
        """
        parts = str(text).replace(":", " ").split()
        try:
            if len(parts) == 2:
                return cls(float(parts[0]), float(parts[1]), scale=scale)
            if len(parts) == 3 and float(parts[2]).is_integer():
                return cls(float(parts[0]), float(parts[1]), int(float(parts[2])), scale=scale)
        except ValueError:
            pass
        raise ParameterError(f"Cannot read the range {text!r}; write LO:HI or LO:HI:N, e.g. -0.1:0.1:21.")

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any]) -> Range:
        """A range from a file's table ``{min, max[, num][, scale]}`` (a sweep dimension).

        Parameters
        ----------
        table : mapping
            The table.

        Returns
        -------
        Range
            The range.
        """
        missing = [k for k in ("min", "max") if k not in table]
        if missing:
            raise ParameterError(
                f"The range table {dict(table)!r} lacks {', '.join(missing)}; give min and max."
            )
        return cls(table["min"], table["max"], table.get("num"), table.get("scale", "linear"))

    @property
    def width(self) -> float:
        """``hi - lo``."""
        return self.hi - self.lo

    def contains(self, x: Any) -> np.ndarray | bool:
        """Whether ``lo <= x <= hi`` (elementwise for an array).

        Parameters
        ----------
        x : float or array_like
            Values.

        Returns
        -------
        bool or numpy.ndarray
            The test.
        """
        a = np.asarray(x, dtype=float)
        inside = (a >= self.lo) & (a <= self.hi)
        return bool(inside) if inside.ndim == 0 else inside

    def grid(self, num: int | None = None) -> np.ndarray:
        """``num`` (default :attr:`num`) points from ``lo`` to ``hi``, linear or geometric.

        Parameters
        ----------
        num : int, optional
            Points; default :attr:`num`.

        Returns
        -------
        numpy.ndarray
            The grid.
        """
        n = self.num if num is None else num
        if n is None:
            raise ParameterError(
                f"The range ({self.lo:g}, {self.hi:g}) has no num; give the number of points."
            )
        if self.scale == "log":
            return np.geomspace(self.lo, self.hi, n)
        return np.linspace(self.lo, self.hi, n)

    def sample(self, u: np.ndarray) -> np.ndarray:
        """Map uniform draws ``u`` in [0, 1) onto the range (log-uniform for a log range).

        Parameters
        ----------
        u : numpy.ndarray
            Uniform draws.

        Returns
        -------
        numpy.ndarray
            Samples in ``[lo, hi)``.
        """
        if self.scale == "log":
            return np.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)

    def to_dict(self) -> dict[str, Any]:
        """``{min, max, num, scale}`` (the sweep spec's table)."""
        return {"min": self.lo, "max": self.hi, "num": self.num, "scale": self.scale}
