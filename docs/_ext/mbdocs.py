"""Sphinx extension of the microbeam site: generated API and CLI pages, local-link check, build stats.

* ``builder-inited``: writes ``api/generated/<module>.rst`` for every public module of the package
  (all but :mod:`microbeam.cli`, which has its own page of ``--help`` texts,
  ``api/generated/cli.rst``). Each page shows the module docstring, a table of every name of the
  module's ``__all__`` with a one-line summary and the paper equations its docstring cites, and
  then the numpydoc documentation of the names defined there. ``api/generated/equations.rst``
  inverts the table: paper equation -> the names that implement it.
* ``build-finished``: every ``href``/``src`` of the built HTML that points into the site must
  name an existing file and, with a ``#fragment``, an existing ``id`` there; a broken one is a
  warning, hence an error under ``-W``; so is a script, stylesheet or image loaded from the network
  (:func:`remote_resources`: the site reads offline, MathJax included). Then ``build-stats.json``
  (pages, executed notebooks, code cells, run times) is written beside ``index.html``.

The page generation needs no Sphinx (:func:`generate`): ``tests/docs/test_site.py`` checks with it
that every public name is documented.
"""

from __future__ import annotations

import contextlib
import html.parser
import importlib
import inspect
import io
import json
import pkgutil
import re
import time
from pathlib import Path
from urllib.parse import unquote, urlsplit

#: The paper numbers its equations (1) to (34).
N_EQUATIONS = 34
_EQ = re.compile(r"\beqs?\.\s*((?:\(?\d+\)?(?:\s*(?:-|\u2013|,|and|to)\s*)?)+)", re.IGNORECASE)


def paper_equations(doc: str) -> list[int]:
    """The paper equations a docstring cites (``eq. (4)``, ``eqs. (22)-(26)``, ``eqs. 1, 2``).

    Parameters
    ----------
    doc : str
        A docstring.

    Returns
    -------
    list of int
        Sorted equation numbers in 1..34.
    """
    found: set[int] = set()
    for m in _EQ.finditer(doc or ""):
        tokens = re.findall(r"\d+|-|\u2013|\bto\b", m.group(1))
        prev, pending_range = None, False
        for tok in tokens:
            if tok.isdigit():
                n = int(tok)
                if pending_range and prev is not None and prev < n <= N_EQUATIONS:
                    found.update(range(prev, n + 1))
                elif 1 <= n <= N_EQUATIONS:
                    found.add(n)
                prev, pending_range = n, False
            else:
                pending_range = True
    return sorted(found)


def format_equations(numbers: list[int]) -> str:
    """``[1, 2, 3, 4, 10]`` -> ``"(1)-(4), (10)"`` (runs of three or more as ranges).

    Parameters
    ----------
    numbers : list of int
        Sorted equation numbers.

    Returns
    -------
    str
        The text, ``""`` for none.
    """
    runs: list[list[int]] = []
    for n in numbers:
        if runs and n == runs[-1][-1] + 1:
            runs[-1].append(n)
        else:
            runs.append([n])
    parts = []
    for r in runs:
        if len(r) >= 3:
            parts.append(f"({r[0]})\u2013({r[-1]})")
        else:
            parts += [f"({n})" for n in r]
    return ", ".join(parts)


#: Internal kernel modules (numba kernels, generated code, tableau data): the engines' insides, described
#: in docs/architecture.md, not part of the reference a user reads.
INTERNAL_MODULES = re.compile(r"^microbeam\.(implement\.kernel|integrate\.(batched_kernel|kernel_rhs|"
                              r"lanes_rhs|rk_codegen|scalar_kernel|system_pack|tableau|tableau_dop853))$")


def public_modules() -> list[str]:
    """Every module of :mod:`microbeam` documented in the API reference.

    Not the CLI (its own page), not ``__main__``, not private modules and not the internal
    kernels (:data:`INTERNAL_MODULES`).

    Returns
    -------
    list of str
        Sorted module names.
    """
    import microbeam

    names = ["microbeam"] + [m.name for m in pkgutil.walk_packages(microbeam.__path__, prefix="microbeam.")]
    return sorted(n for n in names if not n.startswith("microbeam.cli") and not n.endswith("__main__")
                  and not any(p.startswith("_") for p in n.split(".")) and not INTERNAL_MODULES.match(n))


