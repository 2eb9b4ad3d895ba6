"""The README's and docs' results are the notebooks' own output, never typed: their tables,
sentences and single numbers are copied from figures/ (scripts/update_readme.py), a result
number standing outside such a block fails, and the README stays a front page.

Measurements of the machine (times, sizes, test counts) are not results and live in
docs/running.md; numbers of a retrain run are not in figures/ and live only in a paragraph
that says it is a retrain's; training.md's validation numbers are the MANIFEST's of models/.
"""

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("update_readme",
                                                  ROOT / "scripts" / "update_readme.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", _module().DOCUMENTS)
def test_generated_blocks_and_values_match_the_figures(name):
    module = _module()
    text = (ROOT / name).read_text()
    assert module.render(text) == text, \
        f"{name} disagrees with figures/: run scripts/update_readme.py"


@pytest.mark.parametrize("name", ["README.md", "docs/results.md"])
def test_the_results_pages_have_generated_blocks(name):
    module = _module()
    text = (ROOT / name).read_text()
    assert (module.BLOCK.search(text) or module.VALUE.search(text)
            or module.GENERATED_BLOCK.search(text)), \
        f"{name} has no generated table or value"


# A result number: a count or a value next to what it measures.
RESULT = re.compile(
    r"\b(?:MRP|SR|SP|NMSE|delay|collisions?)\s*(?:of\s+)?[0-9][0-9.,]*"
    r"|[0-9][0-9.,]*\s*%\s*(?:delay|and\s+MRP)"
    r"|[0-9][0-9.,]*\s+(?:MRP|SP|SR|collisions)\b")
STRIP = (re.compile(r"<!-- begin .*?<!-- end -->", re.S),
         re.compile(r"<!-- value .*?<!-- /value -->", re.S),
         re.compile(r"```.*?```", re.S), re.compile(r"`[^`\n]*`"),
         re.compile(r"^\|.*\|$", re.M))  # code, and a benchmark's or command's table


def typed_results(text: str, allowed: str | None = None) -> list:
    """Result numbers outside a generated block; with ``allowed``, those of a paragraph
    containing that word are let through."""
    for pattern in STRIP:
        text = pattern.sub(" ", text)
    found = []
    for paragraph in re.split(r"\n\s*\n", text):
        if allowed and allowed in paragraph.lower():
            continue
        found += [m.group(0) for m in RESULT.finditer(paragraph)]
    return found


def test_the_check_finds_a_typed_result():
    assert typed_results("Baseline is the paper's row (MRP 157 against 143).") == ["MRP 157"]
    assert typed_results("it has 53.3% delay") == ["53.3% delay"]
    assert typed_results("<!-- value a.csv | x=1 | MRP -->MRP 157<!-- /value -->") == []
    assert typed_results("A retrain run: MRP 1188.", allowed="retrain") == []


@pytest.mark.parametrize("name", ["README.md", "docs/results.md", "docs/glossary.md",
                                  "docs/design.md"])
def test_no_result_is_typed_by_hand(name):
    assert typed_results((ROOT / name).read_text()) == [], \
        f"{name} types results: generate them from figures/ (scripts/update_readme.py)"


def test_retrain_numbers_stand_only_where_retraining_is_described():
    assert typed_results((ROOT / "docs/running.md").read_text(), allowed="retrain") == []


def test_a_value_names_exactly_one_row(tmp_path):
    module = _module()
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "t.csv").write_text("method,set,MRP\na,x,586\na,y,12.3456\n")
    assert module.value("t.csv | method=a | set=x | MRP", tmp_path) == "586"
    assert module.value("t.csv | set=y | MRP | digits=2", tmp_path) == "12"
    with pytest.raises(ValueError, match="2 rows"):
        module.value("t.csv | method=a | MRP", tmp_path)
    with pytest.raises(ValueError, match="0 rows"):
        module.value("t.csv | method=b | MRP", tmp_path)
    with pytest.raises(ValueError, match="no column"):
        module.value("t.csv | method=a | set=x | SP", tmp_path)
    with pytest.raises(ValueError, match="no such CSV"):
        module.value("missing.csv | method=a | MRP", tmp_path)
    stale = "<!-- value t.csv | set=x | MRP -->600<!-- /value -->"
    assert module.render(stale, tmp_path) == "<!-- value t.csv | set=x | MRP -->586<!-- /value -->"


def test_readme_is_a_front_page():
    text = (ROOT / "README.md").read_text()
    prose = re.sub(r"<!-- begin .*?<!-- end -->", "", text, flags=re.S)  # generated
    assert len(prose.split()) <= 1500, f"README.md has {len(prose.split())} words of prose"
    for heading in ("## Three commands", "## Table I, three readings",
                    "## What is exact, and what depends on the processor",
                    "## Where to read the rest"):
        assert heading in text
    assert "<!-- begin generated:short-table -->" in text
    assert "<!-- begin generated:findings-count -->" in text
    assert "figures/05_table_one_headline.md" in text  # the full table, linked
    for kind in ("SR", "SP", "MRP"):
        assert re.search(rf"^\* \*\*{kind}\*\*: ", text, re.M), f"{kind} is not defined"
    assert "<!-- begin generated:verdicts -->" in text


def _short_table():
    text = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- begin generated:short-table -->\n(.*?)<!-- end -->", text, re.S)
    rows = [[c.strip() for c in line.strip("|").split("|")]
            for line in block.group(1).splitlines()[2:]]
    header = [c.strip() for c in block.group(1).splitlines()[0].strip("|").split("|")]
    return [dict(zip(header, r)) for r in rows]


def test_the_short_table_has_short_labels_and_no_column_of_another_robot():
    rows = _short_table()
    assert all(len(r["method"]) <= 60 for r in rows), [r["method"] for r in rows]
    # The 3x3 block is not the authors' Baseline robot (two-cell rule): the replay of their
    # code stands in a row of its own, never in the 3x3 block's.
    block = next(r for r in rows if "3x3 block" in r["method"])
    assert not block["authors' code: delay (%)"] and not block["authors' code: their count"]
    two_cell = next(r for r in rows if "two-cell rule" in r["method"])
    assert two_cell["authors' code: their count"] and not two_cell["held-out MRP"]


def test_the_readme_counts_the_findings_the_notebooks_have():
    module = _module()
    counts = [module._found(p) for p in sorted((ROOT / "docs" / "notebooks").glob("0*.ipynb"))]
    said = module._findings_count(ROOT)
    low, high = min(counts), max(counts)
    assert (f"({low} to {high} bullets" if low < high else f"({low} bullets") in said


def test_training_docs_list_every_pinned_model_where_it_stopped():
    import json

    text = (ROOT / "docs" / "training.md").read_text()
    block = re.search(r"<!-- begin generated:models-stopped -->\n(.*?)<!-- end -->", text, re.S)
    assert block, "docs/training.md has no generated table of where each model stopped"
    pinned = json.loads((ROOT / "models" / "MANIFEST").read_text())["models"]
    listed = re.findall(r"^\| `([\w.-]+)` \|", block.group(1), re.M)
    assert listed == sorted(pinned)
    for name, entry in pinned.items():
        row = next(line for line in block.group(1).splitlines() if f"`{name}`" in line)
        assert f"{entry['processor_seconds'] / 60:.1f}" in row
        if not entry["stopped"].get("converged", False):
            assert "not converged" in row, name
