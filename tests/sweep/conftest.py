"""Fixtures of the sweep tests: the spec the real-process kill and interrupt tests run."""

from __future__ import annotations

import pytest


@pytest.fixture
def interruptible_spec(tmp_path, interruptible_spec_text):
    """The interruptible spec (tests/conftest.py) written to ``kill.toml`` in the test's directory."""
    p = tmp_path / "kill.toml"
    p.write_text(interruptible_spec_text)
    return p


@pytest.fixture
def store(tmp_path, small_grid_spec):
    """A complete store of the 10-sample grid (3 chunks), written by a real process."""
    from sweep_cli import sweep

    path = tmp_path / "s.zarr"
    r = sweep(small_grid_spec, "--store", path)
    assert r.returncode == 0, r.stderr
    return path
