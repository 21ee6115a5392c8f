"""``report.html`` of ``microbeam study``: the page a reviewer of a controls paper reads first.

:func:`render_study_report` turns the content of ``study.json`` (and the study's figures, as
image bytes) into one self-contained page (:mod:`microbeam.report.html`: nothing loaded from the
network, no script, figures as ``data:`` URIs, the whole ``study.json`` embedded):

* a header: package version, git revision, when the page was written, run time;
* **the answer**: the verdict, the chosen design's gains, its worst-case decay rate over the
  uncertainty set, the optimiser's own word on optimality (converged, or "best found, not a
  proven optimum"), the model the certificate holds on ("Certified on": modes, kinetics,
  nonlinearity, damping, sample rate, delay, saturation, observer, linearised) and the proof's
  verdict (proved / counterexample / undecided, with the undecided volume);
* **hardware**: each limit beside the design's value (peak torque against ``tau_max``, minimum
  stable sample rate against the rate, margins against their minima), each row holds or is violated;
* **the comparison** of designs at an equal budget (worst-case decay on the truth plant, margins,
  minimum sample rate, peak torque, noise RMS, saturation region), the best value of each column
  marked (:data:`~microbeam.figures.study.COMPARISON_CRITERIA`), and every sentence of
  ``comparison.verdicts`` printed as it is ("lqr beats tuned on ...");
* the **nonlinear confirmation**: a run that did not converge (``not_converged``) is shown as a failure;
* noise, saturation region, figures, what is assumed, the stages, the files and the study's input.

Every number cell carries its exact JSON value in a ``data-value`` attribute. Missing values
(``None``, not computed) are shown as ``-`` and a limit they would be checked against as "not
checked"; a minimum sample rate of ``"inf"`` (no rate is stable) violates the rate; a negative
decay rate (unstable somewhere on the set) says ``unstable``. The files are listed as ``files``
names them.
"""

from __future__ import annotations

import html
import json
import math
import os

from microbeam import __version__
from microbeam.display import format_value
from microbeam.errors import ConfigError, ParameterError
from microbeam.figures.study import COMPARISON_CRITERIA, json_number
from microbeam.integrate.status import Status
from microbeam.io import to_jsonable
from microbeam.model.params import Device
from microbeam.report import html as rh

__all__ = ["STUDY_FIGURE_CAPTIONS", "render_study_report", "write_study_report"]

#: Captions of the study's figures, by name.
STUDY_FIGURE_CAPTIONS = {
    "decay_over_set": "Decay rate of each design against the relative change of an uncertain parameter, "
                      "on the truth plant (below zero: unstable).",
    "confirmation": "Nonlinear confirmation of the chosen design: tip deflection, hub torque with the "
                    "actuator limit, energy.",
    "comparison_bars": "The designs compared, each criterion relative to the best design (1 = best).",
}

_CSS = rh.BASE_CSS + """
.verdict{font-size:1.15em;padding:0.6em 0.8em;background:#f6f8fa;border-left:4px solid #0969da}
.box{border:1px solid #d0d7de;border-radius:6px;padding:0.3em 1em;margin:0.8em 0;background:#fbfcfd}
.undecided{color:#9a6700;font-weight:bold}.best{background:#dafbe1;font-weight:bold}
.failure{background:#fff0f0;border-left:4px solid #cf222e;
padding:0.4em 0.8em}.success{background:#f0fff4;border-left:4px solid #1a7f37;padding:0.4em 0.8em}
"""

_REQUIRED = ("study", "verdict", "design", "certified_on", "comparison")
_MARGIN_UNITS = {"gain_margin": "1", "gain_margin_db": "dB", "gain_margin_lower": "1",
                 "gain_margin_upper": "1", "phase_margin_deg": "deg", "disk_margin": "1",
                 "disk_margin_db": "dB", "disk_gain_db": "dB", "disk_phase_deg": "deg", "delay_margin_s": "s"}
_DECAY_HEADER = "worst-case decay over the set on the truth plant"
_PROOF_CLASS = {"proved": "holds", "counterexample": "fails", "undecided": "undecided"}


