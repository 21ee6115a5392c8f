"""Build the documentation site: ``python3 docs/build.py [--out DIR] [--clean]``.

Runs ``sphinx-build -W --keep-going -n -b html docs <out>`` (default ``docs/_build/html``):
warnings are errors, every cross-reference must resolve, every tutorial is executed (a failing
cell fails the build) and the site extension checks every local link and anchor. Prints the
build time, the number of pages and the executed notebooks and code cells (``build-stats.json``).
Exit status: that of sphinx-build.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

DOCS = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DOCS / "_build" / "html", help="output directory")
    ap.add_argument("--clean", action="store_true", help="remove the output and doctrees first")
    a = ap.parse_args(argv)
    doctrees = a.out.parent / "doctrees"
    if a.clean:
        shutil.rmtree(a.out, ignore_errors=True)
        shutil.rmtree(doctrees, ignore_errors=True)
    start = time.perf_counter()
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-b", "html", "-d", str(doctrees),
           str(DOCS), str(a.out)]
    code = subprocess.call(cmd)
    seconds = time.perf_counter() - start
    stats_file = a.out / "build-stats.json"
    if code == 0 and stats_file.is_file():
        stats = json.loads(stats_file.read_text())
        print(f"docs: built in {seconds:.0f} s: {stats['pages']} pages, "
              f"{stats['executed_notebooks']} executed notebooks with {stats['executed_code_cells']} "
              f"code cells -> {a.out / 'index.html'}")
    else:
        print(f"docs: build FAILED (exit {code}) after {seconds:.0f} s", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
