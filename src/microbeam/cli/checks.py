"""Checks of the command line's inputs before any work (issue 24): counts, horizons, finiteness,
output names, and the advice of outcome messages.

* :func:`count_option` / :func:`parse_count` - every count option (``--max-steps``, ``--modes``, ...)
  reads whole numbers and float literals such as ``1e6`` and refuses ``< 1`` or above int64;
* :func:`check_horizon`, :func:`check_finite` - a horizon is finite, > 0 and at least
  :data:`HORIZON_FLOOR` of the plant's first period; an initial state is finite;
* :func:`check_name_length` - no name of an output path exceeds the file system's ``NAME_MAX``;
* :func:`flag_advice` - outcome messages name only the flags of the command (:func:`command_flags`).

Each refusal is a :class:`~microbeam.errors.ParameterError` (exit status 2, one line).
"""

from __future__ import annotations

import math
import os
import re
import sys
from collections.abc import Collection
from pathlib import Path
from typing import Any

import typer

from microbeam.errors import OutputPathError, ParameterError, short_repr

__all__ = [
    "HORIZON_FLOOR",
    "MAX_COUNT",
    "check_finite",
    "check_horizon",
    "check_name_length",
    "command_flags",
    "count_option",
    "count_value",
    "flag_advice",
    "num",
    "parse_count",
]


def num(x: float) -> str:
    """``x`` with 6 significant digits for a message; a zero is ``0``, never ``-0``."""
    return f"{x + 0.0:.6g}" if x == 0 else f"{x:.6g}"


#: Largest count an option takes: 2^63 - 1, the int64 of the engines and stores.
MAX_COUNT = 2**63 - 1


def parse_count(value: str | int, minimum: int = 1) -> int:
    """A count option's value as an int: ``1000000``, ``1_000_000`` and float literals such as ``1e6``.

    Parameters
    ----------
    value : str or int
        What the user wrote (or the default).
    minimum : int, optional
        Smallest count accepted (1; 0 where 0 means "none").

    Returns
    -------
    int
        The count.

    Raises
    ------
    typer.BadParameter
        A value that is not a whole number, below ``minimum`` or above :data:`MAX_COUNT` (click
        prefixes the flag: ``Invalid value for '--max-steps': ...``).
    """
    from decimal import Decimal, InvalidOperation

    text = str(value).strip()
    example = "a whole number (float literals such as 1e6 are read too)"
    try:
        d = Decimal(text) if len(text) <= 100 else Decimal("nan")
    except InvalidOperation:
        d = Decimal("nan")
    if not d.is_finite() or d != d.to_integral_value():
        raise typer.BadParameter(f"{short_repr(text)} is not a whole number; give {example}.")
    if d > MAX_COUNT:
        raise typer.BadParameter(f"{text} is above the limit {MAX_COUNT} (2^63 - 1, the largest int64); "
                                 f"give a smaller count.")
    if d < minimum:
        raise typer.BadParameter(f"{text} must be a whole number >= {minimum}, at most {MAX_COUNT}.")
    return int(d)


def count_value(value: str | int, flag: str, minimum: int = 1) -> int:
    """:func:`parse_count` for a count inside a multi-value option (``--x LO HI N``), naming the flag.

    Parameters
    ----------
    value : str or int
        What the user wrote.
    flag : str
        The option and the value's name, for the message (e.g. ``"--x N"``).
    minimum : int, optional
        Smallest count accepted.

    Returns
    -------
    int
        The count.

    Raises
    ------
    ParameterError
        As :func:`parse_count`.
    """
    try:
        return parse_count(value, minimum)
    except typer.BadParameter as exc:
        raise ParameterError(f"{flag}: {exc.message}") from None


def count_option(flag: str, help: str, minimum: int = 1) -> Any:
    """A ``typer.Option`` for a count: read by :func:`parse_count` (``1e6`` accepted, int64 and
    ``minimum`` enforced, the flag named in the message)."""
    return typer.Option(flag, help=help, parser=lambda v: parse_count(v, minimum), metavar="INTEGER")


#: Advice of an integration outcome (``microbeam.integrate.Status.message``) that names a solver
#: parameter: ``raise bound``, ``increase max_steps``, ``loosen rtol/atol`` (with a ``to``/``if`` tail).
_ADVICE = re.compile(r"(?P<verb>raise|lower|increase|loosen) (?P<name>rtol/atol|max_steps|bound|rtol)\b"
                     r"(?P<tail> (?:to|if) (?:(?! and | or )[^,.;])*)?")


def command_flags() -> set[str]:
    """The options of the command now running (``{"--t-end", "--rtol", ...}``; empty outside one)."""
    try:  # typer >= 0.20 vendors click as typer._click (microbeam.cli imports the same)
        from typer._click.globals import get_current_context
    except ImportError:  # pragma: no cover
        from click import get_current_context

    ctx = get_current_context(silent=True)
    if ctx is None:
        return set()
    return {o for p in ctx.command.params for o in (*p.opts, *p.secondary_opts)}