def _kind(obj) -> str:
    if inspect.isclass(obj):
        return "class"
    if inspect.ismodule(obj):
        return "module"
    if callable(obj):
        return "function"
    return "data"


_ROLE = re.compile(r":[a-z:]+:`~?([^`<]+?)(?:\s*<[^>]*>)?`")


def _plain(text: str) -> str:
    """One line of summary for a table: roles become literals (the table is in another module's context)
    and the bars of an absolute value ``|x|`` are escaped (reST would read a substitution)."""
    line = _ROLE.sub(lambda m: f"``{m.group(1).strip()}``", " ".join(text.split()))
    parts = re.split(r"(``.+?``)", line)  # literals keep their bars
    return "".join(part if i % 2 else _BARS.sub(r"\|\1\|", part) for i, part in enumerate(parts))


def _summary(obj, kind: str) -> str:
    doc = inspect.getdoc(obj) if kind in ("class", "function", "module") else None
    if not doc:
        return ""
    return _plain(doc.strip().split("\n\n")[0])


def module_entries(name: str) -> list[dict]:
    """The public names of one module: name, kind, defining module, summary, paper equations.

    Parameters
    ----------
    name : str
        Module name.

    Returns
    -------
    list of dict
        One entry per name of ``__all__`` (``__version__`` excluded).
    """
    mod = importlib.import_module(name)
    modules = public_modules()
    out = []
    for attr in getattr(mod, "__all__", []):
        if attr.startswith("__"):
            continue
        obj = getattr(mod, attr)
        kind = _kind(obj)
        if kind == "module":
            home = obj.__name__
        elif kind == "data":
            home = name if _data_source(mod, attr) is not None else _data_home(attr, obj, modules, name)
        else:
            home = getattr(obj, "__module__", None)
            home = home if home in modules else name
        doc = _data_source(importlib.import_module(home), attr) if kind == "data" else inspect.getdoc(obj)
        out.append({"name": attr, "kind": kind, "home": home, "defined_here": home == name,
                    "summary": _first_sentence(doc) if kind == "data" else _summary(obj, kind),
                    "equations": paper_equations(doc or "")})
    return out


def _first_sentence(text: str | None) -> str:
    text = _plain(text or "")
    m = re.search(r"(?<!\beq)(?<!\beqs)(?<!e\.g)(?<!i\.e)(?<!\bvs)\.\s", text)
    return text[: m.start() + 1] if m else text


def _data_source(mod, attr: str) -> str | None:
    """The ``#:`` comment above a module-level constant assigned in ``mod`` (None: not assigned there)."""
    try:
        src = inspect.getsource(mod).splitlines()
    except (OSError, TypeError):
        return None
    for i, line in enumerate(src):
        if re.match(rf"^{re.escape(attr)}\s*[:=]", line):
            j, lines = i - 1, []
            while j >= 0 and src[j].lstrip().startswith("#:"):
                lines.insert(0, src[j].lstrip()[2:].strip())
                j -= 1
            return " ".join(lines)
    return None


def _data_home(attr: str, obj, modules: list[str], fallback: str) -> str:
    for m in modules:
        mod = importlib.import_module(m)
        if attr in getattr(mod, "__all__", []) and getattr(mod, attr, None) is obj \
                and _data_source(mod, attr) is not None:
            return m
    return fallback


def _row(cells: list[str]) -> str:
    first, *rest = cells
    return "   * - " + first + "".join(f"\n     - {c}" for c in rest) + "\n"


def _module_page(name: str, entries: list[dict]) -> str:
    title = f"``{name}``"
    lines = [f".. _api-{name}:\n", title, "=" * len(title), "",
             f".. automodule:: {name}", "   :no-members:", ""]
    if entries:
        lines += [".. rubric:: Public names", "", ".. list-table::", "   :header-rows: 1",
                  "   :widths: 28 9 48 15", "", _row(["name", "kind", "summary", "paper eqs."])]
        for e in entries:
            target = e["home"] if e["kind"] == "module" else f"{e['home']}.{e['name']}"
            role = "py:mod" if e["kind"] == "module" else "py:obj"
            lines.append(_row([f":{role}:`{e['name']} <{target}>`", e["kind"] + ("" if e["defined_here"]
                               else " (re-export)"), e["summary"] or "\u2013",
                               _eq_cell(e["equations"])]))
    for e in entries:
        if not e["defined_here"] or e["kind"] == "module":
            continue
        directive = {"class": "autoclass", "function": "autofunction", "data": "autodata"}[e["kind"]]
        lines += [f".. {directive}:: {name}.{e['name']}"]
        if e["kind"] == "data":
            lines += ["   :no-value:"]
        lines += [""]
    return "\n".join(lines) + "\n"


