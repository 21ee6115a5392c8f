"""One status vocabulary: results carry :class:`Status`, files carry its label (issue 19, item 3)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import xarray as xr

from microbeam.errors import ConfigError
from microbeam.integrate import Status
from microbeam.integrate.status import RUNNING

SRC = Path(__file__).resolve().parents[2] / "src" / "microbeam"


def test_running_is_a_member_but_never_an_outcome():
    assert Status.RUNNING == RUNNING == -3 and isinstance(RUNNING, int)
    assert Status.RUNNING.label == "running" and not Status.RUNNING.success
    assert Status.RUNNING not in Status.outcomes()
    assert -3 not in Status.labels() and "running" not in Status.describe_codes()
    assert "Still integrating" in Status.RUNNING.message(1.0, 2.0)


def test_success_is_a_property_of_exactly_one_member():
    assert [s for s in Status if s.success] == [Status.SUCCESS]


@pytest.mark.parametrize("status", list(Status))
def test_labels_and_outcomes_read_back(status):
    assert Status.from_label(status.label) is status
    assert Status.from_label(status.outcome).outcome == status.outcome
    assert Status.from_label(status) is status


def test_nonfinite_outcome_reads_as_diverged():
    assert Status.from_label(Status.NONFINITE.outcome) is Status.DIVERGED


def test_an_unknown_label_is_refused_with_the_valid_ones():
    with pytest.raises(ConfigError, match=r"Unknown status label 'ok'; valid labels are running, "):
        Status.from_label("ok")


def test_status_of_reads_a_dataset_attribute():
    ds = xr.Dataset(attrs={"status": "max_steps"})
    assert Status.of(ds) is Status.MAX_STEPS


def test_no_status_string_is_compared_in_the_sources():
    """Labels are words of files: code compares members, never the strings."""
    pattern = re.compile(r"""[=!]=\s*["'](success|diverged|max_steps|nonfinite|step_underflow)["']""")
    hits = [f"{p.relative_to(SRC)}:{i}" for p in SRC.rglob("*.py")
            for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if pattern.search(line)]
    assert hits == []
