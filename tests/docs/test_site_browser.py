"""The site's browser check (``docs/_ext/site_browser.py``, run on every page by ``docs/build.py``)
finds each fault it is there for, on small pages written like Sphinx's: a formula left as TeX, a
TeX error, a script from a CDN, a console error, an equation number over its formula, a formula
wider than its column, an image that does not decode; and passes a page that has none."""

from __future__ import annotations

import importlib
import importlib.util
import shutil
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"
sys.path.insert(0, str(DOCS / "_ext"))
site_browser = importlib.import_module("site_browser")
sys.path.remove(str(DOCS / "_ext"))

# slow: a real browser on ten pages (the docs build runs the same check on every page of the site)
pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::DeprecationWarning:playwright.*")]

#: furo's rule for equation numbers (absolute, at the right end of the formula's box).
FURO_EQNO = "div.math{position:relative;text-align:center}" \
            "div.math span.eqno{position:absolute;right:.5rem;top:50%;transform:translateY(-50%)}"

SHORT = r"\[E = \tfrac12 m v^2\]"
LONG = r"\[" + " + ".join(f"a_{{{i}}} x^{{{i}}}" for i in range(40)) + r"\]"


def _page(body: str, *, css: bool = True, width: str = "40em", head: str = "") -> str:
    links = '<link rel="stylesheet" href="_static/microbeam.css">' if css else ""
    return ("<!doctype html><html><head><meta charset='utf-8'>"
            f"<style>{FURO_EQNO} main{{width:{width}}}</style>"
            f"{links}{head}<script defer src='_static/mathjax/tex-chtml.js'></script></head>"
            f"<body><main>{body}</main></body></html>")


def _display(tex: str, number: int | None = None) -> str:
    eqno = f'<span class="eqno">({number})<a class="headerlink" href="#e">¶</a></span>' if number else ""
    return f'<div class="math notranslate nohighlight">{eqno}{tex}</div>'


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """A site of one good page and one page per fault, with the bundled MathJax and the site's CSS."""
    spec = importlib.util.find_spec("sphinx-mathjax-offline")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("sphinx-mathjax-offline is not installed (pip install -e '.[docs]')")
    root = tmp_path_factory.mktemp("site")
    static = root / "_static"
    mathjax = Path(next(iter(spec.submodule_search_locations))) / "static" / "mathjax"
    shutil.copytree(mathjax, static / "mathjax")
    shutil.copy(DOCS / "_static" / "microbeam.css", static / "microbeam.css")
    inline = r'<p>Energy <span class="math notranslate nohighlight">\(E = m c^2\)</span>.</p>'
    pages = {
        "good.html": _page(inline + _display(SHORT, 1) + _display(SHORT)
                           + '<pre>code may show \\( raw \\)</pre>'),
        "raw.html": _page(inline, head="<script>window.MathJax = {startup: {typeset: false}}</script>"),
        "texerror.html": _page(_display(r"\[a^b^c\]")),
        "leak.html": _page(r"<p>a delimiter \( left in the text</p>"),
        "cdn.html": _page(inline, head="<script src='https://cdn.example.org/x.js'></script>"),
        "console.html": _page(inline, head="<script>console.error('boom')</script>"),
        "overlap.html": _page(_display(LONG, 3), css=False, width="60em"),
        "wide.html": _page(_display(LONG, 4)),
        "image.html": _page("<img src='missing.png' alt='x'>"),
    }
    for name, text in pages.items():
        (root / name).write_text(text, encoding="utf-8")
    (root / "_static" / "internal.html").write_text("not a page")
    return root


@pytest.fixture(scope="module")
def problems(site, ensure_packages, chromium):
    ensure_packages("playwright")
    found, n = site_browser.check_site(site, chromium=chromium)
    assert n == 9  # _static is not a page
    by_page: dict[str, list[str]] = {}
    for p in found:
        by_page.setdefault(p.page, []).append(p.what)
    return by_page


def test_a_page_without_faults_passes(problems):
    assert "good.html" not in problems


@pytest.mark.parametrize("page, expected", [
    ("raw.html", "1 of 1 formulas not typeset"),
    ("texerror.html", "MathJax could not parse a formula"),
    ("leak.html", "TeX delimiters outside code"),
    ("cdn.html", "network request refused: https://cdn.example.org/x.js"),
    ("console.html", "console error: boom"),
    ("overlap.html", "equation (3) overlaps its formula"),
    ("wide.html", "formula (4) is"),
    ("image.html", "image not decoded: missing.png"),
])
def test_each_fault_is_found(problems, page, expected):
    assert any(expected in what for what in problems.get(page, [])), problems.get(page)


def test_the_site_css_keeps_the_number_off_the_formula(problems):
    # the same wide formula with the site's stylesheet: it scrolls in its column, the number beside it
    assert not any("overlaps" in what for what in problems["wide.html"]), problems["wide.html"]


def test_the_cli_reports_and_exits_1(site, ensure_packages, chromium, capsys, monkeypatch):
    ensure_packages("playwright")
    monkeypatch.setattr(site_browser, "find_chromium", lambda: chromium)
    for name in list(p.name for p in site.glob("*.html")):
        if name != "good.html":
            (site / name).rename(site / f"_{name}")
    try:
        assert site_browser.main([str(site)]) == 0
        assert "1 pages opened offline" in capsys.readouterr().out
    finally:
        for p in site.glob("_*.html"):
            p.rename(site / p.name[1:])
    assert site_browser.main([str(site)]) == 1
    err = capsys.readouterr().err
    assert "cdn.html: network request refused" in err
