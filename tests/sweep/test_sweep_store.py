"""The sweep's Zarr store: round trip through xarray, exactly-once commits, resume, refusals."""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from microbeam.errors import ConfigError, StoreMismatchError
from microbeam.integrate import Status
from microbeam.sweep import runner
from microbeam.sweep.evaluate import evaluate_chunk
from microbeam.sweep.outputs import output_variables
from microbeam.sweep.spec.reader import spec_from_canonical, spec_from_toml
from microbeam.sweep.store import SweepStore, open_store

SPEC = """
[sweep]
design = "random"
samples = 50
seed = 5
chunk_size = 12

[plant]
modes = 2

[horizon]
periods = 2

[solver]
coarse_points = 4

[gains]
abar2 = { min = 1.0, max = 2.8 }
omegabar = { min = 0.0, max = 0.4 }

[device]
length = { min = -0.05, max = 0.05, target = "both" }

[initial]
q_f0 = { min = "0.5e-7 m", max = "1.5e-7 m" }
"""


@pytest.fixture(scope="module")
def spec():
    return spec_from_toml(SPEC, source="store-test")


@pytest.fixture(scope="module")
def reference(spec):
    """Outputs of every chunk evaluated directly."""
    return [evaluate_chunk(spec, i) for i in range(spec.n_chunks)]


def chunk_files(path: Path, chunk: int) -> dict[str, int]:
    """Modification times [ns] of the files that hold chunk ``chunk`` of every per-sample array."""
    out = {}
    for var in path.iterdir():
        c = var / "c" / str(chunk)
        if (var / "zarr.json").is_file() and c.exists():
            files = [c] if c.is_file() else [f for f in c.rglob("*") if f.is_file()]
            for f in files:
                out[str(f.relative_to(path))] = f.stat().st_mtime_ns
    return out


def assert_matches_reference(ds: xr.Dataset, spec, reference) -> None:
    for res in reference:
        for name, values in res.outputs.items():
            np.testing.assert_array_equal(ds[name].values[res.start : res.stop], values, err_msg=name)


def test_round_trip_through_xarray(tmp_path, spec, reference) -> None:
    path = tmp_path / "r.zarr"
    st, created = open_store(path, spec, resume=False)
    assert created and st.pending_chunks() == list(range(spec.n_chunks))
    # before any chunk: the inputs are there, the outputs are fill values
    ds0 = xr.open_zarr(path)
    inp = spec.inputs()
    for name, values in inp.items():
        np.testing.assert_array_equal(ds0[name].values, values)
        assert ds0[name].dims == ("sample",)
    assert np.all(np.isnan(ds0["q_f_peak"].values)) and np.all(ds0["status"].values == Status.NOT_COMPUTED)
    rep = runner.run_sweep(spec, path, resume=True, progress=False)
    assert rep.complete and rep.chunks_computed == spec.n_chunks and rep.chunks_skipped == 0
    ds = xr.open_zarr(path)
    assert ds.sizes["sample"] == spec.n_samples and ds.sizes["state"] == 6 and ds.sizes["coarse"] == 4
    np.testing.assert_array_equal(ds["sample"].values, np.arange(spec.n_samples))
    np.testing.assert_array_equal(ds["evaluated_index"].values, ds["sample"].values)
    np.testing.assert_array_equal(ds["chunk_commits"].values, np.ones(spec.n_chunks))
    np.testing.assert_allclose(ds["coarse_fraction"].values, np.linspace(0, 1, 4))
    for name, values in inp.items():
        np.testing.assert_array_equal(ds[name].values, values)
    assert_matches_reference(ds, spec, reference)
    assert set(output_variables(spec)) <= set(ds.data_vars)
    assert ds["q_f_peak"].attrs["units"] == "m" and ds["tau_peak"].attrs["units"] == "N m"
    assert ds["d_length"].attrs["role"] == "input" and "both" in ds["d_length"].attrs["long_name"]
    assert ds.attrs["spec_hash"] == spec.hash and ds.attrs["complete"] == 1
    assert ds.attrs["spec_text"] == SPEC
    assert spec_from_canonical(json.loads(ds.attrs["spec_json"])).hash == spec.hash
    assert SweepStore.open(path).spec.hash == spec.hash  # spec rebuilt from the store
    codes, counts = np.unique(ds["status"].values, return_counts=True)
    names = [Status.labels()[int(c)] for c in codes]
    assert rep.status_counts == {n: int(k) for n, k in zip(names, counts, strict=True)}
    assert sum(rep.status_counts.values()) == spec.n_samples


