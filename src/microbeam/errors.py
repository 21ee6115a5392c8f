"""Exception types of :mod:`microbeam`, and the checks that several readers share.

Every error raised on bad input names the offending value, the rule it breaks
and how to fix it. The classes subclass the closest built-in so that generic
``except ValueError`` handlers keep working.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

__all__ = [
    "ConfigError",
    "ConvergenceError",
    "GainConditionError",
    "IntegrationError",
    "Interrupted",
    "MicrobeamError",
    "ModelValidityWarning",
    "OutputPathError",
    "ParameterError",
    "StoreMismatchError",
    "UnitError",
    "check_field_names",
    "check_sections",
    "decode_text",
    "short_repr",
    "tidy_message",
]

#: At most this many characters of a user's input are echoed in a message (issue 24).
ECHO_LIMIT = 200


def short_repr(value: object, limit: int = ECHO_LIMIT) -> str:
    """``repr(value)``, cut to about ``limit`` characters for an error message.

    Parameters
    ----------
    value : object
        What the user wrote.
    limit : int, optional
        Characters kept.

    Returns
    -------
    str
        The repr, or its first ``limit`` characters followed by ``... (N characters)``.
    """
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


#: A negative zero as Python prints it (``-0``, ``-0.0``, ``-0.000e+00``), not part of a longer number.
_NEGATIVE_ZERO = re.compile(r"(?<![\w.])-0(?:\.0*)?(?:e[+-]?0+)?(?![\w.])")
#: A run of non-blank characters longer than :data:`ECHO_LIMIT` (echoed input).
_LONG_RUN = re.compile(rf"\S{{{ECHO_LIMIT + 1},}}")


def tidy_message(message: str, limit: int = ECHO_LIMIT) -> str:
    """One line of a message as the command line prints it (issue 24).

    Blanks (newlines included) are collapsed to single spaces, a negative zero prints as ``0``, and
    a word longer than ``limit`` characters (echoed input: a 5 MB number, a 300-character name) is
    cut to its first ``limit`` characters and ``... (N characters)``, and a line longer than ten times
    ``limit`` (many short words of input) to its first ``10 * limit``.

    Parameters
    ----------
    message : str
        The message.
    limit : int, optional
        Characters kept of one word.

    Returns
    -------
    str
        The tidy line.
    """
    line = " ".join(message.split())
    line = _NEGATIVE_ZERO.sub("0", line)
    line = _LONG_RUN.sub(lambda m: f"{m[0][:limit]}... ({len(m[0])} characters)", line)
    cap = 10 * limit  # many short words of input (a list of 100,000 items) are cut too
    return line if len(line) <= cap else f"{line[:cap]}... ({len(line)} characters)"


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
        The :class:`~microbeam.control.certificate.Condition` objects that fail.
    """

    def __init__(self, message: str, violated: list | None = None) -> None:
        super().__init__(message)
        self.violated = list(violated or [])


class IntegrationError(MicrobeamError, RuntimeError):
    """A numerical integration could not be carried out as requested."""


class ConvergenceError(MicrobeamError, RuntimeError):
    """An iterative solver (a root bracketing) did not meet its tolerance in its budget."""


class StoreMismatchError(ConfigError):
    """A sweep specification does not match the store it is resumed into."""


class OutputPathError(ConfigError):
    """An output path cannot be written (read-only directory, a directory where a file is
    expected, an unknown file suffix, ...); raised before any work starts."""


class ModelValidityWarning(UserWarning):
    """A computed result lies outside the validity of the model that computed it (for example a
    beam slope beyond :data:`microbeam.model.validity.SLOPE_LIMIT`); the result is kept, marked."""


class Interrupted(KeyboardInterrupt):
    """A long computation was interrupted (Ctrl-C), saying what it kept.

    It is a :class:`KeyboardInterrupt`, so code that handles Ctrl-C keeps working.

    Attributes
    ----------
    kept : str
        What was kept and how to go on (e.g. the committed chunks of a sweep and the
        resume command).
    """

    def __init__(self, kept: str) -> None:
        super().__init__(kept)
        self.kept = kept


def check_field_names(changes: object, valid: list[str], what: str) -> None:
    """Refuse field names that a dataclass does not have (before a ``replace``).

    Parameters
    ----------
    changes : iterable of str
        The names given.
    valid : list of str
        The dataclass' field names.
    what : str
        What the object is, for the message (``"device"``).

    Raises
    ------
    ParameterError
        If a name is not in ``valid``.
    """
    unknown = sorted(set(changes) - set(valid))
    if unknown:
        raise ParameterError(f"Unknown {what} field(s) {unknown}; valid fields are {valid}.")


def check_sections(data: dict[str, Any], valid: set[str], source: str) -> None:
    """Refuse the tables of a parsed document that its format does not have.

    Parameters
    ----------
    data : dict
        The parsed TOML document.
    valid : set of str
        The format's section names.
    source : str
        Name used in the message.

    Raises
    ------
    ConfigError
        If a table is not in ``valid``.
    """
    unknown = sorted(set(data) - set(valid))
    if unknown:
        raise ConfigError(f"{source}: unknown section(s) {unknown}; valid sections are {sorted(valid)}.")


def decode_text(text: str, what: str, loads: Callable[[str], Any], syntax_error: type[Exception],
                fmt: str, too_deep: str) -> Any:
    """Decode a document with ``loads``, turning every failure into one :class:`ConfigError` line.

    Parameters
    ----------
    text : str
        The document.
    what : str
        What it is, for the message (e.g. ``"Gains file 'g.json'"``).
    loads : callable
        The decoder (``tomllib.loads``, ``json.loads``).
    syntax_error : type
        The decoder's exception for a malformed document.
    fmt : str
        The format's name, for the message (``"TOML"``).
    too_deep : str
        The rest of the sentence after ``what`` when the nesting exceeds Python's recursion limit.

    Returns
    -------
    object
        The decoded value.

    Raises
    ------
    ConfigError
        A malformed document, nesting deeper than Python's recursion limit, an integer of more
        than 4300 digits.
    """
    try:
        return loads(text)
    except syntax_error as exc:
        raise ConfigError(f"{what} is not valid {fmt}: {exc}.") from None
    except RecursionError:
        raise ConfigError(f"{what} {too_deep}") from None
    except ValueError as exc:  # an integer beyond Python's limit of digits
        raise ConfigError(f"{what} holds a number that cannot be read ({short_repr(str(exc), 80)}); "
                          f"write numbers with at most a few dozen digits.") from None
