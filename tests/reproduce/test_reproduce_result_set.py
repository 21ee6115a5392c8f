"""A ``reproduce`` output directory is all-or-nothing (issue 24): a SIGKILLed rewrite of a complete
run never leaves a set that passes :func:`microbeam.resultset.check_result_set`; stale temporaries
of killed writes are removed, live ones never."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from microbeam.io import STALE_AFTER_S, atomic_path, remove_stale_temporaries
from microbeam.resultset import MANIFEST, begin_result_set, check_result_set, finish_result_set

# a short reproduction written into argv[1]; the process SIGKILLs itself once argv[3] files are written
WRITER = """
import os, signal, sys
from microbeam.paper import reproduce as rp
out, t, kill_after = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
res = rp.run_reproduction(settings=rp.ReproduceSettings(t_fig2=t, t_fig3=t, t_fig4=t, n_save=51),
                          progress=False)
written = []
def wrote(path):
    written.append(path)
    if len(written) == kill_after:
        os.kill(os.getpid(), signal.SIGKILL)
rp.write_reproduction(res, out, on_write=wrote)
"""


def _write(out: Path, t_end: float, kill_after: int) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-W", "ignore", "-c", WRITER, str(out), repr(t_end), str(kill_after)]
    return subprocess.run(argv, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_a_sigkilled_reproduce_over_a_complete_run_is_never_taken_for_complete(tmp_path) -> None:
    out = tmp_path / "out"
    first = _write(out, 2e-4, 0)
    assert first.returncode == 0, first.stderr
    assert check_result_set(out) == []
    old = json.loads((out / "summary.json").read_text())
    killed = _write(out, 3e-4, 2)  # killed after figure2.png and figure2.pdf are new
    assert killed.returncode == -signal.SIGKILL
    assert (out / "figure2.png").stat().st_mtime > (out / "figure3.png").stat().st_mtime  # a mixed set
    assert (out / "figure3.nc").is_file()  # old files remain beside the new ones ...
    assert not (out / "summary.json").exists() and not (out / "report.html").exists()
    problems = check_result_set(out)  # ... but nothing says complete
    assert len(problems) == 1 and MANIFEST in problems[0] and "did not finish" in problems[0]
    assert old["settings"]["t_fig2"] == 2e-4


def test_a_changed_or_missing_file_fails_the_check(tmp_path) -> None:
    out = tmp_path / "set"
    begin_result_set(out, ["summary.json"])
    files = []
    for name in ("a.txt", "b.txt", "summary.json"):
        (out / name).write_text(name)
        files.append(out / name)
    finish_result_set(out, files, kind="test")
    assert check_result_set(out) == []
    (out / "a.txt").write_text("other")
    (out / "b.txt").unlink()
    assert check_result_set(out) == ["a.txt differs from the file the run wrote (SHA-256 mismatch)",
                                     "b.txt is listed in MANIFEST.json but missing"]
    (out / MANIFEST).write_text("{")
    assert "cannot be read" in check_result_set(out)[0]
    begin_result_set(out, ["summary.json"])  # a new run starts: the old markers go first
    assert not (out / "summary.json").exists() and not (out / MANIFEST).exists()


HOLDER = """
import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR)
fcntl.lockf(fd, fcntl.LOCK_EX)
print("locked", flush=True)
time.sleep(600)
"""


def test_stale_temporaries_are_removed_and_live_ones_kept(tmp_path) -> None:
    old = time.time() - 2 * STALE_AFTER_S
    stale = tmp_path / ".figure2.nc.ab12cd_9.tmp"
    live = tmp_path / ".figure3.nc.zz99yy00.tmp"
    young = tmp_path / ".figure4.nc.qwertyui.tmp"
    other = tmp_path / ".notes.tmp"  # not a name atomic_path makes
    for f in (stale, live, young, other):
        f.write_text("partial")
    for f in (stale, live, other):
        os.utime(f, (old, old))
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(live)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"  # a writer alive in another process
        assert remove_stale_temporaries(tmp_path) == [stale]
        assert live.exists() and young.exists() and other.exists()
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
    assert remove_stale_temporaries(tmp_path) == [live]  # its writer died: now it is stale
    with atomic_path(tmp_path / "figure4.nc") as tmp:  # a write of the same name leaves young alone
        Path(tmp).write_text("complete")
    assert young.exists() and (tmp_path / "figure4.nc").read_text() == "complete"


def test_a_full_disk_during_a_netcdf_write_is_one_os_error(tmp_path, monkeypatch) -> None:
    import errno
    import shutil

    import numpy as np
    import xarray as xr

    from microbeam.io import write_netcdf_atomic

    ds = xr.Dataset({"a": ("x", np.arange(1000.0))})
    usage = shutil.disk_usage(tmp_path)

    def full(*_args, **_kw):  # the disk fills up while HDF5 writes
        monkeypatch.setattr(shutil, "disk_usage", lambda _p: usage._replace(free=0))
        raise RuntimeError("NetCDF: HDF error")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", full)
    with pytest.raises(OSError) as info:
        write_netcdf_atomic(ds, tmp_path / "f.nc")
    assert info.value.errno == errno.ENOSPC and "no space left on the device while writing" in str(info.value)
    assert list(tmp_path.iterdir()) == []  # no temporary left
    with pytest.raises(OSError) as info:  # and the next write is refused before it starts
        write_netcdf_atomic(ds, tmp_path / "g.nc")
    assert "about 8000 bytes needed, 0 free" in str(info.value)
