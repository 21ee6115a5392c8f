"""``report.html`` of a study: a self-contained page that puts the answer first and hides no failure.

Each test renders a realistic ``study.json`` dict (or one with parts missing, a confirmation that
did not converge, a proof that found a counterexample, LQR beating the tuned design) and reads the
page back with :mod:`html.parser`: the tags nest, nothing is loaded from the network, every
``data-value`` is the exact JSON value of the input, the best value of each column is the one an
independent ranking of the rows finds, and each hardware limit holds or is violated as the numbers say.
"""

from __future__ import annotations

import base64
import copy
import io
import json
import math
from html.parser import HTMLParser

import pytest
from matplotlib.figure import Figure

from microbeam.errors import ParameterError
from microbeam.io import to_jsonable
from microbeam.report.study import render_study_report, write_study_report

REV = {"commit": "0123abcd", "dirty": False}
VOID = {"meta", "img", "br", "hr", "link", "input", "col", "source", "wbr", "area", "base", "embed", "param",
        "track"}


def _margins(gm: float, pm: float, dm: float, delay) -> dict:
    return {"gain_margin": gm, "gain_margin_db": 20 * math.log10(gm), "phase_margin_deg": pm,
            "disk_margin": dm, "disk_margin_db": 20 * math.log10((2 + dm) / (2 - dm)),
            "disk_phase_deg": math.degrees(2 * math.atan(dm / 2)), "delay_margin_s": delay}


def _row(name, torque, margins, decay, rate, noise=None, region=None, stable=True) -> dict:
    return {"name": name, "peak_torque_N_m": torque, "margins": margins, "worst_case_decay_rate_1_s": decay,
            "min_sample_rate_hz": rate, "noise_rms": noise, "saturation_region": region,
            "stable_on_set": stable}


def study_dict() -> dict:
    """A study of the Table 1 device on a 4-mode plant, as ``microbeam study`` writes it."""
    gains = {"abar": [1.2, 0.9, 1.05], "epsbar": 3.5, "omegabar": 0.8}
    tuned = _row("tuned", 9.6e-11, _margins(0.8, 41.0, 0.6, 3.1e-6), 5200.0, 1.2e6,
                 {"rms_tip_deflection_m": 2e-10, "rms_torque_N_m": 1e-12},
                 {"level_set_q_f0_m": 3e-7, "simulated_q_f0_m": 5e-7})
    lqr = _row("lqr", 9.6e-11, _margins(0.5, 60.0, 1.28, 6.7e-6), 17711.0, 84e3,
               {"rms_tip_deflection_m": 3e-10, "rms_torque_N_m": 8e-13})
    default = _row("default", 1.9e-12, _margins(0.717, 12.0, 0.151, 1.55e-6), -763.0, 317e3, stable=False)
    return {
        "microbeam_version": "0.4.0", "seconds": 123.4,
        "files": ["out/study.json", "out/report.html", "out/decay_over_set.png", "out/confirmation.nc"],
        "study": {"file": "examples/table1.toml", "hash": "sha256:abc123",
                  "device": {"length": 5e-4, "width": 3e-5, "thickness": 3e-6},
                  "uncertainty": {"names": ["length"], "lower": [-0.1], "upper": [0.1]},
                  "plant": {"n_modes": 4, "kinetics": "full", "nonlinearity": "inextensible",
                            "damping_ratio": 0.001},
                  "hardware": {"tau_max_N_m": 1e-10, "sample_rate_hz": 2e6, "delay_samples": 1.0,
                               "delay_s": 5e-7, "sensors": ["q_theta", "tip"], "noise": {"tip_m": 1e-10},
                               "min_disk_margin": 0.3, "min_delay_margin_s": 1e-6},
                  "initial_deflection_m": 1e-7},
        "verdict": "The tuned gains are stable over length -10 % .. +10 % on the 4-mode sampled plant <N=4>.",
        "design": {"name": "tuned", "gains": gains, "converged": False,
                   "optimality": "restarts disagree: objectives -0.416, -0.791", "feasible": True,
                   "constraints": {"peak_torque": {"limit": 1e-10, "value": 9.6e-11, "holds": True}}},
        "gains": gains, "worst_case_decay_rate_1_s": 5200.0, "worst_case_point": {"length": 0.1},
        "certified_on": {"n_modes": 4, "kinetics": "full", "nonlinearity": "inextensible",
                         "damping_ratio": 0.001, "sample_rate_hz": 2e6, "delay_s": 5e-7, "tau_max_N_m": 1e-10,
                         "observer": "kalman", "linearised": True, "note": None},
        "proof": {"verdict": "proved", "loops": {"sampled": {"verdict": "proved", "boxes": 37,
                                                             "undecided_volume": 0.0, "seconds": 4.2}}},
        "margins": copy.deepcopy(tuned["margins"]), "peak_torque_N_m": 9.6e-11, "min_sample_rate_hz": 1.2e6,
        "confirmation": {"status": "success", "converged": True, "energy_ratio": 1e-6,
                         "saturated_fraction": 0.02, "t_end_s": 0.01,
                         "reason": "energy below 1e-6 of its start"},
        "noise": {"rms": {"rms_tip_deflection_m": 2e-10}}, "saturation_region": {"level_set_q_f0_m": 3e-7},
        "comparison": {"reference": "tuned", "designs": [tuned, lqr, default],
                       "verdicts": ["lqr beats tuned on the worst-case decay rate over the set: "
                                    "1.771e+04 against 5200.",
                                    "lqr beats tuned on the disk margin: 1.28 against 0.6."]},
        "assumptions": ["structural damping ratio 0.001 in every mode", "material length scale l = 0"],
        "stages": {"synthesis": {"seconds": 80.0, "resumed": False}},
    }


