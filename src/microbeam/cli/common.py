"""What every command of the ``microbeam`` command line shares: options, errors, output, inputs.

* **Printing.** :data:`console` prints to stdout. Text that carries units (``[s]``, ``[rad/s]``)
  must never be read as rich markup, so the commands print through :func:`say` and
  :func:`table`, which hand rich :class:`~rich.text.Text` objects (never parsed for markup)
  and give styles as arguments. Numbers in text output have 6 significant digits
  (:func:`fmt`); ``--json`` prints full precision.
* **Outputs.** :func:`output_file` / :func:`output_dir` / :func:`output_figure` check an
  output path against the policy of :mod:`microbeam.io` before any work starts;
  :func:`write_outputs` (a dataset and a figure) and :func:`write_figure` write them, and
  :func:`wrote` records each file once it is complete, so an interrupt can say what was kept.
  :func:`print_summary` prints a command's summary (``--json`` or text).
* **Ctrl-C.** :class:`Command` (the class of every command) turns an interrupt into exit
  status 130 and one line saying what was kept.

The gain options and the controller they give are in :mod:`microbeam.cli.gains_input`.
"""

from __future__ import annotations

import contextlib
import json
import re
import sys
from collections.abc import Collection, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text
from typer.core import TyperCommand

from microbeam.io import check_output_dir, check_output_file, to_jsonable

__all__ = [
    "DEFAULT_CLI_METHOD",
    "AtolOpt",
    "CliExitError",
    "Command",
    "ConfigOpt",
    "DatasetOutOpt",
    "DesignNonlinearityOpt",
    "FigureOpt",
    "JsonOpt",
    "KineticsOpt",
    "LengthScaleOpt",
    "MethodOpt",
    "ModesOpt",
    "NonlinearityOpt",
    "RtolOpt",
    "check_batch_memory",
    "check_finite",
    "check_horizon",
    "check_name_length",
    "command_flags",
    "console",
    "count_option",
    "flag_advice",
    "fmt",
    "fmt_value",
    "matrix_table",
    "output_dir",
    "output_figure",
    "output_file",
    "parse_count",
    "plants_per_batch",
    "print_json",
    "print_summary",
    "say",
    "scenario_model",
    "table",
    "working",
    "write_figure",
    "write_outputs",
    "written",
    "wrote",
]

console = Console(highlight=False)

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

    from microbeam.errors import short_repr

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


def count_option(flag: str, help: str, minimum: int = 1) -> Any:
    """A ``typer.Option`` for a count: read by :func:`parse_count` (``1e6`` accepted, int64 and
    ``minimum`` enforced, the flag named in the message)."""
    return typer.Option(flag, help=help, parser=lambda v: parse_count(v, minimum), metavar="INTEGER")


ConfigOpt = Annotated[Path | None, typer.Option("--config", help="TOML scenario file (units allowed).")]
ModesOpt = Annotated[int | None, count_option("--modes", "Number of assumed modes N (1 to 40).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of tables.")]
LengthScaleOpt = Annotated[float | None, typer.Option(
    "--length-scale", help="Material length scale l [m] of the theory.")]
#: The commands' default method: ``microbeam.integrate.options.DEFAULT_METHOD``, spelled here so that the
#: CLI imports no numba before a command runs (tests/cli/test_cli_defaults.py checks the two agree).
DEFAULT_CLI_METHOD = "dop853"
MethodOpt = Annotated[str, typer.Option(
    "--method", help="dopri5, dop853 (compiled), scipy-DOP853, scipy-RK45, scipy-Radau, scipy-LSODA.")]
RtolOpt = Annotated[float, typer.Option("--rtol", help="Relative tolerance (nondimensional).")]
AtolOpt = Annotated[float, typer.Option("--atol", help="Absolute tolerance (nondimensional).")]
DatasetOutOpt = Annotated[Path | None, typer.Option("--out", help="Write the dataset (NetCDF, .nc).")]
FigureOpt = Annotated[Path | None, typer.Option("--plot", help="Write the figure (.png, .pdf, .svg).")]

#: Exit status of an interrupted command (128 + SIGINT, what a shell reports for Ctrl-C).
EXIT_INTERRUPTED = 130


