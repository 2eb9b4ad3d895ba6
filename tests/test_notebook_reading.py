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


WORDING = re.compile(r"\bless (?:MRP|SP|SR|caused|collisions|swaps)\b"
                     r"|\b(?:against|than|with|beside) the (?:RandomForest|ConstantVelocity"
                     r"|BehaviorCNN|SocialGRU)\b(?! (?:row|rows|robot|predictor|forecasts?)\b)"
                     r"|\)'s\b")
"""What a predictor's name must not be made to say: "less MRP" (a count: fewer), "against
the RandomForest" (a name takes no article), "Baseline (constant position)'s" (a label in
parentheses made possessive)."""

CHECK_LINES = re.compile(r":\s*(?:True|False)\.?\s*$|\{'[^']+': ", re.MULTILINE)
"""Printed lines that check code rather than tell the reader something: ``...: True`` and a
raw dict (``{'MRP': 53, 'SP': 6}``)."""

FLOAT_COUNT = re.compile(r"^-?\d+\.0$")
"""A table cell that is a whole number printed as a float (``247567.0``)."""

MODEL_FILES = re.compile(r"\b(?:residual_rf|grid_sacadrl|ego_grid|social_gru|behavior_cnn)"
                         r"\w*_seed\d+\b")
"""A model's file name in models/ (``residual_rf_rule_seed1``), shown where "seed 1" is meant."""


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


class _Cells(HTMLParser):
    """The tables of an HTML output: each table's rows as (header, data cells) text."""

    def __init__(self):
        super().__init__()
        self.tables, self._row, self._cell = [], None, None

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self._row = ([], [])
        elif tag in ("th", "td") and self._row is not None:
            self._cell = (tag, [])

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[1].append(data)

    def handle_endtag(self, tag):
        if tag in ("th", "td") and self._cell is not None:
            kind, text = self._cell
            self._row[0 if kind == "th" else 1].append("".join(text).strip())
            self._cell = None
        elif tag == "tr" and self._row is not None and self.tables:
            self.tables[-1].append((" | ".join(self._row[0]), tuple(self._row[1])))
            self._row = None


def _tables(cells):
    """Every HTML table of the notebook's outputs, in order: (cell index, rows)."""
    for i, cell in enumerate(cells):
        for html in _outputs(cell, "text/html"):
            parser = _Cells()
            parser.feed(html)
            yield from ((i, rows) for rows in parser.tables)


def _float_counts(rows) -> list:
    """The columns of a table whose every value is a whole number printed as a float."""
    data = [cells for _, cells in rows if cells]
    width = max((len(c) for c in data), default=0)
    columns = [[c[j] for c in data if len(c) == width and c[j] not in ("", "NaN", "<NA>")]
               for j in range(width)]
    return [j for j, values in enumerate(columns)
            if values and all(FLOAT_COUNT.match(v) for v in values)]


def _repeated_rows(first, second) -> list:
    """Rows of ``second`` that repeat a row of ``first`` (its label and its values)."""
    seen = {row for row in first if row[1]}
    return [label for label, cells in second if cells and (label, cells) in seen
            and "(above)" not in label]


def _reading(cell):
    """What a reader reads of a cell: its outputs, and its text if it is a Markdown cell."""
    source = "".join(cell["source"]) if cell["cell_type"] == "markdown" else ""
    return source + "\n" + _text(cell)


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


def _found(cells, pattern, text=None):
    """Every match of ``pattern`` in the cells' text (``text``: :func:`_text` unless
    given), each as ``cell i: 'match'``."""
    text = text or _text
    return [f"cell {i}: {m.group(0)!r}" for i, cell in enumerate(cells)
            for m in pattern.finditer(text(cell))]


@pytest.mark.parametrize("name", NAMES)
def test_counts_agree_with_their_nouns(name):
    found = _found(_cells(name), DISAGREEING)
    assert not found, f"{name}: {found}"


