"""``crowdnav book`` builds an offline site whose pages open with every
figure: a link check over the built HTML.  The book is built from the golden
smoke notebooks (tests/notebooks), the executed copies a clean clone has."""

import html.parser
import json
import re
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from crowdnav import book

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "notebooks"


class _Refs(html.parser.HTMLParser):
    """Every href and src of a page, with the tag that holds it."""

    def __init__(self):
        super().__init__()
        self.refs = []

    def handle_starttag(self, tag, attrs):
        for key, value in attrs:
            if key in ("href", "src") and value:
                self.refs.append((tag, dict(attrs).get("rel", ""), value))


def _refs(page: Path):
    parser = _Refs()
    parser.feed(page.read_text())
    return parser.refs


def broken_and_remote(site: Path):
    """Local links that point nowhere, and resources (scripts, styles,
    images) fetched from the network, over every page of ``site``."""
    broken, remote = [], []
    for page in sorted(site.rglob("*.html")):
        if page.relative_to(site).parts[0] in ("_static", "_sources"):
            continue  # the theme's Jinja templates and the sources, not pages
        for tag, _rel, ref in _refs(page):
            url = urlparse(ref)
            if url.scheme in ("http", "https"):
                if tag != "a":  # a link a reader may follow is fine; a resource is not
                    remote.append(f"{page.relative_to(site)}: <{tag}> {ref}")
                continue
            if url.scheme or ref.startswith("#") or not url.path:
                continue  # mailto:, data:, javascript:, in-page anchors
            target = (page.parent / unquote(url.path)).resolve()
            if not target.exists():
                broken.append(f"{page.relative_to(site)}: {ref}")
    return broken, remote


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    return book.build(GOLDEN, tmp_path_factory.mktemp("book") / "site")


def test_the_book_has_every_page_in_its_table_of_contents(site):
    index = (site / "index.html").read_text()
    for name in sorted(p.stem for p in GOLDEN.glob("[0-9][0-9]_*.ipynb")):
        assert (site / "notebooks" / f"{name}.html").is_file()
        assert f"notebooks/{name}.html" in index, f"{name} is not in the table of contents"
    for page in book.PAGES:
        assert (site / Path(page).with_suffix(".html")).is_file()
        assert Path(page).with_suffix(".html").as_posix() in index
    assert (site / "search.html").is_file() and (site / "searchindex.js").is_file()
    assert "smoke run" in index  # it says which run it shows


def test_no_link_is_broken_and_nothing_is_fetched_from_the_network(site):
    broken, remote = broken_and_remote(site)
    assert not broken, f"{len(broken)} broken links, e.g. {broken[:5]}"
    assert not remote, f"pages load resources from the network: {remote[:5]}"


def test_every_figure_a_notebook_saves_is_on_its_page(site):
    for path in sorted(GOLDEN.glob("[0-9][0-9]_*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        saved = sum("savefig(" in "".join(c["source"]) for c in cells if c["cell_type"] == "code")
        page = (site / "notebooks" / f"{path.stem}.html").read_text()
        images = [ref for tag, _, ref in _refs(site / "notebooks" / f"{path.stem}.html")
                  if tag == "img" and ref.endswith(".png")]
        assert len(images) >= saved, f"{path.name}: {saved} figures saved, {len(images)} shown"
        assert "Traceback" not in page


def test_the_glossary_shows_its_figure_and_the_exercises_fold_their_solutions(site):
    glossary = [ref for tag, _, ref in _refs(site / "docs" / "glossary.html") if tag == "img"]
    assert any("fig8_collision_types" in ref for ref in glossary)
    exercises = (site / "docs" / "exercises.html").read_text()
    n = len(re.findall(r"^### \d\d\.\d$", (ROOT / "docs" / "exercises.md").read_text(), re.M))
    assert exercises.count('class="exercise admonition"') == n
    assert exercises.count("solution") >= n and "dropdown" in exercises


def test_the_check_finds_a_broken_link_and_a_remote_script(tmp_path):
    (tmp_path / "a.html").write_text('<a href="b.html">b</a><img src="missing.png">'
                                     '<script src="https://cdn.example/x.js"></script>'
                                     '<a href="https://example.org">fine</a>')
    (tmp_path / "b.html").write_text("<p>b</p>")
    broken, remote = broken_and_remote(tmp_path)
    assert broken == ["a.html: missing.png"]
    assert remote == ["a.html: <script> https://cdn.example/x.js"]


def test_a_folder_without_executed_notebooks_is_refused(tmp_path):
    with pytest.raises(ValueError, match="no executed notebooks"):
        book.build(tmp_path)
    source = ROOT / "notebooks" / "01_data.ipynb"
    (tmp_path / "01_data.ipynb").write_text(source.read_text())
    with pytest.raises(ValueError, match="carry no outputs"):
        book.build(tmp_path)
