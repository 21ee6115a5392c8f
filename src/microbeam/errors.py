"""Exception types of :mod:`microbeam`.

Every error raised on bad input names the offending value, the rule it breaks
and how to fix it. The classes subclass the closest built-in so that generic
``except ValueError`` handlers keep working.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "GainConditionError",
    "IntegrationError",
    "MicrobeamError",
    "ParameterError",
    "StoreMismatchError",
    "UnitError",
]


class MicrobeamError(Exception):
    """Base class of every exception raised by :mod:`microbeam`."""


class ParameterError(MicrobeamError, ValueError):
    """A physical parameter, gain or option has an invalid value."""


class UnitError(ParameterError):
    """A quantity has the wrong physical dimension (e.g. ``"500 kg"`` for a length)."""


class ConfigError(MicrobeamError, ValueError):
    """A scenario or sweep file is missing, unreadable or malformed."""


class GainConditionError(ParameterError):
    """Controller gains violate a stability condition of eq. (26) of the paper.

    Attributes
    ----------
    violated : list
        The :class:`~microbeam.control.stability.Condition` objects that fail.
    """

    def __init__(self, message: str, violated: list | None = None) -> None:
        super().__init__(message)
        self.violated = list(violated or [])


class IntegrationError(MicrobeamError, RuntimeError):
    """A numerical integration could not be carried out as requested."""


class StoreMismatchError(ConfigError):
    """A sweep specification does not match the store it is resumed into."""