class CliExitError(Exception):
    """Leave the CLI with a status and a one-line message on stderr."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


# --------------------------------------------------------------------------------------------------
# Commands: Ctrl-C and the usage line
# --------------------------------------------------------------------------------------------------
_WRITTEN: list[str] = []


def wrote(path: str | Path) -> str:
    """Record that ``path`` was written completely (for the interrupt message); return it as str."""
    _WRITTEN.append(str(path))
    return str(path)


def written() -> list[str]:
    """The files the running command has written completely so far (:func:`wrote`)."""
    return list(_WRITTEN)


def _kept(exc: KeyboardInterrupt) -> str:
    kept = getattr(exc, "kept", None)
    if kept:
        return kept
    if _WRITTEN:
        return ("kept " + ", ".join(repr(p) for p in _WRITTEN) + " (complete); nothing else was written "
                "(outputs are written only when complete)")
    return "nothing was written (outputs are written only when complete)"


class Command(TyperCommand):
    """A ``microbeam`` command: Ctrl-C gives exit status 130 and one line; arguments read ``SPEC``."""

    def invoke(self, ctx: Any) -> Any:
        """Run the command; an interrupt becomes :class:`CliExitError` (130) saying what was kept."""
        _WRITTEN.clear()
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt as exc:
            raise CliExitError(EXIT_INTERRUPTED, f"interrupted (Ctrl-C): {_kept(exc)}.") from None

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        """The usage line, with arguments as ``SPEC`` (required) or ``[SPEC]`` (optional)."""
        rv = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            if param.param_type_name == "argument":
                name = (param.metavar or param.name or "").upper()
                name = name if param.required else f"[{name}]"
                rv.append(name + ("..." if param.nargs != 1 else ""))
            else:
                rv.extend(param.get_usage_pieces(ctx))
        return rv


# --------------------------------------------------------------------------------------------------
# Printing
# --------------------------------------------------------------------------------------------------
def print_json(obj) -> None:
    """Print ``obj`` as one JSON object on stdout."""
    sys.stdout.write(json.dumps(to_jsonable(obj), indent=2) + "\n")


def print_summary(summary: dict[str, Any], as_json: bool, *, width: int = 18,
                  skip: Sequence[str] = ()) -> None:
    """Print a command's summary: one JSON object with ``--json``, else one right-aligned ``key: value``
    line per entry (values by :func:`fmt_value`) but those of ``skip``."""
    if as_json:
        print_json(summary)
        return
    for k, v in summary.items():
        if k not in skip:
            say(f"{k:>{width}}: {fmt_value(v)}")


def say(*parts: str | tuple[str, str], soft_wrap: bool = False) -> None:
    """Print one line made of plain strings and ``(text, style)`` pairs; never parsed for markup."""
    line = Text()
    for p in parts:
        if isinstance(p, tuple):
            line.append(p[0], style=p[1])
        else:
            line.append(p)
    console.print(line, soft_wrap=soft_wrap)


def table(title: str, columns: Sequence[str], rows: Iterable[Sequence[Any]], *,
          justify: str = "right", show_header: bool = True) -> Table:
    """A rich table whose title, headers and cells are plain text (units such as ``[s]`` survive).

    Parameters
    ----------
    title : str
        Table title.
    columns : sequence of str
        Column headers.
    rows : iterable of sequences
        Cells; a cell is a string, a number (printed with :func:`fmt`) or a ``(text, style)`` pair.
    justify : str
        Justification of every column but the first.
    show_header : bool
        Show the header row.

    Returns
    -------
    rich.table.Table
        The table.
    """
    t = Table(title=Text(title), show_header=show_header)
    for i, c in enumerate(columns):
        t.add_column(Text(c), justify="left" if i == 0 else justify)
    for row in rows:
        cells = []
        for c in row:
            if isinstance(c, tuple):
                cells.append(Text(str(c[0]), style=c[1]))
            else:
                cells.append(Text(fmt_value(c)))
        t.add_row(*cells)
    return t


@contextlib.contextmanager
def working(enabled: bool, label: str) -> Iterator[None]:
    """A progress display (elapsed time) for one long library call; stderr terminals only."""
    from microbeam.progress import progress_bar

    with progress_bar(enabled, 1, label) as advance:
        yield
        advance(1)


def fmt(x: float) -> str:
    """A number with 6 significant digits (a zero prints ``0``, never ``-0``)."""
    return f"{x + 0.0:.6g}" if x == 0 else f"{x:.6g}"


def fmt_value(v: Any) -> str:
    """A value of a summary for text output: floats with 6 significant digits, the rest as str."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float | np.floating):
        return fmt(float(v))
    return str(v)


