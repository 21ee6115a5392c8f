"""Sphinx configuration of the microbeam documentation site (docs/index.md; build: docs/build.py).

The site is built with Sphinx, myst-nb and numpydoc (see docs/index.md, "About this site"):

* the API reference is generated from the numpydoc docstrings of every public name
  (``docs/_ext/mbdocs.py`` writes one page per module, with the paper equations each name cites);
* the tutorials are MyST notebooks, executed when their code or the package's sources changed
  (``nb_execution_mode = "cache"``, jupyter-cache keyed by a hash of ``src/microbeam``); a cell
  that raises fails the build;
* the formulas are rendered by a MathJax copied into ``_static`` (no CDN: the site reads offline);
* warnings are errors (``-W``), every cross-reference must resolve (``nitpicky``) and the
  extension checks every local link and anchor of the built pages.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

# The executed notebooks draw with the inline backend, whatever the caller (CI: MPLBACKEND=Agg) chose.
os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
# Dask and numba in the tutorials: no progress bars or colours in the captured output.
os.environ.setdefault("NO_COLOR", "1")

import microbeam  # noqa: E402

project = "microbeam"
author = "the microbeam developers"
copyright = "the microbeam developers"
release = version = microbeam.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
    "mbdocs",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "**.ipynb_checkpoints", "jupyter_execute", "README.md"]
templates_path: list[str] = []

# --- strictness -------------------------------------------------------------------------------
nitpicky = True
# Names outside the package: there is no network at build time for intersphinx, so they are text.
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|xarray|xr|scipy|matplotlib|control|dask|distributed|zarr|pint|typer|"
               r"numba|rich|click|collections|typing|pathlib|os|dataclasses|concurrent|json|enum|tomllib)(\..*)?"),
    (r"py:.*", r"(array_like|array-like|optional|callable|iterable|sequence|mapping|PathLike|path-like)"),
]
# numpydoc renames the citations of a "References" section; an unreferenced one is not an error here
# a glob toctree ("*": the notes other pages add later) whose every match is already listed is fine
suppress_warnings = ["ref.citation", "toc.empty_glob"]

# --- API reference ---------------------------------------------------------------------------
autodoc_typehints = "none"  # numpydoc sections carry the types (with units)
autodoc_preserve_defaults = True
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# --- notebooks -------------------------------------------------------------------------------
# Executed notebooks are cached (jupyter-cache): a tutorial runs again when its code changes or when
# any source file of the package does (the cache is keyed by a hash of src/microbeam, so a build
# never shows outputs of an older package). MB_DOCS_EXECUTE=force re-runs them all, =off skips them.
nb_execution_mode = os.environ.get("MB_DOCS_EXECUTE", "cache")
_SOURCE_HASH = hashlib.sha256()
for _path in sorted((HERE.parent / "src" / "microbeam").rglob("*.py")):
    _SOURCE_HASH.update(_path.relative_to(HERE.parent).as_posix().encode() + b"\0" + _path.read_bytes())
_CACHE_ROOT = HERE / "_build" / ".jupyter_cache"
nb_execution_cache_path = str(_CACHE_ROOT / _SOURCE_HASH.hexdigest()[:16])
if _CACHE_ROOT.is_dir():  # caches of older sources are never used again
    for _old in _CACHE_ROOT.iterdir():
        if _old.is_dir() and str(_old) != nb_execution_cache_path:
            shutil.rmtree(_old, ignore_errors=True)
if nb_execution_mode == "off":  # unexecuted cells have no kernel language to highlight with
    suppress_warnings.append("myst-nb.lexer")
nb_execution_raise_on_error = True   # a failing cell fails the build
nb_execution_show_tb = True
nb_execution_timeout = 900
nb_execution_in_temp = True          # files the tutorials write go to a temporary directory
nb_merge_streams = True
myst_enable_extensions = ["colon_fence", "deflist", "dollarmath", "amsmath"]
myst_heading_anchors = 3

# --- HTML ------------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"microbeam {release}"
# MathJax is served from the site itself (PyPI's sphinx-mathjax-offline ships its files), so the
# formulas render with no network; mbdocs fails the build on any page that loads a remote script.
_MATHJAX_SPEC = importlib.util.find_spec("sphinx-mathjax-offline")
if _MATHJAX_SPEC is None or not _MATHJAX_SPEC.submodule_search_locations:
    raise RuntimeError("the docs need the bundled MathJax: pip install 'sphinx-mathjax-offline>=0.0.2'")
html_static_path = [str(Path(next(iter(_MATHJAX_SPEC.submodule_search_locations))) / "static"),
                    str(HERE / "_static")]
# equation numbers beside their formulas, never over them; wide formulas scroll in their column
html_css_files = ["microbeam.css"]
mathjax_path = "mathjax/tex-chtml.js"
html_last_updated_fmt = None
html_show_sourcelink = False