def _text(v) -> str:
    """Plain text of a JSON value: ``-`` for None/NaN, ``inf`` for infinities."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if v in ("inf", "-inf"):
        return v
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return format_value(v)


def _value(v, text: str | None = None) -> str:
    """A span with the exact JSON value in ``data-value`` and ``text`` (default :func:`_text`) shown."""
    exact = json.dumps(to_jsonable(v), allow_nan=False)
    shown = html.escape(_text(v) if text is None else text)
    return f'<span class="value" data-value="{html.escape(exact)}">{shown}</span>'


def _decay(v) -> str:
    x = json_number(v)
    if x < 0:
        return _value(v, "unstable" if math.isinf(x) else f"{_text(v)} (unstable)")
    return _value(v)


def _verdict(ok: bool | None, yes: str = "holds", no: str = "violated", unknown: str = "not checked") -> str:
    if ok is None:
        return f'<span class="undecided">{unknown}</span>'
    return f'<span class="holds">{yes}</span>' if ok else f'<span class="fails">{no}</span>'


def _check(study: dict, figures: dict) -> None:
    """Refuse what is not a study dict or a figure mapping, before anything is rendered."""
    if not isinstance(study, dict):
        raise ParameterError(f"a study must be the dict of study.json; got {type(study).__name__}.")
    missing = [k for k in _REQUIRED if study.get(k) is None]
    if missing:
        raise ParameterError(f"the study dict has no {', '.join(map(repr, missing))}: pass the content of "
                             "study.json as microbeam study writes it.")
    wrong = [k for k in _REQUIRED if not isinstance(study[k], str if k == "verdict" else dict)]
    if wrong:
        raise ParameterError(f"study[{wrong[0]!r}] is a {type(study[wrong[0]]).__name__}; study.json has a "
                             f"{'string' if wrong[0] == 'verdict' else 'dict'} there.")
    designs = study["comparison"].get("designs")
    if not isinstance(designs, list) or any(not isinstance(d, dict) or "name" not in d for d in designs):
        raise ParameterError("study['comparison']['designs'] must be a list of design rows, each with a "
                             "'name'.")
    if not isinstance(figures, dict):
        raise ParameterError(f"figures must be a dict name -> image bytes; got {type(figures).__name__}.")
    for name, data in figures.items():
        if not isinstance(data, bytes) or _mime(data) is None:
            start = f" starting {data[:8]!r}" if isinstance(data, bytes) else ""
            raise ParameterError(f"figure {name!r} must be the bytes of a PNG or SVG file; got "
                                 f"{type(data).__name__}{start}.")


def _mime(data: bytes) -> str | None:
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return "image/png"
    head = data[:200].lstrip()
    return "image/svg+xml" if head.startswith((b"<svg", b"<?xml")) else None


def _gains(gains: dict) -> str:
    g = rh.split_abar(gains or {})
    rows = [(r[0], _value(v), r[2], r[3]) for v, r in zip(g.values(), rh.kv_rows(g), strict=True)]
    return rh.table(("gain", "value", "unit", "meaning"), rows, id="gains")


def _certified_on(c: dict, proof: dict | None) -> str:
    obs, rate, tau = c.get("observer"), c.get("sample_rate_hz"), c.get("tau_max_N_m")
    rows = [
        ("plant modes N", _value(c.get("n_modes"))),
        ("kinetics", _value(c.get("kinetics"))),
        ("elastic nonlinearity", _value(c.get("nonlinearity"))),
        ("modal damping ratio [1]", _value(c.get("damping_ratio"))),
        ("sample rate [Hz]", _value(rate, None if rate else "continuous")),
        ("computation delay [s]", _value(c.get("delay_s"))),
        ("saturation tau_max [N m]", _value(tau, None if tau else "none")),
        ("observer", _value(obs, "none (full state measured)" if obs in (None, "none") else None)),
        ("linearised", _value(c.get("linearised"), "yes: the loop linearised about the set point"
                              if c.get("linearised") else None)),
    ]
    note = f'<p class="undecided" id="certified-note">{html.escape(c["note"])}</p>' if c.get("note") else ""
    model = rh.table(("model", "value"), [(html.escape(a), b) for a, b in rows])
    return f'<div class="box" id="certified-on"><h3>Certified on</h3>{model}{note}{_proof(proof)}</div>'


def _proof(proof: dict | None) -> str:
    if not proof or proof.get("verdict") is None:
        return ('<p id="proof"><b>Proof:</b> <span class="undecided">none</span> (the certificate is '
                "numerical: eigenvalues on a grid of the set, not a proof).</p>")
    v = str(proof["verdict"])
    loops = proof.get("loops") or {}
    vol = sum(json_number(lp.get("undecided_volume")) for lp in loops.values() if lp.get("undecided_volume"))
    extra = f", undecided volume {vol:.3g} of the set" if v == "undecided" else ""
    rows = [(f"<code>{html.escape(k)}</code>",
             f'<span class="{_PROOF_CLASS.get(str(lp.get("verdict")), "")}">'
             f'{html.escape(_text(lp.get("verdict")))}</span>', _value(lp.get("boxes")),
             _value(lp.get("undecided_volume")), _value(lp.get("seconds"))) for k, lp in loops.items()]
    return (f'<p id="proof" data-verdict="{html.escape(v)}"><b>Proof:</b> '
            f'<span class="{_PROOF_CLASS.get(v, "")}">{html.escape(v)}</span>{html.escape(extra)}.</p>'
            + (rh.table(("loop", "verdict", "boxes", "undecided volume [1]", "time [s]"), rows,
                        id="proof-loops") if rows else ""))


def _answer(s: dict) -> str:
    d = s["design"]
    conv = bool(d.get("converged"))
    said = d.get("optimality") or ""
    for head in ("converged: ", "best found, not a proven optimum: "):
        said = said.removeprefix(head)  # the tuner's sentence already starts with its verdict
    line = (f"converged: {said}" if conv
            else f"best found, not a proven optimum{': ' + said if said else ''}")
    feas = "" if d.get("feasible") is None else \
        f" Constraints: {_verdict(bool(d['feasible']), 'all hold', 'not all hold (infeasible)')}."
    point = ", ".join(f"{k} {100 * json_number(v):+.3g} %"
                      for k, v in (s.get("worst_case_point") or {}).items())
    return (
        f'<p class="verdict" id="verdict">{html.escape(s["verdict"])}</p>'
        f"<h3>Gains of the chosen design <code>{html.escape(str(d.get('name', '')))}</code></h3>"
        f"{_gains(d.get('gains') or s.get('gains'))}"
        '<p id="worst-case">Worst-case decay rate over the set [1/s]: '
        f'{_decay(s.get("worst_case_decay_rate_1_s"))}'
        f"{' at ' + html.escape(point) if point else ''}.</p>"
        f'<p id="optimality" data-converged="{str(conv).lower()}"><b>Optimiser:</b> '
        f"{_verdict(conv, 'converged', 'not converged')}, {html.escape(line)}.{feas}</p>"
        f"{_certified_on(s['certified_on'], s.get('proof'))}"
    )


def _limit_row(label: str, value, limit, at_most: bool) -> tuple[str, ...]:
    v, lim = json_number(value), json_number(limit)
    ok = None if math.isnan(v) or math.isnan(lim) else (v <= lim if at_most else v >= lim)
    return (html.escape(label), _value(value), ("&le;" if at_most else "&ge;"), _value(limit),
            _verdict(ok, unknown="not checked" if limit is not None else "no limit set"))


def _hardware(s: dict) -> str:
    hw = s["study"].get("hardware") or {}
    m = s.get("margins") or {}
    rows = [_limit_row(*r) for r in (
        ("peak torque [N m] against tau_max", s.get("peak_torque_N_m"), hw.get("tau_max_N_m"), True),
        ("minimum stable sample rate [Hz] against the rate", s.get("min_sample_rate_hz"),
         hw.get("sample_rate_hz"), True),
        ("disk margin [1] against its minimum", m.get("disk_margin"), hw.get("min_disk_margin"), False),
        ("delay margin [s] against its minimum", m.get("delay_margin_s"), hw.get("min_delay_margin_s"),
         False),
    )]
    out = rh.table(("quantity", "design", "rule", "limit", "verdict"), rows, id="hardware")
    cons = (s["design"].get("constraints") or {}).items()
    crow = [(f"<code>{html.escape(k)}</code>", _value(c.get("limit")), _value(c.get("value")),
             _verdict(c.get("holds"))) for k, c in cons]
    if crow:
        out += "<p>Constraints of the synthesis, as the tuner checked them:</p>" + \
            rh.table(("constraint", "limit", "value", "verdict"), crow, id="constraints")
    return out


def _comparison(c: dict) -> str:
    designs = c["designs"]
    cols = [k for k in COMPARISON_CRITERIA if any(k.value(r) is not None for r in designs)]
    best = {}
    for k in cols:
        scores = [k.score(k.value(r)) for r in designs]
        ok = [x for x in scores if not math.isnan(x)]
        best[k.key] = (max(ok) if k.larger else min(ok)) if ok else None
    head = ("design", "stable on the set", *(
        f"{_DECAY_HEADER if k.key == 'worst_case_decay_rate_1_s' else k.label} [{k.unit}]" for k in cols))
    ref = c.get("reference")
    rows = []
    for r in designs:
        cells = [f"<code>{html.escape(str(r['name']))}</code>{' (reference)' if r['name'] == ref else ''}",
                 _verdict(r.get("stable_on_set"), "stable", "unstable", "-")]
        for k in cols:
            v = k.value(r)
            text = _decay(v) if k.key == "worst_case_decay_rate_1_s" else _value(v)
            if best[k.key] is not None and k.score(v) == best[k.key]:
                text = f'<span class="best" data-best="true">{text} (best)</span>'
            cells.append(text)
        rows.append(tuple(cells))
    body = rh.table(head, rows, id="comparison")
    verdicts = c.get("verdicts") or []
    said = "".join(f"<li>{html.escape(v)}</li>" for v in verdicts) if verdicts else \
        f"<li>No other design beats {html.escape(str(ref))} on any row.</li>"
    budget = json_number(c.get("budget_N_m"))
    given = (f"the same torque budget, {budget:.4g} N m on the linearised sampled model (tau_max "
             f"{json_number(c.get('tau_max_N_m')):.4g} N m)" if math.isfinite(budget)
             else f"the reference <code>{html.escape(str(ref))}</code>'s budget")
    return (f"<p>Every design is given {given}; (best) marks the best value of each column.</p>"
            f"{body}<ul id=\"verdicts\">{said}</ul>")


def _succeeded(label) -> bool:
    """Whether a run's status word is a success (an unknown word is not)."""
    try:
        return Status.from_label(str(label)).success
    except ConfigError:
        return False