@pytest.mark.parametrize("name", NAMES)
def test_a_smoke_run_states_no_verdict_on_the_papers_claims(name):
    cells = _cells(name)
    if not _smoke(cells):
        pytest.skip(f"{name} is not a smoke run's copy")
    found = _found(cells, VERDICTS)
    assert not found, f"{name}: a smoke run's few episodes decide nothing: {found}"
    claims = [i for i, cell in enumerate(cells) if "The paper's claim" in _text(cell)
              or "paper's claim (" in _text(cell)]
    unsaid = [i for i in claims if "smoke run" not in _text(cells[i])]
    assert not unsaid, f"{name}: cells {unsaid} weigh the paper's claim without saying that " \
                       "the run is a smoke run"


@pytest.mark.parametrize("name", NAMES)
def test_counts_print_as_integers(name):
    found = [f"cell {i}: column {j + 1} of {rows[0][0] or 'a table'}"
             for i, rows in _tables(_cells(name)) for j in _float_counts(rows)]
    assert not found, f"{name}: whole numbers printed as floats ('247567.0'): {found}"


@pytest.mark.parametrize("name", NAMES)
def test_names_take_no_article_counts_are_fewer_and_no_label_is_possessive(name):
    found = _found(_cells(name), WORDING, _reading)
    assert not found, f"{name}: {found}"


@pytest.mark.parametrize("name", NAMES)
def test_no_printed_line_is_a_check_or_a_raw_dict(name):
    found = _found(_cells(name), CHECK_LINES)
    assert not found, f"{name}: lines that check code belong in tests: {found}"


@pytest.mark.parametrize("name", NAMES)
def test_no_model_file_name_stands_for_a_seed(name):
    found = [f"cell {i}: {m.group(0)!r}" for i, cell in enumerate(_cells(name))
             for html in _outputs(cell, "text/html") + [_text(cell)]
             for m in MODEL_FILES.finditer(html)]
    assert not found, f"{name}: {found}"


@pytest.mark.parametrize("name", NAMES)
def test_no_table_repeats_the_rows_of_the_table_before_it(name):
    tables = list(_tables(_cells(name)))
    found = [f"cell {i}: {label!r}" for (_, first), (i, second) in zip(tables, tables[1:])
             for label in _repeated_rows(first, second)]
    assert not found, f"{name}: rows shown twice in a row (say '(above)' for a reference row): " \
                      f"{found}"


def test_the_best_predictor_of_03_is_said_of_every_predictor_it_shows():
    cells = _cells("03_nmse.ipynb")
    text = "\n".join(_text(c) for c in cells)
    best = [line for line in text.splitlines() if "smallest NMSE is" in line]
    assert best, "03: no sentence names the smallest NMSE"
    assert all("among the predictors of the error table" in line for line in best), best
    if "SocialGRU" in text:  # shown: its place against the forest is said with its numbers
        assert re.search(r"SocialGRU, \d seeds \(mean \[lowest, highest\]\): NMSE", text)


def test_03_tells_the_two_behavior_cnns_apart():
    cells = _cells("03_nmse.ipynb")
    headers = []
    for _, rows in _tables(cells):
        headers += [label for label, _values in rows]
    text = "\n".join(_text(c) for c in cells) + "\n".join(headers)
    assert "Behavior-CNN (first training, 1 seed)" in text
    assert "Behavior-CNN (after the sweep)" in text
    assert not re.search(r"\bBehaviorCNN\b", text), "03 shows the bare name 'BehaviorCNN'"


def test_04_says_why_a_paired_delay_differs_from_the_tables():
    cells = _cells("04_planning.ipynb")
    first = next((i for i, c in enumerate(cells) if "difference" in _text(c)
                  and "delay" in _text(c)), None)
    assert first is not None, "04: no paired delay"
    assert "episodes both robots finished" in _text(cells[first]), \
        f"04, cell {first}: the first paired delay does not say why it differs from the table's"


