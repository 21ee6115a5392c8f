"""HTML tables for Jupyter: one renderer of a result's ``to_dict()``, with units and verdicts.

A class opts in by inheriting :class:`HtmlRepr` (and having a ``to_dict()``, as every result
of the package does); Jupyter then shows the object as a table instead of its ``repr``.
The one renderer, :func:`to_html`, flattens ``to_dict()`` into rows of *quantity, value,
unit, meaning*:

* the unit and meaning of a key come from the result's field metadata
  (:meth:`microbeam.record.Record.field_info`), else from :data:`KEY_INFO` (the gains of eqs. 10, 14, 20, the
  quantities of eqs. 21-34), else from its suffix (``_m`` metres, ``_s`` seconds, ``_rad_s``
  rad/s; :data:`SUFFIX_UNITS`);
* a list of records with the same keys (the conditions of eqs. 22-26) becomes its own table,
  whose ``unit`` column, if any, gives each row's unit;
* booleans under a verdict key (:data:`VERDICT_KEYS`: ``holds``, ``valid``, ``stable``, ...)
  and the words ``stable``/``marginal``/``unstable`` are shown as verdicts (a check or a cross);
* numbers are printed to six significant digits, complex numbers as ``a+bj``, and long
  numeric lists (grids) as their length and range, so a table stays short.

Nothing here knows the classes it draws: a new result type (e.g. the tuning result) opts in
by adding ``HtmlRepr`` to its bases, and its own keys to :data:`KEY_INFO` if their units
cannot be read off their names.
"""

from __future__ import annotations

import html
import math
import numbers
import re
from typing import Any

import numpy as np

__all__ = ["KEY_INFO", "SUFFIX_UNITS", "VERDICT_KEYS", "HtmlRepr", "format_value", "key_unit", "to_html"]

#: key -> (unit, meaning, with the paper's equation), for keys whose unit is not in their name.
KEY_INFO: dict[str, tuple[str, str]] = {
    "abar": ("1", "(abar1, abar2, abar3): M-hat^-1 relative to M^-1 (eq. 10)"),
    "abar1": ("1", "(M-hat^-1)_11 / (M^-1)_11 (eq. 10)"),
    "abar2": ("1", "(M-hat^-1)_12 / (M^-1)_12 (eq. 10)"),
    "abar3": ("1", "(M-hat^-1)_22 / (M^-1)_22 (eq. 10)"),
    "epsbar": ("1", "eps / (m22 omega_1^2): potential shaping (eq. 20)"),
    "omegabar": ("1", "omega / (m22 omega_1): damping injection (eq. 14)"),
    "a1": ("1/kg", "(M-hat^-1)_11 (eq. 10)"),
    "a2": ("1/(kg m)", "(M-hat^-1)_12 (eq. 10)"),
    "a3": ("1/(kg m^2)", "(M-hat^-1)_22 (eq. 10)"),
    "eps": ("N m/rad^2", "potential-shaping gain (eq. 20)"),
    "omega": ("N m s/rad", "damping-injection gain (eq. 14)"),
    "valid": ("", "every condition of eqs. (22)-(26) holds"),
    "hessian": ("SI (mixed)", "Hessian of the shaped energy at the equilibrium (eq. 21)"),
    "hessian_eigenvalues": ("SI (mixed)", "eigenvalues of eq. (21); only their signs are comparable"),
    "hessian_eigenvalues_scaled": ("1", "eigenvalues of eq. (21) in the integrators' units"),
    "param": ("", "parameter changed relatively, p = p0 (1 + delta) (eq. 28)"),
    "critical_lower": ("1", "nearest critical relative change below 0 (eigenvalues)"),
    "critical_upper": ("1", "nearest critical relative change above 0 (eigenvalues)"),
    "crossing_lower": ("", "how stability is lost below 0 (hopf: flutter, divergence)"),
    "crossing_upper": ("", "how stability is lost above 0"),
    "nominal": ("", "verdict of the nominal loop (delta = 0)"),
    "nominal_stable": ("", "the nominal loop is asymptotically stable"),
    "paper_condition": ("", "the paper's robust-stability condition, eq. (34), beside the eigenvalues"),
    "paper_fails": ("count", "grid points where eq. (34) holds but the loop is unstable"),
    "paper_only_sufficient": ("count", "grid points where the loop is stable but eq. (34) does not hold"),
    "paper_fails_range": ("1", "smallest and largest delta where eq. (34) fails"),
    "paper_fails_intervals": ("1", "contiguous intervals of delta where eq. (34) fails"),
    "paper_only_sufficient_range": ("1", "smallest and largest delta where eq. (34) is only sufficient"),
    "paper_only_sufficient_intervals": ("1", "contiguous intervals where eq. (34) is only sufficient"),
    "paper_condition_grid": ("", "verdict of eq. (34) on the grid"),
    "holds_everywhere": ("", "eq. (34) holds on the whole grid"),
    "holds_nowhere": ("", "eq. (34) holds nowhere on the grid"),
    "agree_stable": ("count", "grid points where eq. (34) and the eigenvalues both say stable"),
    "agree_unstable": ("count", "grid points where both say not stable"),
    "deltas": ("1", "grid of relative changes"),
    "max_real_over_omega1": ("1", "largest closed-loop real part / omega_1 on the grid"),
    "max_real_over_omega1_quantiles": ("1", "quantiles of max Re(lambda) / omega_1 over the samples"),
    "probability_stable": ("1", "fraction of stable samples"),
    "ci": ("1", "confidence interval of the probability of stability"),
    "confidence": ("1", "coverage of the interval"),
    "n_samples": ("count", ""),
    "n_stable": ("count", "samples whose linearised loop is stable"),
    "n_modes": ("count", "modes N of the plants"),
    "seed": ("", "seed of the generators (reproducible draws)"),
    "worst": ("", "the sample with the largest real part (relative changes)"),
    "margin": ("1", "value / value of the reference design abar = (1, 1, 1), epsbar = 1"),
}

