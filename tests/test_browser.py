"""The built book in a real browser: headless Chromium (tests/browser) opens
it from a server on 127.0.0.1, as a reader would.  Its search finds "MRP",
every image loads, a folded exercise solution opens when clicked, and the
console shows no error.  The book is built from the golden smoke notebooks,
as tests/test_book.py builds it.

Skipped, with the reason, where node or the browser packages are missing:
``npm ci --prefix tests/browser`` installs them (README, "Tests")."""

import functools
import http.server
import json
import shutil
import subprocess
import threading
from pathlib import Path

import pytest

from crowdnav import book

ROOT = Path(__file__).resolve().parents[1]
BROWSER = ROOT / "tests" / "browser"
GOLDEN = ROOT / "tests" / "notebooks"


def _missing() -> str | None:
    if shutil.which("node") is None:
        return "node is not installed"
    for package in ("@sparticuz/chromium", "puppeteer-core"):
        if not (BROWSER / "node_modules" / package / "package.json").is_file():
            return f"{package} is not installed: run `npm ci --prefix tests/browser`"
    return None


pytestmark = pytest.mark.skipif(_missing() is not None, reason=_missing() or "")


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # the test reads the browser's report, not the log
        pass


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    site = book.build(GOLDEN, tmp_path_factory.mktemp("book") / "site")
    server = http.server.ThreadingHTTPServer(
        ("127.0.0.1", 0), functools.partial(_Quiet, directory=str(site)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    # Every notebook the book holds, in its order (a sixth one is opened like the first five).
    notebooks = [f"notebooks/{p.stem}.html" for p in sorted(GOLDEN.glob("[0-9][0-9]_*.ipynb"))]
    try:
        done = subprocess.run(["node", str(BROWSER / "check_book.js"),
                               f"http://127.0.0.1:{server.server_address[1]}/", *notebooks],
                              cwd=BROWSER, capture_output=True, text=True, timeout=600)
    finally:
        server.shutdown()
        server.server_close()
    assert done.returncode == 0, f"the browser run failed:\n{done.stderr[-3000:]}"
    opened = json.loads(done.stdout)
    assert [p for p in opened["pages"] if p.startswith("notebooks/")] == notebooks
    return opened


def test_the_search_page_finds_mrp(report):
    hits = report["search"]["hits"]
    assert any("glossary" in h for h in hits), f"search for MRP found {hits}"
    assert any("05_results" in h for h in hits)


def test_every_image_loads(report):
    shown = sum(page["images"] for page in report["pages"].values())
    assert shown >= 20, f"only {shown} images on the pages opened"
    broken = {name: page["broken"] for name, page in report["pages"].items() if page["broken"]}
    assert not broken, f"images that did not load: {broken}"


def test_a_folded_solution_opens_when_clicked(report):
    solution = report["solution"]
    assert solution["found"], "no folded solution on the exercises page"
    assert not solution["before"] and solution["after"]
    assert "assert" in solution["text"]  # the solution's code is what opened


def test_the_console_shows_no_error(report):
    errors = {name: page["errors"] for name, page in report["pages"].items() if page["errors"]}
    if report["search"]["errors"]:
        errors["search.html"] = report["search"]["errors"]
    assert not errors, f"console errors: {errors}"
