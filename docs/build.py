"""Build the documentation site: ``python3 docs/build.py [--out DIR] [--clean]``.

Runs ``sphinx-build -W --keep-going -n -b html docs <out>`` (default ``docs/_build/html``):
warnings are errors, every cross-reference must resolve, every tutorial is executed (a failing
cell fails the build) and the site extension checks every local link and anchor. Prints the
build time, the number of pages and the executed notebooks and code cells (``build-stats.json``).
Then every page is opened in headless Chromium with the network blocked (``_ext/site_browser.py``:
no console error, no request off the disk, no formula left as TeX, no equation over its number or
wider than its column, every image decoded); ``--no-browser-check`` leaves that out.
Exit status: that of sphinx-build, else 1 when a page fails the browser check.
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
    ap.add_argument("--no-browser-check", action="store_true",
                    help="do not open the built pages in headless Chromium")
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
    if code != 0 or a.no_browser_check:
        return code
    return _browser_check(a.out)


def _browser_check(htmldir: Path) -> int:
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        import site_browser
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    start = time.perf_counter()
    problems, n = site_browser.check_site(htmldir, progress=True)
    for p in problems:
        print(f"docs: {p}", file=sys.stderr)
    print(f"docs: browser check of {n} pages, network blocked, in {time.perf_counter() - start:.0f} s: "
          f"{'no problem' if not problems else f'{len(problems)} problems (FAILED)'}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