def test_04_sets_the_papers_baseline_beside_no_3x3_block():
    for i, rows in _tables(_cells("04_planning.ipynb")):
        for label, cells in rows:
            assert not ("3x3 block" in label and "7.57" in cells), \
                f"04, cell {i}: the paper's two-cell Baseline (7.57%) beside {label!r}"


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
    for said in ("SocialGRU has less MRP than RandomForest", "against the RandomForest: NMSE",
                 "the largest Baseline (constant position)'s (0.0618)"):
        assert WORDING.search(said), said
    assert not WORDING.search("fewer MRP; less delay; the RandomForest row; that of Baseline "
                              "(constant position)")
    assert CHECK_LINES.search("every goal reached, delay at most 1%: True.")
    assert CHECK_LINES.search("collisions by type: {'MRP': 53, 'SP': 6}")
    assert not CHECK_LINES.search("its collisions: 53 MRP, 6 SP.")
    assert MODEL_FILES.search("0  residual_rf_rule_seed1  76131") and \
        not MODEL_FILES.search("seed 1")
    cells = _Cells()
    cells.feed("<table><tr><th></th><th>n</th><th>s</th></tr>"
               "<tr><th>random split</th><td>247567.0</td><td>474.3</td></tr>"
               "<tr><th>time split</th><td>180981.0</td><td>379.3</td></tr></table>"
               "<table><tr><th>Perfect</th><td>1.44</td></tr>"
               "<tr><th>new</th><td>2.4</td></tr></table>")
    first, second = cells.tables
    assert _float_counts(first) == [0]
    assert _repeated_rows([("Perfect", ("1.44",))], second) == ["Perfect"]
    assert _repeated_rows([("Perfect", ("1.44",))], [("Perfect (above)", ("1.44",))]) == []




# ------------------------------------------------------------------------------------------
# Notebooks 05 and 06, and notebook 04 from its GA3C-CADRL appendix on: what the tables show
# and the verdicts say (a student's reading of the full run found each of these).

RESULTS = "05_results.ipynb"
LEARNING = "06_learning.ipynb"
APPENDIX_FROM = "rl-ablation-md"
"""The id of the first cell of notebook 04's GA3C-CADRL appendix (the cells before it are
checked with the rest of notebook 04)."""

RAW_CELLS = re.compile(r"^(?:True|False|NaN|nan|<NA>|None)$")
"""A table cell a reader should never see: a Python truth value or a missing-value marker."""

WHOLE_AS_FLOAT = re.compile(r"^[+-]?\d+\.0$")
"""A count printed as a float (``698.0``)."""

COUNT_WITH_FRACTION = re.compile(r"^[+-]?\d+ \[[+-]?\d+(?:\.\d+)?, [+-]?\d+\.\d+\]$"
                                 r"|^[+-]?\d+ \[[+-]?\d+\.\d+, [+-]?\d+(?:\.\d+)?\]$")
"""A whole-number value whose interval bound has a fraction (``4 [1, 8.02]``): a count's
percentile shown between two counts (checked on Table I's count columns)."""

OVERLAP = re.compile(r"intervals (?:do not )?overlap")
"""Overlapping intervals used as a test of a difference (they are not one)."""

UNSHOWN = re.compile(r"better forecast|bought fewer|more delay not shown|\(the goal\)")
"""Verdicts beyond their paired intervals: a forecast called better on no measure that
shows it, a goal scored as met because more delay was not shown."""

PYTHON_LIST = re.compile(r": \[[-\d.]+(?:, [-\d.]+)*\]")
"""A Python list printed in a sentence (``rule: [1, 2]``)."""

GOAL_COUNTED = re.compile(r"The goal\b.*?\bis (?:not )?met: \d+ of \d+ seeds"
                          r"|too few episodes to tell whether the goal is met")
