"""Fixtures shared by the whole suite.

* the Table-1 objects most tests start from: the one-mode ``model``, its ``scales``, the
  default controlled-Lagrangian controller ``ctrl`` and the nominal ``plant``
  (session-scoped: they are immutable);
* the command line: ``run`` calls :func:`microbeam.cli.main` in-process and returns
  ``(exit code, stdout, stderr)``, ``run_json`` parses the ``--json`` output,
  ``one_line_error`` / ``cli_error`` check the one-line error contract of the CLI;
* files: ``write_file`` writes a (TOML) text into the test's temporary directory,
  ``small_grid_spec`` (``small_grid_spec_text``) is the 10-sample grid sweep the sweep-CLI tests run,
  ``small_study_text`` the small study of the study-CLI and CF-attribute tests;
* the section-5 reproduction, run once per session (``reproduction``, ``reproduction_result``)
  for the tests of :mod:`microbeam.paper.reproduce` and the behaviour-snapshot comparison.
"""

from __future__ import annotations

import json
import textwrap
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before anything imports pyplot: no display in tests

import pytest

from microbeam.control import DEFAULT_GAINS, design_controlled_lagrangian
from microbeam.model.assembly import HubBeamModel
from microbeam.model.plant import Plant
from microbeam.scaling import Scales

#: The repository root (tests/ is one level below it).
ROOT = Path(__file__).resolve().parents[1]

#: A 10-sample grid sweep (2 abar2 values, one violating eq. 26, x 5 initial deflections) in 3 chunks.
SMALL_GRID_SPEC = """
[sweep]
design = "grid"
chunk_size = 4

[horizon]
periods = 2

[gains]
abar2 = { values = [1.9136, 9.0] }

[initial]
q_f0 = { values = ["1e-7 m", "2e-7 m", "3e-7 m", "4e-7 m", "5e-7 m"] }
"""


# --------------------------------------------------------------------------------------------------
# Table 1 objects
# --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root."""
    return ROOT


@pytest.fixture(scope="session")
def model() -> HubBeamModel:
    """The one-mode Table-1 model (theory ``paper``, l = 0): the design model of the paper."""
    return HubBeamModel.from_device()


@pytest.fixture(scope="session")
def scales(model) -> Scales:
    """Reference scales of the Table-1 model (time 1/omega_1, deflection h, angle h/L)."""
    return Scales.from_model(model)


@pytest.fixture(scope="session")
def ctrl(model):
    """The controlled-Lagrangian controller with the default gains, designed on ``model``."""
    return design_controlled_lagrangian(model, DEFAULT_GAINS)


@pytest.fixture(scope="session")
def plant(model) -> Plant:
    """The nominal plant: identical to the design model."""
    return Plant.from_model(model)


# --------------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------------
@pytest.fixture
def run(capsys) -> Callable[..., tuple[int, str, str]]:
    """``run(*argv)``: call ``microbeam.cli.main(argv)``; return ``(code, stdout, stderr)``."""
    from microbeam.cli import main

    def _run(*args: str) -> tuple[int, str, str]:
        capsys.readouterr()  # drop what earlier calls printed
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return _run


@pytest.fixture
def run_json(run) -> Callable[..., dict]:
    """``run_json(*argv)``: run with ``--json`` appended, require exit 0, return the parsed object."""

    def _run_json(*args: str) -> dict:
        code, out, err = run(*args, "--json")
        assert code == 0, err
        return json.loads(out)

    return _run_json


def _check_one_line_error(err: str) -> None:
    assert err.endswith("\n"), err
    assert err.count("\n") == 1, err
    assert err.startswith("microbeam: "), err
    assert "Traceback" not in err


@pytest.fixture(scope="session")
def one_line_error() -> Callable[[str], None]:
    """``one_line_error(stderr)``: the CLI's error contract (one line ``microbeam: ...``, no traceback)."""
    return _check_one_line_error


@pytest.fixture
def cli_error(run) -> Callable[..., str]:
    """``cli_error(argv, code, *fragments)``: run; require the exit code and a one-line error with them."""

    def _cli_error(args, code: int, *fragments: str) -> str:
        c, out, err = run(*args)
        assert c == code, (out, err)
        _check_one_line_error(err)
        for f in fragments:
            assert f in err, err
        return err

    return _cli_error


# --------------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------------
@pytest.fixture
def write_file(tmp_path) -> Callable[..., Path]:
    """``write_file(text, name="scenario.toml")``: write dedented ``text`` to ``tmp_path / name``."""

    def _write(text: str, name: str = "scenario.toml") -> Path:
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text), encoding="utf-8")
        return p

    return _write


#: 4000 random samples in 40 chunks of 100, a few seconds in one process: long enough to be
#: interrupted (SIGKILL, Ctrl-C) after its first commits, short enough to be resumed in a test.
INTERRUPTIBLE_SPEC = """
[sweep]
design = "random"
samples = 4000
seed = 99
chunk_size = 100

[horizon]
periods = 4

[gains]
abar2 = { min = 1.5, max = 2.2 }
epsbar = { min = 0.5, max = 2.0 }
omegabar = { min = 0.1, max = 0.3 }

[initial]
q_f0 = { min = "0.5e-7 m", max = "1.5e-7 m" }
"""


@pytest.fixture(scope="session")
def interruptible_spec_text() -> str:
    """:data:`INTERRUPTIBLE_SPEC`: a sweep long enough to be interrupted after its first commits."""
    return INTERRUPTIBLE_SPEC


@pytest.fixture(scope="session")
def small_grid_spec_text() -> str:
    """:data:`SMALL_GRID_SPEC`: 10 samples in 3 chunks, 5 of them with gains violating eq. (26)."""
    return SMALL_GRID_SPEC


@pytest.fixture
def small_grid_spec(write_file, small_grid_spec_text) -> Path:
    """:data:`SMALL_GRID_SPEC` written to ``spec.toml`` in the test's temporary directory."""
    return write_file(small_grid_spec_text, "spec.toml")


# --------------------------------------------------------------------------------------------------
# The section-5 reproduction (about 8 s): run once, shared by the tests that read it
# --------------------------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def reproduction_result(tmp_path_factory):
    """``(out, summary, result)``: :func:`~microbeam.paper.reproduce.run_reproduction` (no progress bar) and
    :func:`~microbeam.paper.reproduce.write_reproduction` into ``out`` -- what ``reproduce(out)`` does."""
    from microbeam.paper.reproduce import run_reproduction, write_reproduction

    out = tmp_path_factory.mktemp("reproduce")
    result = run_reproduction(progress=False)
    summary = write_reproduction(result, out)
    return out, summary, result


@pytest.fixture(scope="session")
def reproduction(reproduction_result) -> tuple[Path, dict]:
    """``(out, summary)`` of the section-5 reproduction (``microbeam reproduce --out out --json``)."""
    out, summary, _ = reproduction_result
    return out, summary


#: A small study (docs/study.md): two modes, a coarse search and the tuned design against LQR.
SMALL_STUDY = """
[model]
modes = 2

[uncertainty]
length = [-0.1, 0.1]

[hardware]
tau_max = "100 pN*m"
sample_rate = "2 MHz"
delay_samples = 1

[design]
designs = ["tuned", "lqr"]
restarts = 1
maxiter = 4
proof_boxes = 64
horizon_periods = 5
grid = 9
"""


@pytest.fixture(scope="session")
def small_study_text() -> str:
    """:data:`SMALL_STUDY`: the study file of the study CLI and CF-attribute tests."""
    return SMALL_STUDY
