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
import sys
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text
from typer.core import TyperCommand

from microbeam.cli.checks import check_name_length, count_option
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
    "console",
    "fmt",
    "fmt_value",
    "matrix_table",
    "output_dir",
    "output_figure",
    "output_file",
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


# --------------------------------------------------------------------------------------------------
# Outputs (the policy of microbeam.io, checked before any work starts)
# --------------------------------------------------------------------------------------------------
#: Suffixes of the writers: NetCDF datasets and figures.
NETCDF_SUFFIXES = (".nc",)



def output_file(path: Path | None, flag: str, suffixes: Sequence[str] | None = None) -> Path | None:
    """``path`` checked as an output file (``None`` passes): :func:`~microbeam.cli.checks.check_name_length`,
    then :func:`microbeam.io.check_output_file`."""
    return None if path is None else check_output_file(check_name_length(path, flag), flag=flag,
                                                       suffixes=suffixes)


def output_dir(path: Path | None, flag: str, what: str) -> Path | None:
    """``path`` checked as an output directory (``None`` passes): the length of its names
    (:func:`~microbeam.cli.checks.check_name_length`), then :func:`microbeam.io.check_output_dir`."""
    return None if path is None else check_output_dir(check_name_length(path, flag, "directory"), flag=flag,
                                                      what=what)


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