"""The residual robot's goal sentence: how many seeds meet it, and whether it is met."""

LONGEST_LABEL = 80
"""The longest row label notebook 05 shows (the residual robot's full label is 95
characters; its tables say "seed S")."""


def _td(html):
    """The data cells' text of an HTML table."""
    return [m.strip() for m in re.findall(r"<td[^>]*>(.*?)</td>", html, re.S)]


def _checked(name):
    """The cells of notebooks 05 and 06 whole, and of notebook 04 from its appendix on."""
    cells = _cells(name)
    if name in (RESULTS, LEARNING):
        return list(enumerate(cells))
    start = next((i for i, c in enumerate(cells) if c.get("id") == APPENDIX_FROM), None)
    assert start is not None, f"{name}: no cell {APPENDIX_FROM}"
    return list(enumerate(cells))[start:]


@pytest.mark.parametrize("name", [RESULTS, LEARNING, "04_planning.ipynb"])
def test_tables_show_words_and_whole_counts(name):
    found = []
    for i, cell in _checked(name):
        for html in _outputs(cell, "text/html"):
            for text in _td(html):
                if RAW_CELLS.match(text) or WHOLE_AS_FLOAT.match(text):
                    found.append(f"cell {i}: {text!r}")
    assert not found, f"{name}: raw values in shown tables: {sorted(set(found))[:12]}"


@pytest.mark.parametrize("name", [RESULTS, LEARNING, "04_planning.ipynb"])
def test_sentences_judge_differences_by_paired_intervals(name):
    found = [f"cell {i}: {m.group(0)!r}" for i, cell in _checked(name)
             for pattern in (OVERLAP, UNSHOWN, PYTHON_LIST) for m in pattern.finditer(
                 _text(cell))]
    assert not found, f"{name}: {found}"


def test_the_residual_goal_is_counted_seed_by_seed():
    texts = [_text(c) for c in _cells(LEARNING)]
    assert any(GOAL_COUNTED.search(t) for t in texts), \
        "notebook 06 does not say how many seeds meet the residual robot's goal"


def test_notebook_05_names_its_baselines_and_keeps_labels_short():
    problems = []
    for i, cell in enumerate(_cells(RESULTS)):
        for html in _outputs(cell, "text/html"):
            tables = _Tables()
            tables.feed(html)
            problems += [f"cell {i}: long label {h!r}" for h in tables.headers
                         if len(h) > LONGEST_LABEL]
            problems += [f"cell {i}: bare {t!r}" for t in _td(html) if t == "Baseline"]
    assert not problems, problems


def test_the_new_checks_catch_what_they_are_for():
    assert RAW_CELLS.match("True") and RAW_CELLS.match("NaN") and not RAW_CELLS.match("yes")
    assert WHOLE_AS_FLOAT.match("698.0") and not WHOLE_AS_FLOAT.match("8.48")
    assert not WHOLE_AS_FLOAT.match("1.000")  # a rate to three decimals
    assert COUNT_WITH_FRACTION.match("4 [1, 8.02]") and COUNT_WITH_FRACTION.match("1 [0.5, 3]")
    assert not COUNT_WITH_FRACTION.match("20.2 [17.6, 23]")
    assert not COUNT_WITH_FRACTION.match("586 [530, 645]")
    assert OVERLAP.search("cannot be told apart (the intervals overlap)")
    assert UNSHOWN.search("the better forecast bought fewer MRP collisions")
    assert PYTHON_LIST.search("rule: [1, 2]; screen: [0]")
    assert not PYTHON_LIST.search("MRP 586 [530, 645]")
    assert GOAL_COUNTED.search("The goal (fewer MRP at no more delay) is not met: 0 of 3 seeds")
    assert GOAL_COUNTED.search("The goal: fewer MRP, both shown. It is not met: 0 of 3 seeds")
    assert _td("<tr><td>True</td><td> 3 </td></tr>") == ["True", "3"]


