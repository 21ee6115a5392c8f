"""``report.html``: one self-contained page of a reproduction that a reviewer can open offline.

:func:`write_report` turns the summary that :func:`microbeam.paper.reproduce.write_reproduction`
writes to ``summary.json`` into a single HTML file beside it, with

* a header: package version, git revision of the source (and whether it had local changes),
  when the page was written and how long the computation took;
* the claims of section 5 of the paper as a table (figure, claim, the quantity that tests it,
  its value, the claim's *basis* and the verdict), the same rows as ``summary.json`` (each value
  cell also carries the exact JSON value in its ``data-value`` attribute), and what each
  basis means;
* the figures (the PNG files of the summary's file list), embedded as ``data:`` URIs;
* the parameters: the device with units, the theory, the initial condition, the horizons and
  tolerances, the gains in normalised and SI form with units (:data:`microbeam.display.KEY_INFO`);
* the list of files written and the whole summary as embedded JSON.

The page loads nothing from the network and runs no script.
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

from microbeam import __version__
from microbeam.display import format_value
from microbeam.io import to_jsonable
from microbeam.model.params import Device
from microbeam.report.html import (
    BASE_CSS,
    figure_element,
    git_revision,
    json_script,
    kv_rows,
    meta_table,
    page,
    split_abar,
    table,
    write_page,
)

__all__ = ["FIGURE_CAPTIONS", "git_revision", "render_report", "write_report"]

#: Captions of the figures, by file stem (the paper's figure numbers).
FIGURE_CAPTIONS = {
    "figure2": "Figure 2: controlled-Lagrangian control without damping injection (omegabar = 0): "
               "(a) beam deflection, (b) hub angle, (c) shaped energy, (d) phase plane of q_f.",
    "figure3": "Figure 3: with damping injection: vibration and shaped energy decay, stable focus.",
    "figure4": "Figure 4: fixed gains, beam-length error l~ on the plant only: l~ = -0.06, -0.07, -0.09.",
}

_SETTING_UNITS = {"q_f0": "m", "t_fig2": "s", "t_fig3": "s", "t_fig4": "s", "rtol": "1", "atol": "1",
                  "n_save": "count"}

def _claims(summary: dict) -> str:
    rows = []
    for i, c in enumerate(summary["claims"]):
        ok = bool(c["holds"])
        value = json.dumps(to_jsonable(c["value"]), allow_nan=False)
        verdict = '<span class="holds">holds</span>' if ok else '<span class="fails">does not hold</span>'
        rows.append(
            f'<tr class="claim {"claim-holds" if ok else "claim-fails"}" data-index="{i}" '
            f'data-holds="{str(ok).lower()}" data-basis="{html.escape(c["basis"])}">'
            f'<td class="figure">{html.escape(str(c["figure"]))}</td>'
            f'<td class="text">{html.escape(c["claim"])}</td>'
            f'<td class="quantity">{html.escape(c["quantity"])}</td>'
            f'<td class="value" data-value="{html.escape(value)}">'
            f'{html.escape(format_value(c["value"]))}</td>'
            f'<td class="basis">{html.escape(c["basis"])}</td><td class="verdict">{verdict}</td></tr>'
        )
    head = "".join(f"<th>{h}</th>" for h in ("Fig.", "claim", "quantity", "value", "basis", "verdict"))
    return f'<table id="claims"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>'


def _counts(summary: dict) -> str:
    claims = summary["claims"]
    by = {}
    for c in claims:
        n, k = by.get(c["basis"], (0, 0))
        by[c["basis"]] = (n + 1, k + bool(c["holds"]))
    parts = [f"{k} of {n} {html.escape(b)}" for b, (n, k) in by.items()]
    ok = sum(bool(c["holds"]) for c in claims)
    return (f'<p id="verdict-summary"><b>{ok} of {len(claims)} claims hold</b> ({", ".join(parts)} hold). '
            "Only the <span class=\"basis\">independent</span> claims are evidence about the paper; see "
            "the bases below.</p>")


def _figures(summary: dict, base: Path) -> str:
    out = []
    for f in summary.get("files", []):
        p = Path(f)
        if p.suffix.lower() != ".png":
            continue
        if not p.is_absolute() and not p.is_file():
            p = base / p.name
        out.append(figure_element(p.stem, FIGURE_CAPTIONS.get(p.stem, p.stem), p.read_bytes(), p.name))
    return "".join(out)


def _parameters(summary: dict) -> str:
    device = table(("parameter", "value", "unit"), kv_rows(summary.get("device", {}), Device.units()),
                   id="device")
    ic = dict(summary.get("initial_condition", {}))
    note = ic.pop("note", "")
    settings = kv_rows(summary.get("settings", {}), _SETTING_UNITS)
    gains = split_abar(summary.get("gains", {}))
    ic_rows = kv_rows(ic, {"velocities": "m/s, rad/s"})
    si = kv_rows(summary.get("gains_si", {}))
    return (
        f"<h3>Device</h3><p>Theory <code>{html.escape(str(summary.get('theory', '')))}</code>.</p>{device}"
        f"<h3>Initial condition</h3>{table(('quantity', 'value', 'unit'), ic_rows)}"
        f"<p>{html.escape(note)}</p>"
        f"<h3>Horizons and tolerances</h3>{table(('setting', 'value', 'unit'), settings)}"
        "<p>Tolerances are those of the nondimensional state (deflection in units of h, angle of h/L).</p>"
        f"<h3>Gains</h3>{table(('gain', 'value', 'unit', 'meaning'), kv_rows(gains), id='gains')}"
        f"{table(('gain (SI)', 'value', 'unit', 'meaning'), si, id='gains-si')}"
        "<p>Figure 2 uses the same gains with omegabar = 0.</p>"
    )


def render_report(summary: dict, *, base: str | os.PathLike = ".", revision: dict | None = None,
                  written_at: str | None = None) -> str:
    """The HTML page of a reproduction summary (see the module docstring).

    Parameters
    ----------
    summary : dict
        The content of ``summary.json`` (:meth:`microbeam.paper.reproduce.Reproduction.summary`).
    base : str or PathLike
        Directory the summary's relative file names are read from (the figures).
    revision : dict, optional
        ``{"commit", "dirty"}`` (default :func:`git_revision`).
    written_at : str, optional
        Time stamp shown (default: now, UTC, ISO 8601).

    Returns
    -------
    str
        The page.
    """
    meta = meta_table(summary.get("microbeam_version", __version__), revision,
                      summary.get("elapsed_s", float("nan")), written_at)
    bases = "".join(f"<dt class=\"basis\">{html.escape(k)}</dt><dd>{html.escape(v)}</dd>"
                    for k, v in summary.get("bases", {}).items())
    names = [Path(f).name for f in summary.get("files", [])]
    names += [] if "summary.json" in names else ["summary.json"]
    files = "".join(f"<li><code>{html.escape(n)}</code></li>" for n in names)
    return page("microbeam: reproduction of section 5", BASE_CSS, (
        "<h1>Controlled Lagrangians for a rotating microbeam: reproduction of section 5</h1>"
        f"{meta}<h2>Claims</h2>{_counts(summary)}{_claims(summary)}<dl>{bases}</dl>"
        f"<h2>Figures</h2>{_figures(summary, Path(base))}"
        f"<h2>Parameters</h2>{_parameters(summary)}"
        f"<h2>Files</h2><ul id=\"files\">{files}</ul>"
        f'{json_script(summary, "summary-json")}'
    ))


def write_report(summary: dict, path: str | os.PathLike) -> str:
    """Write :func:`render_report` of ``summary`` to ``path`` atomically.

    Parameters
    ----------
    summary : dict
        The reproduction summary (its PNG files are embedded).
    path : str or PathLike
        Destination, e.g. ``out/report.html``; relative figure names are read beside it.

    Returns
    -------
    str
        The path written.
    """
    return write_page(render_report(summary, base=Path(path).parent), path)
