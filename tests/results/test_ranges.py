"""One range type (:class:`microbeam.ranges.Range`) behind every spelling of a range."""

from __future__ import annotations

import numpy as np
import pytest

from microbeam.control.tune.uncertainty import parse_uncertainty
from microbeam.errors import ParameterError
from microbeam.ranges import Range
from microbeam.robustness.ranges import check_delta_range
from microbeam.sweep.spec.dimension import Dimension


@pytest.mark.parametrize("text", ["-0.1:0.1:5", "-0.1 0.1 5", " -0.1 : 0.1 : 5 "])
def test_text_spellings_read_as_one_range(text):
    assert Range.parse(text) == Range(-0.1, 0.1, 5) == Range.from_mapping({"min": -0.1, "max": 0.1, "num": 5})


def test_a_range_unpacks_as_its_ends_and_makes_its_grid():
    lo, hi = Range(1.0, 100.0, 3, "log")
    assert (lo, hi) == (1.0, 100.0)
    np.testing.assert_allclose(Range(1.0, 100.0, 3, "log").grid(), [1.0, 10.0, 100.0])
    np.testing.assert_allclose(Range(-1.0, 1.0).grid(5), [-1.0, -0.5, 0.0, 0.5, 1.0])
    np.testing.assert_allclose(Range(2.0, 4.0).sample(np.array([0.0, 0.5])), [2.0, 3.0])
    assert Range(0.0, 1.0).contains(0.5) and not Range(0.0, 1.0).contains(1.5)
    assert Range(0.0, 1.0, 3).to_dict() == {"min": 0.0, "max": 1.0, "num": 3, "scale": "linear"}


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((1.0, 0.0), r"finite ends with lo <= hi"),
        ((0.0, np.inf), r"finite ends"),
        (("a", 1.0), r"needs two numbers"),
        ((0.0, 1.0, 0), r"num = 0 must be an integer >= 1"),
        ((0.0, 1.0, None, "cubic"), r"Unknown range scale 'cubic'; use one of linear, log"),
        ((0.0, 1.0, None, "log"), r"A log range needs lo > 0"),
    ],
)
def test_bad_ranges_are_refused(args, match):
    with pytest.raises(ParameterError, match=match):
        Range(*args)


def test_bad_spellings_are_refused_with_the_way_to_write_them():
    with pytest.raises(ParameterError, match=r"write LO:HI or LO:HI:N"):
        Range.parse("0.1")
    with pytest.raises(ParameterError, match=r"lacks max"):
        Range.from_mapping({"min": 0.0})
    with pytest.raises(ParameterError, match=r"has no num"):
        Range(0.0, 1.0).grid()


def test_the_range_spellings_of_sweeps_tuning_and_robustness_meet_in_range():
    dim = Dimension("d_length", "range", (-0.1, 0.1), num=5)
    assert dim.range == Range(-0.1, 0.1, 5)
    np.testing.assert_array_equal(dim.grid_values(), Range(-0.1, 0.1, 5).grid())
    assert Dimension("q_f0", "fixed", (1e-7,)).range is None
    box = parse_uncertainty("length=-0.1:0.2")
    assert box.ranges == (Range(-0.1, 0.2),)
    assert parse_uncertainty({"length": Range(-0.1, 0.2)}).ranges == box.ranges
    assert check_delta_range(Range(-0.5, 0.5)) == (-0.5, 0.5)