def test_table_one_counts_have_whole_interval_bounds():
    """crowdnav.results.formatted, which writes Table I's cells (and figures/05_table_one.csv):
    a count's bounds whole, a delay's as they are."""
    import numpy as np
    import pandas as pd

    from crowdnav import results
    row = {s: 4.0 for s in results.STATS}
    row.update({f"{s} low": 1.0 for s in results.STATS})
    row.update({f"{s} high": 8.025 for s in results.STATS})
    row.update({f"{s} (paper)": np.nan for s in results.PAPER_STATS})
    cells = results.formatted(pd.DataFrame([row], index=["D* Lite + Perfect"])).iloc[0]
    assert cells["MRP"] == "4 [1, 8]" and not COUNT_WITH_FRACTION.match(cells["SP"])
    assert COUNT_WITH_FRACTION.match(cells["delay (%)"])  # a delay keeps its digits


# ------------------------------------------------------------------------------------------
# One meaning per word, and tables that say what their cells are (a student's reading of
# the full run found each of these).

ONE_SEED_INTERVAL = re.compile(r"^(\S+) \[\1, \1\]$")
"""A model fitted once shown as a mean over seeds: ``0.01688 [0.01688, 0.01688]``."""

INTERVAL = re.compile(r"^\S+ \[\S+, \S+\]$")
"""A cell ``value [low, high]``."""

ACROSS_SEEDS = "mean [lowest seed, highest seed]"
"""The caption of a table of means over seeds (crowdnav.results.ACROSS_SEEDS_CAPTION)."""

SEARCH_START = re.compile(r"\bthe start's\b|\bstart still queued\b")
"""D* Lite's ``s_start`` called "the start" where the robot's cell is meant (the robot's
first cell is S)."""


def _sources(cells, needle):
    return [(i, c) for i, c in enumerate(cells) if needle in "".join(c["source"])
            and c["cell_type"] == "code"]


def test_the_pseudocode_renders_as_html_and_reads_as_plain_text():
    shown = _sources(_cells("04_planning.ipynb"), "pseudocode_table()")
    assert shown, "notebook 04 shows no pseudocode"
    for i, cell in shown:
        html, plain = _outputs(cell, "text/html"), _outputs(cell, "text/plain")
        assert html and "<table" in html[0], f"cell {i}: the pseudocode is not an HTML table"
        assert plain and not plain[0].startswith("<"), f"cell {i}: plain text {plain[0][:60]!r}"
        assert "CalculateKey(s)" in plain[0]


@pytest.mark.parametrize("name", ["03_nmse.ipynb", "04_planning.ipynb"])
def test_tables_of_means_over_seeds_say_so_and_a_single_fit_is_one_number(name):
    problems = []
    for i, cell in _sources(_cells(name), "formatted_across_seeds("):
        for html in _outputs(cell, "text/html"):
            parser = _Cells()
            parser.feed(html)
            for rows in parser.tables:
                data = [cells for _, cells in rows if cells]
                if not any(INTERVAL.match(t) for cells in data for t in cells):
                    continue  # not a table of means over seeds
                if ACROSS_SEEDS not in html:
                    problems.append(f"cell {i}: no caption {ACROSS_SEEDS!r}")
                # A row of one seed (its first cell, "seeds", is 1): no interval of one value.
                problems += [f"cell {i}: {t!r}" for cells in data if cells[0] == "1"
                             for t in cells if ONE_SEED_INTERVAL.match(t)]
    assert not problems, problems


