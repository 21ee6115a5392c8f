"""A Dask sweep leaves no process behind: neither when it completes nor when it is interrupted.

``microbeam sweep --cluster local:2`` is started as a real process in a session of its own
(``start_new_session``), so every process it spawns -- the Dask nanny and worker processes, the
multiprocessing helpers -- shares its session id unless it escapes with ``setsid``, which none of
them does. After the command exits, ``/proc`` must list no process of that session.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

CLI = [sys.executable, "-c", "import sys; from microbeam.cli import main; sys.exit(main())"]

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")


def _session_members(sid: int) -> list[int]:
    """Pids of the live (not zombie) processes whose session id is ``sid`` (/proc/PID/stat)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:  # the process ended while we looked
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) ": state, ppid, pgrp, session
        # a zombie has exited; it waits only for init to reap it (on some machines after seconds)
        if fields[0] != "Z" and int(fields[3]) == sid and int(entry.name) != os.getpid():
            pids.append(int(entry.name))
    return pids


def _no_members_within(sid: int, seconds: float) -> list[int]:
    """Wait up to ``seconds`` for the session to empty; return what is still there."""
    deadline = time.monotonic() + seconds
    while (left := _session_members(sid)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return left


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _popen(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([*CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, NUMBA_NUM_THREADS="1"), start_new_session=True,
                            preexec_fn=_default_sigint)


def _kill_session(sid: int) -> None:
    for pid in _session_members(sid):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def test_completed_dask_sweep_leaves_no_process(tmp_path, small_grid_spec) -> None:
    proc = _popen(["sweep", str(small_grid_spec), "--store", str(tmp_path / "d.zarr"), "--cluster", "local:2",
                   "--no-progress"])
    try:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        assert "complete." in out
        assert _no_members_within(proc.pid, 10.0) == []
    finally:
        _kill_session(proc.pid)


def test_interrupted_dask_sweep_leaves_no_process(tmp_path, interruptible_spec) -> None:
    store = tmp_path / "k.zarr"
    proc = _popen(["sweep", str(interruptible_spec), "--store", str(store), "--cluster", "local:2",
                   "--no-progress"])
    try:
        commits = store / "chunk_commits" / "c"
        deadline = time.monotonic() + 120
        # the workers are running once the first chunk is committed
        while not (commits.is_dir() and any(f.name.isdigit() for f in commits.iterdir())):
            assert proc.poll() is None, f"the sweep ended early: {proc.communicate()}"
            assert time.monotonic() < deadline, "no chunk was committed in time"
            time.sleep(0.01)
        assert len(_session_members(proc.pid)) > 1  # the worker processes exist: the check can fail
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal: the whole foreground group
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, err
        assert _no_members_within(proc.pid, 10.0) == []
    finally:
        _kill_session(proc.pid)