def matrix_table(title: str, a: np.ndarray, unit: str) -> Table:
    """A table of a matrix, titled with its unit."""
    rows = [[f"{v: .6e}" for v in row] for row in np.atleast_2d(a)]
    return table(f"{title} [{unit}]", [""] * len(rows[0]), rows, show_header=False)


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


# --------------------------------------------------------------------------------------------------
# Outputs (the policy of microbeam.io, checked before any work starts)
# --------------------------------------------------------------------------------------------------
#: Suffixes of the writers: NetCDF datasets and figures.
NETCDF_SUFFIXES = (".nc",)


#: Characters the atomic writers add to a name: ``.NAME.XXXXXXXX.tmp`` (files) and
#: ``.NAME.XXXXXXXX.creating`` (sweep stores).
_TMP_EXTRA = {"file": 14, "directory": 19}


def check_name_length(path: Path, flag: str, kind: str = "file") -> None:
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

    Raises
    ------
    microbeam.errors.OutputPathError
        A name that is too long (``OSError: File name too long`` only after the work, before).
    """
    import os

    from microbeam.errors import OutputPathError, short_repr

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


def output_file(path: Path | None, flag: str, suffixes: Sequence[str] | None = None) -> Path | None:
    """``path`` checked as an output file (``None`` passes): the length of its names
    (:func:`check_name_length`), then :func:`microbeam.io.check_output_file`."""
    if path is None:
        return None
    check_name_length(path, flag)
    return check_output_file(path, flag=flag, suffixes=suffixes)


def output_dir(path: Path | None, flag: str, what: str) -> Path | None:
    """``path`` checked as an output directory (``None`` passes): the length of its names
    (:func:`check_name_length`), then :func:`microbeam.io.check_output_dir`."""
    if path is None:
        return None
    check_name_length(path, flag, "directory")
    return check_output_dir(path, flag=flag, what=what)


def output_figure(path: Path | None, flag: str = "--plot") -> Path | None:
    """``path`` checked as a figure file (:data:`microbeam.figures.FIGURE_SUFFIXES`; ``None`` passes)."""
    if path is None:
        return None
    from microbeam.figures.save import FIGURE_SUFFIXES

    return output_file(path, flag, FIGURE_SUFFIXES)


def write_figure(fig: Any, path: Path | None) -> str | None:
    """Save ``fig`` to ``path`` (atomically, the format its suffix names) and record it; ``None`` skips."""
    if path is None:
        return None
    from microbeam import figures  # looked up at call time (tests interrupt it)

    return wrote(figures.save_figure_as(fig, path))


def write_outputs(ds: Any, out: Path | None, fig: Any, plot: Path | None) -> dict[str, str | None]:
    """Write ``ds`` to ``--out`` (NetCDF), then ``fig`` to ``--plot``, each if given, atomically and recorded.

    Build the figure before the call (a failing plot then leaves nothing written). Returns the
    summary entries ``{"out": path or None, "plot": path or None}``.
    """
    if out is not None:
        from microbeam.io import write_netcdf_atomic

        write_netcdf_atomic(ds, out)
        wrote(out)
    return {"out": None if out is None else str(out), "plot": write_figure(fig, plot)}


# --------------------------------------------------------------------------------------------------
# Memory budget of batched model assembly
# --------------------------------------------------------------------------------------------------
#: Working copies of the quartic tensor per plant when a batch of plants is assembled and linearised
#: (measured: 880 MB peak for 201 plants of N = 16, about 5 copies of 201 x 17^4 doubles).
_COPIES = 6


def memory_budget() -> int:
    """Bytes a command may plan to hold at once: :func:`microbeam.sizing.memory_limit` (half the
    machine's physical memory)."""
    from microbeam.sizing import memory_limit

    return memory_limit()


def plants_per_batch(n_modes: int) -> int:
    """How many N-mode plants fit in :func:`memory_budget` at once (the quartic tensors dominate)."""
    per_plant = _COPIES * 8 * (n_modes + 1) ** 4
    return max(1, memory_budget() // per_plant)


def check_batch_memory(n_modes: int, batch: int, what: str, fix: str) -> None:
    """Refuse, before any work, a batch of ``batch`` N-mode plants that does not fit in memory.

    Parameters
    ----------
    n_modes : int
        Plant modes N.
    batch : int
        Plants assembled at once.
    what : str
        What they are, for the message (e.g. ``"--grid 201 plants"``).
    fix : str
        How to make it fit, for the message (e.g. ``"lower --grid or --modes"``).
    """
    need = _COPIES * 8 * (n_modes + 1) ** 4 * batch
    if need > memory_budget():
        fit = plants_per_batch(n_modes)
        raise CliExitError(2, f"error: {what} of N = {n_modes} modes need about {need / 2**30:.3g} GB at "
                              f"once (each holds (N+1)^4 cubic coefficients), more than the budget of "
                              f"{memory_budget() / 2**30:.3g} GB (half this machine's memory); {fix} "
                              f"(at most {fit} such plants fit).")
    from microbeam.sizing import warn_memory

    warn_memory(need, f"{what} of N = {n_modes} modes", fix, memory_budget())


#: Shortest horizon a command accepts, as a fraction of the first period 2 pi / omega_1 of its plant.
HORIZON_FLOOR = 1e-3


def num(x: float) -> str:
    """``x`` with 6 significant digits for a message; a zero is ``0``, never ``-0``."""
    return fmt(x)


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
    import math

    if not math.isfinite(value):
        raise CliExitError(2, f"error: {flag} {value!r} is not finite; give a finite number [{unit}], e.g. "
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
    import math

    if not (math.isfinite(t_end) and t_end > 0):
        raise CliExitError(2, f"error: {flag} {num(t_end)} must be a finite horizon > 0 [s], e.g. "
                              f"{flag} {example}.")
    if omega1 is None:
        return
    period = 2 * math.pi / omega1
    floor = HORIZON_FLOOR * period
    if t_end < floor:
        sub = (" (a subnormal number, below the smallest normal double 2.2e-308)"
               if t_end < sys.float_info.min else "")
        raise CliExitError(2, f"error: {flag} {num(t_end)} s{sub} is below {num(floor)} s, a thousandth of "
                              f"the plant's first period 2 pi / omega_1 = {num(period)} s: it resolves "
                              f"none of the dynamics; give a horizon of at least {num(floor)} s, e.g. "
                              f"{flag} {example}.")


# --------------------------------------------------------------------------------------------------
# Inputs: the scenario (the gains: microbeam.cli.gains_input)
# --------------------------------------------------------------------------------------------------
def plant_modes(config: Path | None, modes: int | None) -> int:
    """Modes N of the plant: ``--modes``, else the scenario's ``[model] modes``, else 1 (checked)."""
    from microbeam.model.scenario import load_config

    return load_config(config).model_spec(n_modes=modes).n_modes


def scenario_model(config: Path | None, modes: int | None, theory: str | None, length_scale: float | None,
                   *, kinetics: str | None = None, nonlinearity: str | None = None, design: bool = False):
    """Load the scenario and build the model the flags describe.

    The flags win over the scenario's ``[model]`` keys, which win over the defaults (``paper``
    kinetics, ``stretching`` cubic: the paper's eqs. 1-2). ``design=True`` builds the design model
    of the controlled Lagrangian, whose derivation needs a constant mass matrix: its kinetics are
    the paper's whatever the scenario says (docs/high_fidelity.md); ``nonlinearity`` is then the
    design model's cubic (``--design-nonlinearity``).
    """
    from microbeam.model.assembly import HubBeamModel
    from microbeam.model.scenario import load_config
    from microbeam.model.theories import with_length_scale

    sc = load_config(config)
    spec = sc.model_spec(n_modes=modes, theory=theory, kinetics=kinetics, nonlinearity=nonlinearity)
    if design:
        spec = spec.replace(kinetics="paper")
    device = sc.device
    if length_scale is not None:
        device = with_length_scale(device, spec.theory, length_scale)
    return HubBeamModel.from_device(device, spec)


KineticsOpt = Annotated[str | None, typer.Option(
    "--kinetics", help="Kinetic energy of the plant: paper (eq. 2), conventional or full "
                       "(docs/high_fidelity.md); default: the config's [model] kinetics, else paper. "
                       "The controller is designed with eq. 2.")]
NonlinearityOpt = Annotated[str | None, typer.Option(
    "--nonlinearity", help="Cubic stiffness of the plant: stretching (eq. 1), inextensible or linear; "
                           "default: the config's [model] nonlinearity, else stretching.")]
DesignNonlinearityOpt = Annotated[str | None, typer.Option(
    "--design-nonlinearity", help="Cubic of the design model: stretching, inextensible or linear; "
                                  "default: the config's [model] nonlinearity, else stretching "
                                  "(the paper's eq. 1).")]
