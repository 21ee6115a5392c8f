"""The ``microbeam`` command line (thin: it parses, calls the library and prints).

Every command lives in a module of this package, one per command group, and is
registered here explicitly: :mod:`~microbeam.cli.model_cmd` (``model``, ``design``),
:mod:`~microbeam.cli.simulate_cmd` (``simulate``, ``reproduce``),
:mod:`~microbeam.cli.spinup_cmd` (``spinup``),
:mod:`~microbeam.cli.robustness_cmd` (``robustness``, ``montecarlo``, ``spillover``, ``map``),
:mod:`~microbeam.cli.warmup_cmd` (``warm-up``, the engines' cache),
:mod:`~microbeam.cli.certify_cmd` (``certify``), :mod:`~microbeam.cli.study_cmd` (``study``) and
:mod:`~microbeam.cli.sweep_cmd` (``sweep``);
:mod:`~microbeam.cli.common` holds the shared options and helpers.

Exit status (docs/cli.md): 0 success; 1 an operating-system error while working (disk
full, ...); 2 bad flags or input, including output paths that cannot be written, checked
before any work starts (one line on stderr, no traceback); 3 controller gains that violate
eq. (26); 4 a simulation that did not reach its horizon (diverged or out of steps); ``certify``: 0 proved,
3 counterexample, 4 undecided; ``study``: 0 certified, 3 not certified, 4 not settled; 130
interrupted (Ctrl-C), with one line saying what was kept and how to go on.

Help texts are printed without rich markup (``rich_markup_mode=None``), so units such as
``[s]`` and ``[rad/s]`` are shown as written.
"""

from __future__ import annotations

import sys
import warnings
from typing import Annotated

import typer

from microbeam import __version__
from microbeam.cli.certify_cmd import certify_cmd
from microbeam.cli.common import EXIT_INTERRUPTED, CliExitError, Command
from microbeam.cli.implement_cmd import implement_cmd
from microbeam.cli.model_cmd import design_cmd, model_cmd
from microbeam.cli.robustness_cmd import map_cmd, montecarlo_cmd, robustness_cmd, spillover_cmd
from microbeam.cli.simulate_cmd import reproduce_cmd, simulate_cmd
from microbeam.cli.spinup_cmd import spinup_cmd
from microbeam.cli.study_cmd import study_cmd
from microbeam.cli.sweep_cmd import sweep_cmd
from microbeam.cli.tune_cmd import tune_cmd
from microbeam.cli.warmup_cmd import warmup_cmd
from microbeam.errors import GainConditionError, MicrobeamError, ModelValidityWarning, tidy_message

try:  # typer >= 0.20 vendors click as typer._click; older releases use click itself
    from typer import _click as click
except ImportError:  # pragma: no cover
    import click

__all__ = ["COMMANDS", "app", "main"]

#: Every command, by name, in the order of ``microbeam --help``.
COMMANDS = {
    "model": model_cmd,
    "design": design_cmd,
    "simulate": simulate_cmd,
    "spinup": spinup_cmd,
    "reproduce": reproduce_cmd,
    "robustness": robustness_cmd,
    "montecarlo": montecarlo_cmd,
    "spillover": spillover_cmd,
    "map": map_cmd,
    "sweep": sweep_cmd,
    "tune": tune_cmd,
    "implement": implement_cmd,
    "warm-up": warmup_cmd,
    "certify": certify_cmd,
    "study": study_cmd,
}

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Modelling, controlled-Lagrangian control and robustness of a rotating microbeam.",
)
for _name, _command in COMMANDS.items():
    # the first line of the docstring in `microbeam --help` (click would cut it at "eqs.")
    app.command(_name, cls=Command, short_help=(_command.__doc__ or "").strip().split("\n")[0])(_command)


def _print_version(value: bool) -> None:
    if value:
        sys.stdout.write(f"microbeam {__version__}\n")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", help="Print the version and exit.", is_eager=True,
                                          callback=_print_version)] = False,
) -> None:
    """Modelling, controlled-Lagrangian control and robustness of a rotating microbeam."""