class Page(HTMLParser):
    """Tags, attributes and text of a page; fails on a closing tag that does not match."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.tags: list[tuple[str, dict]] = []
        self.path_text: list[tuple[tuple[str, ...], str]] = []
        self.ids: list[tuple[str, ...]] = []
        self.feed(text)
        self.close()
        assert self.stack == [], f"unclosed tags {self.stack}"

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag not in VOID:
            self.stack.append(tag)
            self.ids.append(a.get("id") or "")

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes {self.stack[-1:]}"
        self.stack.pop()
        self.ids.pop()

    def handle_data(self, data):
        self.path_text.append((tuple(i for i in self.ids if i), data))

    def text(self, element_id: str) -> str:
        return "".join(t for ids, t in self.path_text if element_id in ids)


def _png() -> bytes:
    fig = Figure(figsize=(1, 1))
    fig.add_subplot().plot([0, 1])
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=20)
    return buf.getvalue()


def _cells(text: str, table_id: str) -> list[list[str]]:
    """The rows of a table as lists of cell HTML."""
    body = text.split(f'<table id="{table_id}">', 1)[1].split("</table>", 1)[0]
    rows = body.split("<tbody>", 1)[1].split("</tr>")[:-1]
    return [r.removeprefix("<tr><td>").removesuffix("</td>").split("</td><td>") for r in rows]


def _data_value(cell: str):
    found = [a["data-value"] for _, a in Page(cell).tags if "data-value" in a]
    assert len(found) <= 1, cell
    return json.loads(found[0]) if found else None


def test_page_parses_and_loads_nothing():
    fig = _png()
    text = render_study_report(study_dict(), {"decay_over_set": fig, "extra": fig}, revision=REV)
    p = Page(text)
    for tag, a in p.tags:
        assert tag not in ("link", "iframe", "object", "embed"), tag
        if tag == "script":
            assert a.get("type") == "application/json"
        for k in ("src", "href", "srcset", "data", "action"):
            assert not str(a.get(k, "")).lower().startswith(("http", "//")), (tag, a)
    imgs = [a["src"] for t, a in p.tags if t == "img"]
    assert len(imgs) == 2 and all(base64.b64decode(s.split(",", 1)[1]) == fig for s in imgs)
    assert "http" not in text.lower().replace("http-equiv", "")
    blob = json.loads(p.text("study-json").replace("<\\/", "</"))
    assert blob == to_jsonable(study_dict())
    assert [t for ids, t in p.path_text if "files" in ids] == study_dict()["files"]
    s = {**study_dict(), "files": ["datasets/confirmation.nc"]}
    shown = [t for ids, t in Page(render_study_report(s, {}, revision=REV)).path_text if "files" in ids]
    assert shown == ["datasets/confirmation.nc", "study.json", "report.html"]


def test_the_answer_comes_first_with_the_exact_gains():
    s = study_dict()
    text = render_study_report(s, {}, revision=REV)
    p = Page(text)
    assert p.text("verdict") == s["verdict"]
    assert text.index('id="verdict"') < text.index('id="hardware"') < text.index('id="comparison"')
    gains = {r[0].split(">")[1].split("<")[0]: _data_value(r[1]) for r in _cells(text, "gains")}
    assert gains == {"abar1": 1.2, "abar2": 0.9, "abar3": 1.05, "epsbar": 3.5, "omegabar": 0.8}
    box = p.text("certified-on")
    for word in ("4", "full", "inextensible", "0.001", "2e+06", "5e-07", "1e-10", "kalman", "linearised"):
        assert word in box, word
    assert "proved" in box and "certified-note" not in text
    s["certified_on"]["note"] = "the certificate holds for the one-mode model only"
    assert Page(render_study_report(s, {}, revision=REV)).text("certified-note") == s["certified_on"]["note"]
    opt = p.text("optimality")
    assert "not converged" in opt and "best found, not a proven optimum" in opt and "-0.416" in opt
    s["design"]["converged"] = True
    s["design"]["optimality"] = "3 restarts agree within 1e-3"
    opt = Page(render_study_report(s, {}, revision=REV)).text("optimality")
    assert "converged" in opt and "not" not in opt and "restarts agree" in opt


def test_the_verdict_sentences_are_printed_plainly():
    s = study_dict()
    p = Page(render_study_report(s, {}, revision=REV))
    assert p.text("verdicts") == "".join(s["comparison"]["verdicts"])
    s["comparison"]["verdicts"] = []
    assert "No other design beats tuned" in Page(render_study_report(s, {}, revision=REV)).text("verdicts")


def test_the_best_of_each_column_is_the_independently_ranked_one():
    s = study_dict()
    text = render_study_report(s, {}, revision=REV)
    rows = _cells(text, "comparison")
    head = Page(text.split('<table id="comparison">', 1)[1].split("</thead>", 1)[0] + "</thead>")
    titles = [t for _, t in head.path_text]
    assert len(rows) == 3 and len(rows[0]) == 12
    designs = s["comparison"]["designs"]
    # column index -> (value of a row, larger is better), ranked here without the package
    ranking = {2: (lambda r: r["worst_case_decay_rate_1_s"], True),
               3: (lambda r: abs(r["margins"]["gain_margin_db"]), True),
               4: (lambda r: r["margins"]["phase_margin_deg"], True),
               5: (lambda r: r["margins"]["disk_margin"], True),
               6: (lambda r: r["margins"]["delay_margin_s"], True),
               7: (lambda r: r["min_sample_rate_hz"], False),
               8: (lambda r: r["peak_torque_N_m"], False)}
    for col, (value, larger) in ranking.items():
        vals = [value(r) for r in designs]
        best = max(vals) if larger else min(vals)
        marked = [i for i, r in enumerate(rows) if 'data-best="true"' in r[col]]
        assert marked == [i for i, v in enumerate(vals) if v == best], col
    assert marked == [2]  # the default gains' smaller peak torque
    assert "lqr" in rows[1][0] and 'data-best="true"' in rows[1][2]
    assert "(unstable)" in rows[2][2] and "unstable" in rows[2][1]
    assert [_data_value(r[7]) for r in rows] == [1.2e6, 84e3, 317e3]
    assert len(titles) == 12 and all(t.endswith("]") for t in titles[2:])  # a unit in every header


def test_a_failed_confirmation_and_a_counterexample_are_failures():
    s = study_dict()
    s["confirmation"].update(status="not_converged", converged=False, energy_ratio=5.3e4,
                             saturated_fraction=1.0, reason="saturated limit cycle")
    loop = {"verdict": "counterexample", "boxes": 5, "undecided_volume": None, "seconds": 1.0}
    s["proof"] = {"verdict": "counterexample", "loops": {"sampled": loop}}
    text = render_study_report(s, {}, revision=REV)
    p = Page(text)
    conf = next(a for t, a in p.tags if a.get("id") == "confirmation")
    assert conf["class"] == "failure" and conf["data-ok"] == "false"
    said = p.text("confirmation")
    assert "success" not in said and "NOT confirmed" in said and "not_converged" in said
    assert '<span class="fails">not_converged</span>' in text
    assert [_data_value(r[1]) for r in _cells(text, "confirmation-table")[2:4]] == [5.3e4, 1.0]
    proof = next(a for t, a in p.tags if a.get("id") == "proof")
    assert proof["data-verdict"] == "counterexample"
    assert '<span class="fails">counterexample</span>' in text
    s["proof"] = {"verdict": "undecided", "loops": {"a": {"verdict": "undecided", "undecided_volume": 0.01},
                                                    "b": {"verdict": "proved", "undecided_volume": 0.02}}}
    assert "undecided volume 0.03 of the set" in Page(render_study_report(s, {}, revision=REV)).text("proof")


def test_missing_and_non_finite_values():
    s = study_dict()
    for key in ("proof", "confirmation", "noise", "saturation_region", "min_sample_rate_hz"):
        s[key] = None
    s["margins"]["delay_margin_s"] = None
    s["worst_case_decay_rate_1_s"] = "-inf"
    s["comparison"]["designs"][1]["margins"]["delay_margin_s"] = "inf"
    s["comparison"]["designs"][0]["worst_case_decay_rate_1_s"] = float("nan")
    s["study"]["hardware"]["min_disk_margin"] = None
    text = render_study_report(s, {}, revision=REV)
    p = Page(text)
    assert "None" not in "".join(t for ids, t in p.path_text if "study-json" not in ids)
    assert "No nonlinear confirmation was run" in p.text("confirmation")
    assert "none" in p.text("proof") and "numerical" in p.text("proof")
    assert p.text("worst-case").endswith("unstable at length +10 %.")
    hw = {r[0]: r for r in _cells(text, "hardware")}
    rate = hw["minimum stable sample rate [Hz] against the rate"]
    assert _data_value(rate[1]) is None and "not checked" in rate[4]
    assert "no limit set" in hw["disk margin [1] against its minimum"][4]
    rows = _cells(text, "comparison")
    assert 'data-best="true"' in rows[1][6] and ">inf<" in rows[1][6]
    assert ">-<" in rows[0][2] and _data_value(rows[0][2]) is None


def test_hardware_limits_hold_or_are_violated_as_the_numbers_say():
    s = study_dict()
    s["peak_torque_N_m"] = 1.58e-9  # 15.8 x the actuator
    s["margins"]["disk_margin"] = 0.151
    text = render_study_report(s, {}, revision=REV)
    hw = _cells(text, "hardware")
    limits = s["study"]["hardware"]
    expect = [s["peak_torque_N_m"] <= limits["tau_max_N_m"],
              s["min_sample_rate_hz"] <= limits["sample_rate_hz"],
              s["margins"]["disk_margin"] >= limits["min_disk_margin"],
              s["margins"]["delay_margin_s"] >= limits["min_delay_margin_s"]]
    assert expect == [False, True, False, True]
    for row, ok in zip(hw, expect, strict=True):
        assert ("holds" if ok else "violated") in row[4], row
    assert [_data_value(r[1]) for r in hw] == [1.58e-9, 1.2e6, 0.151, 3.1e-6]
    assert [_data_value(r[3]) for r in hw] == [1e-10, 2e6, 0.3, 1e-6]
    s["min_sample_rate_hz"] = "inf"  # no rate is stable
    rate = _cells(render_study_report(s, {}, revision=REV), "hardware")[1]
    assert "violated" in rate[4] and ">inf<" in rate[1]


def test_every_data_value_is_exact_json():
    s = study_dict()
    s["comparison"]["designs"][0]["peak_torque_N_m"] = 0.1 + 0.2  # not a short decimal
    text = render_study_report(s, {}, revision=REV)
    values = [json.loads(a["data-value"]) for _, a in Page(text).tags if "data-value" in a]
    assert len(values) > 60
    assert 0.1 + 0.2 in values and 0.30000000000000004 == 0.1 + 0.2


def test_bad_input_is_refused_in_one_line():
    s = study_dict()
    del s["verdict"]
    with pytest.raises(ParameterError, match=r"has no 'verdict'"):
        render_study_report(s, {})
    with pytest.raises(ParameterError, match=r"must be a list of design rows"):
        render_study_report({**study_dict(), "comparison": {"designs": [{"peak_torque_N_m": 1.0}]}}, {})
    with pytest.raises(ParameterError, match=r"figure 'decay' must be the bytes of a PNG or SVG file"):
        render_study_report(study_dict(), {"decay": b"GIF89a..."})
    with pytest.raises(ParameterError, match=r"study\['certified_on'\] is a list; study.json has a dict"):
        render_study_report({**study_dict(), "certified_on": []}, {})
    with pytest.raises(ParameterError, match=r"a study must be the dict"):
        render_study_report([], {})


def test_write_is_atomic(tmp_path):
    path = tmp_path / "out" / "report.html"
    assert write_study_report(study_dict(), {"decay_over_set": _png()}, path) == str(path)
    first = path.read_text(encoding="utf-8")
    Page(first)
    assert study_dict()["verdict"].replace("<", "&lt;").replace(">", "&gt;") in first
    with pytest.raises(ParameterError):
        write_study_report(study_dict(), {"decay_over_set": b"not an image"}, path)
    assert path.read_text(encoding="utf-8") == first
    with pytest.raises(ParameterError):
        write_study_report({"study": {}}, {}, tmp_path / "other.html")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["out", "report.html"]