def _confirmation(conf: dict | None) -> str:
    if not conf:
        return '<p id="confirmation" class="failure">No nonlinear confirmation was run.</p>'
    ok = bool(conf.get("converged")) and _succeeded(conf.get("status"))
    head = ("Confirmed: the nonlinear run approaches the set point." if ok else
            f"NOT confirmed: the nonlinear run ended with status {conf.get('status')!s}"
            f"{' (' + conf['reason'] + ')' if conf.get('reason') else ''}.")
    rows = [("status", _verdict(ok, str(conf.get("status")), str(conf.get("status")))),
            ("converged", _value(conf.get("converged"))), ("energy ratio (end / start) [1]",
            _value(conf.get("energy_ratio"))), ("saturated fraction of the time [1]",
            _value(conf.get("saturated_fraction"))), ("horizon [s]", _value(conf.get("t_end_s"))),
            ("reason", html.escape(_text(conf.get("reason"))))]
    return (f'<p id="confirmation" class="{"success" if ok else "failure"}" data-ok="{str(ok).lower()}">'
            f'{_verdict(ok, "success", "failure")}: {html.escape(head)}</p>'
            + rh.table(("quantity", "value"), [(html.escape(a), b) for a, b in rows],
                       id="confirmation-table"))


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in (d or {}).items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def _kv(d: dict | None, element_id: str, units: dict | None = None) -> str:
    if not d:
        return f'<p id="{element_id}">Not computed.</p>'
    flat = _flat(d)
    rows = [(r[0], _value(v), r[2], r[3])
            for v, r in zip(flat.values(), rh.kv_rows(flat, units), strict=True)]
    return rh.table(("quantity", "value", "unit", "meaning"), rows, id=element_id)


