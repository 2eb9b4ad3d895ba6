"""The notebooks: committed without outputs, and golden smoke copies for
nbval beside these tests (regenerate them with the command in the README)."""

import json
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
GOLDEN = ROOT / "tests" / "notebooks"


def test_there_are_notebooks():
    assert [p.name for p in SOURCES][:1] == ["01_data.ipynb"]


def test_reproduce_and_the_book_take_the_notebooks_in_their_numbered_order():
    """01, 02, ... with no gap, the learning robots' 06 after the results' 05: `crowdnav
    reproduce` runs them in this order, `--only 06` picks one, the book lists them so."""
    from crowdnav import book, reproduce

    found = reproduce.discover()
    assert found == SOURCES
    assert [p.name[:2] for p in found] == [f"{i:02d}" for i in range(1, len(found) + 1)]
    assert [p.name for p in reproduce.discover(only=["06"])] == ["06_learning.ipynb"]
    toc = book._toc(found)
    assert toc.index("notebooks/05_results") < toc.index("notebooks/06_learning")


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_source_notebook_carries_no_outputs(path):
    nb = json.loads(path.read_text())
    dirty = [i for i, c in enumerate(nb["cells"]) if c["cell_type"] == "code"
             and (c.get("outputs") or c.get("execution_count") is not None)]
    assert not dirty, f"{path.name}: code cells {dirty} carry outputs; clear them before committing"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_source_notebook_has_one_parameters_cell(path):
    nb = json.loads(path.read_text())
    tagged = [c for c in nb["cells"] if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(tagged) == 1
    assert "smoke" in "".join(tagged[0]["source"])


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_every_source_notebook_has_a_golden_copy_of_the_same_code(path):
    golden = GOLDEN / path.name
    assert golden.is_file(), f"no golden copy {golden}; regenerate it (README, 'Tests')"
    source_code = [c["source"] for c in json.loads(path.read_text())["cells"]
                   if c["cell_type"] == "code"]
    golden_cells = json.loads(golden.read_text())["cells"]
    golden_code = [c["source"] for c in golden_cells if c["cell_type"] == "code"
                   and "injected-parameters" not in c.get("metadata", {}).get("tags", [])]
    normalise = lambda cells: ["".join(s) if isinstance(s, list) else s for s in cells]  # noqa: E731
    assert normalise(golden_code) == normalise(source_code), (
        f"{golden} is stale: its code differs from {path}; regenerate it"
    )


# The executed copies checked below: the golden copies, or a folder of freshly
# executed notebooks (``crowdnav reproduce --smoke --output DIR``) named by
# $CROWDNAV_EXECUTED, to check a change before the goldens are regenerated.
EXECUTED = Path(os.environ.get("CROWDNAV_EXECUTED") or GOLDEN)


def _executed(name):
    path = EXECUTED / name
    if not path.is_file():
        pytest.fail(f"no executed copy {path}; "
                    f"run `crowdnav reproduce --smoke --output {EXECUTED}`")
    return json.loads(path.read_text())


def _source(cell):
    return "".join(cell["source"]) if isinstance(cell["source"], list) else cell["source"]


def _shows(cell, mime):
    return any(mime in o.get("data", {}) for o in cell.get("outputs", []))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: p.name)
def test_every_cell_that_saves_a_figure_shows_it(path):
    """A figure written to figures/ is also on the page, where it is made
    (nbval does not compare images, so it would not notice)."""
    cells = [c for c in _executed(path.name)["cells"] if c["cell_type"] == "code"]
    saving = [i for i, c in enumerate(cells, start=1) if "savefig(" in _source(c)]
    blank = [i for i, c in enumerate(cells, start=1)
             if i in saving and not _shows(c, "image/png")]
    assert saving, f"{path.name} saves no figure; the test looks for savefig( calls"
    assert not blank, (f"{EXECUTED / path.name}: code cells {blank} save a figure but show "
                       "no image")


def test_notebook_04_shows_both_episodes_as_animations():
    cells = [c for c in _executed("04_planning.ipynb")["cells"] if c["cell_type"] == "code"]
    animations = [c for c in cells if "animation_html(" in _source(c)]
    assert len(animations) == 2, "one D* Lite episode and one RL episode, animated"
    for cell in animations:
        html = "".join("".join(o["data"]["text/html"]) for o in cell.get("outputs", [])
                       if "text/html" in o.get("data", {}))
        assert "<img id=" in html and "animation" in html.lower(), (
            "an animation cell shows no to_jshtml player")
