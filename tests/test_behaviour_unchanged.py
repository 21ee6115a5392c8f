"""Every CLI command prints and writes what version 0.1.0 did (``scripts/behaviour_snapshot.py``).

Each case of the script's :data:`CASES` is rerun and compared with the recording in
``tests/data/golden-0.1.0``: the same JSON keys and numbers to round-off, the same data
variables in the files written; the differences that are the point of a change are listed,
with the reason, in the script's ``INTENDED_CHANGES``. The slow ``reproduce`` case is compared
on the session's reproduction (the one ``tests/reproduce/test_reproduce.py`` reads) instead of
a second run.
"""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import pytest

from microbeam.io import to_jsonable

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "golden-0.1.0"


def _load_snapshot_script():
    """Import ``scripts/behaviour_snapshot.py`` (the scripts directory is not a package)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        return importlib.import_module("behaviour_snapshot")
    finally:
        sys.path.remove(str(ROOT / "scripts"))


snapshot = _load_snapshot_script()
FAST_CASES = [case for case in snapshot.CASES if case[0] not in snapshot.SLOW]


def test_the_recording_covers_every_case():
    names = [name for name, _ in snapshot.CASES]
    assert len(set(names)) == len(names)
    assert {p.stem for p in GOLDEN.glob("*.json")} == set(names)
    for name, files in snapshot.FILES.items():
        for f in files:
            assert (GOLDEN / f"{name}__{snapshot._file_key(f)}.npz").is_file(), (name, f)
    assert {"reproduce"} == snapshot.SLOW
    # every intended change names a recorded case and says why
    assert all(case in names and why for (case, _), why in snapshot.INTENDED_CHANGES.items())


def _declared(name: str) -> set:
    return {key for key in snapshot.INTENDED_CHANGES if key[0] == name}


@pytest.mark.parametrize("case", FAST_CASES, ids=[name for name, _ in FAST_CASES])
def test_command_behaviour_unchanged(case):
    problems, intended, used = snapshot.compare(GOLDEN, [case])
    assert problems == []
    # every intended change declared for the case still happens (no stale entry hides a future change)
    assert used == _declared(case[0]), sorted(_declared(case[0]) - used)
    assert len(intended) >= len(used)


def test_reproduce_behaviour_unchanged(reproduction, monkeypatch):
    """``microbeam reproduce --out DIR --json``, compared on the session's reproduction of DIR."""
    out, summary = reproduction
    (case,) = [c for c in snapshot.CASES if c[0] == "reproduce"]
    assert case[1] == ["reproduce", "--out", "{tmp}/repro", "--json"]

    def precomputed(argv, tmp):
        # what the command prints (print_json of the summary) and writes (the files, under {tmp}/repro)
        assert argv == case[1]
        (tmp / "repro").symlink_to(out, target_is_directory=True)
        return 0, json.loads(json.dumps(to_jsonable(summary), indent=2))

    monkeypatch.setattr(snapshot, "_run", precomputed)
    problems, _, used = snapshot.compare(GOLDEN, [case])
    assert problems == []
    assert used == _declared("reproduce"), sorted(_declared("reproduce") - used)


def test_the_comparison_sees_real_changes():
    """The comparator is not blind: small physical entries of SI matrices and vectors count, and an
    intended-change entry accepts only a bounded numeric difference of its own kind."""
    model = json.loads((GOLDEN / "model.json").read_text())["stdout"]
    design = json.loads((GOLDEN / "design.json").read_text())["stdout"]
    assert snapshot.diff_json(model, json.loads(json.dumps(model))) == []
    changed = json.loads(json.dumps(model))
    changed["mass_matrix"][-1][-1] *= 1.002  # the hub's modal mass (3.5e-17 beside 1e-10), 0.2 %
    assert snapshot.diff_json(model, changed) != []
    changed = json.loads(json.dumps(model))
    changed["mass_matrix"][0][1] *= 1.0 + 1e-6  # a physical coupling, not round-off
    assert snapshot.diff_json(model, changed) != []
    eig = design["hessian_eigenvalues"]
    for i in range(len(eig)):  # every eigenvalue counts, the smallest (~1e-17) included
        changed = json.loads(json.dumps(design))
        changed["hessian_eigenvalues"][i] *= 1.0 + 1e-6
        assert snapshot.diff_json(design, changed) != [], i
    # bounded entries: within the bound accepted, beyond it or of another kind refused
    assert snapshot.intended_entry("simulate_cl", "cl.nc:q_f", 5e-8)
    assert snapshot.intended_entry("simulate_cl", "cl.nc:q_f", 1e-3) is None
    assert snapshot.intended_entry("simulate_cl", "cl.nc", None) is None  # a variable gone or new
    assert snapshot.intended_entry("reproduce", "repro/figure4_-0.09.nc:q_f", 2e-5)
    assert snapshot.intended_entry("reproduce", "repro/figure2.nc:q_f", 2e-5) is None
    assert snapshot.intended_entry("simulate_cl", ".n_accepted", None)  # an exact entry takes any change
    assert snapshot.intended_entry("model", ".mass_matrix[0][1]", 0.0) is None