def _inputs(st: dict) -> str:
    u = st.get("uncertainty") or {}
    urows = [(f"<code>{html.escape(n)}</code>", _value(lo), _value(hi))
             for n, lo, hi in zip(u.get("names", []), u.get("lower", []), u.get("upper", []), strict=True)]
    return (
        f"<p>Study file <code>{html.escape(str(st.get('file')))}</code>, hash "
        f"<code>{html.escape(str(st.get('hash')))}</code>; initial deflection q_1(0) [m] "
        f"{_value(st.get('initial_deflection_m'))}.</p>"
        f"<h3>Device</h3>{_kv(st.get('device'), 'device', Device.units())}"
        f"<h3>Uncertainty set (relative changes, p = p0 (1 + delta), eq. 28)</h3>"
        f"{rh.table(('parameter', 'lower [1]', 'upper [1]'), urows, id='uncertainty')}"
        f"<h3>Truth plant</h3>{_kv(st.get('plant'), 'plant', {'n_modes': 'count', 'damping_ratio': '1'})}"
        f"<h3>Hardware</h3>{_kv(st.get('hardware'), 'hardware-input', {'delay_samples': 'samples'})}"
    )


def render_study_report(study: dict, figures: dict[str, bytes], *, revision: dict | None = None) -> str:
    """The HTML page of a study (see the module docstring).

    Parameters
    ----------
    study : dict
        The content of ``study.json`` (``microbeam study``); optional parts may be ``None``.
    figures : dict
        Figure name -> the bytes of its PNG (or SVG) file, embedded in this order
        (:data:`STUDY_FIGURE_CAPTIONS` captions the known names).
    revision : dict, optional
        ``{"commit", "dirty"}`` (default :func:`~microbeam.report.html.git_revision`).

    Returns
    -------
    str
        The page.
    """
    _check(study, figures)
    s = study
    figs = {n: rh.figure_element(n, STUDY_FIGURE_CAPTIONS.get(n, n), b, mime=_mime(b))
            for n, b in figures.items()}
    inline = {n: figs.pop(n, "") for n in ("decay_over_set", "comparison_bars", "confirmation")}
    names = [str(f) for f in s.get("files") or []]
    names += [n for n in ("study.json", "report.html") if n not in {os.path.basename(f) for f in names}]
    files = "".join(f"<li><code>{html.escape(n)}</code></li>" for n in names)
    assumed = "".join(f"<li>{html.escape(a)}</li>" for a in s.get("assumptions") or []) or \
        "<li>none stated</li>"
    stages = [(f"<code>{html.escape(k)}</code>", _value(v.get("seconds")), _value(v.get("resumed")))
              for k, v in (s.get("stages") or {}).items()]
    title = f"microbeam study: {s['study'].get('file') or 'study'}"
    return rh.page(title, _CSS, (
        f"<h1>{html.escape(title)}</h1>"
        f"{rh.meta_table(s.get('microbeam_version', __version__), revision, json_number(s.get('seconds')))}"
        f'<h2>The answer</h2><section id="answer">{_answer(s)}</section>'
        f"<h2>Hardware</h2>{_hardware(s)}"
        f"<h2>Designs compared</h2>{_comparison(s['comparison'])}{inline['decay_over_set']}"
        f"{inline['comparison_bars']}"
        f"<h2>Nonlinear confirmation</h2>{_confirmation(s.get('confirmation'))}{inline['confirmation']}"
        f"<h2>Margins of the chosen design</h2>{_kv(s.get('margins'), 'margins', _MARGIN_UNITS)}"
        f"<h2>Noise</h2>{_kv(s.get('noise'), 'noise')}"
        f"<h2>Saturation region</h2>{_kv(s.get('saturation_region'), 'saturation-region')}"
        f"{'<h2>Other figures</h2>' + ''.join(figs.values()) if figs else ''}"
        f'<h2>What is assumed</h2><ul id="assumptions">{assumed}</ul>'
        f"<h2>Stages</h2>{rh.table(('stage', 'time [s]', 'resumed'), stages, id='stages')}"
        f'<h2>Files</h2><ul id="files">{files}</ul>'
        f"<h2>Study input</h2>{_inputs(s['study'])}"
        f"{rh.json_script(s, 'study-json')}"
    ))


def write_study_report(study: dict, figures: dict[str, bytes], path: str | os.PathLike) -> str:
    """Write :func:`render_study_report` to ``path`` atomically (rendered first: an error leaves no file).

    Parameters
    ----------
    study : dict
        The content of ``study.json``.
    figures : dict
        Figure name -> PNG (or SVG) bytes.
    path : str or PathLike
        Destination, e.g. ``out/report.html``.

    Returns
    -------
    str
        The path written.
    """
    return rh.write_page(render_study_report(study, figures), path)