def _eq_cell(numbers: list[int]) -> str:
    """``eqs. (10), (14)`` (a bare ``(14)`` would be read by reST as a list item)."""
    if not numbers:
        return "\u2013"
    return ("eq. " if len(numbers) == 1 else "eqs. ") + format_equations(numbers)


def _equation_page(index: dict[str, list[dict]]) -> str:
    by_eq: dict[int, list[str]] = {}
    for name, entries in index.items():
        for e in entries:
            if e["defined_here"]:
                for n in e["equations"]:
                    by_eq.setdefault(n, []).append(f":py:obj:`{e['name']} <{name}.{e['name']}>`")
    lines = ["Paper equation index", "====================", "",
             "Each public name of the package whose docstring cites an equation of the paper, by equation.",
             "", ".. list-table::", "   :header-rows: 1", "   :widths: 10 90", "",
             _row(["eq.", "implemented or used by"])]
    for n in range(1, N_EQUATIONS + 1):
        lines.append(_row([f"eq. ({n})", ", ".join(by_eq.get(n, [])) or "\u2013"]))
    return "\n".join(lines) + "\n"


def _cli_page() -> str:
    from microbeam.cli import COMMANDS, main

    lines = [".. _cli-reference:", "", "Command line", "============", "",
             "Every command of ``microbeam`` with its ``--help`` text (generated at build time). Exit "
             "status: 0 success, 2 bad flags or input (one line on stderr), 3 gains violating eq. (26), "
             "4 a simulation that did not reach its horizon.", ""]
    for cmd in COMMANDS:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
            main([cmd, "--help"])
        text = buf.getvalue().rstrip()
        head = f"``microbeam {cmd}``"
        lines += [f".. _cli-{cmd}:", "", head, "-" * len(head), "", ".. code-block:: text", ""]
        lines += [f"   {line}".rstrip() for line in text.splitlines()] + [""]
    return "\n".join(lines) + "\n"


def generate(outdir: str | Path) -> dict[str, list[dict]]:
    """Write the API pages (one per module, the equation index, the CLI page) into ``outdir``.

    Files are rewritten only when their text changes (so Sphinx rebuilds only what changed).

    Parameters
    ----------
    outdir : str or Path
        Directory of the generated pages (``docs/api/generated``).

    Returns
    -------
    dict
        Module name -> its entries (:func:`module_entries`).
    """
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    index = {name: module_entries(name) for name in public_modules()}
    pages = {f"{name}.rst": _module_page(name, entries) for name, entries in index.items()}
    pages["equations.rst"] = _equation_page(index)
    pages["cli.rst"] = _cli_page()
    pages["modules.rst"] = "API modules\n===========\n\n.. toctree::\n   :maxdepth: 1\n\n" + "".join(
        f"   {name}\n" for name in index)
    for fname, text in pages.items():
        p = out / fname
        if not p.is_file() or p.read_text(encoding="utf-8") != text:
            p.write_text(text, encoding="utf-8")
    for stale in set(p.name for p in out.glob("*.rst")) - set(pages):
        (out / stale).unlink()
    return index


