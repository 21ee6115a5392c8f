"""The documentation site's sources: every public name in the API reference, every command in a
tutorial, the link checker, the README's build command and CI's docs step (the build itself runs in
``.ci/run``: ``python3 docs/build.py``)."""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))
mbdocs = importlib.import_module("mbdocs")
sys.path.remove(str(DOCS / "_ext"))


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    out = tmp_path_factory.mktemp("api")
    return out, mbdocs.generate(out)


def test_every_public_name_is_in_the_api_reference(generated):
    out, index = generated
    import microbeam

    assert "microbeam.export.doors" in index and "microbeam.report.reproduction" in index
    assert "microbeam.display" in index
    for name, entries in index.items():
        page = (out / f"{name}.rst").read_text()
        mod = importlib.import_module(name)
        public = [a for a in getattr(mod, "__all__", []) if not a.startswith("__")]
        assert [e["name"] for e in entries] == public, name
        for e in entries:
            if e["kind"] == "module":
                continue
            if e["defined_here"]:
                assert re.search(rf"^\.\. auto(class|function|data):: {re.escape(name)}\.{e['name']}$", page,
                                 re.M), (name, e["name"])
            else:  # a re-export links to where it is documented
                assert f"<{e['home']}.{e['name']}>" in page, (name, e["name"])
                assert e["home"] in index, (name, e["name"], e["home"])
    assert (out / "equations.rst").is_file() and (out / "cli.rst").is_file()
    assert microbeam.__version__


def test_paper_equations_of_the_core_names(generated):
    _, index = generated
    eqs = {(m, e["name"]): e["equations"] for m, es in index.items() for e in es}
    assert eqs[("microbeam.control.certificate", "check_gains")] == [22, 23, 24, 25, 26]
    assert 21 in eqs[("microbeam.control.certificate", "shaped_hessian")]
    assert 34 in eqs[("microbeam.robustness.paper_condition", "paper_condition")]
    assert mbdocs.paper_equations("eqs. (5)–(9), eq. 12 and eqs. 1, 2; eq. 28: p = p0 (1 + d); eq. (99)") == \
        [1, 2, 5, 6, 7, 8, 9, 12, 28]
    assert mbdocs.format_equations([1, 2, 3, 4, 10, 11]) == "(1)\u2013(4), (10), (11)"


def test_every_command_has_a_tutorial_and_a_reference_entry(generated):
    from microbeam.cli import COMMANDS

    out, _ = generated
    text = "\n".join(p.read_text() for p in (DOCS / "tutorials").glob("*.md"))
    pattern = r"^!?microbeam {c}\b|\"microbeam\", \"{c}\""
    missing = [c for c in COMMANDS if not re.search(pattern.format(c=c), text, re.M)]
    assert missing == [], f"write a tutorial that runs these commands: {missing}"
    cli = (out / "cli.rst").read_text()
    for c in COMMANDS:
        assert f"``microbeam {c}``" in cli and "Usage:" in cli


def test_link_checker_finds_broken_links(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "index.html").write_text(
        '<a href="sub/page.html#here">ok</a><a href="sub/page.html#gone">x</a>'
        '<a href="missing.html">x</a><a href="https://example.org/">ext</a>'
        '<img src="data:image/png;base64,AA"><a id="top" href="#top">t</a>')
    (tmp_path / "sub" / "page.html").write_text('<h1 id="here">h</h1><a href="../index.html#top">up</a>')
    assert mbdocs.broken_links(tmp_path) == ["index.html: sub/page.html#gone (no such anchor)",
                                             "index.html: missing.html"]


def test_tutorials_are_executed_notebooks():
    pages = sorted((DOCS / "tutorials").glob("[01]*.md"))
    assert [p.stem[:2] for p in pages] == ["01", "02", "03", "04", "05", "06", "07", "08", "09", "10", "11"]
    for p in pages:
        head = p.read_text().split("---")[1]
        assert "file_format: mystnb" in head and "name: python3" in head, p
        assert p.read_text().count("```{code-cell} python") >= 3, p
    conf = (DOCS / "conf.py").read_text()
    assert 'nb_execution_raise_on_error = True' in conf and "nitpicky = True" in conf