def test_interrupted_sweep_resumes_without_recomputing(tmp_path, spec, reference, monkeypatch) -> None:
    path = tmp_path / "i.zarr"
    evaluated: list[int] = []
    real = runner.evaluate_chunk

    def counting(s, i):
        evaluated.append(i)
        return real(s, i)

    monkeypatch.setattr(runner, "evaluate_chunk", counting)

    class SimulatedCrashError(Exception):
        pass

    def crash_after_two(res):
        if res.chunk == 1:
            raise SimulatedCrashError

    with pytest.raises(SimulatedCrashError):
        runner.run_sweep(spec, path, progress=False, on_commit=crash_after_two)
    st = SweepStore.open(path, spec)
    assert st.pending_chunks() == list(range(2, spec.n_chunks)) and not st.complete
    assert not xr.open_zarr(path).attrs["complete"]
    before = {i: chunk_files(path, i) for i in (0, 1)}
    assert before[0] and before[1]
    # a chunk whose outputs were written but not committed (a crash between the two)
    garbage = {k: np.full_like(v, 7) for k, v in reference[2].outputs.items()}
    for name, v in garbage.items():
        st._group[name][reference[2].start : reference[2].stop] = v
    leftover = path / "status" / "c" / "3.0123abcd.partial"  # as a writer killed mid-file leaves it
    leftover.parent.mkdir(parents=True, exist_ok=True)
    leftover.write_bytes(b"half")
    evaluated.clear()
    rep = runner.run_sweep(spec, path, resume=True, progress=False)
    assert not leftover.exists()
    assert evaluated == list(range(2, spec.n_chunks))  # committed chunks are not recomputed
    assert rep.chunks_computed == spec.n_chunks - 2 and rep.chunks_skipped == 2 and rep.complete
    assert {i: chunk_files(path, i) for i in (0, 1)} == before  # nor rewritten
    ds = xr.open_zarr(path)
    np.testing.assert_array_equal(ds["chunk_commits"].values, np.ones(spec.n_chunks))
    np.testing.assert_array_equal(ds["evaluated_index"].values, np.arange(spec.n_samples))
    assert_matches_reference(ds, spec, reference)
    assert ds.attrs["complete"] == 1
    # resuming a complete store computes nothing
    evaluated.clear()
    rep2 = runner.run_sweep(spec, path, resume=True, progress=False)
    assert evaluated == [] and rep2.chunks_computed == 0 and rep2.complete


def test_committed_chunks_are_never_rewritten(tmp_path, spec, reference) -> None:
    st = SweepStore.create(tmp_path / "w.zarr", spec)
    st.write_chunk(reference[0])
    with pytest.raises(StoreMismatchError, match="already committed"):
        st.write_chunk(reference[0])
    bad = type(reference[1])(chunk=1, start=0, stop=12, outputs=reference[1].outputs, seconds=0.0)
    with pytest.raises(StoreMismatchError, match="expects"):
        st.write_chunk(bad)
    assert st.chunk_commits().tolist() == [1] + [0] * (spec.n_chunks - 1)


def test_existing_store_needs_resume(tmp_path, spec) -> None:
    path = tmp_path / "e.zarr"
    SweepStore.create(path, spec)
    with pytest.raises(ConfigError, match=r"already exists; pass --resume .* or choose a new --store path"):
        runner.run_sweep(spec, path, progress=False)
    with pytest.raises(ConfigError, match="already exists"):
        SweepStore.create(path, spec)


def test_mismatched_spec_is_refused(tmp_path, spec) -> None:
    path = tmp_path / "m.zarr"
    SweepStore.create(path, spec)
    other = spec_from_toml(SPEC.replace("periods = 2", "periods = 3").replace("seed = 5", "seed = 6"))
    with pytest.raises(StoreMismatchError) as info:
        runner.run_sweep(other, path, resume=True, progress=False)
    msg = str(info.value)
    assert spec.hash[:12] in msg and other.hash[:12] in msg
    assert "horizon.periods" in msg and "seed" in msg and "new --store path" in msg
    assert SweepStore.open(path, spec).pending_chunks() == list(range(spec.n_chunks))  # untouched


