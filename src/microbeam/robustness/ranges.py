"""Ranges of relative parameter changes, as the robustness analyses search and sample them (eq. 28)."""

from __future__ import annotations

import math
from typing import Any

from microbeam.errors import ParameterError

__all__ = ["check_delta_range"]


def check_delta_range(
    delta_range: Any, *, name: str = "delta_range", around_zero: bool = True, example: str = "(-0.5, 0.5)"
) -> tuple[float, float]:
    """Validate a range ``(lo, hi)`` of relative changes.

    Parameters
    ----------
    delta_range : tuple of float or Range
        ``(lo, hi)`` (a :class:`~microbeam.ranges.Range` unpacks as its ends).
    name : str
        Name in the message (e.g. ``"--range"``).
    around_zero : bool
        Require ``lo < 0 < hi`` (a search around the nominal device); otherwise ``lo < hi``.
    example : str
        A valid value, shown in the message.

    Returns
    -------
    tuple of float
        ``(lo, hi)``.

    Raises
    ------
    ParameterError
        If the range is not two finite numbers with ``-1 < lo < (0 <) hi``.
    """
    try:
        lo, hi = (float(x) for x in delta_range)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} = {delta_range!r} must be two numbers (lo, hi), e.g. {example}."
        ) from None
    ok = -1 < lo < 0 < hi if around_zero else -1 < lo < hi
    if not (ok and math.isfinite(hi)):
        rule = "-1 < lo < 0 < hi" if around_zero else "-1 < lo < hi"
        raise ParameterError(
            f"{name} = ({lo:g}, {hi:g}) must satisfy {rule} (relative changes, p = p0 (1 + delta) > 0); "
            f"e.g. {example}."
        )
    return lo, hi