class _Links(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()
        self.links: list[str] = []
        self.remote: list[str] = []

    def handle_starttag(self, tag, attrs) -> None:
        d = dict(attrs)
        loaded = d.get("src") if tag in ("script", "img", "iframe") else \
            d.get("href") if tag == "link" and "stylesheet" in (d.get("rel") or "") else None
        if loaded and (urlsplit(loaded).scheme in ("http", "https") or loaded.startswith("//")):
            self.remote.append(f"<{tag}> {loaded}")
        for key in ("id", "name"):
            if d.get(key):
                self.ids.add(d[key])
        for key in ("href", "src"):
            v = d.get(key)
            if v and not v.startswith(("data:", "mailto:", "javascript:")):
                self.links.append(v)


def broken_links(htmldir: str | Path) -> list[str]:
    """Local links and anchors of a built site that lead nowhere.

    Parameters
    ----------
    htmldir : str or Path
        The HTML output directory.

    Returns
    -------
    list of str
        ``"page.html: link"`` for each broken one (external ``http(s)`` links are not followed).
    """
    root = Path(htmldir)
    parsed: dict[Path, _Links] = {}

    def parse(p: Path) -> _Links:
        if p not in parsed:
            parser = _Links()
            parser.feed(p.read_text(encoding="utf-8", errors="replace"))
            parsed[p] = parser
        return parsed[p]

    bad = []
    for page in sorted(root.rglob("*.html")):
        if "_static" in page.parts:
            continue
        for link in parse(page).links:
            u = urlsplit(link)
            if u.scheme or u.netloc:
                continue
            target = (page.parent / unquote(u.path)).resolve() if u.path else page
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                bad.append(f"{page.relative_to(root)}: {link}")
            elif u.fragment and target.suffix == ".html" and unquote(u.fragment) not in parse(target).ids:
                bad.append(f"{page.relative_to(root)}: {link} (no such anchor)")
    return bad


def remote_resources(htmldir: str | Path) -> list[str]:
    """Scripts, stylesheets, images and frames of a built site loaded from the network.

    The site must read offline (MathJax is bundled into ``_static``), so every one found is a
    warning of the build, hence an error.

    Parameters
    ----------
    htmldir : str or Path
        The HTML output directory.

    Returns
    -------
    list of str
        ``"page.html: <script> https://..."`` for each one.
    """
    root = Path(htmldir)
    found = []
    for page in sorted(root.rglob("*.html")):
        if "_static" in page.parts:
            continue
        parser = _Links()
        parser.feed(page.read_text(encoding="utf-8", errors="replace"))
        found += [f"{page.relative_to(root)}: {r}" for r in parser.remote]
    return found


def _code_cells(path: Path) -> int:
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".ipynb":
        return sum(c.get("cell_type") == "code" for c in json.loads(text).get("cells", []))
    return len(re.findall(r"^```\{code-cell\}", text, flags=re.MULTILINE))


def _locate(dotted: str) -> tuple[str | None, bool]:
    """:func:`_find` that treats any error while importing as "not found"."""
    try:
        return _find(dotted)
    except Exception:  # a module that does not import is the build's error, reported by autodoc
        return None, False


def _find(dotted: str) -> tuple[str | None, bool]:
    """Where the Python object reached by ``dotted`` is documented, and whether it exists at all.

    A re-export or an inherited member is followed to its definition
    (``microbeam.integrate.PolySystem`` -> ``microbeam.integrate.system.PolySystem``); a dataclass
    field, documented in its class's Attributes section, leads to the class.

    Returns
    -------
    tuple
        ``(documented name or None, exists)``.
    """
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        owner, attr = obj, None
        for attr in parts[i:]:
            fields = getattr(obj, "__dataclass_fields__", {})
            if inspect.isclass(obj) and attr in fields and not hasattr(obj, attr):
                last = attr == parts[-1]
                return (f"{obj.__module__}.{obj.__qualname__}" if last else None), last
            if not hasattr(obj, attr):
                return None, False
            owner, obj = obj, getattr(obj, attr)
        if inspect.ismodule(obj):
            return obj.__name__, True
        if inspect.isclass(obj) or inspect.isfunction(obj):
            mod, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", "")
            if inspect.isfunction(obj) and inspect.isclass(owner) and attr:
                home = next((c for c in owner.__mro__ if attr in vars(c)), owner)
                return f"{home.__module__}.{home.__qualname__}.{attr}", True
            return (f"{mod}.{qual}" if mod and "<" not in qual else None), True
        if inspect.isclass(owner) and attr:  # a property or other class attribute
            home = next((c for c in owner.__mro__ if attr in vars(c)), owner)
            return f"{home.__module__}.{home.__qualname__}.{attr}", True
        if inspect.ismodule(owner) and attr:  # module data: where it is assigned
            for name in public_modules():
                mod = importlib.import_module(name)
                if getattr(mod, attr, None) is obj and _data_source(mod, attr) is not None:
                    return f"{name}.{attr}", True
        return None, True
    return None, False


def _missing_reference(app, env, node, contnode):
    """Resolve a Python reference that the Python domain did not find.

    A re-exported or inherited name, or a dataclass field, is found by importing it; a name written
    unqualified in a docstring (``:class:`Plant```) links when exactly one documented object has that
    name (preferring the referring module). A name that exists in the package but is not part of the
    API reference (a module constant outside ``__all__``) is shown as text. Anything else -- a name
    that does not exist -- stays a warning, hence an error of the build.
    """
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.")
    objects = env.get_domain("py").objects
    here, cls = node.get("py:module") or "", node.get("py:class") or ""
    exists = False
    hits: list[str] = []
    for dotted in (f"{here}.{cls}.{target}" if cls else None, f"{here}.{target}" if here else None, target):
        key, found = _locate(dotted) if dotted else (None, False)
        exists = exists or found
        if key in objects:
            hits = [key]
            break
    if not hits and "." in target:  # ``Condition.margin``: a documented class, then its member
        head, rest = target.split(".", 1)
        owners = [k for k in objects if k.endswith("." + head)]
        if len(owners) == 1:
            key, found = _locate(f"{owners[0]}.{rest}")
            exists = exists or found
            hits = [key] if key in objects else []
    if not hits:
        hits = [k for k in objects if k == target or k.endswith("." + target)]
        if len(hits) > 1 and node.get("reftype") != "mod":  # ``tune``: the function, not its package
            hits = [k for k in hits if objects[k].objtype != "module"] or hits
        if len(hits) > 1:
            near = [k for k in hits if here and k.startswith(here + ".")]
            hits = near if len(near) == 1 else hits
    if len(hits) != 1:
        return contnode if exists else None
    from sphinx.util.nodes import make_refnode

    obj = objects[hits[0]]
    return make_refnode(app.builder, node["refdoc"], obj.docname, obj.node_id, contnode, hits[0])


#: ``|x|`` written for an absolute value in a plain-text docstring (reST would read a substitution).
_BARS = re.compile(r"(?<![\\`|])\|(?=[^\s|`])([^|`\n]*?[^\s|`\\])\|(?![|_\w])")


def _escape_bars(app, what, name, obj, options, lines) -> None:
    """Docstrings write |x| for absolute values: escape the bars (reST has no substitutions here)."""
    for i, line in enumerate(lines):
        if "|" in line and not line.lstrip().startswith(("|", "+")):
            lines[i] = _BARS.sub(r"\|\1\|", line)


def _builder_inited(app) -> None:
    app.env.mb_started = time.perf_counter()
    generate(Path(app.srcdir) / "api" / "generated")


def _build_finished(app, exception) -> None:
    if exception is not None or app.builder.format != "html":
        return
    from myst_nb.sphinx_ import NbMetadataCollector
    from sphinx.util import logging

    log = logging.getLogger("mbdocs")
    for line in broken_links(app.outdir):
        log.warning(f"broken link: {line}", type="mbdocs", subtype="link")
    for line in remote_resources(app.outdir):
        log.warning(f"loads from the network (the site must read offline): {line}", type="mbdocs",
                    subtype="offline")
    executed = {}
    for docname in sorted(app.env.found_docs):
        data = NbMetadataCollector.get_exec_data(app.env, docname)
        if data:
            src = Path(app.env.doc2path(docname))
            executed[docname] = {"runtime_s": data.get("runtime"), "succeeded": data.get("succeeded"),
                                 "method": data.get("method"), "code_cells": _code_cells(src)}
    stats = {"pages": len(app.env.found_docs), "executed_notebooks": len(executed),
             "executed_code_cells": sum(v["code_cells"] for v in executed.values()),
             "notebooks": executed}
    (Path(app.outdir) / "build-stats.json").write_text(json.dumps(stats, indent=1) + "\n", encoding="utf-8")


def setup(app):
    """Register the extension.

    Parameters
    ----------
    app : sphinx.application.Sphinx
        The application.

    Returns
    -------
    dict
        Extension metadata.
    """
    app.connect("builder-inited", _builder_inited)
    app.connect("build-finished", _build_finished)
    app.connect("missing-reference", _missing_reference)
    app.connect("autodoc-process-docstring", _escape_bars)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