def test_readme_and_ci_build_the_site():
    readme = (ROOT / "README.md").read_text()
    top = readme.split("---")[0]
    assert 'python3 -m pip install -e ".[docs]" && python3 docs/build.py' in readme
    assert "docs/build.py" not in top, "the README's top keeps its two set-up commands"
    ci = (ROOT / ".ci" / "run").read_text()
    assert "python3 docs/build.py" in ci and "chromium" in ci
    assert 'python3 -m pip install -e ".[test]" && python3 -m pytest -q' in readme
    pyproject = (ROOT / "pyproject.toml").read_text()
    docs_extra = pyproject.split("docs = [")[1].split("]")[0]
    for pkg in ("sphinx", "myst-nb", "sphinx-mathjax-offline", "jupyter-cache", "numpydoc", "furo",
                "ipykernel", "nbclient", "playwright"):
        assert f'"{pkg}' in docs_extra, pkg


def test_docs_do_not_cite_files_outside_the_repository():
    for p in [*DOCS.rglob("*.md"), *DOCS.rglob("*.py"), *DOCS.rglob("*.ipynb")]:
        if "_build" in p.parts or "generated" in p.parts:
            continue
        assert "DESIGN.md" not in p.read_text(), p


def test_remote_resources_are_found(tmp_path):
    (tmp_path / "index.html").write_text(
        '<script src="https://cdn.jsdelivr.net/npm/mathjax@4/tex-mml-chtml.js"></script>'
        '<script src="_static/mathjax/tex-chtml.js"></script><a href="https://example.org/">a link</a>'
        '<link rel="stylesheet" href="//fonts.example.org/a.css"><img src="http://example.org/x.png">')
    assert mbdocs.remote_resources(tmp_path) == [
        "index.html: <script> https://cdn.jsdelivr.net/npm/mathjax@4/tex-mml-chtml.js",
        "index.html: <link> //fonts.example.org/a.css", "index.html: <img> http://example.org/x.png"]


def test_formulas_render_from_the_site_itself(tmp_path):
    """A page with maths, built with the site's MathJax settings, loads MathJax from its own _static."""
    src, out = tmp_path / "src", tmp_path / "html"
    src.mkdir()
    (src / "conf.py").write_text(
        "import runpy, os\n"
        f"site = runpy.run_path({str(DOCS / 'conf.py')!r})\n"
        "html_static_path, mathjax_path = site['html_static_path'], site['mathjax_path']\n"
        "extensions = ['sphinx.ext.mathjax', 'myst_parser']\n"
        "myst_enable_extensions = ['dollarmath', 'amsmath']\n")
    (src / "index.md").write_text("# Maths\n\nInline $a^2 + b^2$ and\n\n$$\nE = \\tfrac12 m v^2\n$$ (e)\n")
    r = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-W", "-b", "html", str(src), str(out)],
                       capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-3000:]
    page = (out / "index.html").read_text()
    scripts = re.findall(r'<script[^>]*src="([^"]+)"', page)
    mathjax = [s for s in scripts if "mathjax" in s.lower()]
    assert mathjax and all(not s.startswith(("http", "//")) for s in scripts), scripts
    assert (out / mathjax[0].split("?")[0]).is_file()
    assert mbdocs.remote_resources(out) == [] and mbdocs.broken_links(out) == []


def test_curated_reference_links_documented_names(generated):
    """Every name of the curated page (docs/api/index.md) is documented where the page says."""
    _, index = generated
    documented = {f"{m}.{e['name']}" for m, es in index.items() for e in es if e["defined_here"]}
    page = (DOCS / "api" / "index.md").read_text()
    targets = re.findall(r"\{py:(?:func|class|data|obj|mod)\}`~?([^`]+)`", page)
    assert len(targets) > 30
    missing = [t for t in targets if t not in documented and t not in index]
    assert missing == []
    assert not any(mbdocs.INTERNAL_MODULES.match(m) for m in index)
    assert "microbeam.integrate.scalar_kernel" not in index and "microbeam.integrate" in index


def test_notebooks_are_cached_per_package_source():
    """Cache mode, its cache keyed by the package's sources (a changed source re-runs every tutorial)."""
    code = ("import runpy, sys\n"
            f"c = runpy.run_path({str(DOCS / 'conf.py')!r})\n"
            "print(c['nb_execution_mode']); print(c['nb_execution_cache_path'])\n")
    env = {k: v for k, v in os.environ.items() if k != "MB_DOCS_EXECUTE"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False,
                       env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    mode, path = r.stdout.split()
    assert mode == "cache"
    assert re.fullmatch(r"[0-9a-f]{16}", Path(path).name)
    assert Path(path).parent == DOCS / "_build" / ".jupyter_cache"
