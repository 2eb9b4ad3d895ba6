"""The solutions of docs/exercises.md run, and every exercise a notebook sets
has one.  Each solution is a Python block ending in its own ``assert``s."""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXERCISES = ROOT / "docs" / "exercises.md"
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
SOLUTION = re.compile(r"^### (\d\d\.\d)\n(.*?)```python\n(.*?)```", re.S | re.M)
SET = re.compile(r"\*\*(\d\d\.\d)\*\*")


def solutions() -> dict[str, str]:
    return {name: code for name, _, code in SOLUTION.findall(EXERCISES.read_text())}


def set_in_notebooks() -> dict[str, list[str]]:
    out = {}
    for path in NOTEBOOKS:
        cells = json.loads(path.read_text())["cells"]
        text = "".join("".join(c["source"]) for c in cells if c["cell_type"] == "markdown")
        out[path.name] = SET.findall(text.split("## Exercises")[-1]) if "## Exercises" in text \
            else []
    return out


@pytest.mark.parametrize("notebook, names", list(set_in_notebooks().items()))
def test_every_notebook_ends_with_two_to_four_exercises_that_have_solutions(notebook, names):
    assert 2 <= len(names) <= 4, f"{notebook} sets {len(names)} exercises, not 2 to 4"
    missing = [n for n in names if n not in solutions()]
    assert not missing, f"{notebook} sets exercises {missing} with no solution in {EXERCISES}"
    assert all(n.startswith(notebook[:2]) for n in names)


def test_every_notebook_ends_with_its_findings_then_its_exercises():
    for path in NOTEBOOKS:
        cells = json.loads(path.read_text())["cells"]
        headings = [c["source"][0].strip() for c in cells
                    if c["cell_type"] == "markdown" and c["source"]
                    and c["source"][0].startswith("## ")]
        assert headings[-2:] == ["## What we found", "## Exercises"], path.name
        found = [i for i, c in enumerate(cells) if "".join(c["source"]) .startswith(
            "## What we found")][0]
        assert "findings." in "".join(cells[found + 1]["source"]), (
            f"{path.name}: the findings are not computed by crowdnav.findings")


def test_every_notebook_opens_with_three_learning_goals():
    for path in NOTEBOOKS:
        first = "".join(json.loads(path.read_text())["cells"][0]["source"])
        goals = first.split("**Learning goals.**")[-1].split("\n\n")[0]
        assert "**Learning goals.**" in first and len(re.findall(r"^\d\. ", goals, re.M)) == 3, (
            path.name)


@pytest.mark.parametrize("name", sorted(solutions()))
def test_solution_runs(name, real_data_home):
    exec(compile(solutions()[name], f"docs/exercises.md, solution {name}", "exec"),
         {"data_home": real_data_home, "__name__": f"solution_{name.replace('.', '_')}"})
