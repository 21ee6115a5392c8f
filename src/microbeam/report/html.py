"""The pieces every self-contained HTML report of the package is made of.

A report (:mod:`~microbeam.report.reproduction`, :mod:`~microbeam.report.study`) is one page that
loads nothing from the network and runs no script: a style sheet in the page (:data:`BASE_CSS`),
a header of version, git revision (:func:`git_revision`), time stamp and run time
(:func:`meta_table`), tables (:func:`table`, :func:`kv_rows`), figures embedded as ``data:`` URIs
(:func:`figure_element`), the whole summary embedded as JSON (:func:`json_script`; a
``type="application/json"`` element is data, never executed), and an atomic write
(:func:`write_page`).
"""

from __future__ import annotations

import base64
import datetime
import html
import json
import os
import subprocess
from pathlib import Path

from microbeam.display import KEY_INFO, format_value, key_unit
from microbeam.io import atomic_path, to_jsonable

__all__ = ["BASE_CSS", "figure_element", "git_revision", "json_script", "kv_rows", "meta_table", "page",
           "split_abar", "table", "write_page"]

#: The style sheet of every report (a report may append its own rules).
BASE_CSS = """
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


def table(header: tuple[str, ...] | None, rows: list[tuple[str, ...]], **attrs: str) -> str:
    """An HTML table of cells that are already HTML.

    Parameters
    ----------
    header : tuple of str or None
        Column titles (plain text, escaped here); ``None`` for a table without a header.
    rows : list of tuple of str
        Cells as HTML (escape text with :func:`html.escape` first); cells beyond the header's
        length are dropped.
    **attrs : str
        Attributes of the ``<table>`` element (``class_`` for ``class``), escaped here.

    Returns
    -------
    str
        The table.
    """
    a = "".join(f' {k.rstrip("_")}="{html.escape(v)}"' for k, v in attrs.items())
    head = "" if header is None else \
        "<thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr></thead>"
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row[:len(header or row)]) + "</tr>"
                   for row in rows)
    return f"<table{a}>{head}<tbody>{body}</tbody></table>"


def kv_rows(values: dict, units: dict[str, str] | None = None) -> list[tuple[str, ...]]:
    """Rows ``(key, value, unit, meaning)`` of a flat dict, as HTML cells for :func:`table`.

    Parameters
    ----------
    values : dict
        Key -> value (shown with :func:`~microbeam.display.format_value`).
    units : dict, optional
        Key -> unit; a key not in it takes :func:`~microbeam.display.key_unit`.

    Returns
    -------
    list of tuple of str
        One row per key; the meaning is that of :data:`~microbeam.display.KEY_INFO` (or empty).
    """
    rows = []
    for k, v in values.items():
        unit = (units or {}).get(k) or key_unit(k)
        rows.append((f"<code>{html.escape(k)}</code>", html.escape(format_value(v)), html.escape(unit),
                     html.escape(KEY_INFO.get(k, ("", ""))[1])))
    return rows


def split_abar(gains: dict) -> dict:
    """Normalised gains with ``abar = [a1, a2, a3]`` written as ``abar1``, ``abar2``, ``abar3`` (eq. 10).

    Parameters
    ----------
    gains : dict
        ``{"abar": [...], "epsbar": ..., "omegabar": ...}`` (``Gains.to_dict``).

    Returns
    -------
    dict
        A new dict, the ``abar`` entries first.
    """
    g = dict(gains)
    if isinstance(g.get("abar"), list | tuple):
        g = {**{f"abar{i + 1}": a for i, a in enumerate(g.pop("abar"))}, **g}
    return g


def meta_table(version: str, revision: dict | None, seconds: float, written_at: str | None = None) -> str:
    """The header table: package version, git revision, when the page was written, run time.

    Parameters
    ----------
    version : str
        Package version of the run.
    revision : dict, optional
        ``{"commit", "dirty"}`` (default :func:`git_revision`).
    seconds : float
        Run time of the computation [s].
    written_at : str, optional
        Time stamp shown (default: now, UTC, ISO 8601).

    Returns
    -------
    str
        The table (``id="meta"``).
    """
    rev = revision if revision is not None else git_revision()
    commit = rev.get("commit") or "unknown (not a git checkout)"
    if rev.get("dirty"):
        commit += " (with uncommitted changes)"
    when = written_at or datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return table(None, [
        ("microbeam version", html.escape(str(version))),
        ("git revision", f"<code>{html.escape(commit)}</code>"),
        ("written", html.escape(when)),
        ("run time", html.escape(f"{seconds:.1f} s")),
    ], class_="meta", id="meta")


def figure_element(stem: str, caption: str, data: bytes, name: str | None = None,
                   mime: str = "image/png") -> str:
    """A ``<figure>`` whose image is embedded as a ``data:`` URI.

    Parameters
    ----------
    stem : str
        Its ``id``.
    caption : str
        Caption and ``alt`` text (plain text).
    data : bytes
        The image file's content.
    name : str, optional
        A file name shown after the caption.
    mime : str
        Media type of ``data``.

    Returns
    -------
    str
        The element.
    """
    b64 = base64.b64encode(data).decode("ascii")
    shown = "" if name is None else f" (<code>{html.escape(name)}</code>)"
    return (f'<figure id="{html.escape(stem)}"><img alt="{html.escape(caption)}" '
            f'src="data:{mime};base64,{b64}"><figcaption>{html.escape(caption)}{shown}</figcaption></figure>')


def json_script(obj, element_id: str) -> str:
    """``obj`` embedded as an inert JSON data element (never executed).

    Parameters
    ----------
    obj : object
        JSON-able after :func:`~microbeam.io.to_jsonable`.
    element_id : str
        The element's ``id``.

    Returns
    -------
    str
        ``<script type="application/json" id=...>`` with ``</`` escaped.
    """
    blob = json.dumps(to_jsonable(obj), indent=1, allow_nan=False).replace("</", "<\\/")
    return f'<script type="application/json" id="{html.escape(element_id)}">{blob}</script>'


def page(title: str, css: str, body: str) -> str:
    """A whole HTML document.

    Parameters
    ----------
    title : str
        The ``<title>`` (plain text).
    css : str
        The style sheet.
    body : str
        The body's HTML.

    Returns
    -------
    str
        The document, ending in a newline.
    """
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(title)}</title><style>{css}</style></head><body>{body}</body></html>\n"
    )


def write_page(text: str, path: str | os.PathLike) -> str:
    """Write a rendered page atomically (a complete file or none).

    Parameters
    ----------
    text : str
        The page (render it first, so that an error leaves no file).
    path : str or PathLike
        Destination.

    Returns
    -------
    str
        The path written.
    """
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return str(path)