#: Name suffix -> unit, for keys not in :data:`KEY_INFO` (the first matching suffix wins).
SUFFIX_UNITS: tuple[tuple[str, str], ...] = (
    ("max_real_rad_s", "1/s"), ("_rad_s", "rad/s"), ("_1_s", "1/s"), ("_n_m", "N m"), ("_hz", "Hz"),
    ("_m", "m"), ("_s", "s"),
    ("_j", "J"), ("_nm", "N m"), ("_rad", "rad"), ("_over_omega1", "1"),
)

#: Keys whose boolean (or stable/marginal/unstable) value is a verdict.
VERDICT_KEYS = frozenset({"holds", "valid", "stable", "nominal_stable", "all_hold", "all_independent_hold",
                          "applicable", "positive_stiffness", "converged", "success"})

_WORDS = {"stable": True, "unstable": False, "marginal": None}
_ROLE = re.compile(r":[a-z]+:`~?([^`<]+?)(?:\s*<[^>]*>)?`")  # a Sphinx role -> its text
_LONG = 6  # numeric lists longer than this are summarised
_STYLE_TABLE = "border-collapse:collapse;margin:0.3em 0;font-size:0.9em"
_STYLE_CELL = "border:1px solid #ccc;padding:0.15em 0.5em;text-align:left;vertical-align:top"


class HtmlRepr:
    """Mixin: Jupyter shows the object's ``to_dict()`` as a table with units and verdicts."""

    def _repr_html_(self) -> str:
        return to_html(self)


def key_unit(key: str) -> str:
    """The unit of a ``to_dict()`` key (:data:`KEY_INFO`, else :data:`SUFFIX_UNITS`; ``""`` if none).

    Parameters
    ----------
    key : str
        The key.

    Returns
    -------
    str
        The unit (``"1"`` for dimensionless, ``"count"`` for counts).
    """
    if key in KEY_INFO:
        return KEY_INFO[key][0]
    for suffix, unit in SUFFIX_UNITS:
        if key.lower().endswith(suffix):
            return unit
    return ""


