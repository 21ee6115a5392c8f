"""Fixtures of the documentation tests: tools the tests install themselves when they are missing.

* ``ensure_packages(*names)``: import each module, ``pip install`` the missing ones into this
  interpreter (the ``[docs]`` extra lists them; a fresh clone with only ``[test]`` gets them here);
* ``chromium``: the path of Debian's Chromium, installed with ``apt-get`` (as root, non-interactive)
  when it is missing; the test is skipped only where it can be neither found nor installed and
  ``CI`` is not set (in CI that is a failure).
"""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys

import pytest

#: module -> the pip requirement that provides it (kept in step with the ``[docs]`` extra).
PIP_NAMES = {"playwright": "playwright>=1.45", "nbclient": "nbclient>=0.10", "nbformat": "nbformat>=5.10",
             "ipykernel": "ipykernel>=6.29", "ipywidgets": "ipywidgets>=8"}


def _ensure(*modules: str) -> None:
    missing = []
    for m in modules:
        try:
            importlib.import_module(m)
        except ImportError:
            missing.append(m)
    if missing:
        cmd = [sys.executable, "-m", "pip", "install", "--quiet", *(PIP_NAMES[m] for m in missing)]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, check=False)
        importlib.invalidate_caches()
        if r.returncode != 0:
            pytest.fail(f"could not install {missing}: {r.stderr[-2000:]}")
        for m in missing:
            importlib.import_module(m)


@pytest.fixture(scope="session")
def ensure_packages():
    """``ensure_packages("playwright", ...)``: import, installing with pip what is missing."""
    return _ensure


def _find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture(scope="session")
def chromium() -> str:
    """Path of the system Chromium (installed with apt-get if missing and possible)."""
    path = _find_chromium()
    if path is None and hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("apt-get"):
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        for cmd in (["apt-get", "update", "-qq"],
                    ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "chromium"]):
            subprocess.run(cmd, env=env, capture_output=True, timeout=900, check=False)
        path = _find_chromium()
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("Chromium is not installed and could not be installed with apt-get "
                        "(.ci/run installs it)")
        pytest.skip("no Chromium on this machine (apt-get install chromium)")
    return path


_EXECUTE = """
import sys
import nbformat
from nbclient import NotebookClient
nb = nbformat.read(sys.argv[1], as_version=4)
client = NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": sys.argv[2]}})
client.execute()
nbformat.write(nb, sys.argv[1])
"""


@pytest.fixture
def execute_notebook(tmp_path):
    """``execute_notebook(nb) -> nb``: run a notebook in a Jupyter kernel from a fresh process.

    The kernel's client runs in its own process, not in pytest's: earlier tests (Dask clusters,
    asyncio loops) leave event-loop state behind that an in-process nbclient may wait on forever.
    ``MPLBACKEND`` is removed so that the kernel chooses its own (inline) backend.
    """
    import os
    import subprocess
    import sys

    def _run(nb):
        import nbformat

        path = tmp_path / "notebook.ipynb"
        nbformat.write(nb, path)
        env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
        r = subprocess.run([sys.executable, "-c", _EXECUTE, str(path), str(tmp_path)], env=env,
                           capture_output=True, text=True, timeout=900, cwd=tmp_path)
        assert r.returncode == 0, r.stderr[-4000:]
        return nbformat.read(path, as_version=4)

    return _run
