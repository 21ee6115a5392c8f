"""``report.html`` of ``microbeam reproduce`` in a real headless browser (Debian's Chromium, Playwright).

The page of the session's reproduction (``reproduction`` fixture: the files ``microbeam reproduce``
writes) is opened from disk with every network request refused. It must load without a console
error or a page error, show every figure of the summary's file list (each image decoded, with a
nonzero size), and its claims table must be the claims of ``summary.json``: the same number of rows
and, row by row, the figure, claim, quantity, basis, verdict and value (the exact JSON value in the
cell's ``data-value``, and the shown text). A full-page screenshot is written to the test's
temporary directory, and also to ``$MB_SCREENSHOT_DIR`` when that is set (to look at it).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from microbeam.display import format_value
from microbeam.report.reproduction import FIGURE_CAPTIONS, render_report

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning:playwright.*")


@pytest.fixture(scope="module")
def browser(ensure_packages, chromium):
    ensure_packages("playwright")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()


CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"]


def _open(browser, url: str):
    """A page at ``url`` with console errors, page errors and network requests recorded."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 900}, offline=True)
    page = ctx.new_page()
    record = {"console": [], "errors": [], "requests": []}
    page.on("console", lambda m: record["console"].append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: record["errors"].append(str(e)))

    def route(r):
        if r.request.url.startswith(("file:", "data:")):
            r.continue_()
        else:
            record["requests"].append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.goto(url, wait_until="load")
    return ctx, page, record


def test_report_in_browser(browser, reproduction, tmp_path):
    out, summary = reproduction
    report = out / "report.html"
    assert str(report) in summary["files"]
    on_disk = json.loads((out / "summary.json").read_text())
    ctx, page, record = _open(browser, report.as_uri())
    try:
        assert record["console"] == [] and record["errors"] == [], record
        assert record["requests"] == [], "the report must not touch the network"
        assert page.title() == "microbeam: reproduction of section 5"

        # every figure of the file list, decoded and drawn
        pngs = [Path(f).stem for f in on_disk["files"] if f.endswith(".png")]
        assert pngs == ["figure2", "figure3", "figure4"]
        figures = page.eval_on_selector_all(
            "figure img", "els => els.map(e => [e.closest('figure').id, e.complete, e.naturalWidth, "
                          "e.naturalHeight, e.getBoundingClientRect().width])")
        assert [f[0] for f in figures] == pngs
        for fid, complete, w, h, shown in figures:
            assert complete and w > 500 and h > 300 and shown > 300, (fid, w, h, shown)
        captions = page.eval_on_selector_all("figure figcaption", "els => els.map(e => e.textContent)")
        assert [c.startswith(FIGURE_CAPTIONS[p]) for c, p in zip(captions, pngs, strict=True)] == [True] * 3

        # the claims table is summary.json's claims
        rows = page.eval_on_selector_all(
            "#claims tbody tr", "els => els.map(r => ({cells: [...r.cells].map(c => c.textContent.trim()), "
                                "value: r.querySelector('td.value').dataset.value, holds: r.dataset.holds, "
                                "basis: r.dataset.basis}))")
        claims = on_disk["claims"]
        assert len(rows) == len(claims) >= 10
        for row, c in zip(rows, claims, strict=True):
            fig, text, quantity, value, basis, verdict = row["cells"]
            assert (fig, text, quantity, basis) == (c["figure"], c["claim"], c["quantity"], c["basis"])
            assert verdict == ("holds" if c["holds"] else "does not hold")
            assert row["holds"] == str(c["holds"]).lower() and row["basis"] == c["basis"]
            assert json.loads(row["value"]) == c["value"]
            assert value == format_value(c["value"])
        summary_line = page.text_content("#verdict-summary")
        assert f"{sum(c['holds'] for c in claims)} of {len(claims)} claims hold" in summary_line

        # parameters, gains, version, revision, run time are on the page
        meta = page.text_content("#meta")
        assert on_disk["microbeam_version"] in meta and "git revision" in meta and "run time" in meta
        assert page.eval_on_selector_all("#device tbody tr", "els => els.length") == len(on_disk["device"])
        assert "1.9136" in page.text_content("#gains")
        embedded = json.loads(page.text_content("#summary-json"))
        assert embedded == on_disk

        shot = tmp_path / "report.png"
        page.screenshot(path=str(shot), full_page=True)
        assert shot.stat().st_size > 50_000
        if os.environ.get("MB_SCREENSHOT_DIR"):
            dest = Path(os.environ["MB_SCREENSHOT_DIR"])
            dest.mkdir(parents=True, exist_ok=True)
            shutil.copy(shot, dest / "report.png")
    finally:
        ctx.close()


def test_a_broken_page_is_caught(browser, reproduction, tmp_path):
    """The checks above can fail: a missing figure file and a script error are seen."""
    out, summary = reproduction
    page_html = render_report(summary, base=out, revision={"commit": None, "dirty": None})
    broken = page_html.replace(
        "</body>", "<img id='missing' src='nothing.png'><script>undefinedCall()</script></body>")
    (tmp_path / "broken.html").write_text(broken)
    ctx, page, record = _open(browser, (tmp_path / "broken.html").as_uri())
    try:
        assert record["errors"] and "undefinedCall" in record["errors"][0]
        assert page.eval_on_selector("#missing", "e => e.naturalWidth") == 0
    finally:
        ctx.close()