def format_value(value: Any) -> str:
    """One value as short text: six significant digits, ``a+bj``, ranges of long lists.

    Parameters
    ----------
    value : object
        A number, complex number (or ``{"real", "imag"}`` dict), string, ``None``, list or array.

    Returns
    -------
    str
        Plain text (not yet HTML-escaped).
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if value is None:
        return "none"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, dict) and set(value) == {"real", "imag"}:
        value = complex(value["real"] or math.nan, value["imag"] or math.nan)
    if isinstance(value, complex | np.complexfloating):
        return f"{value.real:.6g}{value.imag:+.6g}j"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return f"{float(value):.6g}"
    if isinstance(value, list | tuple):
        if value and all(isinstance(v, list | tuple) for v in value) and len(value) <= _LONG:
            return "; ".join(format_value(v) for v in value)  # a small matrix, row by row
        flat = np.asarray(value, dtype=object).ravel().tolist() if value else []
        if len(flat) > _LONG and all(isinstance(v, bool | np.bool_) for v in flat):
            return f"{len(flat)} flags, {sum(map(bool, flat))} true"
        if len(flat) > _LONG and all(isinstance(v, numbers.Real) for v in flat):
            a = np.asarray(flat, dtype=float)
            return f"{a.size} values in [{np.nanmin(a):.6g}, {np.nanmax(a):.6g}]"
        return "(" + ", ".join(format_value(v) for v in value) + ")"
    if isinstance(value, dict):
        return ", ".join(f"{k} = {format_value(v)}" for k, v in value.items())
    return str(value)


def _verdict(key: str, value: Any) -> bool | str | None:
    """True/False/None (marginal) for a verdict, or ``""`` for an ordinary value."""
    if isinstance(value, bool | np.bool_) and key in VERDICT_KEYS | {"nominal"}:
        return bool(value)
    if isinstance(value, str) and key in VERDICT_KEYS | {"nominal"} and value in _WORDS:
        return _WORDS[value]
    return ""


def _badge(verdict: bool | None, text: str) -> str:
    mark, colour = {True: ("\u2714", "#1a7f37"), False: ("\u2718", "#cf222e"), None: ("\u25cb", "#9a6700")}[
        verdict]
    return f'<span style="color:{colour};font-weight:bold">{mark} {html.escape(text)}</span>'


def _cell(key: str, value: Any) -> str:
    v = _verdict(key, value)
    text = format_value(value)
    return _badge(v, text) if v != "" else html.escape(text)


def _is_records(value: Any) -> bool:
    return (isinstance(value, list | tuple) and bool(value) and all(isinstance(v, dict) for v in value)
            and all(set(v) == set(value[0]) for v in value))


def _records_table(records: list[dict]) -> str:
    cols = list(records[0])
    head = "".join(f'<th style="{_STYLE_CELL}">{html.escape(c)}</th>' for c in cols)
    body = "".join("<tr>" + "".join(f'<td style="{_STYLE_CELL}">{_cell(c, r[c])}</td>' for c in cols)
                   + "</tr>" for r in records)
    return f'<table style="{_STYLE_TABLE}"><tr>{head}</tr>{body}</table>'


def _rows(data: dict, prefix: str = "", unit: str = "",
          declared: dict[str, tuple[str, str]] | None = None) -> list[tuple[str, str, str, str]]:
    """``(quantity, value html, unit, meaning)`` rows of a nested dict (a leaf without a unit of its
    own takes its parent's, e.g. the quantiles of a quantity); ``declared`` units and meanings (of the
    top-level keys, from a record's field metadata) come first."""
    rows = []
    for key, value in data.items():
        name = f"{prefix}{key}"
        info = (declared or {}).get(str(key)) or KEY_INFO.get(str(key), ("", ""))
        own = (info[0] if declared and str(key) in declared else key_unit(str(key))) or unit
        if isinstance(value, dict) and set(value) != {"real", "imag"} and value:
            rows.append((name, "", "", info[1]))
            rows += _rows(value, prefix=f"{name}.", unit=own)
        elif _is_records(value):
            rows.append((name, _records_table(list(value)), "", info[1]))
        else:
            rows.append((name, _cell(str(key), value), own, info[1]))
    return rows


def _headline(data: dict) -> str:
    for key in ("valid", "all_hold", "nominal", "nominal_stable", "stable"):
        if key in data and _verdict(key, data[key]) != "":
            return " " + _badge(_verdict(key, data[key]), f"{key}: {format_value(data[key])}")
    if "probability_stable" in data:
        return f" P(stable) = {format_value(data['probability_stable'])}"
    return ""


def to_html(obj: Any, *, title: str | None = None) -> str:
    """An HTML table of ``obj.to_dict()`` (see the module docstring).

    Parameters
    ----------
    obj : object
        Anything with a ``to_dict()`` method returning a (nested) dict.
    title : str, optional
        Caption (default: the class name and the first line of its docstring).

    Returns
    -------
    str
        A self-contained HTML fragment (inline styles only).
    """
    data = obj.to_dict()
    declared = obj.field_info() if callable(getattr(obj, "field_info", None)) else None
    if title is None:
        doc = _ROLE.sub(r"\1", (type(obj).__doc__ or "").strip()).replace("``", "").splitlines()
        title = type(obj).__name__ + (f": {doc[0].rstrip('.')}" if doc else "")
    head = "".join(f'<th style="{_STYLE_CELL}">{h}</th>' for h in ("quantity", "value", "unit", "meaning"))
    body = "".join(
        "<tr>" + f'<td style="{_STYLE_CELL}"><code>{html.escape(q)}</code></td>'
        f'<td style="{_STYLE_CELL}">{v}</td><td style="{_STYLE_CELL}">{html.escape(u)}</td>'
        f'<td style="{_STYLE_CELL}">{html.escape(m)}</td></tr>'
        for q, v, u, m in _rows(data, declared=declared)
    )
    caption = (f'<caption style="text-align:left;font-weight:bold">{html.escape(title)}{_headline(data)}'
               "</caption>")
    return f'<table class="microbeam-result" style="{_STYLE_TABLE}">{caption}<tr>{head}</tr>{body}</table>'