def flag_advice(message: str, flags: Collection[str]) -> str:
    """An outcome message with its advice in the command's flags: ``raise bound`` becomes ``raise --bound``
    where the command has ``--bound``, and the advice is left out where it has not (``spinup`` has no
    ``--bound``, issue 24).

    Parameters
    ----------
    message : str
        The library's message (:meth:`microbeam.integrate.Status.message`).
    flags : collection of str
        The options of the command (``{"--t-end", "--rtol", ...}``).

    Returns
    -------
    str
        The message, naming only flags of ``flags``.
    """
    def sub(m: re.Match) -> str:
        have = [f for f in ("--" + n.replace("_", "-") for n in m["name"].split("/")) if f in flags]
        return f"{m['verb']} {'/'.join(have)}{m['tail'] or ''}" if have else "\0"

    out = _ADVICE.sub(sub, message)
    while "\0" in out:  # a left-out clause goes with one conjunction beside it
        out, n = re.subn(r",? (?:or|and) \0|\0,? (?:or|and) |,? \0(?=[.;])", "", out, count=1)
        if not n:
            out = out.replace("\0", "", 1)
    return re.sub(r"(;|,|,? so) *(?=\.)", "", out)


#: Characters the atomic writers add to a name: ``.NAME.<8 random>.tmp`` (files) and
#: ``.NAME.<8 random>.creating`` (sweep stores).
_TMP_EXTRA = {"file": 14, "directory": 19}


def check_name_length(path: Path, flag: str, kind: str = "file") -> Path:
    """Refuse, before any work, a path one of whose names is longer than the file system allows
    (``NAME_MAX``, 255 on Linux, less what the atomic writer adds for its temporary).

    Parameters
    ----------
    path : Path
        The output path.
    flag : str
        Its flag, for the message.
    kind : str, optional
        ``"file"`` or ``"directory"`` (the temporary of a sweep store is longer).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    microbeam.errors.OutputPathError
        A name that is too long (``OSError: File name too long`` only after the work, before).
    """
    anc = Path(path).absolute().parent
    while not os.path.exists(anc) and anc != anc.parent:  # Path.exists raises on too long a name
        anc = anc.parent
    try:
        name_max = os.pathconf(anc, "PC_NAME_MAX")
    except (OSError, ValueError):  # pragma: no cover - unknown on this system
        name_max = 255
    parts = Path(path).parts
    for i, name in enumerate(parts):
        limit = name_max - (_TMP_EXTRA[kind] if i == len(parts) - 1 else 0)
        if len(name.encode()) > limit:
            raise OutputPathError(
                f"{flag}: the name {short_repr(name, 40)} is {len(name.encode())} bytes long, more than "
                f"the {limit} this file system allows (NAME_MAX {name_max}"
                + (f", less {_TMP_EXTRA[kind]} for the temporary of the atomic write" if limit < name_max
                   else "") + "); choose a shorter name.")
    return Path(path)


#: Shortest horizon a command accepts, as a fraction of the first period 2 pi / omega_1 of its plant.
HORIZON_FLOOR = 1e-3


def check_finite(value: float, flag: str, unit: str, example: str) -> None:
    """Refuse, before any work, a NaN or infinite value of ``flag`` (an initial state, ...): it is *not
    finite*, whatever bound or stiffness it would later break.

    Parameters
    ----------
    value : float
        What the user gave.
    flag : str
        Its flag, for the message.
    unit : str
        Its SI unit, for the message.
    example : str
        A plausible value.
    """
    if not math.isfinite(value):
        raise ParameterError(f"{flag} {value!r} is not finite; give a finite number [{unit}], e.g. "
                             f"{flag} {example}.")


def check_horizon(t_end: float, flag: str, omega1: float | None, example: str = "3e-3") -> None:
    """Refuse, before any work, a horizon that is not finite, not > 0, or below :data:`HORIZON_FLOOR`
    of the first period (``1e-320`` is subnormal: no step of the integrator resolves it).

    Parameters
    ----------
    t_end : float
        The horizon [s].
    flag : str
        Its flag, for the message (e.g. ``"--t-end"``).
    omega1 : float or None
        First natural frequency of the plant [rad/s] (eq. 3), which sets the floor; ``None`` checks
        only finite and > 0 (before the model is built).
    example : str, optional
        A plausible value for the message.
    """
    if not (math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"{flag} {num(t_end)} must be a finite horizon > 0 [s], e.g. "
                              f"{flag} {example}.")
    if omega1 is None:
        return
    period = 2 * math.pi / omega1
    floor = HORIZON_FLOOR * period
    if t_end < floor:
        sub = (" (a subnormal number, below the smallest normal double 2.2e-308)"
               if t_end < sys.float_info.min else "")
        raise ParameterError(f"{flag} {num(t_end)} s{sub} is below {num(floor)} s, a thousandth of "
                              f"the plant's first period 2 pi / omega_1 = {num(period)} s: it resolves "
                              f"none of the dynamics; give a horizon of at least {num(floor)} s, e.g. "
                              f"{flag} {example}.")
