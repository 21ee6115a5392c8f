"""Fixtures of the command-line tests: a directory nothing can be written into."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest


def _writable(d: Path) -> bool:
    try:
        fd, name = tempfile.mkstemp(dir=d)
    except OSError:
        return False
    os.close(fd)
    os.unlink(name)
    return True


@pytest.fixture
def read_only_dir(tmp_path) -> Path:
    """A directory in which no file can be created.

    A ``chmod 555`` directory for an ordinary user; root ignores permission bits, so there
    ``/sys`` (sysfs: nothing can be created in it, even by root) stands in. Skipped where
    neither works.
    """
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        if not _writable(d):
            yield d
            return
        sysfs = Path("/sys")
        if sysfs.is_dir() and not _writable(sysfs):
            yield sysfs
            return
        pytest.skip("no directory that refuses file creation is available here")
    finally:
        d.chmod(0o755)
