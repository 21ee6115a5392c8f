"""The documentation site's sources: every public name in the API reference, every command in a
tutorial, the link checker, the README's build command and CI's docs step (the build itself runs in
``.ci/run``: ``python3 docs/build.py``)."""

from __future__ import annotations

import importlib
import re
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
    pages = sorted((DOCS / "tutorials").glob("0*.md"))
    assert [p.stem[:2] for p in pages] == ["01", "02", "03", "04", "05", "06", "07", "08", "09"]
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
    for pkg in ("sphinx", "myst-nb", "numpydoc", "furo", "ipykernel", "nbclient", "playwright"):
        assert f'"{pkg}' in docs_extra, pkg


def test_docs_do_not_cite_files_outside_the_repository():
    for p in [*DOCS.rglob("*.md"), *DOCS.rglob("*.py"), *DOCS.rglob("*.ipynb")]:
        if "_build" in p.parts or "generated" in p.parts:
            continue
        assert "DESIGN.md" not in p.read_text(), p
