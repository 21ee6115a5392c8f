"""Damaged stores, lost commit records, leftovers of killed creations and power loss, on real processes.

* a chunk file emptied, deleted, truncated or altered after the sweep: ``--resume`` detects it
  (commit record + CRC-32 digests), recomputes exactly that chunk and says so;
* the commit record deleted: the complete chunks are re-committed without recomputing;
* an array's metadata deleted: restored from the consolidated metadata;
* ``.NAME.*.creating`` directories of killed creations are removed by the next run, those of a
  live creation are left alone;
* power loss: a real sweep runs with ``os.fsync``/``os.replace``/``os.rename``/``os.link`` logged;
  replaying the log against a model of what a power cut keeps shows that a durable commit record
  always implies durable data, at every point of the run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import xarray as xr
from sweep_cli import CLI, ENV, alter, assert_matches_fresh_evaluation, commit_mtimes, sweep

from microbeam.sweep.outputs import output_variables
from microbeam.sweep.spec.reader import load_spec


def _empty(f: Path) -> None:
    f.write_bytes(b"")


def _delete(f: Path) -> None:
    f.unlink()


def _truncate(f: Path) -> None:
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])


def test_damaged_chunks_are_recomputed_and_reported(store, small_grid_spec) -> None:
    """The issue's case (``status/c/0`` emptied: Zstd decompression error), a deleted chunk file
    (zarr would silently read fill values) and an unreadable commit record, in one real resume."""
    before = commit_mtimes(store)
    _empty(store / "status" / "c" / "0")
    _delete(store / "q_f_peak" / "c" / "1")
    _empty(store / "chunk_commits" / "c" / "2")
    r = sweep(small_grid_spec, "--store", store, "--resume")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "repaired: chunk 0: status: its chunk file cannot be read (" in out, out
    assert "repaired: chunk 1: q_f_peak: its values do not match the digest written with the chunk; " \
           "recomputed it." in out, out
    assert "repaired: chunk 2: its commit record cannot be read (" in out, out
    assert "computed 3 chunk(s)" in out and "complete." in out
    assert_matches_fresh_evaluation(store, small_grid_spec)
    assert set(commit_mtimes(store)) == set(before)


@pytest.mark.parametrize(("rel", "damage", "chunk"), [("x_final/c/0/0", _truncate, 0),
                                                      ("energy_ratio/c/0", alter, 0),
                                                      ("status/c/1", alter, 1)],
                         ids=["truncated", "altered", "altered-status"])
def test_truncated_or_altered_chunk_is_recomputed_alone(tmp_path, small_grid_spec, rel, damage, chunk):
    from microbeam.sweep.runner import run_sweep

    spec = load_spec(small_grid_spec)
    path = tmp_path / "t.zarr"
    run_sweep(spec, path, progress=False)
    before = commit_mtimes(path)
    damage(path / rel)
    rep = run_sweep(spec, path, resume=True, progress=False)
    assert [(x.chunk, x.action) for x in rep.repairs] == [(chunk, "recompute")]
    assert rep.repairs[0].reason.startswith(rel.split("/")[0] + ": ")
    assert rep.chunks_computed == 1 and rep.complete
    after = commit_mtimes(path)
    assert {i: t for i, t in after.items() if i != chunk} == {i: t for i, t in before.items() if i != chunk}
    assert_matches_fresh_evaluation(path, small_grid_spec)
    assert run_sweep(spec, path, resume=True, progress=False).repairs == ()  # clean now


def test_lost_commit_record_is_recommitted_without_recomputing(tmp_path, small_grid_spec, run) -> None:
    """The issue: deleting chunk_commits made the resume recompute everything, silently."""
    import shutil

    path = tmp_path / "l.zarr"
    code, _, err = run("sweep", small_grid_spec, "--store", path, "--no-progress")
    assert code == 0, err
    outputs = {f: f.stat().st_mtime_ns for f in (path / "status" / "c").iterdir()}
    shutil.rmtree(path / "chunk_commits")
    code, out, err = run("sweep", small_grid_spec, "--store", path, "--resume", "--no-progress")
    assert code == 0, err
    lines = [ln for ln in out.splitlines() if ln.startswith("repaired:")]
    assert any("metadata of array 'chunk_commits' was missing" in ln for ln in lines), out
    assert sum("re-committed it without recomputing" in ln for ln in lines) == 3, out
    assert "computed 0 chunk(s)" in out and "complete." in out
    assert {f: f.stat().st_mtime_ns for f in (path / "status" / "c").iterdir()} == outputs
    assert_matches_fresh_evaluation(path, small_grid_spec)
    ds = xr.open_zarr(path, consolidated=False)  # the array's own metadata is back on disk
    assert ds["chunk_commits"].values.tolist() == [1, 1, 1]


def test_leftovers_of_killed_creations_are_removed(tmp_path, small_grid_spec, run) -> None:
    """A sweep SIGKILLed while it creates a big store leaves ``.s.zarr.*.creating``; the next run
    removes it and says so, and leaves alone the directory of a creation that is still alive."""
    big = tmp_path / "big.toml"
    big.write_text('[sweep]\ndesign = "random"\nsamples = 3000000\nseed = 1\nchunk_size = 100000\n'
                   '[horizon]\nperiods = 1\n[gains]\nabar2 = { min = 1.5, max = 1.9 }\n')
    store = tmp_path / "s.zarr"
    proc = subprocess.Popen([*CLI, "sweep", str(big), "--store", str(store), "--no-progress"], env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not list(tmp_path.glob(".s.zarr.*.creating")):
            assert proc.poll() is None and time.monotonic() < deadline, "the creation was not seen"
            time.sleep(0.005)
        time.sleep(0.2)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    (dead,) = tmp_path.glob(".s.zarr.*.creating")
    assert not store.exists()
    alive = tmp_path / ".s.zarr.alive.creating"
    alive.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import fcntl, os, sys, time; fd = os.open(sys.argv[1], "
                               "os.O_RDONLY); fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); "
                               "time.sleep(60)", str(alive)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        code, out, err = run("sweep", small_grid_spec, "--store", store, "--no-progress")
    finally:
        holder.kill()
        holder.wait()
        holder.stdout.close()
    assert code == 0, err
    assert f"repaired: {str(dead)!r} was left by a killed store creation; removed it." in out
    assert not dead.exists() and alive.is_dir()


# ------------------------------------------------------------------------------------------------
# Power loss: the order of the durability calls of a real run
# ------------------------------------------------------------------------------------------------
LOGGER = r'''
import json, os, sys
log = open(sys.argv[1], "w")
real = {n: getattr(os, n) for n in ("fsync", "replace", "rename", "link")}

def path_of(fd):
    return os.readlink(f"/proc/self/fd/{fd}")

def fsync(fd):
    real["fsync"](fd)
    log.write(json.dumps(["fsync", path_of(fd)]) + "\n")

def moved(name):
    def f(src, dst, *a, **k):
        real[name](src, dst, *a, **k)
        log.write(json.dumps(["put", os.path.abspath(os.fspath(dst))]) + "\n")
    return f

os.fsync = fsync
for n in ("replace", "rename", "link"):
    setattr(os, n, moved(n))
from microbeam.cli import main
code = main(sys.argv[2:])
log.close()
sys.exit(code)
'''


def test_a_commit_is_durable_only_after_its_data(tmp_path, small_grid_spec) -> None:
    """Replay a real run's log: after a power cut at any event, a chunk whose commit record survives
    has all its data files surviving.

    Model of a power cut (ext4-like, no data journalling): a file put in place by a rename survives
    with its content only if the file was fsynced after the rename *and* its directory was fsynced
    after the rename (the directory entry of a new name).
    """
    script = tmp_path / "logged.py"
    script.write_text(LOGGER)
    log = tmp_path / "events.jsonl"
    store = tmp_path / "p.zarr"
    r = subprocess.run([sys.executable, str(script), str(log), "sweep", str(small_grid_spec), "--store",
                        str(store), "--no-progress"], capture_output=True, text=True, env=ENV)
    assert r.returncode == 0, r.stderr
    events = [json.loads(line) for line in log.read_text().splitlines()]
    spec = load_spec(small_grid_spec)
    root = str(store.resolve())
    data = {i: [] for i in range(spec.n_chunks)}
    for name in (*output_variables(spec), "chunk_seconds", "chunk_digests"):
        for f in (store / name / "c").rglob("*"):
            if f.is_file():
                data[int(f.relative_to(store / name / "c").parts[0])].append(str(f.resolve()))
    commits = {i: str((store / "chunk_commits" / "c" / str(i)).resolve()) for i in range(spec.n_chunks)}

    def durable(path: str, upto: int) -> bool:
        puts = [k for k in range(upto) if events[k] == ["put", path]]
        if not puts:
            return False
        k0 = puts[-1]
        file_ok = any(events[k] == ["fsync", path] for k in range(k0, upto))
        dir_ok = any(events[k] == ["fsync", os.path.dirname(path)] for k in range(k0, upto))
        return file_ok and dir_ok

    assert all(data.values()), data
    checked = 0
    for cut in range(len(events) + 1):
        for i in range(spec.n_chunks):
            if durable(commits[i], cut):
                missing = [f for f in data[i] if not durable(f, cut)]
                assert not missing, (cut, i, missing)
                checked += 1
    assert checked > 0
    assert all(durable(c, len(events)) for c in commits.values())  # every commit durable at the end
    assert any(e == ["fsync", root] for e in events)  # the store directory itself (creation)
