"""The commands that integrate one run default to the package's method (``DEFAULT_METHOD``)."""

from __future__ import annotations

import inspect

import pytest

from microbeam.cli.simulate_cmd import simulate_cmd
from microbeam.cli.spinup_cmd import spinup_cmd
from microbeam.integrate.options import DEFAULT_METHOD
from microbeam.robustness.spillover import spillover
from microbeam.sweep.spec.schema import DEFAULT_SWEEP_METHOD


@pytest.mark.parametrize("command", [simulate_cmd, spinup_cmd, spillover])
def test_single_run_commands_default_to_the_package_method(command) -> None:
    # the CLI keeps numba out of its import (cli.common.DEFAULT_CLI_METHOD): it must equal DEFAULT_METHOD
    assert inspect.signature(command).parameters["method"].default == DEFAULT_METHOD == "dop853"


def test_sweeps_keep_dopri5_for_their_step_sampled_summaries() -> None:
    assert DEFAULT_SWEEP_METHOD == "dopri5"
