"""numba's cache of the kernels is keyed on every source they are compiled from (issue 22)."""

from __future__ import annotations

import ast
import importlib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from numba.core.dispatcher import Dispatcher

from microbeam.integrate import kernel_cache
from microbeam.integrate.kernel_cache import (
    TAG_LENGTH,
    SourceDigestLocator,
    source_digest,
    source_files,
    sweep_stale,
)

SRC = Path(__file__).resolve().parents[2] / "src"
PACKAGE = SRC / "microbeam"
#: Anything that defines compiled code (or code compiled into a kernel).
JIT = re.compile(
    r"\b(njit|numba\.jit|cuda\.jit|cfunc|vectorize|generated_jit|register_jitable|overload)\b|inline=")

#: A child process: the derivative of a two-mode constant-mass loop through the compiled
#: ``eval_states``, which compiles in ``rhs_const`` and ``_forces`` of kernel_rhs.py.
CHILD = """
import json
import sys
WAIT = "--wait" in sys.argv
import numpy as np
from microbeam.integrate import PolySystem, state_derivatives
n = 3
C = np.zeros((n, n, n, n)); C[0, 0, 0, 0] = 0.3
s = PolySystem(Minv=np.eye(n) / 2.0, K=np.diag([1.0, 2.0, 0.0]), C=C, b=np.array([0.1, 0.2, 1.0]),
               kq=np.array([0.0, 0.0, -1.0]), kv=-0.2 * np.ones(n), qref=np.zeros(n),
               cm=np.array([1.0, 0.0, 0.0]), kc=0.0, tau0=0.0)
if WAIT:
    print("ready", flush=True)
    input()
ydot, tau = state_derivatives(s, 0.0, np.full((1, 2 * n), 0.1))
print(json.dumps(ydot[0].tolist()))
"""

HELPER_LINE = "        f = lin[j] * tau\n"


