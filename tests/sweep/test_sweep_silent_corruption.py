"""Silent corruption of a store's inputs, root metadata and commit records (issue 24), real processes.

* a flipped bit in an input chunk (``abar2``) or the ``sample`` coordinate: the resume finds it,
  rewrites the chunk from the spec and recomputes that chunk's outputs;
* the root ``zarr.json`` deleted: the resume rebuilds it from the spec (every committed result is
  kept); without ``--resume``, or with another spec, a one-line message says how to recover;
* a commit record set to a garbage byte: not a commit; rechecked against the digests.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from sweep_cli import alter, assert_matches_fresh_evaluation, commit_mtimes, sweep


@pytest.mark.parametrize("rel", ["abar2/c/1", "sample/c/2"])
def test_a_flipped_bit_in_an_input_chunk_is_rewritten_and_its_chunk_recomputed(store, small_grid_spec,
                                                                               rel) -> None:
    chunk = int(rel.rsplit("/", 1)[1])
    name = rel.split("/")[0]
    before = commit_mtimes(store)
    alter(store / rel)
    r = sweep(small_grid_spec, "--store", store, "--resume")
    assert r.returncode == 0, r.stderr
    assert f"repaired: chunk {chunk}: input(s) {name} differ from the spec (a damaged chunk file); rewrote " \
           f"it from the spec." in r.stdout, r.stdout
    assert f"repaired: chunk {chunk}: its inputs were damaged, so its outputs may be too; recomputed it." \
           in r.stdout, r.stdout
    assert "computed 1 chunk(s)" in r.stdout
    after = commit_mtimes(store)
    assert {i: t for i, t in after.items() if i != chunk} == {i: t for i, t in before.items() if i != chunk}
    assert_matches_fresh_evaluation(store, small_grid_spec)
    with xr.open_zarr(store) as ds:
        assert ds["sample"].values.tolist() == list(range(ds.sizes["sample"]))
    again = sweep(small_grid_spec, "--store", store, "--resume")
    assert "repaired" not in again.stdout and "computed 0 chunk(s)" in again.stdout


def test_a_deleted_root_zarr_json_is_rebuilt_from_the_spec(store, small_grid_spec, tmp_path) -> None:
    outputs = {f: f.stat().st_mtime_ns for f in (store / "status" / "c").iterdir()}
    (store / "zarr.json").unlink()
    plain = sweep(small_grid_spec, "--store", store)
    assert plain.returncode == 2
    assert plain.stderr.strip() == (
        f"microbeam: error: store {str(store)!r} has lost its root metadata (zarr.json); its results are "
        f"intact: run the sweep again with --resume and the spec the store was created with to rebuild it.")
    other = tmp_path / "other.toml"
    other.write_text(small_grid_spec.read_text().replace("1.9136", "1.95"))
    wrong = sweep(other, "--store", store, "--resume")
    assert wrong.returncode == 2 and not (store / "zarr.json").exists()
    assert wrong.stderr.strip() == (
        f"microbeam: error: store {str(store)!r} has lost its root metadata (zarr.json) and its arrays are "
        f"not those of the given spec; resume with the spec the store was created with to rebuild it.")
    r = sweep(small_grid_spec, "--store", store, "--resume")
    assert r.returncode == 0, r.stderr
    assert "repaired: the store's root metadata (zarr.json) was missing; rebuilt it from the spec" in r.stdout
    assert "computed 0 chunk(s)" in r.stdout and "complete." in r.stdout
    assert {f: f.stat().st_mtime_ns for f in (store / "status" / "c").iterdir()} == outputs
    assert_matches_fresh_evaluation(store, small_grid_spec)


@pytest.mark.parametrize(("garbage", "action"), [(b"\x37", "re-committed it without recomputing"),
                                                 (b"\xff", "re-committed it without recomputing")])
def test_a_garbage_commit_record_is_not_a_commit(store, small_grid_spec, garbage, action) -> None:
    (store / "chunk_commits" / "c" / "1").write_bytes(garbage)
    value = int(np.frombuffer(garbage, dtype=np.int8)[0])
    r = sweep(small_grid_spec, "--store", store, "--resume")
    assert r.returncode == 0, r.stderr
    assert f"repaired: chunk 1: its commit record held the invalid value {value} (not 0 or 1) but its " \
           f"outputs are complete and match their digests; {action}." in r.stdout, r.stdout
    assert (store / "chunk_commits" / "c" / "1").read_bytes() == b"\x01"


def test_a_garbage_commit_record_of_a_damaged_chunk_is_recomputed(store, small_grid_spec) -> None:
    (store / "chunk_commits" / "c" / "0").write_bytes(b"\x05")
    alter(store / "energy_ratio" / "c" / "0")
    r = sweep(small_grid_spec, "--store", store, "--resume")
    assert r.returncode == 0, r.stderr
    assert "repaired: chunk 0: its commit record held the invalid value 5 (not 0 or 1); recomputed it." \
           in r.stdout, r.stdout
    assert "computed 1 chunk(s)" in r.stdout
    assert_matches_fresh_evaluation(store, small_grid_spec)