def test_a_spec_that_states_no_chunk_size_resumes_a_store_with_its_own(tmp_path, spec) -> None:
    path = tmp_path / "c.zarr"
    SweepStore.create(path, spec)  # chunk_size = 12, stated
    unstated = spec_from_toml(SPEC.replace("chunk_size = 12\n", ""), source="no-chunk-size")
    assert unstated.chunk_size != spec.chunk_size and unstated.hash != spec.hash  # the parser's default
    st = SweepStore.open(path, unstated)
    assert st.spec.chunk_size == 12 and st.spec.hash == spec.hash
    other = spec_from_toml(SPEC.replace("chunk_size = 12", "chunk_size = 10"))
    with pytest.raises(StoreMismatchError, match="chunk_size"):
        SweepStore.open(path, other)  # a stated chunk size is the user's: a mismatch
    built = spec_from_canonical({**spec.to_dict(), "chunk_size": 10})
    with pytest.raises(StoreMismatchError, match="chunk_size"):
        SweepStore.open(path, built)  # no TOML text: nothing says the size was left to the default


def test_paths_that_are_not_stores_are_refused(tmp_path, spec) -> None:
    plain = tmp_path / "plain"
    plain.mkdir()
    (tmp_path / "file.zarr").write_text("x")
    foreign = tmp_path / "foreign.zarr"
    foreign.mkdir()
    (foreign / "zarr.json").write_text('{"attributes": {"format": "other"}}')
    for p in (plain, tmp_path / "file.zarr", foreign):
        for resume in (False, True):
            with pytest.raises(ConfigError, match="is not a microbeam sweep store"):
                open_store(p, spec, resume=resume)


def test_resume_creates_a_missing_store_and_ignores_leftovers(tmp_path, spec) -> None:
    (tmp_path / ".n.zarr.abc.creating").mkdir()  # a creation killed before its rename
    st, created = open_store(tmp_path / "n.zarr", spec, resume=True)
    assert created and st.pending_chunks() == list(range(spec.n_chunks))
    assert sorted(p.name for p in tmp_path.iterdir()) == [".n.zarr.abc.creating", "n.zarr"]


def test_a_store_being_written_is_locked(tmp_path, spec) -> None:
    path = tmp_path / "l.zarr"
    SweepStore.create(path, spec)
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another writer holds the store
        with pytest.raises(ConfigError, match="being written by another sweep process"):
            runner.run_sweep(spec, path, resume=True, progress=False)
    finally:
        os.close(fd)
    rep = runner.run_sweep(spec, path, resume=True, progress=False)  # the lock is released with the fd
    assert rep.complete


def test_a_root_rebuild_waits_for_the_writer_lock(spec, tmp_path):
    """A resume that must rebuild the root zarr.json is refused while another writer holds the store,
    and leaves the store as it was (the rebuild runs under the lock)."""
    path = tmp_path / "r.zarr"
    runner.run_sweep(spec, path, progress=False)
    (path / "zarr.json").unlink()
    before = sorted(p.name for p in path.iterdir())
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another writer holds the store
        with pytest.raises(ConfigError, match="being written by another sweep process"):
            runner.run_sweep(spec, path, resume=True, progress=False)
        assert sorted(p.name for p in path.iterdir()) == before and not (path / "zarr.json").exists()
    finally:
        os.close(fd)
    rep = runner.run_sweep(spec, path, resume=True, progress=False)
    assert rep.complete and (path / "zarr.json").is_file()


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"cluster": "local:2", "scheduler": "tcp://x:1"}, "were both given"),
        ({"cluster": "local:2", "workers": 2}, "cannot be combined"),
        ({"cluster": "local:0"}, "local:N with N >= 1"),
        ({"cluster": "remote:2"}, "is not understood"),
        ({"workers": 0}, "--workers 0 must be an integer"),
        ({"workers": 10_000}, "must be an integer in [1,"),
    ],
)
def test_runner_options_are_checked(tmp_path, spec, kwargs, fragment) -> None:
    with pytest.raises(ConfigError) as info:
        runner.run_sweep(spec, tmp_path / "o.zarr", progress=False, **kwargs)
    assert fragment in str(info.value)
    assert not (tmp_path / "o.zarr").exists()  # refused before anything is written


def test_in_process_workers_and_progress(tmp_path, spec, reference) -> None:
    import numba

    seen = []
    before = numba.get_num_threads()
    rep = runner.run_sweep(
        spec,
        tmp_path / "p.zarr",
        workers=1,
        progress=True,
        on_commit=lambda r: seen.append((r.pid, r.threads)),
    )
    assert rep.complete and rep.runner == "in-process" and rep.samples_per_second > 0
    assert seen == [(os.getpid(), 1)] * spec.n_chunks
    assert numba.get_num_threads() == before
    assert_matches_reference(xr.open_zarr(tmp_path / "p.zarr"), spec, reference)