def _module(path: Path) -> str:
    return ".".join(path.with_suffix("").relative_to(SRC).parts).removesuffix(".__init__")


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``path`` imports at module level."""
    out = set()
    for node in ast.parse(path.read_text()).body:
        names = []
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        out.update(m for m in names if m in modules)
    return out


def test_every_module_compiled_code_reaches_is_in_the_digest():
    modules = {_module(p): p for p in PACKAGE.rglob("*.py")}
    jit = {m for m, p in modules.items() if JIT.search(p.read_text())}
    assert {"microbeam.integrate.kernel_rhs", "microbeam.implement.kernel"} <= jit
    reached, todo = set(), sorted(jit)
    while todo:  # the modules that define compiled code and everything they import, transitively
        m = todo.pop()
        if m not in reached:
            reached.add(m)
            todo += sorted(_imports(modules[m], modules))
    keyed = {_module(p) for p in source_files(PACKAGE)}
    assert reached <= keyed, sorted(reached - keyed)


def test_every_cached_kernel_is_stamped_with_the_digest():
    stamped = 0
    for p in source_files(PACKAGE):
        if p.name == "gpu.py" or not JIT.search(p.read_text()):
            continue
        mod = importlib.import_module(_module(p))
        for obj in vars(mod).values():
            own = isinstance(obj, Dispatcher) and obj.py_func.__module__ == mod.__name__
            if own and obj._cache.cache_path:
                loc = obj._cache._impl.locator
                assert isinstance(loc, SourceDigestLocator), obj
                assert loc.get_source_stamp() == "microbeam-sources:" + source_digest()
                stamped += 1
    assert stamped >= 10


def test_the_digest_follows_the_bytes_not_the_mtimes(tmp_path):
    pkg = tmp_path / "microbeam"
    shutil.copytree(PACKAGE, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    first = kernel_cache.source_digest.__wrapped__(pkg)
    assert first == source_digest.__wrapped__(PACKAGE)
    helper = pkg / "integrate" / "kernel_rhs.py"
    os.utime(helper, (1.0, 1.0))
    assert source_digest.__wrapped__(pkg) == first
    helper.write_text(helper.read_text() + "\n")
    assert source_digest.__wrapped__(pkg) != first
    (pkg / "model" / "params.py").write_text("# not compiled into any kernel\n")
    (pkg / "integrate" / "kernel_rhs.py").write_text(helper.read_text()[:-1])
    assert source_digest.__wrapped__(pkg) == first


def test_the_sweep_deletes_other_tags_of_microbeam_modules_only(tmp_path):
    tag, old = "a" * TAG_LENGTH, "b" * TAG_LENGTH
    base = "scalar_kernel.eval_states-235"
    names = [f"{base}.{tag}.py311.nbi", f"{base}.{tag}.py311.1.nbc", f"{base}.{old}.py311.nbi",
             f"{base}.{old}.py311.1.nbc", f"{base}.py311.nbi", f"{base}.py311.2.nbc",
             "other.f-3.py311.nbi", "scalar_kernel.cpython-311.pyc"]
    for name in names:
        (tmp_path / name).write_bytes(b"x")
    assert sweep_stale(str(tmp_path), frozenset({"scalar_kernel"}), tag) == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names[:2] + names[-2:])
    assert sweep_stale(str(tmp_path), frozenset({"scalar_kernel"}), tag) == 0
    assert sweep_stale(str(tmp_path / "absent"), frozenset({"scalar_kernel"}), tag) == 0


def test_a_file_another_process_removes_first_is_skipped(tmp_path, monkeypatch):
    old = "b" * TAG_LENGTH
    for k in range(3):
        (tmp_path / f"fixed.fixed_task-67.{old}.py311.{k}.nbc").write_bytes(b"x")
    real = os.unlink

    def racing(path):  # another process deletes the file between the listing and this unlink
        if path.endswith(".1.nbc"):
            real(path)
        real(path)

    monkeypatch.setattr(kernel_cache.os, "unlink", racing)
    assert sweep_stale(str(tmp_path), frozenset({"fixed"}), "a" * TAG_LENGTH) == 2
    assert not list(tmp_path.iterdir())


def _tags(root: Path) -> set[str]:
    """The tags of the cache files of ``eval_states`` under ``root``."""
    return {p.name.split(".")[2] for p in root.rglob("scalar_kernel.eval_states-*.nb[ic]")}


def _child(env: dict[str, str]) -> list[float]:
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True,
                         timeout=600, check=False)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.slow
@pytest.mark.parametrize("cache_dir", [False, True], ids=["in-tree", "NUMBA_CACHE_DIR"])
def test_an_edited_helper_takes_effect_in_the_next_process(tmp_path, cache_dir):
    src = tmp_path / "src"
    shutil.copytree(PACKAGE, src / "microbeam", ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(src)
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    before = _child(env)
    assert _child(env) == before  # loaded from the cache
    first = _tags(tmp_path)
    assert len(first) == 1
    helper = src / "microbeam" / "integrate" / "kernel_rhs.py"  # not the file that defines eval_states
    text = helper.read_text()
    assert text.count(HELPER_LINE) == 1
    helper.write_text(text.replace(HELPER_LINE, HELPER_LINE.rstrip("\n") + " + 1.0\n"))
    after = _child(env)
    n = len(before) // 2
    assert after[:n] == before[:n] and all(a != b for a, b in zip(after[n:], before[n:], strict=True))
    assert len(_tags(tmp_path)) == 1 and _tags(tmp_path) != first  # the stale files are gone
    helper.write_text(text)
    assert _child(env) == before


@pytest.mark.slow
def test_a_process_of_the_old_sources_running_beside_a_new_one_keeps_its_own_kernels(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(PACKAGE, src / "microbeam", ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(src)
    before = _child(env)  # the old sources' kernels are in the cache
    old = subprocess.Popen([sys.executable, "-c", CHILD, "--wait"], env=env, stdin=subprocess.PIPE,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert old.stdout.readline() == "ready\n"  # imported the old sources, kernels not yet loaded
        helper = src / "microbeam" / "integrate" / "kernel_rhs.py"
        helper.write_text(helper.read_text().replace(HELPER_LINE, HELPER_LINE.rstrip("\n") + " + 1.0\n"))
        new = _child(env)  # sweeps the old sources' files away, compiles and saves its own
        out, err = old.communicate("\n", timeout=600)
    finally:
        if old.poll() is None:
            old.kill()
    assert old.returncode == 0, err
    assert json.loads(out) == before and new != before  # each process ran the kernels of its own sources