def test_04_gives_each_word_one_meaning():
    cells = _cells("04_planning.ipynb")
    said = "\n".join(_reading(c) for c in cells)
    assert "the paper's Baseline" not in said, "the paper's Baseline: its text's or its row's?"
    found = [m.group(0) for m in SEARCH_START.finditer(said)]
    assert not found, f"'start' for the robot's cell: {found}"
    first_paired = next(i for i, c in enumerate(cells)
                        if re.search(r"\bpaired\b", _reading(c)))
    assert "**paired**" in _reading(cells[first_paired]), \
        f"cell {first_paired} says 'paired' before it is defined"
    first_loop = next(i for i, c in enumerate(cells) if "control loop" in _reading(c))
    assert "**control loop**" in _reading(cells[first_loop]), \
        f"cell {first_loop} says 'control loop' before it is defined"


def test_the_one_meaning_checks_catch_what_they_are_for():
    assert ONE_SEED_INTERVAL.match("0.01688 [0.01688, 0.01688]")
    assert INTERVAL.match("10.5 [8.5, 11.6]") and not INTERVAL.match("0.01688")
    assert not ONE_SEED_INTERVAL.match("0.01126 [0.01113, 0.01137]")
    assert SEARCH_START.search("not below the start's (7, 6)")
    assert not SEARCH_START.search("the robot's first cell (4, 0)")


POINT_VERDICTS = {
    "03_nmse.ipynb": ("every seed below it", "every seed above it"),
    "04_planning.ipynb": ("8-neighbourhood", "the count each predictor above starts from"),
    "05_results.ipynb": ("the most with", "ladder.UNFILTERED_STEP_CAP", "does not reach the "
                         "target of", "reaches the target of"),
}
"""Phrases read as verdicts on point values, or as riddles, that the notebooks no longer
say: a seed "below" the forest by its point value (03's verdict is the paired test), "the
most" collisions with no paired test between the top rows (05), the authors' robots
"blocking their own 8-neighbourhood" (04), a code constant where its value is meant."""


@pytest.mark.parametrize("name", sorted(POINT_VERDICTS))
def test_point_values_are_not_said_as_verdicts(name):
    cells = _cells(name)
    for i, cell in enumerate(cells):
        text = _reading(cell)
        for phrase in POINT_VERDICTS[name]:
            assert phrase not in text, f"{name}, cell {i}: {phrase!r}"


def test_what_point_values_and_targets_are_is_said():
    text03 = "\n".join(_reading(c) for c in _cells("03_nmse.ipynb"))
    if "SocialGRU, time split" in text03:
        assert "These are point values, not a verdict" in text03
    first = text03.find("Behavior-CNN (first training, 1 seed)** is the one model")
    assert 0 <= first < text03.find("Beyond the paper: a predictor"), \
        "03: 'first training' explained only after the error table"
    text04 = "\n".join(_reading(c) for c in _cells("04_planning.ipynb"))
    assert "By point values, the change that lowers the delay most is" in text04
    assert "reads three nearby pedestrians" in text04
    text05 = "\n".join(_reading(c) for c in _cells("05_results.ipynb"))
    assert "RandomForest's, as a point value" in text05
    if "the target" in text05 or "own target" in text05:
        assert "crowdnav's own target (the paper sets none" in text05


def test_the_rl_notebooks_say_which_rule_stopped_each_pinned_seed():
    """04's Grid-SA-CADRL and 06's ego-grid and residual robots: the rule each seed's
    MANIFEST settings name (the earlier unpaired rule, the paired one, or none), said
    under its learning curves, so that no text sends the reader to the wrong rule."""
    from crowdnav import pinned
    from crowdnav.training import manifest

    entries = manifest.read_manifest()
    for notebook, names in (("04_planning.ipynb", pinned.robot_seeds("grid-sacadrl")),
                            (LEARNING, {**pinned.robot_seeds("ego-grid"),
                                        **{f"r{k}": v for k, v in
                                           pinned.residual_seeds().items()}})):
        text = "\n".join(_reading(c) for c in _cells(notebook))
        missing = {name for name in names.values()
                   if f"trained under {pinned.stopping_rule(entries[name])}" not in text}
        assert not missing, f"{notebook} does not say which rule stopped {sorted(missing)}"
        assert "met the stopping rule" not in text
