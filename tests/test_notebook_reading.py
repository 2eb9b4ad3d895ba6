"""What a student reads in the executed notebooks: tables narrow enough to read, row labels
that say which predictor they are and are not cut to the same text, counts in agreement with
their nouns, and no verdict drawn from a smoke run's dozen episodes.

The executed copies checked are the golden smoke copies, or the folder named by
$CROWDNAV_EXECUTED (``crowdnav reproduce --smoke --output DIR``), as in test_notebooks.py.
"""

import json
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXECUTED = Path(os.environ.get("CROWDNAV_EXECUTED") or ROOT / "tests" / "notebooks")
NAMES = [p.name for p in sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))]

MAX_COLUMNS = 9
"""The widest table a notebook shows, its index columns included; a wider one is written
whole to figures/ (plotting.save_table) and shown by the columns its text reads."""

VAGUE_LABELS = {"Baseline", "D* Lite + Baseline"}
"""Row labels that do not say which of the three Baselines they are (the 3x3 block, the
constant-position forecast, the authors' two-cell rule)."""

DISAGREEING = re.compile(r"(?<![\d.,])1 (?:collisions|episodes|seeds|candidates|windows)\b"
                         r"|(?<![\d.,])1 of \d+ \w+ (?:differ|end)\b")
"""A count of one with a plural noun or verb ("1 collisions", "1 of 7 rows differ")."""

VERDICTS = re.compile(r"holds for (?:no|every|\d+ of \d+) seeds?|is reached by"
                      r"|beyond chance at every")
"""The words of a verdict on the paper's claims, which a smoke run must not state."""


class _Tables(HTMLParser):
    """The tables of an HTML output: each row's cell count, and the row headers' text."""

    def __init__(self):
        super().__init__()
        self.widths, self.headers = [], []
        self._row, self._th = None, None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self._row = 0
        elif tag in ("th", "td") and self._row is not None:
            self._row += int(dict(attrs).get("colspan") or 1)
            self._th = [] if tag == "th" else None

    def handle_data(self, data):
        if self._th is not None:
            self._th.append(data)

    def handle_endtag(self, tag):
        if tag == "tr" and self._row is not None:
            self.widths.append(self._row)
            self._row = None
        elif tag == "th" and self._th is not None:
            self.headers.append("".join(self._th).strip())
            self._th = None


def _cells(name):
    path = EXECUTED / name
    if not path.is_file():
        pytest.fail(f"no executed copy {path}; run `crowdnav reproduce --smoke --output "
                    f"{EXECUTED}`")
    return json.loads(path.read_text())["cells"]


def _outputs(cell, mime):
    return ["".join(o.get("data", {}).get(mime, "")) for o in cell.get("outputs", [])
            if mime in o.get("data", {})]


def _text(cell):
    """What a reader reads of a cell's outputs: its Markdown and printed lines."""
    parts = _outputs(cell, "text/markdown")
    parts += ["".join(o.get("text", "")) for o in cell.get("outputs", [])
              if o.get("output_type") == "stream"]
    return "\n".join(parts)


def _smoke(cells):
    return any("**Smoke run.**" in _text(c) for c in cells)


@pytest.mark.parametrize("name", NAMES)
def test_no_table_is_wider_than_a_reader_can_read(name):
    wide = []
    for i, cell in enumerate(_cells(name)):
        for html in _outputs(cell, "text/html"):
            tables = _Tables()
            tables.feed(html)
            if tables.widths and max(tables.widths) > MAX_COLUMNS:
                wide.append(f"cell {i}: {max(tables.widths)} columns")
    assert not wide, f"{name}: tables wider than {MAX_COLUMNS} columns: {wide}"


@pytest.mark.parametrize("name", NAMES)
def test_row_labels_say_which_baseline_and_are_not_cut(name):
    problems = []
    for i, cell in enumerate(_cells(name)):
        for html in _outputs(cell, "text/html"):
            tables = _Tables()
            tables.feed(html)
            problems += [f"cell {i}: {h!r}" for h in tables.headers
                         if h in VAGUE_LABELS or h.endswith("...")]
    assert not problems, f"{name}: vague or truncated row labels: {problems}"


@pytest.mark.parametrize("name", NAMES)
def test_counts_agree_with_their_nouns(name):
    found = [f"cell {i}: {m.group(0)!r}" for i, cell in enumerate(_cells(name))
             for m in DISAGREEING.finditer(_text(cell))]
    assert not found, f"{name}: {found}"


@pytest.mark.parametrize("name", NAMES)
def test_a_smoke_run_states_no_verdict_on_the_papers_claims(name):
    cells = _cells(name)
    if not _smoke(cells):
        pytest.skip(f"{name} is not a smoke run's copy")
    found = [f"cell {i}: {m.group(0)!r}" for i, cell in enumerate(cells)
             for m in VERDICTS.finditer(_text(cell))]
    assert not found, f"{name}: a smoke run's few episodes decide nothing: {found}"
    claims = [i for i, cell in enumerate(cells) if "The paper's claim" in _text(cell)
              or "paper's claim (" in _text(cell)]
    unsaid = [i for i in claims if "smoke run" not in _text(cells[i])]
    assert not unsaid, f"{name}: cells {unsaid} weigh the paper's claim without saying that " \
                       "the run is a smoke run"


def test_the_checks_catch_what_they_are_for():
    tables = _Tables()
    tables.feed("<table><tr><th></th>" + "<th>c</th>" * 10 + "</tr>"
                "<tr><th>Baseline</th><td>1</td></tr>"
                "<tr><th>Grid-SA-CADRL, 1000 episodes (the paper's budge...</th></tr></table>")
    assert max(tables.widths) == 11
    assert "Baseline" in tables.headers and tables.headers[-1].endswith("...")
    assert DISAGREEING.search("the authors' code counts 1 collisions on 12 episodes")
    assert DISAGREEING.search("1 of 7 rows differ between the draws")
    assert not DISAGREEING.search("11 collisions, 1 collision, 0.1 episodes, 1 of 7 rows differs")
    assert VERDICTS.search("The paper's claim holds for no seed here")