def _flag_hint(exc) -> str:
    """``--json true``: say that flags take no value (click only says 'unexpected extra argument')."""
    import re

    ctx = getattr(exc, "ctx", None)
    m = re.search(r"extra arguments? ?\(s?\)? ?\((\S+)", exc.format_message())
    if ctx is None or m is None:
        return ""
    extra = m.group(1).rstrip(")")
    flags = {o for p in ctx.command.params if getattr(p, "is_flag", False) for o in p.opts}
    argv = sys.argv[1:] if _ARGV is None else _ARGV
    for i, tok in enumerate(argv[1:], start=1):
        if tok == extra and argv[i - 1] in flags:
            return f"; {argv[i - 1]} takes no value: write {argv[i - 1]} alone, or leave it out"
    return ""


_ARGV: list[str] | None = None

#: Flags that take an output path, with an example (``--out ''`` wrote into the current directory).
_PATH_FLAGS = {"--out": "out", "--store": "results.zarr", "--plot": "plot.png", "--mat": "model.mat",
               "--config": "device.toml", "--gains-file": "gains.json", "--figure": "box.png",
               "--gains-out": "gains.json"}


def _empty_path_flag(argv: list[str]) -> str | None:
    """The first path flag given an empty value (``--out ''`` or ``--out=``), else ``None``."""
    for i, tok in enumerate(argv):
        flag, eq, value = tok.partition("=")
        if flag in _PATH_FLAGS and ((eq and not value.strip()) or (
                not eq and i + 1 < len(argv) and not argv[i + 1].strip())):
            return flag
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``microbeam`` console script."""
    global _ARGV
    cmd = typer.main.get_command(app)
    args = sys.argv[1:] if argv is None else argv
    _ARGV = list(args)
    empty = _empty_path_flag(_ARGV)
    if empty is not None:
        return _fail(2, f"error: {empty} '' is empty; give a path (an empty path would mean the current "
                        f"directory), e.g. {empty} {_PATH_FLAGS[empty]}.")
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_model_warning
            rv = cmd.main(args=args, prog_name="microbeam", standalone_mode=False)
    except click.exceptions.NoArgsIsHelpError as exc:
        sys.stdout.write(exc.format_message() + "\n")
        return 0
    except typer.Exit as exc:
        return exc.exit_code
    except click.exceptions.ClickException as exc:
        message = exc.format_message() + _flag_hint(exc)
        return _fail(2, f"error: {message}")
    except typer.Abort:
        return _fail(EXIT_INTERRUPTED, "interrupted (Ctrl-C): nothing was written.")
    except CliExitError as exc:  # the command's own message (design lists violated conditions)
        first, *rest = str(exc).splitlines() or [""]  # design: one violated condition per indented line
        sys.stderr.write(f"microbeam: {tidy_message(first)}\n"
                         + "".join(f"{ln[:len(ln) - len(ln.lstrip())]}{tidy_message(ln)}\n" for ln in rest))
        return exc.code
    except GainConditionError as exc:
        return _fail(3, f"invalid gains: {exc}")
    except MicrobeamError as exc:
        return _fail(2, f"error: {exc}")
    except OSError as exc:  # the disk filled up, a file vanished, ... while working
        return _fail(1, f"error: {exc}; nothing half-written was left (outputs are written atomically).")
    if rv == EXIT_INTERRUPTED:  # Ctrl-C outside a command (while parsing): typer returns 130
        return _fail(EXIT_INTERRUPTED, "interrupted (Ctrl-C): nothing was written.")
    return rv if isinstance(rv, int) else 0


def _show_model_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A :class:`~microbeam.errors.ModelValidityWarning` as one line ``microbeam: warning: ...`` on
    stderr (the result is still printed, and carries ``validity``); other warnings as Python shows them."""
    if issubclass(category, ModelValidityWarning):
        sys.stderr.write("microbeam: warning: " + tidy_message(str(message)) + "\n")
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def _fail(code: int, message: str) -> int:
    """Write ``microbeam: message`` as one line on stderr; return ``code``."""
    sys.stderr.write("microbeam: " + tidy_message(message) + "\n")
    return code
