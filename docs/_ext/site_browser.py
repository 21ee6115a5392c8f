"""Every page of the built site in a real headless browser with the network blocked.

``python3 docs/_ext/site_browser.py [HTMLDIR]`` (also run by ``docs/build.py`` after a successful
build). Each HTML page is opened from disk in Chromium (driven by Playwright) in an offline
context in which every request that is not ``file:`` or ``data:`` is refused. A page fails when

* the console logs an error or the page raises one;
* it asks for anything off the disk (a CDN script, a font, an image);
* a formula is left as TeX: an element of Sphinx's ``math`` class that MathJax did not replace,
  a MathJax error node (``mjx-merror``: TeX it could not parse), or ``\\(``/``\\[`` delimiters
  left in the page's text outside code;
* a displayed equation overlaps its equation number (the formula runs into ``(3)``), or is wider
  than its column at the desktop width of 1280 px (a reader would have to scroll it);
* an image did not decode (zero natural size).

Exit status 0 when every page passes, 1 otherwise (one line per problem, ``page: what``).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

#: Chromium switches for a headless run in a container, with no background traffic.
CHROMIUM_ARGS = ("--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic")

#: Seconds a page may take to load and to finish typesetting its formulas.
PAGE_TIMEOUT_S = 60.0

#: Run in the page once MathJax is done: the page's formula, image and layout problems.
_INSPECT = (Path(__file__).with_suffix(".js")).read_text(encoding="utf-8")


@dataclass(frozen=True)
class Problem:
    """One problem of one page: its path relative to the site and what is wrong."""

    page: str
    what: str

    def __str__(self) -> str:
        return f"{self.page}: {self.what}"


def find_chromium() -> str | None:
    """Path of the system Chromium, or ``None``."""
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


def pages(htmldir: str | Path) -> list[Path]:
    """Every HTML page of the site (the search page's index and Sphinx's internals excluded)."""
    root = Path(htmldir)
    return sorted(p for p in root.rglob("*.html")
                  if not any(part.startswith(("_", ".")) for part in p.relative_to(root).parts))


def check_page(browser, path: Path, root: Path) -> list[Problem]:
    """The problems of one page (module docstring), opened offline in ``browser``."""
    rel = path.relative_to(root).as_posix()
    ctx = browser.new_context(viewport={"width": 1280, "height": 900}, offline=True)
    found: list[str] = []
    try:
        page = ctx.new_page()
        page.on("console",
                lambda m: found.append(f"console error: {m.text[:200]}") if m.type == "error" else None)
        page.on("pageerror", lambda e: found.append(f"page error: {str(e)[:200]}"))

        def route(r) -> None:
            if r.request.url.startswith(("file:", "data:")):
                r.continue_()
            else:
                found.append(f"network request refused: {r.request.url[:200]}")
                r.abort()

        page.route("**/*", route)
        page.goto(path.resolve().as_uri(), wait_until="load", timeout=PAGE_TIMEOUT_S * 1e3)
        found.extend(page.evaluate(_INSPECT))
    finally:
        ctx.close()
    return [Problem(rel, w) for w in found]


def check_site(htmldir: str | Path, chromium: str | None = None,
               progress: bool = False) -> tuple[list[Problem], int]:
    """Open every page of ``htmldir`` offline; return the problems and the number of pages.

    Raises ``RuntimeError`` when no Chromium or no Playwright is installed.
    """
    chromium = chromium or find_chromium()
    if chromium is None:
        raise RuntimeError("no Chromium on this machine: apt-get install chromium (.ci/run installs it)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        raise RuntimeError("the browser check needs Playwright: pip install -e '.[docs]'") from exc
    root = Path(htmldir).resolve()
    todo = pages(root)
    problems: list[Problem] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=list(CHROMIUM_ARGS), headless=True)
        try:
            for i, path in enumerate(todo, 1):
                problems.extend(check_page(browser, path, root))
                if progress and (i % 25 == 0 or i == len(todo)):
                    print(f"docs: browser check {i}/{len(todo)} pages", flush=True)
        finally:
            browser.close()
    return problems, len(todo)


def main(argv: list[str] | None = None) -> int:
    """Command line: check a built site, print every problem, exit 1 if there is one."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("htmldir", nargs="?", type=Path,
                    default=Path(__file__).resolve().parents[1] / "_build" / "html")
    a = ap.parse_args(argv)
    start = time.perf_counter()
    problems, n = check_site(a.htmldir, progress=True)
    for p in problems:
        print(p, file=sys.stderr)
    print(f"docs: {n} pages opened offline in {time.perf_counter() - start:.0f} s: "
          f"{len(problems)} problems on {len({p.page for p in problems})} pages")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
