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

import base64
import datetime
import html
import json
import os
import subprocess
from pathlib import Path

from microbeam import __version__
from microbeam.display import KEY_INFO, format_value, key_unit
from microbeam.io import atomic_path, to_jsonable
from microbeam.model.params import Device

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

_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:72em;margin:1.5em auto;padding:0 1em;
color:#1f2328;line-height:1.45}
h1{font-size:1.6em;margin-bottom:0.2em}
h2{border-bottom:1px solid #d0d7de;padding-bottom:0.2em;margin-top:1.6em}
table{border-collapse:collapse;margin:0.5em 0;font-size:0.92em}
th,td{border:1px solid #d0d7de;padding:0.25em 0.55em;text-align:left;vertical-align:top}
th{background:#f6f8fa}code{font-size:0.95em}
.holds{color:#1a7f37;font-weight:bold}.fails{color:#cf222e;font-weight:bold}
tr.claim-fails{background:#fff0f0}
.meta td:first-child{font-weight:bold}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #d0d7de}
figcaption{font-size:0.92em;color:#57606a}
.basis{font-variant:small-caps}
"""


def git_revision(path: str | os.PathLike | None = None) -> dict:
    """The git commit of the source tree the package runs from, if it is a git checkout.

    Parameters
    ----------
    path : str or PathLike, optional
        A directory inside the checkout (default: the package's own directory).

    Returns
    -------
    dict
        ``{"commit": str or None, "dirty": bool or None}``; ``None`` entries when git or the
        checkout is not there (an installed wheel).
    """
    where = str(path or Path(__file__).resolve().parent)

    def git(*args: str) -> str | None:
        try:
            r = subprocess.run(["git", "-C", where, *args], capture_output=True, text=True, timeout=10,
                               check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        return r.stdout.strip() if r.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def _table(header: tuple[str, ...] | None, rows: list[tuple[str, ...]], **attrs: str) -> str:
    a = "".join(f' {k.rstrip("_")}="{html.escape(v)}"' for k, v in attrs.items())
    head = "" if header is None else \
        "<thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr></thead>"
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row[:len(header or row)]) + "</tr>"
                   for row in rows)
    return f"<table{a}>{head}<tbody>{body}</tbody></table>"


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
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        caption = FIGURE_CAPTIONS.get(p.stem, p.stem)
        out.append(f'<figure id="{html.escape(p.stem)}"><img alt="{html.escape(caption)}" '
                   f'src="data:image/png;base64,{data}"><figcaption>{html.escape(caption)} '
                   f"(<code>{html.escape(p.name)}</code>)</figcaption></figure>")
    return "".join(out)


def _kv_rows(values: dict, units: dict[str, str] | None = None) -> list[tuple[str, ...]]:
    rows = []
    for k, v in values.items():
        unit = (units or {}).get(k) or key_unit(k)
        rows.append((f"<code>{html.escape(k)}</code>", html.escape(format_value(v)), html.escape(unit),
                     html.escape(KEY_INFO.get(k, ("", ""))[1])))
    return rows


def _parameters(summary: dict) -> str:
    device = _table(("parameter", "value", "unit"), _kv_rows(summary.get("device", {}), Device.units()),
                    id="device")
    ic = dict(summary.get("initial_condition", {}))
    note = ic.pop("note", "")
    settings = _kv_rows(summary.get("settings", {}), _SETTING_UNITS)
    gains = dict(summary.get("gains", {}))
    if isinstance(gains.get("abar"), list | tuple):
        gains = {**{f"abar{i + 1}": a for i, a in enumerate(gains.pop("abar"))}, **gains}
    ic_rows = _kv_rows(ic, {"velocities": "m/s, rad/s"})
    si = _kv_rows(summary.get("gains_si", {}))
    return (
        f"<h3>Device</h3><p>Theory <code>{html.escape(str(summary.get('theory', '')))}</code>.</p>{device}"
        f"<h3>Initial condition</h3>{_table(('quantity', 'value', 'unit'), ic_rows)}"
        f"<p>{html.escape(note)}</p>"
        f"<h3>Horizons and tolerances</h3>{_table(('setting', 'value', 'unit'), settings)}"
        "<p>Tolerances are those of the nondimensional state (deflection in units of h, angle of h/L).</p>"
        f"<h3>Gains</h3>{_table(('gain', 'value', 'unit', 'meaning'), _kv_rows(gains), id='gains')}"
        f"{_table(('gain (SI)', 'value', 'unit', 'meaning'), si, id='gains-si')}"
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
    rev = revision if revision is not None else git_revision()
    commit = rev.get("commit") or "unknown (not a git checkout)"
    if rev.get("dirty"):
        commit += " (with uncommitted changes)"
    when = written_at or datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    meta = _table(None, [
        ("microbeam version", html.escape(str(summary.get("microbeam_version", __version__)))),
        ("git revision", f"<code>{html.escape(commit)}</code>"),
        ("written", html.escape(when)),
        ("run time", html.escape(f"{summary.get('elapsed_s', float('nan')):.1f} s")),
    ], class_="meta", id="meta")
    bases = "".join(f"<dt class=\"basis\">{html.escape(k)}</dt><dd>{html.escape(v)}</dd>"
                    for k, v in summary.get("bases", {}).items())
    names = [Path(f).name for f in summary.get("files", [])]
    names += [] if "summary.json" in names else ["summary.json"]
    files = "".join(f"<li><code>{html.escape(n)}</code></li>" for n in names)
    blob = json.dumps(to_jsonable(summary), indent=1, allow_nan=False).replace("</", "<\\/")
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>microbeam: reproduction of section 5</title><style>{_CSS}</style></head><body>"
        "<h1>Controlled Lagrangians for a rotating microbeam: reproduction of section 5</h1>"
        f"{meta}<h2>Claims</h2>{_counts(summary)}{_claims(summary)}<dl>{bases}</dl>"
        f"<h2>Figures</h2>{_figures(summary, Path(base))}"
        f"<h2>Parameters</h2>{_parameters(summary)}"
        f"<h2>Files</h2><ul id=\"files\">{files}</ul>"
        f'<script type="application/json" id="summary-json">{blob}</script></body></html>\n'
    )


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
    page = render_report(summary, base=Path(path).parent)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(page, encoding="utf-8")
    return str(path)
