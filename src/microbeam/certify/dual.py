"""Balls that carry their centre value and enclosures of their derivatives (mean-value form).

Over a box ``X`` of relative parameter changes with centre ``m`` and half-widths ``r``, a quantity
``f(delta)`` computed in plain ball arithmetic is enclosed with an overestimation proportional to
the box width (the dependency effect: every occurrence of ``delta`` varies independently). A
:class:`Dual` carries three enclosures: ``f(m)`` (a point ball: rounding only), ``f(X)`` and the
gradient ``grad f(X)`` (forward-mode differentiation in arb arithmetic). After every operation the
value is tightened by the mean-value theorem,

    f(X) is contained in f(m) + sum_i df/ddelta_i (X) [-r_i, r_i],

whose overestimation shrinks quadratically with the box (Moore, Kearfott and Cloud, *Introduction
to Interval Analysis*, SIAM 2009, sec. 6.4). Every enclosure is rigorous: the intersection of two
enclosures of the same range is one. The device-to-model assembly runs unchanged on numpy object
arrays of Duals.
"""

from __future__ import annotations

from typing import Any

import flint

__all__ = ["Dual", "variable"]


def _ball(x: Any) -> flint.arb:
    return x if isinstance(x, flint.arb) else flint.arb(x)


def _tighten(value: flint.arb, centre: flint.arb, grad: tuple, half: tuple) -> flint.arb:
    if value.rad() == 0:  # exact (a constant): nothing to tighten
        return value
    mv = centre
    for g, r in zip(grad, half, strict=True):
        mv = mv + g * flint.arb(0, r)
    if mv.rad() >= value.rad():
        return value
    try:
        return value.intersection(mv)
    except ValueError:  # disjoint enclosures cannot happen; keep the sound one if rounding says so
        return value


class Dual:
    """Centre value, box value and gradient enclosures of one quantity over a box.

    Parameters
    ----------
    value : flint.arb
        Enclosure over the box.
    grad : tuple of flint.arb
        Enclosures of the partial derivatives over the box.
    centre : flint.arb
        Enclosure at the box centre.
    half : tuple of float
        Half-widths of the box (shared by every Dual of one evaluation).
    """

    __slots__ = ("centre", "grad", "half", "value")

    def __init__(self, value: Any, grad: tuple, centre: Any, half: tuple) -> None:
        self.grad = tuple(grad)
        self.centre = _ball(centre)
        self.half = half
        self.value = _tighten(_ball(value), self.centre, self.grad, half)

    def _lift(self, other: Any) -> Dual:
        if isinstance(other, Dual):
            return other
        c = _ball(other)
        return Dual(c, tuple(flint.arb(0) for _ in self.grad), c, self.half)

    def __add__(self, other: Any) -> Dual:
        o = self._lift(other)
        return Dual(self.value + o.value, tuple(a + b for a, b in zip(self.grad, o.grad, strict=True)),
                    self.centre + o.centre, self.half)

    __radd__ = __add__

    def __neg__(self) -> Dual:
        return Dual(-self.value, tuple(-a for a in self.grad), -self.centre, self.half)

    def __sub__(self, other: Any) -> Dual:
        return self + (-self._lift(other))

    def __rsub__(self, other: Any) -> Dual:
        return self._lift(other) - self

    def __mul__(self, other: Any) -> Dual:
        if not isinstance(other, Dual):
            c = _ball(other)
            return Dual(self.value * c, tuple(a * c for a in self.grad), self.centre * c, self.half)
        grad = tuple(a * other.value + self.value * b for a, b in zip(self.grad, other.grad, strict=True))
        return Dual(self.value * other.value, grad, self.centre * other.centre, self.half)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> Dual:
        if not isinstance(other, Dual):
            c = _ball(other)
            return Dual(self.value / c, tuple(a / c for a in self.grad), self.centre / c, self.half)
        return self * other.reciprocal()

    def __rtruediv__(self, other: Any) -> Dual:
        return self.reciprocal() * other

    def reciprocal(self) -> Dual:
        """``1 / self``; ``ZeroDivisionError`` when the (tightened) value ball may hold 0."""
        if self.value.contains(0):
            raise ZeroDivisionError("division by a ball that may contain 0")
        inv = 1 / self.value
        return Dual(inv, tuple(-a * inv * inv for a in self.grad), 1 / self.centre, self.half)

    def __pow__(self, k: Any) -> Dual:
        if isinstance(k, int) and k >= 0:
            out = self._lift(1.0)
            for _ in range(k):
                out = out * self
            return out
        if isinstance(k, int):
            return (self ** (-k)).reciprocal()
        return (self.log() * k).exp()

    def sqrt(self) -> Dual:
        """Square root (``numpy.sqrt`` of an object array calls it)."""
        r = self.value.sqrt()
        return Dual(r, tuple(a / (2 * r) for a in self.grad), self.centre.sqrt(), self.half)

    def log(self) -> Dual:
        """Natural logarithm."""
        return Dual(self.value.log(), tuple(a / self.value for a in self.grad), self.centre.log(), self.half)

    def exp(self) -> Dual:
        """Exponential."""
        e = self.value.exp()
        return Dual(e, tuple(a * e for a in self.grad), self.centre.exp(), self.half)

    def __abs__(self) -> Dual:
        if self.value > 0:
            return self
        if self.value < 0:
            return -self
        # |f| is Lipschitz with the bound |f'|: a symmetric slope ball keeps the mean-value form sound
        return Dual(abs(self.value), tuple(flint.arb(0, abs(a).upper()) for a in self.grad),
                    abs(self.centre), self.half)

    def __float__(self) -> float:
        return float(self.centre.mid())

    def mid(self) -> flint.arb:
        """Midpoint of the centre ball."""
        return self.centre.mid()

    def is_finite(self) -> bool:
        """Whether every enclosure is finite."""
        return self.value.is_finite() and self.centre.is_finite() and all(a.is_finite() for a in self.grad)

    def __lt__(self, other: Any) -> bool:
        return self.value < self._lift(other).value

    def __gt__(self, other: Any) -> bool:
        return self.value > self._lift(other).value

    def __le__(self, other: Any) -> bool:
        return self.value <= self._lift(other).value

    def __ge__(self, other: Any) -> bool:
        return self.value >= self._lift(other).value

    def __repr__(self) -> str:
        return f"Dual({self.value}, grad={list(self.grad)}, centre={self.centre})"


def variable(p0: float, index: int, centre: tuple, half: tuple) -> Dual:
    """The parameter ``p0 (1 + delta_index)`` over the box, as a Dual.

    Parameters
    ----------
    p0 : float
        Nominal value (SI).
    index : int
        Which box coordinate.
    centre, half : tuple of float
        Box centre and half-widths [-].

    Returns
    -------
    Dual
        Its value, gradient ``p0 e_index`` and centre value.
    """
    b = flint.arb(p0)
    m, r = centre[index], half[index]
    grad = tuple(b if j == index else flint.arb(0) for j in range(len(centre)))
    return Dual(b * (1 + flint.arb(m, r)), grad, b * (1 + flint.arb(m)), tuple(half))
