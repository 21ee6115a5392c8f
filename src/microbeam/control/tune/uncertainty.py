"""Uncertainty sets of the gain tuning: boxes of relative parameter changes (eq. 28; docs/tuning.md).

A set is a box ``{delta : lo_i <= delta_i <= hi_i}`` of relative changes ``p_i = p0_i (1 + delta_i)``
of device parameters (:data:`microbeam.model.params.PARAMETER_NAMES`), written on the command line as
``length=-0.1:0.1,youngs_modulus=-0.05:0.05`` (``name=W`` is short for ``name=-W:W``). The set of
scale ``r`` is the box ``r [lo, hi]`` (the size objective of :func:`microbeam.control.tune.search.tune`
grows it); :meth:`UncertaintySet.gauge` is the smallest ``r`` whose set holds a point. The points
evaluated are its vertices, tensor grids, and the shells of :meth:`UncertaintySet.shells`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from microbeam.errors import ParameterError
from microbeam.model.params import PARAMETER_NAMES
from microbeam.ranges import Range

__all__ = ["UncertaintySet", "parse_uncertainty"]

#: Largest number of points of one grid (the per-axis count is lowered to stay below it).
MAX_GRID_POINTS = 20000


@dataclass(frozen=True, eq=False)
class UncertaintySet:
    """A box of relative parameter changes (see the module docstring).

    Parameters
    ----------
    names : tuple of str
        Parameters (:data:`microbeam.model.params.PARAMETER_NAMES`), distinct.
    lo, hi : tuple of float
        Bounds of each relative change [-], ``-1 < lo_i <= 0 <= hi_i``, ``lo_i < hi_i``.
    """

    names: tuple[str, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def __post_init__(self) -> None:
        names = tuple(self.names)
        if not names:
            raise ParameterError(
                "The uncertainty set is empty; give at least one parameter, e.g. "
                "--uncertainty length=-0.1:0.1."
            )
        if len(self.lo) != len(names) or len(self.hi) != len(names):
            raise ParameterError(
                f"The uncertainty set has {len(names)} names but {len(self.lo)} lower and {len(self.hi)} "
                f"upper bounds; give one range per parameter."
            )
        for name in names:
            if name not in PARAMETER_NAMES:
                raise ParameterError(
                    f"Unknown uncertain parameter {name!r}; valid names are {', '.join(PARAMETER_NAMES)}."
                )
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ParameterError(f"Parameter {dup[0]!r} is given twice in the uncertainty set; give it once.")
        lo, hi = [], []
        for name, a, b in zip(names, self.lo, self.hi, strict=True):
            a, b = float(a), float(b)
            if not (math.isfinite(a) and math.isfinite(b) and -1.0 < a <= 0.0 <= b and a < b):
                raise ParameterError(
                    f"The range of {name} = {a:g}:{b:g} must satisfy -1 < LO <= 0 <= HI with LO < HI "
                    f"(relative changes, p = p0 (1 + delta) > 0); e.g. {name}=-0.1:0.1."
                )
            lo.append(a)
            hi.append(b)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lo", tuple(lo))
        object.__setattr__(self, "hi", tuple(hi))

    @property
    def ranges(self) -> tuple[Range, ...]:
        """The box as one :class:`~microbeam.ranges.Range` of relative change per parameter."""
        return tuple(Range(a, b) for a, b in zip(self.lo, self.hi, strict=True))

    @property
    def dimension(self) -> int:
        """Number of uncertain parameters d."""
        return len(self.names)

    def scaled(self, scale: float) -> UncertaintySet:
        """The set ``scale [lo, hi]`` (same parameters).

        Parameters
        ----------
        scale : float
            Factor r > 0 [-].

        Returns
        -------
        UncertaintySet
            The scaled box.
        """
        r = float(scale)
        if not (math.isfinite(r) and r > 0):
            raise ParameterError(f"scale = {scale!r} must be a finite number > 0.")
        return UncertaintySet(self.names, tuple(r * a for a in self.lo), tuple(r * b for b in self.hi))

    def max_scale(self) -> float:
        """Largest scale r that keeps every relative change above -1 (with a 2 % reserve)."""
        return min((0.98 / -a for a in self.lo if a < 0), default=math.inf)

    def vertices(self) -> np.ndarray:
        """The ``2^d`` corners, shape ``(2^d, d)`` [-]."""
        return np.array(list(itertools.product(*zip(self.lo, self.hi, strict=True))), dtype=float)

    def grid(self, n_per_axis: int) -> np.ndarray:
        """A tensor grid of ``n`` points per axis (vertices and the nominal point included).

        The per-axis count is lowered so that the grid has at most
        :data:`MAX_GRID_POINTS` points; the nominal point ``delta = 0`` is appended when the
        grid misses it.

        Parameters
        ----------
        n_per_axis : int
            Points per axis (>= 2).

        Returns
        -------
        numpy.ndarray
            ``(n_points, d)`` relative changes.
        """
        n = _count("n_per_axis", n_per_axis, 2)
        n = max(2, min(n, int(MAX_GRID_POINTS ** (1.0 / self.dimension))))
        axes = [np.linspace(a, b, n) for a, b in zip(self.lo, self.hi, strict=True)]
        pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=-1)
        if not np.any(np.all(pts == 0.0, axis=-1)):
            pts = np.concatenate([pts, np.zeros((1, self.dimension))])
        return pts

    def shells(self, n_shells: int, n_per_axis: int) -> tuple[np.ndarray, np.ndarray]:
        """Points on the boundaries of the nested sets of scales ``k / n_shells``, k = 0..n_shells.

        Parameters
        ----------
        n_shells : int
            Number of nested sets (>= 1).
        n_per_axis : int
            Points per axis of the boundary grid of each shell (>= 2).

        Returns
        -------
        tuple of numpy.ndarray
            ``(points (n, d), shell index (n,))``; shell 0 is the nominal point.
        """
        k = _count("n_shells", n_shells, 1)
        base = self.grid(n_per_axis)
        on_boundary = np.isclose(self.gauge(base), 1.0)
        base = base[on_boundary]
        pts = [np.zeros((1, self.dimension))] + [base * (j / k) for j in range(1, k + 1)]
        idx = [np.zeros(1, dtype=np.int64)] + [np.full(len(base), j, dtype=np.int64) for j in range(1, k + 1)]
        return np.concatenate(pts), np.concatenate(idx)

    def gauge(self, points: ArrayLike) -> np.ndarray:
        """Smallest scale r with each point in ``r [lo, hi]`` (the box's gauge function) [-].

        Parameters
        ----------
        points : array_like
            ``(..., d)`` relative changes.

        Returns
        -------
        numpy.ndarray
            ``(...)`` gauges (0 at the nominal point).
        """
        p = np.asarray(points, dtype=float)
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(p > 0, p / np.where(hi > 0, hi, np.inf), 0.0)
            down = np.where(p < 0, p / np.where(lo < 0, lo, -np.inf), 0.0)
        return np.max(np.maximum(up, down), axis=-1)

    def changes(self, points: ArrayLike) -> dict[str, np.ndarray]:
        """The mapping ``name -> relative changes`` of :meth:`microbeam.model.plant.Plant.with_changes`.

        Parameters
        ----------
        points : array_like
            ``(n, d)`` relative changes.

        Returns
        -------
        dict
            One array of length n per parameter.
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        return {name: p[:, i] for i, name in enumerate(self.names)}

    def point_dict(self, point: ArrayLike) -> dict[str, float]:
        """One point as ``{name: relative change}``.

        Parameters
        ----------
        point : array_like
            ``(d,)`` relative changes.

        Returns
        -------
        dict
            Parameter -> relative change [-].
        """
        return {name: float(v) for name, v in zip(self.names, np.asarray(point, dtype=float), strict=True)}

    def to_dict(self) -> dict:
        """JSON-friendly dict ``{name: [lo, hi]}``."""
        return {name: [a, b] for name, a, b in zip(self.names, self.lo, self.hi, strict=True)}

    def __str__(self) -> str:
        return ",".join(f"{n}={a:g}:{b:g}" for n, a, b in zip(self.names, self.lo, self.hi, strict=True))


def _count(name: str, value: int, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ParameterError(f"{name} = {value!r} must be an integer >= {minimum}.")
    return int(value)


def parse_uncertainty(spec: str | Mapping[str, tuple[float, float]]) -> UncertaintySet:
    """Parse ``"length=-0.1:0.1,youngs_modulus=-0.05:0.05"`` (or a mapping) into a set.

    Parameters
    ----------
    spec : str or mapping
        Comma-separated ``name=LO:HI`` (or ``name=W`` for ``-W:W``) items, or a mapping
        ``name -> (lo, hi)`` or ``name ->`` :class:`~microbeam.ranges.Range`.

    Returns
    -------
    UncertaintySet
        The box.

    Raises
    ------
    ParameterError
        If an item is malformed, a name unknown or given twice, or a range invalid.
    """
    if isinstance(spec, Mapping):
        items = [(k, tuple(v)) for k, v in spec.items()]
        return UncertaintySet(
            tuple(k for k, _ in items), tuple(v[0] for _, v in items), tuple(v[1] for _, v in items)
        )
    if not isinstance(spec, str) or not spec.strip():
        raise ParameterError(
            f"--uncertainty {spec!r} is empty; give NAME=LO:HI items, e.g. "
            f"length=-0.1:0.1,youngs_modulus=-0.05:0.05."
        )
    names, lo, hi = [], [], []
    for item in spec.split(","):
        name, sep, rng = item.strip().partition("=")
        parts = rng.split(":")
        try:
            if not sep or not name or len(parts) > 2:
                raise ValueError
            vals = [float(x) for x in parts]
        except ValueError:
            raise ParameterError(
                f"--uncertainty item {item.strip()!r} must be NAME=LO:HI (or NAME=W for -W:W), "
                f"e.g. length=-0.1:0.1."
            ) from None
        a, b = (-abs(vals[0]), abs(vals[0])) if len(vals) == 1 else vals
        names.append(name.strip())
        lo.append(a)
        hi.append(b)
    return UncertaintySet(tuple(names), tuple(lo), tuple(hi))
