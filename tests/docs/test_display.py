"""Jupyter displays: ``_repr_html_`` of gains, certificates, robustness and Monte Carlo results."""

from __future__ import annotations

import html.parser
from dataclasses import dataclass

import numpy as np
import pytest

from microbeam.control import DEFAULT_GAINS, Gains, check_gains
from microbeam.display import HtmlRepr, format_value, key_unit, to_html
from microbeam.robustness import Uniform, critical_perturbations, monte_carlo


class _Cells(html.parser.HTMLParser):
    """Rows of the top-level table: [quantity, value text, unit, meaning]."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[list[str]] = []
        self.depth = 0
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag == "table":
            self.depth += 1
        if tag == "tr" and self.depth == 1:
            self.rows.append([])
        if tag == "td" and self.depth == 1:
            self.rows[-1].append("")

    def handle_endtag(self, tag):
        if tag == "table":
            self.depth -= 1

    def handle_data(self, data):
        if self.depth >= 1 and self.rows and self.rows[-1]:
            self.rows[-1][-1] += data


def table(obj) -> dict[str, list[str]]:
    p = _Cells()
    p.feed(obj._repr_html_())
    assert p.tags.count("table") >= 1 and p.tags[0] == "table"
    return {r[0]: r[1:] for r in p.rows if r}


def test_gains(model):
    rows = table(DEFAULT_GAINS)
    assert rows["abar"][:2] == ["(1, 1.9136, 1)", "1"]
    assert "eq. 10" in rows["abar"][2] and "eq. 14" in rows["omegabar"][2]
    batch = Gains(abar=(1.0, np.array([1.8, 1.9]), 1.0), epsbar=1.0, omegabar=0.2)
    assert "1.8" in batch._repr_html_()


def test_certificate(model):
    good = check_gains(model, DEFAULT_GAINS)._repr_html_()
    assert "valid: yes" in good and "\u2714" in good
    for eq in ("eq22", "eq23", "eq24", "eq25", "eq26_eps", "eq26_a3", "eq26_det", "eq26_D"):
        assert eq in good
    assert "N^2 kg^2 m^2 / rad^2" in good and "1/(kg^2 m^2)" in good  # each condition's unit
    bad = check_gains(model, Gains(abar=(1.0, 2.1, 1.0), epsbar=1.0, omegabar=0.2))._repr_html_()
    assert "valid: no" in bad and "\u2718" in bad
    rows = table(check_gains(model, DEFAULT_GAINS))
    assert rows["convex_interval_m"][:2] == ["(-inf, inf)", "m"]


def test_robustness_and_monte_carlo(model, ctrl):
    r = critical_perturbations(model, ctrl, "length", n_grid=61)
    rows = table(r)
    assert rows["critical_lower"][1] == "1"
    assert float(rows["critical_lower"][0]) == pytest.approx(-0.075, abs=1e-3)
    assert rows["frequency_lower_rad_s"][1] == "rad/s"
    assert rows["crossing_lower"][0] == "hopf"
    assert "stable" in rows["nominal"][0] and "\u2714" in rows["nominal"][0]
    assert rows["deltas"][0].startswith("61 values in [-0.5, 0.5]")
    assert rows["paper_condition.paper_fails"][1] == "count"
    mc = monte_carlo(model, ctrl, {"length": Uniform(-0.1, 0.1)}, n_samples=500, seed=0)
    rows = table(mc)
    assert float(rows["probability_stable"][0]) == pytest.approx(mc.probability)
    assert rows["nominal_max_real_rad_s"][1] == "1/s" and rows["omega1_rad_s"][1] == "rad/s"
    assert rows["max_real_over_omega1_quantiles.median"][1] == "1"  # a quantile takes its parent's unit
    assert "P(stable)" in mc._repr_html_()


def test_tuning_result_opts_in():
    """The tuning result shows a table like the others (the same renderer of its ``to_dict()``)."""
    from microbeam.control.tune.result import TuneResult

    assert issubclass(TuneResult, HtmlRepr)


def test_one_renderer_for_any_result():
    @dataclass
    class Made(HtmlRepr):
        """A made-up result <with markup>."""

        def to_dict(self):
            return {"valid": False, "peak_m": 1.5e-7, "settle_s": 0.002,
                    "freq_rad_s": 3.0,
                    "label": "<b>x</b>", "z": {"real": 1.0, "imag": -2.0}, "grid": list(range(10)),
                    "flags": [True] * 7 + [False],
                    "rows": [{"a": 1, "holds": True}, {"a": 2, "holds": False}]}

    page = Made()._repr_html_()
    assert page == to_html(Made())
    assert "&lt;with markup&gt;" in page and "<b>x</b>" not in page and "&lt;b&gt;x&lt;/b&gt;" in page
    rows = table(Made())
    assert rows["peak_m"] == ["1.5e-07", "m", ""] and rows["settle_s"][1] == "s"
    assert rows["freq_rad_s"][1] == "rad/s"
    assert rows["z"][0] == "1-2j" and rows["grid"][0] == "10 values in [0, 9]"
    assert rows["flags"][0] == "8 flags, 7 true"
    assert "valid: no" in page


def test_formatting_and_units():
    assert format_value(None) == "none" and format_value(np.float64(2.0)) == "2"
    assert format_value(np.array([[1.0, 2.0], [3.0, 4.0]])) == "(1, 2); (3, 4)"
    assert format_value(complex(1, 2)) == "1+2j" and format_value(np.int64(3)) == "3"
    assert key_unit("abar2") == "1" and key_unit("eps") == "N m/rad^2" and key_unit("max_real_rad_s") == "1/s"
    assert key_unit("unknown") == ""
    assert key_unit("worst_case_decay_rate_1_s") == "1/s" and key_unit("peak_torque_N_m") == "N m"
