"""The package's structural rules, checked on the source with :mod:`ast` (docs/architecture.md).

* (a) no import cycles among the modules of ``microbeam``, counting module-level imports only
  (an import inside a function runs when it is called, e.g. a ``.plot()`` method importing
  the figures layer, and cannot take part in an import-time cycle);
  ``from microbeam.x import y`` imports ``microbeam.x``, and ``microbeam.x.y`` if that is a module;
* (b) no module imports a private name (``_name``) from another ``microbeam`` module;
* (c) no module is longer than 400 lines unless its docstring says why;
* (d) nothing in ``src/``, ``docs/`` or ``README.md`` cites ``DESIGN.md`` (a file outside the repository).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = SRC / "microbeam"
MAX_LINES = 400
WHY_LONGER = "longer than the package's ~400-line rule"


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES: dict[str, Path] = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
TREES: dict[str, ast.Module] = {name: ast.parse(p.read_text(encoding="utf-8"), str(p))
                                for name, p in MODULES.items()}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _absolute(module: str, node: ast.ImportFrom) -> str:
    """The absolute module an ``ImportFrom`` names (relative imports resolved against ``module``)."""
    if not node.level:
        return node.module or ""
    base = module.split(".") if _is_package(module) else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _imports(module: str, nodes) -> list[tuple[str, ast.stmt]]:
    """``(imported microbeam module, node)`` for the import statements among ``nodes``."""
    out = []
    for node in nodes:
        if isinstance(node, ast.Import):
            out += [(a.name, node) for a in node.names if a.name in MODULES]
        elif isinstance(node, ast.ImportFrom):
            target = _absolute(module, node)
            if target in MODULES:
                out.append((target, node))
                out += [(f"{target}.{a.name}", node) for a in node.names if f"{target}.{a.name}" in MODULES]
    return out


def _module_level_statements(body):
    """Statements executed when the module is imported: the body and its if/try/with blocks."""
    for node in body:
        yield node
        if isinstance(node, ast.If):
            yield from _module_level_statements(node.body)
            yield from _module_level_statements(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody, *(h.body for h in node.handlers)):
                yield from _module_level_statements(block)
        elif isinstance(node, ast.With):
            yield from _module_level_statements(node.body)


def import_graph() -> dict[str, set[str]]:
    """Module -> the microbeam modules it imports at module level."""
    return {name: {target for target, _ in _imports(name, _module_level_statements(tree.body))
                   if target != name}
            for name, tree in TREES.items()}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(cycles)


# ------------------------------------------------------------------------------------------------
# The checker itself
# ------------------------------------------------------------------------------------------------
def test_the_checker_sees_the_package():
    assert len(MODULES) > 40
    assert {"microbeam", "microbeam.cli", "microbeam.integrate.system", "microbeam.robustness.critical"} \
        <= set(MODULES)
    graph = import_graph()
    # from microbeam.model.params import ...
    assert "microbeam.model.params" in graph["microbeam.model.assembly"]
    assert "microbeam.integrate.system" in graph["microbeam.integrate"]  # a package's re-exports
    # imports inside functions are not module-level: the CLI commands import the library lazily
    assert "microbeam.simulate" not in graph["microbeam.cli.simulate_cmd"]


def test_the_cycle_finder_finds_cycles():
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []
    rel = ast.parse("from . import status\nfrom .system import PolySystem\nfrom .. import params\n")
    assert [_absolute("microbeam.integrate.batched", n) for n in rel.body] == [
        "microbeam.integrate", "microbeam.integrate.system", "microbeam"]
    assert [_absolute("microbeam.integrate", n) for n in rel.body][:2] == [
        "microbeam.integrate", "microbeam.integrate.system"]
    assert [t for t, _ in _imports("microbeam.integrate.batched", rel.body[:1])] == [
        "microbeam.integrate", "microbeam.integrate.status"]


# ------------------------------------------------------------------------------------------------
# (a) no import cycles
# ------------------------------------------------------------------------------------------------
def test_no_import_cycles():
    cycles = import_cycles(import_graph())
    assert cycles == [], "module-level import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


# ------------------------------------------------------------------------------------------------
# (b) no private names across modules
# ------------------------------------------------------------------------------------------------
def _private_imports(name: str) -> list[str]:
    out = []
    for node in ast.walk(TREES[name]):
        if isinstance(node, ast.ImportFrom):
            target = _absolute(name, node)
            if target.split(".")[0] != "microbeam" or target == name:
                continue
            out += [f"{name}:{node.lineno} imports {a.name} from {target}" for a in node.names
                    if a.name.startswith("_") and not (a.name.startswith("__") and a.name.endswith("__"))]
        elif isinstance(node, ast.Import):  # import microbeam._private_module
            out += [f"{name}:{node.lineno} imports {a.name}" for a in node.names
                    if a.name.split(".")[0] == "microbeam"
                    and any(p.startswith("_") and not p.startswith("__") for p in a.name.split("."))]
    return out


def test_no_private_names_imported_across_modules():
    found = [line for name in MODULES for line in _private_imports(name)]
    assert found == [], "private names used across modules (make them public or move the code): " + \
        "; ".join(found)


# ------------------------------------------------------------------------------------------------
# (c) module length
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "path"), list(MODULES.items()), ids=list(MODULES))
def test_module_length(name, path):
    n_lines = len(path.read_text(encoding="utf-8").splitlines())
    if n_lines > MAX_LINES:
        doc = ast.get_docstring(TREES[name]) or ""
        assert WHY_LONGER in " ".join(doc.split()), (
            f"{path.relative_to(ROOT)} has {n_lines} lines (> {MAX_LINES}) and its docstring does not "
            f"say why (the phrase {WHY_LONGER!r})"
        )


# ------------------------------------------------------------------------------------------------
# (d) no DESIGN.md citations
# ------------------------------------------------------------------------------------------------
def _text_files() -> list[Path]:
    def built(p: Path) -> bool:  # build outputs (git ignores them), not sources
        return "__pycache__" in p.parts or any(q.endswith(".egg-info") for q in p.parts) or \
            p.suffix in {".pyc", ".so", ".nbi", ".nbc"} or \
            any(part in {"_build", "jupyter_execute", "generated"} for part in p.relative_to(ROOT).parts)

    files = [p for d in (SRC, ROOT / "docs") for p in sorted(d.rglob("*")) if p.is_file() and not built(p)]
    return [*files, ROOT / "README.md"]


@pytest.mark.parametrize("path", _text_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_design_md_citation(path):
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = [i + 1 for i, line in enumerate(text.splitlines()) if "DESIGN.md" in line]
    assert not lines, f"{path.relative_to(ROOT)} cites DESIGN.md on line(s) {lines}"
