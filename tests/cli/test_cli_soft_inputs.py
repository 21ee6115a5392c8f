"""Issue 24, the soft cases of bad input: each a real ``microbeam`` process, refused before any work.

* counts (``--max-steps``, ``--modes``, ``--samples``, ...) read float literals such as ``1e6`` and
  refuse what is not a whole number, ``< 1`` or above int64, naming the flag and the limit;
* a horizon below a thousandth of the first period (``1e-320``, subnormal), infinite or negative, and a
  non-finite initial state are refused as such (not as stiffness or a divergence bound);
* a file name longer than the file system allows exits 2 before work (it exited 1 after it);
* an empty path is refused for every path flag of every command;
* no message prints ``-0`` for a zero, nor echoes more than about 200 characters of one input.
"""

from __future__ import annotations

import os
import subprocess
import sys
import typing
from pathlib import Path

import pytest

CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())"]
INT64_MAX = 2**63 - 1


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``microbeam ARGS`` in a real process."""
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env=dict(os.environ, NUMBA_NUM_THREADS="1"))


def refused(r: subprocess.CompletedProcess, *needles: str) -> str:
    """Exit 2, one line ``microbeam: error: ...`` holding every needle, nothing on stdout; the line."""
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stdout == "" and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith("microbeam: error: ") and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in r.stderr, (n, r.stderr)
    return r.stderr


# --------------------------------------------------------------------------------------------------
# 1. Counts
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("text", "value"), [("1e6", 10**6), ("1_000", 1000), ("7", 7), ("2.0", 2),
                                             (str(INT64_MAX), INT64_MAX), ("9.2e18", 92 * 10**17)])
def test_a_count_reads_whole_numbers_and_float_literals(text, value):
    from microbeam.cli.checks import parse_count

    assert parse_count(text) == value


@pytest.mark.parametrize(("text", "needle"), [
    ("1e20", f"above the limit {INT64_MAX}"), (str(INT64_MAX + 1), f"above the limit {INT64_MAX}"),
    ("0", ">= 1"), ("-3", ">= 1"), ("1.5", "not a whole number"), ("inf", "not a whole number"),
    ("nan", "not a whole number"), ("two", "not a whole number"), ("9" * 5000, "(5002 characters)"),
])
def test_a_count_out_of_range_is_refused_with_the_limit(text, needle):
    import typer

    from microbeam.cli.checks import parse_count

    with pytest.raises(typer.BadParameter, match=None) as info:
        parse_count(text)
    assert needle in str(info.value) and len(str(info.value)) < 400


def test_max_steps_1e20_names_the_flag_and_the_int64_limit():
    refused(cli("simulate", "--max-steps", "1e20"), "'--max-steps'", f"above the limit {INT64_MAX}")
    refused(cli("simulate", "--max-steps", "0"), "'--max-steps'", ">= 1")


def test_max_steps_1e6_is_read_as_a_million():
    r = cli("simulate", "--max-steps", "1e6", "--t-end", "1e-4", "--json")
    assert r.returncode == 0, r.stderr


@pytest.mark.slow  # several real processes
def test_map_grid_counts_follow_the_same_rule():
    refused(cli("map", "--x", "1.5", "1.95", "1e20", "--y", "0.8", "1.2", "3"),
            "--x N: 1e20 is above the limit")
    refused(cli("map", "--x", "1.5", "1.95", "2", "--y", "0.8", "1.2", "0"),
            "--y N: 0 must be a whole number")


def _count_params():
    """Every option of every command annotated ``int`` (a count; seeds are numbers, not counts)."""
    import typer

    from microbeam.cli import COMMANDS, app

    group = typer.main.get_command(app)
    for name, func in COMMANDS.items():
        hints = typing.get_type_hints(func, include_extras=True)
        for p in group.commands[name].params:
            base = typing.get_args(hints[p.name])[0] if p.name in hints else None
            if base in (int, int | None) and p.name != "seed":
                yield name, p


def test_every_count_option_of_every_command_reads_1e1_and_refuses_int64_overflow():
    seen = set()
    for name, p in _count_params():
        seen.add(p.opts[0])
        parser = p.type_descriptor.parameter_info.parser
        assert parser is not None, (name, p.opts)
        assert parser("1e1") == 10, (name, p.opts)
        with pytest.raises(Exception, match=str(INT64_MAX)):
            parser("1e20")
    assert {"--max-steps", "--modes", "--grid", "--samples", "--max-modes", "--workers"} <= seen


# --------------------------------------------------------------------------------------------------
# 2-3. Horizons and initial states
# --------------------------------------------------------------------------------------------------
def test_a_subnormal_horizon_is_refused_with_a_floor_from_the_first_period(tmp_path):
    line = refused(cli("simulate", "--t-end", "1e-320", "--out", tmp_path / "r.nc"), "--t-end", "subnormal",
                   "first period", "at least")
    assert "stiff" not in line and "step_underflow" not in line
    assert not (tmp_path / "r.nc").exists()
    refused(cli("implement", "--fs", "2e6", "--t-end", "1e-320"), "--t-end", "first period")
    refused(cli("spinup", "--omega-s", "10", "--t-ramp", "1e-300"), "--t-ramp", "first period")


@pytest.mark.parametrize("value", ["inf", "nan", "-1", "-inf"])
def test_an_infinite_nan_or_negative_horizon_is_refused(value):
    refused(cli("simulate", "--t-end", value), f"--t-end {value} ", "must be a finite horizon > 0")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_non_finite_initial_state_is_not_finite_not_outside_a_bound(value):
    for argv in (["simulate"], ["implement", "--fs", "2e6"]):
        line = refused(cli(*argv, "--q-f0", value), f"--q-f0 {value}", "is not finite")
        assert "divergence bound" not in line


# --------------------------------------------------------------------------------------------------
# 4. Names too long for the file system
# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["simulate", "--out", "{n}.nc"],
    ["simulate", "--plot", "{n}/x.png"],
    ["reproduce", "--out", "{n}"],
    ["sweep", "{spec}", "--store", "{n}.zarr"],
])
def test_a_name_longer_than_the_file_system_allows_exits_2_before_work(tmp_path, argv):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\ndesign = "grid"\nchunk_size = 4\n[gains]\nabar2 = { values = [1.9, 9.0] }\n')
    args = [a.format(n="n" * 300, spec=spec) for a in argv]
    line = refused(cli(*args, cwd=tmp_path), argv[-2], "bytes long", "NAME_MAX", "choose a shorter name")
    assert len(line) < 400
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


# --------------------------------------------------------------------------------------------------
# 8. Empty paths
# --------------------------------------------------------------------------------------------------
EMPTY_PATH_CASES = [
    ["sweep", "SPEC", "--store", ""], ["sweep", "SPEC", "--store="], ["reproduce", "--out", ""],
    ["simulate", "--out", ""], ["simulate", "--plot", ""], ["map", "--out", ""], ["model", "--mat", ""],
    ["certify", "--uncertainty", "length=0.1", "--figure", ""],
    ["tune", "--uncertainty", "length=0.1", "--gains-out", ""], ["study", "SPEC", "--out", ""],
    ["implement", "--fs", "2e6", "--out", ""], ["robustness", "--param", "length", "--plot", ""],
]


@pytest.mark.parametrize("argv", EMPTY_PATH_CASES)
def test_an_empty_path_is_refused_and_never_means_the_current_directory(tmp_path, argv):
    flag = next(a.split("=")[0] for a in argv if a.startswith("--") and a.split("=")[0] in
                {"--store", "--out", "--plot", "--mat", "--figure", "--gains-out"})
    line = refused(cli(*[a.replace("SPEC", "x.toml") for a in argv], cwd=tmp_path), f"{flag} '' is empty")
    assert "remove" not in line and list(tmp_path.iterdir()) == []


def test_every_path_option_of_every_command_is_checked_for_an_empty_value():
    import typer

    from microbeam.cli import _PATH_FLAGS, COMMANDS, app

    group = typer.main.get_command(app)
    for name, func in COMMANDS.items():
        hints = typing.get_type_hints(func, include_extras=True)
        for p in group.commands[name].params:
            base = typing.get_args(hints[p.name])[0] if p.name in hints else None
            if base in (Path, Path | None) and p.param_type_name == "option":
                assert set(p.opts) & set(_PATH_FLAGS), (name, p.opts)


# --------------------------------------------------------------------------------------------------
# 13. No "-0", no long echoes
# --------------------------------------------------------------------------------------------------
def test_a_negative_zero_is_printed_as_0():
    for argv in (["simulate", "--bound", "-0"], ["simulate", "--rtol", "-0.0"], ["simulate", "--t-end", "-0"],
                 ["montecarlo", "--param", "length=uniform:-0:-0"]):
        line = refused(cli(*argv))
        assert " -0" not in line.replace(" -0.", " x").replace("-0.1", "x") and "(-0" not in line, line


def test_no_message_echoes_more_than_about_200_characters_of_one_input():
    line = refused(cli("simulate", "--method", "x" * 5000), "(5003 characters)")
    assert len(line) < 500


def test_tidy_message_rules():
    from microbeam.errors import tidy_message

    assert tidy_message("bound = -0.0 must; (-0, -0) 1e-08 -0.5 x-0 -0.000e+00") == \
        "bound = 0 must; (0, 0) 1e-08 -0.5 x-0 0"
    assert tidy_message("a\n  b") == "a b"
    assert tidy_message("y" * 300) == "y" * 200 + "... (300 characters)"
    many = " ".join(["1"] * 5000)
    assert tidy_message(many) == many[:2000] + "... (9999 characters)"
