"""Fixtures of the sweep tests: the spec the real-process kill and interrupt tests run."""

from __future__ import annotations

import pytest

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


@pytest.fixture
def interruptible_spec(tmp_path):
    """:data:`INTERRUPTIBLE_SPEC` written to ``kill.toml`` in the test's temporary directory."""
    p = tmp_path / "kill.toml"
    p.write_text(INTERRUPTIBLE_SPEC)
    return p


@pytest.fixture
def store(tmp_path, small_grid_spec):
    """A complete store of the 10-sample grid (3 chunks), written by a real process."""
    from sweep_cli import sweep

    path = tmp_path / "s.zarr"
    r = sweep(small_grid_spec, "--store", path)
    assert r.returncode == 0, r.stderr
    return path
